//! Training state to a [`MixtureModel`]: context bounds from the data, precisions from the
//! context covariances, the prior, and the experts.

use faer::Mat;

use crate::component::Component;
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::linalg::{half_log_det, precision_cholesky};
use crate::model::{Expert, GatingModel, MixtureModel};

/// Builds the model of `components`; with `softmax` gating weights (K x (C + 1)) an EM model,
/// otherwise ML-Cur's context gating with a uniform prior (every curriculum sums to 1, so
/// p(o) = sum_i nu_oi / K = 1 / K).
pub(crate) fn to_model(
    data: &SampleSet,
    components: &[Component],
    softmax: Option<Mat<f64>>,
    store_covariance: bool,
) -> Result<MixtureModel, TrainError> {
    let (c, w, k) = (data.context_dim(), data.sample_dim(), components.len());
    let context_bounds = (0..c)
        .map(|j| {
            let col = (0..data.len()).map(|i| data.contexts[(i, j)]);
            let lo = col.clone().fold(f64::INFINITY, f64::min);
            let hi = col.fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        })
        .collect();
    let gating = match softmax {
        Some(weights) => GatingModel::Softmax { weights },
        None => GatingModel::Context {
            prior: vec![1.0 / k as f64; k],
            means: components.iter().map(|comp| comp.context_mean.clone()).collect(),
            precision_cholesky: components
                .iter()
                .map(|comp| precision_cholesky(comp.context_cholesky.as_ref()))
                .collect::<Result<_, _>>()?,
        },
    };
    let experts = components
        .iter()
        .map(|comp| Expert {
            matrix: comp.expert.clone(),
            covariance_cholesky: store_covariance.then(|| comp.expert_cholesky.clone()),
            half_log_det: Some(half_log_det(comp.expert_cholesky.as_ref())),
        })
        .collect();
    Ok(MixtureModel { context_dim: c, output_dim: w, context_bounds, gating, experts, promp: None })
}
