//! Small dense linear algebra on faer matrices: weighted moments, Cholesky factors kept positive
//! definite, Gaussian log-densities of many rows at once, weighted least squares. Everything runs
//! sequentially (`Par::Seq`) so results do not depend on the thread count; the trainer
//! parallelises over components instead.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par, Side};

use crate::error::TrainError;

/// ln(2 pi).
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Lower Cholesky factor of `a` (symmetrised) + `reg` I. If that is not positive definite, the
/// jitter grows tenfold until it is: covariances stay usable whatever the data.
pub fn cholesky(a: MatRef<'_, f64>, reg: f64) -> Result<Mat<f64>, TrainError> {
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)].abs()).fold(0.0f64, f64::max).max(1.0);
    let mut jitter = reg.max(0.0);
    for _ in 0..40 {
        let sym = Mat::from_fn(n, n, |i, j| {
            0.5 * (a[(i, j)] + a[(j, i)]) + if i == j { jitter } else { 0.0 }
        });
        if sym.as_ref().is_all_finite()
            && let Ok(llt) = sym.llt(Side::Lower)
        {
            let l = llt.L().to_owned();
            if (0..n).all(|i| l[(i, i)] > 0.0 && l[(i, i)].is_finite()) {
                return Ok(Mat::from_fn(n, n, |i, j| if i >= j { l[(i, j)] } else { 0.0 }));
            }
        }
        jitter = if jitter == 0.0 { 1e-12 * scale } else { jitter * 10.0 };
    }
    Err(TrainError::Infeasible(
        "a covariance could not be made positive definite (values of extreme magnitude? try \
         standardising the data, or a larger --reg-covar)"
            .into(),
    ))
}

/// Solves L X = B in place (L lower triangular), sequentially.
pub fn solve_lower_in_place(l: MatRef<'_, f64>, b: faer::MatMut<'_, f64>) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, b, Par::Seq);
}

/// Solves A X = B in place for symmetric positive (semi)definite A (kept positive definite by
/// [`cholesky`]): the normal equations of the least-squares fits.
pub fn solve_spd_in_place(
    a: MatRef<'_, f64>,
    mut b: faer::MatMut<'_, f64>,
) -> Result<(), TrainError> {
    let l = cholesky(a, 0.0)?;
    solve_lower_in_place(l.as_ref(), b.as_mut());
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(l.transpose(), b, Par::Seq);
    Ok(())
}

/// Lower Cholesky factor of the inverse of L L^T (for storing a precision from a covariance).
pub fn precision_cholesky(l: MatRef<'_, f64>) -> Result<Mat<f64>, TrainError> {
    let n = l.nrows();
    // Sigma^-1 = L^-T L^-1; form it from X = L^-1.
    let mut x = Mat::<f64>::identity(n, n);
    solve_lower_in_place(l, x.as_mut());
    let mut p = Mat::<f64>::zeros(n, n);
    matmul(p.as_mut(), Accum::Replace, x.transpose(), x.as_ref(), 1.0, Par::Seq);
    cholesky(p.as_ref(), 0.0)
}

/// ln det(L L^T) / 2 = sum ln L_ii.
pub fn half_log_det(l: MatRef<'_, f64>) -> f64 {
    (0..l.nrows()).map(|i| l[(i, i)].ln()).sum()
}

/// ln N(x_i | 0, L L^T) for every row x_i of `residuals` (N x D).
pub fn gaussian_log_density_rows(residuals: MatRef<'_, f64>, l: MatRef<'_, f64>) -> Vec<f64> {
    let (n, d) = residuals.shape();
    let norm = -half_log_det(l) - 0.5 * d as f64 * LN_2PI;
    if d == 0 {
        return vec![norm; n];
    }
    let mut z = residuals.transpose().to_owned();
    solve_lower_in_place(l, z.as_mut());
    (0..n)
        .map(|i| {
            let col = z.col(i);
            let q: f64 = col.iter().map(|v| v * v).sum();
            norm - 0.5 * q
        })
        .collect()
}

/// Weighted mean and covariance (weights summing to 1) of the rows of `x` (N x C).
pub fn weighted_moments(x: MatRef<'_, f64>, w: &[f64]) -> (Vec<f64>, Mat<f64>) {
    let (n, c) = x.shape();
    let mean: Vec<f64> = (0..c).map(|j| (0..n).map(|i| w[i] * x[(i, j)]).sum()).collect();
    let centred = Mat::from_fn(n, c, |i, j| (x[(i, j)] - mean[j]) * w[i].sqrt());
    let mut cov = Mat::<f64>::zeros(c, c);
    matmul(cov.as_mut(), Accum::Replace, centred.transpose(), centred.as_ref(), 1.0, Par::Seq);
    (mean, cov)
}

/// [c; 1] for every row: the N x (C + 1) design matrix of the linear experts.
pub fn design(contexts: MatRef<'_, f64>) -> Mat<f64> {
    let (n, c) = contexts.shape();
    Mat::from_fn(n, c + 1, |i, j| if j < c { contexts[(i, j)] } else { 1.0 })
}

/// Y - X A: residuals of a linear expert.
pub fn residuals(x: MatRef<'_, f64>, y: MatRef<'_, f64>, a: MatRef<'_, f64>) -> Mat<f64> {
    let mut r = y.to_owned();
    matmul(r.as_mut(), Accum::Add, x, a, -1.0, Par::Seq);
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_repairs_a_singular_matrix() {
        let a = Mat::from_fn(3, 3, |_, _| 1.0);
        let l = cholesky(a.as_ref(), 0.0).unwrap();
        assert!((0..3).all(|i| l[(i, i)] > 0.0));
    }

    #[test]
    fn log_density_matches_the_formula() {
        let l = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) => 2.0,
            (1, 0) => 0.5,
            (1, 1) => 1.5,
            _ => 0.0,
        });
        let r = Mat::from_fn(1, 2, |_, j| [0.3, -0.7][j]);
        // Sigma = L L^T; direct formula with the explicit inverse.
        let s = [[4.0, 1.0], [1.0, 0.25 + 2.25]];
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let inv = [[s[1][1] / det, -s[0][1] / det], [-s[1][0] / det, s[0][0] / det]];
        let x = [0.3, -0.7];
        let q: f64 = (0..2).map(|i| (0..2).map(|j| x[i] * inv[i][j] * x[j]).sum::<f64>()).sum();
        let expected = -0.5 * q - 0.5 * det.ln() - LN_2PI;
        assert!((gaussian_log_density_rows(r.as_ref(), l.as_ref())[0] - expected).abs() < 1e-12);
        let p = precision_cholesky(l.as_ref()).unwrap();
        let pp = |i: usize, j: usize| (0..2).map(|k| p[(i, k)] * p[(j, k)]).sum::<f64>();
        assert!((pp(0, 1) - inv[0][1]).abs() < 1e-12 && (pp(1, 1) - inv[1][1]).abs() < 1e-12);
    }
}
