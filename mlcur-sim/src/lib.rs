//! `mlcur-sim`: tasks and verification for mlcur models.
//!
//! - [`planar`]: the paper's planar reacher, kinematics only.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod baselines;
pub mod chart;
pub mod core_model;
pub mod demonstration;
pub mod evaluate;
pub mod ik;
pub mod kept;
pub mod panda;
pub mod physics;
pub mod planar;
pub mod table_tennis;
