//! `mlcur-train`: the workstation side of mlcur. Reads demonstrations, fits ProMPs, trains ML-Cur
//! and its baselines, and writes model files through `mlcur-core`'s encoder.
//!
//! ```
//! use faer::Mat;
//! use mlcur_train::{MlCurParams, SampleSet, mlcur};
//!
//! // Two modes for the same contexts: w = 2 c + 1 (70%) and w = -2 c - 1 (30%).
//! let n = 200;
//! let c = Mat::from_fn(n, 1, |i, _| (i % 50) as f64 / 50.0);
//! let w = Mat::from_fn(n, 1, |i, _| if i % 10 < 7 { 2.0 * c[(i, 0)] + 1.0 } else { -2.0 * c[(i, 0)] - 1.0 });
//! let data = SampleSet::new(c, w, "example".as_ref())?;
//! let fit = mlcur::fit(&data, &MlCurParams::new(2).seed(1).check()?)?;
//! assert_eq!(fit.model.components(), 2);
//! assert!(fit.report.n_iter > 0);
//! # Ok::<(), mlcur_train::TrainError>(())
//! ```
#![warn(clippy::missing_errors_doc)]

mod batch;
mod component;
pub mod data;
mod driver;
mod dual;
pub mod em;
mod error;
mod export;
mod fastexp;
mod fastln;
mod init;
pub mod knn;
mod learner;
mod linalg;
pub mod memory;
pub mod mlcur;
mod model;
pub mod nn;
pub mod output;
mod params;
pub mod pipe;
pub mod predict;
mod prepared;
pub mod promp_fit;
#[cfg(feature = "python")]
mod python;
mod report;
pub mod scores;
pub mod synthetic;
mod wide;

pub use data::{Demonstration, SampleSet};
pub use dual::{ALPHA_MAX, ALPHA_MIN, AlphaSolution};
pub use error::TrainError;
pub use fastexp::log_sum_exp;
pub use learner::Fit;
pub use mlcur::CurriculumWeights;
pub use model::{Expert, GatingModel, MixtureModel, ProMpSettings};
pub use output::{Outputs, write_atomically};
pub use params::{
    Ablation, Alpha, CommonParams, DEFAULT_GATING, DEFAULT_INIT, DEFAULT_N_INIT, EffectiveSamples,
    EmParams, EmValidParams, GatingFit, Init, KMEANS_SEEDINGS, MAX_COMPONENTS, MAX_ITER,
    MAX_N_INIT, MlCurParams, MlCurValidParams, Overcommit, WIDENING_SHARE,
};
pub use report::{FitReport, Iteration, Observer, Step, StepTimer, StepTimes, Unobserved};
