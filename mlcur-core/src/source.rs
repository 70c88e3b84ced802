//! What the encoder reads a model from. The trainer implements it for its own (heap, f64) model,
//! the core for its fixed-size models, so both write files through the same encoder.

use crate::error::Field;
use crate::format::{Dims, Slot};

/// Read access to every value of a model, in `f64` (the encoder rounds to the file's scalar).
///
/// Cholesky accessors are asked for the lower triangle only (`row >= col`).
pub trait ModelSource {
    /// The model's dimensions.
    fn dims(&self) -> Dims;
    /// p(o) (only asked for context-gated models).
    fn prior(&self, o: usize) -> f64;
    /// Training range of context dimension `dim`: (lower, upper).
    fn context_bounds(&self, dim: usize) -> (f64, f64);
    /// Entry `i` of the mean of p(c|o).
    fn context_mean(&self, o: usize, i: usize) -> f64;
    /// Entry (row, col) of the lower Cholesky factor of the precision of p(c|o).
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64;
    /// Softmax gating weight of component `o` for input `input` (C = the bias); only asked for
    /// softmax-gated models.
    fn gating_weight(&self, o: usize, input: usize) -> f64 {
        let _ = (o, input);
        0.0
    }
    /// Entry of A_o: coefficient of input `input` (C = the bias) for output `output`.
    fn expert(&self, o: usize, input: usize, output: usize) -> f64;
    /// Entry (row, col) of the lower Cholesky factor of the expert covariance (only when S > 0).
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        let _ = (o, row, col);
        0.0
    }
    /// 1/2 ln |S_o| of component `o` (only asked when [`Dims::expert_log_det`] is set).
    fn expert_half_log_det(&self, o: usize) -> f64 {
        let _ = o;
        0.0
    }
    /// ProMP basis width h (ProMP models only).
    fn basis_width(&self) -> f64 {
        0.0
    }
    /// ProMP basis centre `b` (ProMP models only).
    fn basis_centre(&self, b: usize) -> f64 {
        let _ = b;
        0.0
    }
    /// ProMP movement duration in seconds, if known (ProMP models only).
    fn duration(&self) -> Option<f64> {
        None
    }
}

/// The value of `slot` in `src` (the duration slot reads as 0 when absent).
pub(crate) fn value_of(src: &impl ModelSource, slot: &Slot) -> f64 {
    let Slot { component: o, row, col, .. } = *slot;
    match slot.field {
        Field::Prior => src.prior(o),
        Field::ContextBounds => {
            let (lo, hi) = src.context_bounds(row);
            if col == 0 { lo } else { hi }
        }
        Field::ContextMean => src.context_mean(o, row),
        Field::ContextPrecision => src.context_precision_cholesky(o, row, col),
        Field::GatingWeights => src.gating_weight(o, row),
        Field::ExpertMean => src.expert(o, row, col),
        Field::ExpertCovariance => src.expert_covariance_cholesky(o, row, col),
        Field::ExpertLogDet => src.expert_half_log_det(o),
        Field::BasisWidth => src.basis_width(),
        Field::BasisCentres => src.basis_centre(row),
        Field::Duration => src.duration().unwrap_or(0.0),
    }
}
