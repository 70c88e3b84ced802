//! The Franka Panda obstacle-avoidance task (the paper's real-robot task) in MuJoCo.

pub mod demonstrator;
pub mod fits;
pub mod geometry;
pub mod playback;
pub mod plot;
pub mod run;
pub mod scene;
pub mod seeds;
pub mod selection;
