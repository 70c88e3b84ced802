//! One mixture component during training: a context Gaussian and a linear-Gaussian expert, their
//! weighted maximum-likelihood fit (the M-step shared by ML-Cur and EM) and their log-densities
//! on all samples at once.

use faer::Mat;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::data::SampleSet;
use crate::error::TrainError;
use crate::linalg::{self, cholesky};

/// Ridge on the expert slopes (not the bias): keeps the normal equations solvable for
/// collinear or constant contexts without visibly biasing the fit.
const SLOPE_RIDGE: f64 = 1e-10;

/// A component's parameters.
#[derive(Debug, Clone)]
pub(crate) struct Component {
    /// Mean of p(c|o).
    pub context_mean: Vec<f64>,
    /// Lower Cholesky factor of the covariance of p(c|o).
    pub context_cholesky: Mat<f64>,
    /// A, (C + 1) x W.
    pub expert: Mat<f64>,
    /// Lower Cholesky factor of the expert covariance.
    pub expert_cholesky: Mat<f64>,
}

/// The data in the forms every iteration needs.
#[derive(Debug)]
pub(crate) struct Prepared<'a> {
    pub data: &'a SampleSet,
    /// [c; 1] rows.
    pub design: Mat<f64>,
}

impl<'a> Prepared<'a> {
    pub fn new(data: &'a SampleSet) -> Self {
        Prepared { data, design: linalg::design(data.contexts.as_ref()) }
    }
}

impl Component {
    /// Weighted fit: `w` holds one weight per sample, summing to 1.
    pub fn fit(p: &Prepared<'_>, w: &[f64], reg_covar: f64) -> Result<Component, TrainError> {
        let (mean, cov) = linalg::weighted_moments(p.data.contexts.as_ref(), w);
        let context_cholesky = cholesky(cov.as_ref(), reg_covar)?;
        let expert = linalg::weighted_least_squares(
            p.design.as_ref(),
            p.data.samples.as_ref(),
            w,
            SLOPE_RIDGE,
        )?;
        let r = linalg::residuals(p.design.as_ref(), p.data.samples.as_ref(), expert.as_ref());
        let (_, rcov) = weighted_moments_zero_mean(r.as_ref(), w);
        let expert_cholesky = cholesky(rcov.as_ref(), reg_covar)?;
        Ok(Component { context_mean: mean, context_cholesky, expert, expert_cholesky })
    }

    /// The reference's random start: expert matrix entries ~ N(0, 1), expert covariance = sample
    /// covariance of w, context mean = the given data context, context covariance = sample
    /// covariance of c.
    pub fn random(
        p: &Prepared<'_>,
        context_index: usize,
        reg_covar: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, TrainError> {
        let n = p.data.len();
        let uniform = vec![1.0 / n as f64; n];
        let (_, ccov) = linalg::weighted_moments(p.data.contexts.as_ref(), &uniform);
        let (_, wcov) = linalg::weighted_moments(p.data.samples.as_ref(), &uniform);
        let (c, w) = (p.data.context_dim(), p.data.sample_dim());
        Ok(Component {
            context_mean: (0..c).map(|j| p.data.contexts[(context_index, j)]).collect(),
            context_cholesky: cholesky(ccov.as_ref(), reg_covar)?,
            expert: Mat::from_fn(c + 1, w, |_, _| StandardNormal.sample(rng)),
            expert_cholesky: cholesky(wcov.as_ref(), reg_covar)?,
        })
    }

    /// ln N(w_i | A^T [c_i; 1], S) for every sample.
    pub fn expert_log_density(&self, p: &Prepared<'_>) -> Vec<f64> {
        let r = linalg::residuals(p.design.as_ref(), p.data.samples.as_ref(), self.expert.as_ref());
        linalg::gaussian_log_density_rows(r.as_ref(), self.expert_cholesky.as_ref())
    }

    /// ln N(c_i | mu, Sigma) for every sample.
    pub fn context_log_density(&self, p: &Prepared<'_>) -> Vec<f64> {
        let c = &p.data.contexts;
        let centred = Mat::from_fn(c.nrows(), c.ncols(), |i, j| c[(i, j)] - self.context_mean[j]);
        linalg::gaussian_log_density_rows(centred.as_ref(), self.context_cholesky.as_ref())
    }
}

/// Weighted second moment of rows that already have zero weighted mean (residuals).
fn weighted_moments_zero_mean(r: faer::MatRef<'_, f64>, w: &[f64]) -> (Vec<f64>, Mat<f64>) {
    let scaled = Mat::from_fn(r.nrows(), r.ncols(), |i, j| r[(i, j)] * w[i].sqrt());
    let mut cov = Mat::<f64>::zeros(r.ncols(), r.ncols());
    faer::linalg::matmul::matmul(
        cov.as_mut(),
        faer::Accum::Replace,
        scaled.transpose(),
        scaled.as_ref(),
        1.0,
        faer::Par::Seq,
    );
    (vec![0.0; r.ncols()], cov)
}
