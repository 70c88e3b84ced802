//! One mixture component during training: a context Gaussian and a linear-Gaussian expert, their
//! weighted maximum-likelihood fit (the M-step shared by ML-Cur and EM) and their log-densities
//! on all samples at once.
//!
//! The hot loops work on transposed data (one column per sample, so every sample is a
//! contiguous slice) and hand the heavy lifting to faer's matrix products and triangular solves.

use faer::{Mat, Par};
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::data::SampleSet;
use crate::error::TrainError;
use crate::linalg::{self, LN_2PI, cholesky, half_log_det, solve_lower_in_place};

/// From this output dimension on, residuals, whitening and the residual covariance go through
/// faer's blocked, SIMD matrix kernels; below it the per-sample loops are faster (no copies).
const BATCH_FROM: usize = 16;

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
    /// [c; 1] rows, N x (C + 1).
    pub design: Mat<f64>,
    /// [c; 1] of every sample, contiguous: N rows of C + 1.
    design_rows: Vec<f64>,
    /// Every sample, contiguous: N rows of W.
    sample_rows: Vec<f64>,
    /// [c; 1] as columns, (C + 1) x N, for the batched kernels.
    design_t: Mat<f64>,
    /// Samples as columns, W x N, for the batched kernels.
    samples_t: Mat<f64>,
    /// C + 1.
    c1: usize,
    /// W.
    w: usize,
}

impl<'a> Prepared<'a> {
    pub fn new(data: &'a SampleSet) -> Self {
        let design = linalg::design(data.contexts.as_ref());
        let rows = |m: &Mat<f64>| -> Vec<f64> {
            (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect()
        };
        Prepared {
            data,
            design_rows: rows(&design),
            sample_rows: rows(&data.samples),
            c1: design.ncols(),
            w: data.sample_dim(),
            design_t: design.transpose().to_owned(),
            samples_t: data.samples.transpose().to_owned(),
            design,
        }
    }

    fn x(&self, i: usize) -> &[f64] {
        &self.design_rows[i * self.c1..(i + 1) * self.c1]
    }

    fn y(&self, i: usize) -> &[f64] {
        &self.sample_rows[i * self.w..(i + 1) * self.w]
    }

    fn n(&self) -> usize {
        self.data.len()
    }

    fn c(&self) -> usize {
        self.data.context_dim()
    }
}

/// ln N(x | 0, L L^T) of many vectors: L in row-major form for the forward substitution.
struct Whitener {
    rows: Vec<f64>,
    inv_diag: Vec<f64>,
    norm: f64,
    dim: usize,
}

impl Whitener {
    fn new(l: &Mat<f64>) -> Self {
        let d = l.nrows();
        let rows = (0..d * d).map(|k| l[(k / d, k % d)]).collect();
        let inv_diag = (0..d).map(|j| 1.0 / l[(j, j)]).collect();
        Whitener {
            rows,
            inv_diag,
            norm: -half_log_det(l.as_ref()) - 0.5 * d as f64 * LN_2PI,
            dim: d,
        }
    }

    /// ln N(x | 0, L L^T); `x` is overwritten by L^-1 x.
    #[inline]
    fn log_density(&self, x: &mut [f64]) -> f64 {
        let mut q = 0.0;
        for j in 0..self.dim {
            let row = &self.rows[j * self.dim..j * self.dim + j];
            let mut s = x[j];
            for (l, z) in row.iter().zip(&x[..j]) {
                s -= l * z;
            }
            let v = s * self.inv_diag[j];
            x[j] = v;
            q += v * v;
        }
        self.norm - 0.5 * q
    }
}

/// Adds w x y^T to the row-major `acc` (x.len() x y.len()); with `lower`, only j <= i of a
/// square accumulation.
#[inline]
fn accumulate(acc: &mut [f64], w: f64, x: &[f64], y: &[f64], lower: bool) {
    let m = y.len();
    for (i, &xi) in x.iter().enumerate() {
        let wx = w * xi;
        let end = if lower { i + 1 } else { m };
        for (a, &yj) in acc[i * m..i * m + end].iter_mut().zip(&y[..end]) {
            *a += wx * yj;
        }
    }
}

/// A symmetric matrix from the lower triangle of a row-major accumulation.
fn symmetric(acc: &[f64], d: usize) -> Mat<f64> {
    Mat::from_fn(d, d, |i, j| if j <= i { acc[i * d + j] } else { acc[j * d + i] })
}

impl Component {
    /// A^T, contiguous: W rows of C + 1.
    fn expert_rows(&self) -> Vec<f64> {
        let (c1, w) = self.expert.shape();
        (0..w * c1).map(|k| self.expert[(k % c1, k / c1)]).collect()
    }

    /// Residual w_i - A^T [c_i; 1] of sample `i` into `r`, with `at` from [`Self::expert_rows`].
    #[inline]
    fn residual(p: &Prepared<'_>, at: &[f64], i: usize, r: &mut [f64]) {
        let (x, y) = (p.x(i), p.y(i));
        for ((rj, a), &yj) in r.iter_mut().zip(at.chunks_exact(p.c1)).zip(y) {
            let mut v = yj;
            for (ak, xk) in a.iter().zip(x) {
                v -= ak * xk;
            }
            *rj = v;
        }
    }

    /// Weighted fit: `w` holds one weight per sample, summing to 1. The regression is solved on
    /// centred contexts and samples (then the bias is recovered), which keeps it well conditioned
    /// for large offsets; the ridge touches the slopes only.
    pub fn fit(p: &Prepared<'_>, w: &[f64], reg_covar: f64) -> Result<Component, TrainError> {
        let (n, c, d) = (p.n(), p.c(), p.w);
        let mut mean_c = vec![0.0; c];
        let mut mean_y = vec![0.0; d];
        for i in 0..n {
            let (x, y) = (p.x(i), p.y(i));
            for (m, xv) in mean_c.iter_mut().zip(x) {
                *m += w[i] * xv;
            }
            for (m, yv) in mean_y.iter_mut().zip(y) {
                *m += w[i] * yv;
            }
        }
        let mut scc = vec![0.0; c * c];
        let mut scy = vec![0.0; c * d];
        let (mut dc, mut dy) = (vec![0.0; c], vec![0.0; d]);
        for i in 0..n {
            let (x, y) = (p.x(i), p.y(i));
            for j in 0..c {
                dc[j] = x[j] - mean_c[j];
            }
            for j in 0..d {
                dy[j] = y[j] - mean_y[j];
            }
            accumulate(&mut scc, w[i], &dc, &dc, true);
            accumulate(&mut scy, w[i], &dc, &dy, false);
        }
        let context_cov = symmetric(&scc, c);
        let context_cholesky = cholesky(context_cov.as_ref(), reg_covar)?;
        // Slopes B = (S_cc + ridge)^-1 S_cy, bias = mean_y - B^T mean_c.
        let mut slopes = Mat::from_fn(c, d, |i, j| scy[i * d + j]);
        if c > 0 {
            let mut normal = context_cov;
            for j in 0..c {
                normal[(j, j)] += SLOPE_RIDGE;
            }
            crate::linalg::solve_spd_in_place(normal.as_ref(), slopes.as_mut())?;
        }
        let expert = Mat::from_fn(c + 1, d, |i, j| {
            if i < c {
                slopes[(i, j)]
            } else {
                mean_y[j] - (0..c).map(|k| slopes[(k, j)] * mean_c[k]).sum::<f64>()
            }
        });
        let mut fitted = Component {
            context_mean: mean_c,
            context_cholesky,
            expert,
            expert_cholesky: Mat::identity(d, d),
        };
        let residual_cov = if d >= BATCH_FROM {
            let mut r = fitted.residuals_t(p);
            for i in 0..n {
                let s = w[i].sqrt();
                for v in r.col_as_slice_mut(i) {
                    *v *= s;
                }
            }
            let mut g = Mat::<f64>::zeros(d, d);
            faer::linalg::matmul::matmul(
                g.as_mut(),
                faer::Accum::Replace,
                r.as_ref(),
                r.transpose(),
                1.0,
                Par::Seq,
            );
            g
        } else {
            let mut srr = vec![0.0; d * d];
            let mut r = vec![0.0; d];
            let at = fitted.expert_rows();
            for i in 0..n {
                Self::residual(p, &at, i, &mut r);
                accumulate(&mut srr, w[i], &r, &r, true);
            }
            symmetric(&srr, d)
        };
        fitted.expert_cholesky = cholesky(residual_cov.as_ref(), reg_covar)?;
        Ok(fitted)
    }

    /// All residuals as columns, W x N (the batched path).
    fn residuals_t(&self, p: &Prepared<'_>) -> Mat<f64> {
        let mut r = p.samples_t.clone();
        faer::linalg::matmul::matmul(
            r.as_mut(),
            faer::Accum::Add,
            self.expert.transpose(),
            p.design_t.as_ref(),
            -1.0,
            Par::Seq,
        );
        r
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

    /// ln N(w_i | A^T [c_i; 1], S) for every sample.
    pub fn expert_log_density(&self, p: &Prepared<'_>) -> Vec<f64> {
        if p.w >= BATCH_FROM {
            let mut z = self.residuals_t(p);
            solve_lower_in_place(self.expert_cholesky.as_ref(), z.as_mut());
            let norm = -half_log_det(self.expert_cholesky.as_ref()) - 0.5 * p.w as f64 * LN_2PI;
            return (0..p.n())
                .map(|i| norm - 0.5 * z.col_as_slice(i).iter().map(|v| v * v).sum::<f64>())
                .collect();
        }
        let white = Whitener::new(&self.expert_cholesky);
        let at = self.expert_rows();
        let mut r = vec![0.0; p.w];
        (0..p.n())
            .map(|i| {
                Self::residual(p, &at, i, &mut r);
                white.log_density(&mut r)
            })
            .collect()
    }

    /// ln N(c_i | mu, Sigma) for every sample.
    pub fn context_log_density(&self, p: &Prepared<'_>) -> Vec<f64> {
        let white = Whitener::new(&self.context_cholesky);
        let mut d = vec![0.0; p.c()];
        (0..p.n())
            .map(|i| {
                let x = p.x(i);
                for (j, dj) in d.iter_mut().enumerate() {
                    *dj = x[j] - self.context_mean[j];
                }
                white.log_density(&mut d)
            })
            .collect()
    }
}
