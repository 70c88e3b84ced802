//! The planar reacher (paper Fig. 2): a 10-link arm reaching 2-D targets around three boxes.

pub mod arm;
pub mod demonstrator;
pub mod experiment;
pub mod plot;
pub mod starts;
