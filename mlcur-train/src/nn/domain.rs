//! What a network model maps from and to: the dimensions, the standardisation it trained in,
//! the training contexts' range, and the ProMP its outputs play on.

use faer::Mat;

use super::net::{NnResult, Standardiser, tensor};
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::model::ProMpSettings;

/// The data side of a network model.
#[derive(Debug, Clone, PartialEq)]
pub struct Domain {
    /// Context dimension C.
    pub context_dim: usize,
    /// Output dimension W.
    pub output_dim: usize,
    /// Standardisation of the contexts.
    pub contexts: Standardiser,
    /// Standardisation of the outputs.
    pub samples: Standardiser,
    /// Per-dimension range of the training contexts.
    pub context_bounds: Vec<(f64, f64)>,
    /// ProMP settings, for models over ProMP weights.
    pub promp: Option<ProMpSettings>,
}

impl Domain {
    /// The domain of a training set.
    pub(crate) fn of(data: &SampleSet) -> Self {
        let (n, c) = data.contexts.shape();
        let context_bounds = (0..c)
            .map(|j| {
                (0..n).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
                    let v = data.contexts[(i, j)];
                    (lo.min(v), hi.max(v))
                })
            })
            .collect();
        Domain {
            context_dim: c,
            output_dim: data.sample_dim(),
            contexts: Standardiser::fit(&data.contexts),
            samples: Standardiser::fit(&data.samples),
            context_bounds,
            promp: None,
        }
    }

    /// The standardised contexts and samples of `data` as tensors.
    pub(crate) fn tensors(
        &self,
        data: &SampleSet,
    ) -> NnResult<(candle_core::Tensor, candle_core::Tensor)> {
        let n = data.len();
        Ok((
            tensor(self.contexts.apply(&data.contexts), n, self.context_dim)?,
            tensor(self.samples.apply(&data.samples), n, self.output_dim)?,
        ))
    }

    /// [`Domain::tensors`] after checking the data's widths against the model's.
    pub(crate) fn check_samples(
        &self,
        data: &SampleSet,
    ) -> NnResult<(candle_core::Tensor, candle_core::Tensor)> {
        if data.context_dim() != self.context_dim || data.sample_dim() != self.output_dim {
            return Err(TrainError::Shape(format!(
                "the model maps {} -> {} values, the data has {} -> {}",
                self.context_dim,
                self.output_dim,
                data.context_dim(),
                data.sample_dim()
            )));
        }
        self.tensors(data)
    }

    /// Checks a batch of contexts and standardises it.
    pub(crate) fn contexts_tensor(&self, contexts: &Mat<f64>) -> NnResult<candle_core::Tensor> {
        if contexts.ncols() != self.context_dim {
            return Err(TrainError::Shape(format!(
                "contexts have {} columns, the model expects {}",
                contexts.ncols(),
                self.context_dim
            )));
        }
        for i in 0..contexts.nrows() {
            if let Some(j) = (0..contexts.ncols()).find(|&j| !contexts[(i, j)].is_finite()) {
                return Err(TrainError::Shape(format!(
                    "contexts row {i}: context value {j} is {} (must be finite)",
                    contexts[(i, j)]
                )));
            }
        }
        crate::memory::check(
            || format!("{} predictions of {} values", contexts.nrows(), self.output_dim),
            (contexts.nrows() as u64)
                .checked_mul(8 * self.output_dim as u64 + 64)
                .and_then(crate::memory::f64s),
        )?;
        tensor(self.contexts.apply(contexts), contexts.nrows(), self.context_dim)
    }
}
