//! `mlcur-train`: the workstation side of mlcur. Reads demonstrations, fits ProMPs, trains ML-Cur
//! and its baselines, and writes model files through `mlcur-core`'s encoder.
//!
//! This first version holds the trainer's model type, its file I/O and seeded synthetic models;
//! the learners follow.

mod error;
mod model;
pub mod synthetic;

pub use error::TrainError;
pub use model::{Component, MixtureModel, ProMpSettings, write_atomically};
