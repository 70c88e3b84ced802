//! The Franka Panda obstacle-avoidance task (the paper's real-robot task) in MuJoCo.

pub mod demonstrator;
pub mod experiment;
pub mod geometry;
pub mod scene;
