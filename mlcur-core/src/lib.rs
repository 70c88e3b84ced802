//! `mlcur-core`: heap-free inference for ML-Cur models, for robot controller firmware.
//!
//! An ML-Cur model (Li et al., "Curriculum-Based Imitation of Versatile Skills", ICRA 2023) is a
//! mixture of linear experts p(w|c) = sum_o p(o|c) N(w | A_o^T [c; 1], S_o) whose gating comes from
//! a Gaussian context distribution per component, p(o|c) = p(c|o) p(o) / p(c). Over ProMP weights
//! w, each prediction is a joint trajectory. This crate turns a task context into that trajectory,
//! step by step, with fixed work per step and no allocation:
//!
//! - [`Mixture`]: gating p(o|c), expert means, the mode prediction and sampling with caller-supplied
//!   random numbers;
//! - [`ProMp`] / [`Basis`]: normalised Gaussian radial basis functions and the joint positions and
//!   velocities they give;
//! - [`Chain`] / [`Cylinder`]: the robot's collision geometry and the task's obstacles, for the
//!   check a controller runs before it moves ([`ProMpModel::weights_passing`]);
//! - [`ProMpModel`]: both, decoded from a model file (format in `docs/model-format.md`);
//! - [`inference`]: the mixture's inference over run-time-sized slices, which [`Mixture`] and
//!   the trainer's model both call;
//! - [`panda`]: the Franka Panda obstacle task's constants, limits, obstacles and goal;
//! - `encode` (feature `host`) and [`read`]: the encoder the trainer writes files with and the
//!   run-time-sized reader host tools use, so there is one definition of the format.
//!
//! Without features the crate is decoding and inference only. The `host` feature adds the
//! encoder, `ModelSource`, `read_f64` and the fitting of a solid's enclosures.
//!
//! Sizes are const generics: `K` components, context dimension `C` (and `C1 = C + 1`), `D` joints,
//! `B` basis functions (and `W = D * B` weights), `S` in {0, W} for the stored expert covariance.
//! Stable Rust cannot write `C + 1` in a type, so the derived sizes are parameters checked at
//! compile time.
//!
//! ```
//! use mlcur_core::{Dims, Gating, ModelKind, ModelSource, ProMpModel, encode, encoded_len};
//!
//! // A one-component ProMP model (1-D context, 1 joint, 2 basis functions) from any source; the
//! // trainer implements `ModelSource` for its own models.
//! struct Tiny;
//! impl ModelSource for Tiny {
//!     fn dims(&self) -> Dims {
//!         Dims { kind: ModelKind::ProMp, gating: Gating::Context, components: 1, context: 1, output: 2, covariance: 0, joints: 1, basis: 2, expert_log_det: false }
//!     }
//!     fn prior(&self, _: usize) -> f64 { 1.0 }
//!     fn context_bounds(&self, _: usize) -> (f64, f64) { (-1.0, 1.0) }
//!     fn context_mean(&self, _: usize, _: usize) -> f64 { 0.0 }
//!     fn context_precision_cholesky(&self, _: usize, _: usize, _: usize) -> f64 { 1.0 }
//!     // weight b = 2 c + b: the start and end positions grow with the context
//!     fn expert(&self, _: usize, input: usize, output: usize) -> f64 {
//!         if input == 0 { 2.0 } else { output as f64 }
//!     }
//!     fn basis_width(&self) -> f64 { 0.1 }
//!     fn basis_centre(&self, b: usize) -> f64 { b as f64 }
//!     fn duration(&self) -> Option<f64> { Some(2.0) }
//! }
//!
//! let mut file = [0u8; 256];
//! let n = encode::<f32>(&Tiny, &mut file)?;
//! assert_eq!(n, encoded_len::<f32>(&Tiny)?);
//!
//! // Firmware side: decode in place, then evaluate.
//! let mut model = ProMpModel::<f32, 1, 1, 2, 1, 2, 2, 0>::zeroed();
//! model.decode_into(&file[..n])?;
//! let (mut q, mut qd) = ([[0.0f32; 1]; 5], [[0.0f32; 1]; 5]);
//! model.trajectory(&[0.5], None, &mut q, &mut qd)?;
//! assert!(q[0][0] < q[4][0] && qd[2][0] > 0.0);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![warn(clippy::missing_errors_doc)]

#[cfg(test)]
extern crate std;

pub mod basis;
mod chain;
mod clearance;
mod decode;
mod dims;
#[cfg(feature = "host")]
mod enclosure;
#[cfg(feature = "host")]
mod encode;
mod error;
pub mod format;
mod gjk;
pub mod inference;
mod limits;
mod mixture;
mod model;
pub mod panda;
mod pose;
pub mod promp;
mod real;
mod solid;
#[cfg(feature = "host")]
mod source;
mod state;
pub mod table_tennis;

pub use basis::Basis;
pub use chain::{Chain, Contact};
pub use clearance::{Clearance, Goal, SWEEP_DEPTH};
#[cfg(feature = "host")]
pub use decode::read_f64;
pub use decode::{read, read_header};
pub use dims::{Dimension, Dims, Gating, ModelKind};
#[cfg(feature = "host")]
pub use encode::{encode, encoded_len};
pub use error::{
    ChainPart, DecodeError, EncodeError, Field, GeometryError, InputError, LimitsError, ModelError,
};
pub use format::{Header, Slot};
pub use inference::argmax;
pub use limits::{JointLimits, Limit, Violation};
pub use mixture::{Mixture, Rule};
pub use model::ProMpModel;
pub use pose::Pose;
pub use promp::{ProMp, Steps};
pub use real::{Real, ScalarType};
pub use solid::{Cylinder, Solid};
#[cfg(feature = "host")]
pub use source::ModelSource;
pub use state::State;
