//! The paper's network baselines and EIM: a mixture density network ([`mdn`]), a conditional
//! normalising flow ([`flow`]) and Expected Information Maximisation for a mixture of linear
//! experts ([`eim`]), all on candle's CPU device in f64.
//!
//! The MDN and the flow are host models: they are written as safetensors files with an mlcur
//! header ([`host_file`]) and predict through [`HostModel`] and `mlcur-train predict`. They do
//! not run in firmware (`docs/firmware.md` says what it would take). EIM's result is a mixture
//! of linear experts, a [`crate::MixtureModel`] like EM's, so it ships in the model file and
//! runs in the core.

mod domain;
pub mod eim;
pub mod flow;
pub mod host_file;
pub mod mdn;
mod net;
mod params;

pub use domain::Domain;
pub use host_file::{AnyModel, HostFileError, HostModel, is_host_model};
pub use net::{Observer, Progress, Standardiser, TrainingReport};
pub use params::{
    EimParams, EimValidParams, FlowParams, FlowValidParams, MAX_COUPLINGS, MAX_EPOCHS, MAX_LAYERS,
    MAX_WIDTH, MdnParams, MdnValidParams, NetParams,
};

use crate::data::SampleSet;
use crate::error::TrainError;

/// The network learners need a context, and enough samples to hold some out.
fn require_samples(data: &SampleSet, validation: f64) -> Result<(), TrainError> {
    if data.context_dim() == 0 {
        return Err(TrainError::Infeasible(
            "the network learners map a context to the samples, and this data has no context \
             columns: use --method em or mlcur for an unconditional mixture"
                .into(),
        ));
    }
    let least = if validation > 0.0 { 4 } else { 2 };
    if data.len() < least {
        return Err(TrainError::Infeasible(format!(
            "{} samples: a network needs at least {least}{}",
            data.len(),
            if validation > 0.0 { " (some are held out to stop early)" } else { "" }
        )));
    }
    Ok(())
}
