//! What the encoder reads a model from. The trainer implements it for its own (heap, f64) model,
//! the core for its fixed-size models, so both write files through the same encoder.

use nalgebra::SMatrix;

use crate::dims::{Dims, ModelKind};
use crate::error::Field;
use crate::format::Slot;
use crate::mixture::Mixture;
use crate::model::ProMpModel;
use crate::real::Real;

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

fn get<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, r: usize, c: usize) -> f64 {
    m.get((r, c)).map_or(0.0, |x| x.to_f64())
}

impl<T: Real, const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize>
    ModelSource for Mixture<T, K, C, C1, W, S>
{
    fn dims(&self) -> Dims {
        // With S = W the log-determinants follow from the factors and are not stored again.
        let expert_log_det = S == 0 && self.has_log_det;
        Dims { gating: self.gating_kind(), expert_log_det, ..Self::dims() }
    }
    fn prior(&self, o: usize) -> f64 {
        self.prior.get(o).map_or(0.0, |x| x.to_f64())
    }
    fn gating_weight(&self, o: usize, input: usize) -> f64 {
        self.gating_weights.get(o).and_then(|g| g.get(input)).map_or(0.0, |x| x.to_f64())
    }
    fn context_bounds(&self, dim: usize) -> (f64, f64) {
        let lo = self.context_lower.get(dim).map_or(0.0, |x| x.to_f64());
        let hi = self.context_upper.get(dim).map_or(0.0, |x| x.to_f64());
        (lo, hi)
    }
    fn context_mean(&self, o: usize, i: usize) -> f64 {
        self.context_mean.get(o).and_then(|m| m.get(i)).map_or(0.0, |x| x.to_f64())
    }
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.context_precision.get(o).map_or(0.0, |m| get(m, row, col))
    }
    fn expert(&self, o: usize, input: usize, output: usize) -> f64 {
        self.expert.get(o).map_or(0.0, |m| get(m, input, output))
    }
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.expert_covariance.get(o).map_or(0.0, |m| get(m, row, col))
    }
    fn expert_half_log_det(&self, o: usize) -> f64 {
        self.expert_half_log_det.get(o).map_or(0.0, |x| x.to_f64())
    }
}

impl<
    T: Real,
    const K: usize,
    const C: usize,
    const C1: usize,
    const D: usize,
    const B: usize,
    const W: usize,
    const S: usize,
> ModelSource for ProMpModel<T, K, C, C1, D, B, W, S>
{
    fn dims(&self) -> Dims {
        Dims { kind: ModelKind::ProMp, joints: D, basis: B, ..ModelSource::dims(&self.mixture) }
    }
    fn prior(&self, o: usize) -> f64 {
        ModelSource::prior(&self.mixture, o)
    }
    fn gating_weight(&self, o: usize, input: usize) -> f64 {
        ModelSource::gating_weight(&self.mixture, o, input)
    }
    fn context_bounds(&self, dim: usize) -> (f64, f64) {
        ModelSource::context_bounds(&self.mixture, dim)
    }
    fn context_mean(&self, o: usize, i: usize) -> f64 {
        ModelSource::context_mean(&self.mixture, o, i)
    }
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        ModelSource::context_precision_cholesky(&self.mixture, o, row, col)
    }
    fn expert(&self, o: usize, input: usize, output: usize) -> f64 {
        ModelSource::expert(&self.mixture, o, input, output)
    }
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        ModelSource::expert_covariance_cholesky(&self.mixture, o, row, col)
    }
    fn expert_half_log_det(&self, o: usize) -> f64 {
        ModelSource::expert_half_log_det(&self.mixture, o)
    }
    fn basis_width(&self) -> f64 {
        self.promp.basis.width.to_f64()
    }
    fn basis_centre(&self, b: usize) -> f64 {
        self.promp.basis.centres.get(b).map_or(0.0, |x| x.to_f64())
    }
    fn duration(&self) -> Option<f64> {
        self.promp.duration().map(|d| d.to_f64())
    }
}
