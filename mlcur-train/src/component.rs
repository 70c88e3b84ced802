//! One mixture component during training: a context Gaussian and a linear-Gaussian expert, their
//! weighted maximum-likelihood fit (the M-step shared by ML-Cur and EM) and their log-densities
//! on all samples at once.
//!
//! The loops over samples live in [`crate::batch`]; this file turns parameters into the linear
//! maps those loops apply, and weighted moments back into parameters.

use std::sync::Mutex;

use faer::Mat;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::batch::{Batch, Moments, Whitening, packed};
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::linalg::{self, LN_2PI, cholesky, half_log_det, solve_lower_in_place};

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
    /// [c; 1] rows, N x (C + 1) (the softmax gating's inputs).
    pub design: Mat<f64>,
    /// The chunked, centred copy the hot loops run on.
    batch: Batch,
    /// The moments' buffers, reused by every M-step (megabytes at large N: allocating them
    /// anew each time cost page faults and zeroing).
    moments: Mutex<Moments>,
}

impl<'a> Prepared<'a> {
    pub fn new(data: &'a SampleSet) -> Self {
        Prepared {
            data,
            design: linalg::design(data.contexts.as_ref()),
            batch: Batch::new(data.contexts.as_ref(), data.samples.as_ref()),
            moments: Mutex::default(),
        }
    }

    fn n(&self) -> usize {
        self.data.len()
    }

    fn c(&self) -> usize {
        self.data.context_dim()
    }

    /// (expert, context) log-densities of every sample under each component.
    pub fn log_densities(&self, comps: &[Component]) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.batch.log_densities(&self.maps(comps))
    }

    /// The linear maps [`Self::log_densities_of`] applies, one per component.
    pub fn maps(&self, comps: &[Component]) -> Vec<Whitening> {
        comps.par_iter().map(|c| c.whitening(&self.batch)).collect()
    }

    /// [`Self::log_densities`] from the components' maps, into `out` (its vectors reused).
    pub fn log_densities_of(&self, maps: &[Whitening], out: &mut Vec<(Vec<f64>, Vec<f64>)>) {
        self.batch.log_densities_into(maps, out);
    }

    /// The weighted fit of one component per weight vector (each summing to 1).
    pub fn fit(&self, weights: &[&[f64]], reg_covar: f64) -> Result<Vec<Component>, TrainError> {
        let mut m = self.moments.lock().unwrap_or_else(|e| e.into_inner());
        self.batch.moments_into(weights, &mut m);
        (0..m.len())
            .into_par_iter()
            .map(|o| Component::from_moments(&self.batch, &m.component(o), reg_covar))
            .collect()
    }

    /// [`Self::fit`], with each component's map for the next log-densities made in the same
    /// parallel task (one parallel region fewer per iteration).
    pub fn fit_with_maps(
        &self,
        weights: &[&[f64]],
        reg_covar: f64,
    ) -> Result<(Vec<Component>, Vec<Whitening>), TrainError> {
        let mut m = self.moments.lock().unwrap_or_else(|e| e.into_inner());
        self.batch.moments_into(weights, &mut m);
        let fitted: Vec<(Component, Whitening)> = (0..m.len())
            .into_par_iter()
            .map(|o| {
                let c = Component::from_moments(&self.batch, &m.component(o), reg_covar)?;
                let map = c.whitening(&self.batch);
                Ok((c, map))
            })
            .collect::<Result<_, TrainError>>()?;
        Ok(fitted.into_iter().unzip())
    }
}

/// L^-1 of a lower triangular L.
fn inverse_lower(l: &Mat<f64>) -> Mat<f64> {
    let mut x = Mat::<f64>::identity(l.nrows(), l.nrows());
    solve_lower_in_place(l.as_ref(), x.as_mut());
    x
}

impl Component {
    /// The weighted maximum-likelihood fit from the weighted moments of [c - c_mean; 1; w - w_mean]
    /// (packed lower triangle, see [`Batch::moments`]). The regression runs on the moments about
    /// the weighted means (the bias is recovered after), which keeps it well conditioned for
    /// large offsets; the ridge touches the slopes only; the residual covariance is the Schur
    /// complement S_ww - S_wc B.
    fn from_moments(batch: &Batch, m: &[f64], reg_covar: f64) -> Result<Component, TrainError> {
        let f = batch.features();
        let c = batch.context_centre.len();
        let d = f - c - 1;
        let g = |a: usize, b: usize| m[packed(a, b)];
        // Feature index of context j is j, of sample j is c + 1 + j; c is the constant 1.
        let total = g(c, c);
        if !(total > 0.0 && total.is_finite()) {
            return Err(TrainError::Infeasible(
                "a component's data weights sum to 0 or are not finite".into(),
            ));
        }
        let mean: Vec<f64> = (0..f).map(|a| g(a, c) / total).collect();
        let cov = |a: usize, b: usize| g(a, b) / total - mean[a] * mean[b];
        let context_cov = Mat::from_fn(c, c, &cov);
        let context_cholesky = cholesky(context_cov.as_ref(), reg_covar)?;
        // Slopes B = (S_cc + ridge)^-1 S_cw.
        let mut slopes = Mat::from_fn(c, d, |i, j| cov(i, c + 1 + j));
        if c > 0 {
            let mut normal = context_cov;
            for j in 0..c {
                normal[(j, j)] += SLOPE_RIDGE;
            }
            linalg::solve_spd_in_place(normal.as_ref(), slopes.as_mut())?;
        }
        let residual = Mat::from_fn(d, d, |i, j| {
            let explained: f64 = (0..c).map(|k| cov(c + 1 + i, k) * slopes[(k, j)]).sum();
            cov(c + 1 + i, c + 1 + j) - explained
        });
        let context_mean: Vec<f64> = (0..c).map(|j| mean[j] + batch.context_centre[j]).collect();
        let expert = Mat::from_fn(c + 1, d, |i, j| {
            if i < c {
                slopes[(i, j)]
            } else {
                mean[c + 1 + j] + batch.sample_centre[j]
                    - (0..c).map(|k| slopes[(k, j)] * context_mean[k]).sum::<f64>()
            }
        });
        Ok(Component {
            context_mean,
            context_cholesky,
            expert,
            expert_cholesky: cholesky(residual.as_ref(), reg_covar)?,
        })
    }

    /// Both log-densities as one linear map of the batch's feature vector (see [`Whitening`]).
    fn whitening(&self, batch: &Batch) -> Whitening {
        let f = batch.features();
        let c = self.context_mean.len();
        let d = self.expert.ncols();
        let lc = inverse_lower(&self.context_cholesky);
        let le = inverse_lower(&self.expert_cholesky);
        let mut rows = vec![0.0; (c + d) * f];
        let mut ends = Vec::with_capacity(c + d);
        // Context rows: L_c^-1 [I | -(mu - c_mean)].
        let shift: Vec<f64> =
            (0..c).map(|j| self.context_mean[j] - batch.context_centre[j]).collect();
        for r in 0..c {
            let row = &mut rows[r * f..(r + 1) * f];
            for j in 0..=r {
                row[j] = lc[(r, j)];
            }
            row[c] = -(0..=r).map(|j| lc[(r, j)] * shift[j]).sum::<f64>();
            ends.push(c + 1);
        }
        // Expert rows: L_e^-1 [-A_c^T | -offset | I], the residual in centred coordinates having
        // offset = bias + A_c^T c_mean - w_mean.
        let offset: Vec<f64> = (0..d)
            .map(|j| {
                self.expert[(c, j)]
                    + (0..c).map(|k| self.expert[(k, j)] * batch.context_centre[k]).sum::<f64>()
                    - batch.sample_centre[j]
            })
            .collect();
        for r in 0..d {
            let row = &mut rows[(c + r) * f..(c + r + 1) * f];
            for j in 0..c {
                row[j] = -(0..=r).map(|k| le[(r, k)] * self.expert[(j, k)]).sum::<f64>();
            }
            row[c] = -(0..=r).map(|k| le[(r, k)] * offset[k]).sum::<f64>();
            for k in 0..=r {
                row[c + 1 + k] = le[(r, k)];
            }
            ends.push(c + 2 + r);
        }
        let norm = |l: &Mat<f64>| -half_log_det(l.as_ref()) - 0.5 * l.nrows() as f64 * LN_2PI;
        Whitening {
            rows,
            ends,
            context_norm: norm(&self.context_cholesky),
            expert_norm: norm(&self.expert_cholesky),
        }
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
        let n = p.n();
        let uniform = vec![1.0 / n as f64; n];
        let (_, ccov) = linalg::weighted_moments(p.data.contexts.as_ref(), &uniform);
        let (_, wcov) = linalg::weighted_moments(p.data.samples.as_ref(), &uniform);
        let (c, w) = (p.c(), p.data.sample_dim());
        Ok(Component {
            context_mean: (0..c).map(|j| p.data.contexts[(context_index, j)]).collect(),
            context_cholesky: cholesky(ccov.as_ref(), reg_covar)?,
            expert: Mat::from_fn(c + 1, w, |_, _| StandardNormal.sample(rng)),
            expert_cholesky: cholesky(wcov.as_ref(), reg_covar)?,
        })
    }
}
