//! A plain f64, heap-based implementation of the model, written independently of the crate: it
//! forms precision matrices explicitly, uses determinants by elimination and the textbook softmax,
//! so agreement with the crate checks the crate's factor-based shortcuts.
#![allow(dead_code)]

use mlcur_core::{Dims, Gating, ModelKind, ModelSource};

/// A model with run-time sizes; every value explicit.
#[derive(Debug, Clone)]
pub struct RefModel {
    pub kind: ModelKind,
    pub gating: Gating,
    /// Softmax gating weights [o][input], input c = bias (softmax gating only).
    pub gate_w: Vec<Vec<f64>>,
    pub k: usize,
    pub c: usize,
    pub w: usize,
    pub s: usize,
    pub d: usize,
    pub b: usize,
    pub prior: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub mean: Vec<Vec<f64>>,
    /// [o][row][col], lower triangle used.
    pub prec_chol: Vec<Vec<Vec<f64>>>,
    /// [o][input][output], input c = bias.
    pub expert: Vec<Vec<Vec<f64>>>,
    /// [o][row][col], lower triangle used.
    pub cov_chol: Vec<Vec<Vec<f64>>>,
    /// Stored 1/2 ln |S_o| per component (files without covariance only).
    pub log_det: Option<Vec<f64>>,
    pub width: f64,
    pub centres: Vec<f64>,
    pub duration: Option<f64>,
}

impl ModelSource for RefModel {
    fn dims(&self) -> Dims {
        Dims {
            kind: self.kind,
            gating: self.gating,
            components: self.k,
            context: self.c,
            output: self.w,
            covariance: self.s,
            joints: self.d,
            basis: self.b,
            expert_log_det: self.log_det.is_some(),
        }
    }
    fn prior(&self, o: usize) -> f64 {
        self.prior[o]
    }
    fn context_bounds(&self, dim: usize) -> (f64, f64) {
        (self.lower[dim], self.upper[dim])
    }
    fn context_mean(&self, o: usize, i: usize) -> f64 {
        self.mean[o][i]
    }
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.prec_chol[o][row][col]
    }
    fn expert(&self, o: usize, input: usize, output: usize) -> f64 {
        self.expert[o][input][output]
    }
    fn gating_weight(&self, o: usize, input: usize) -> f64 {
        self.gate_w[o][input]
    }
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.cov_chol[o][row][col]
    }
    fn expert_half_log_det(&self, o: usize) -> f64 {
        self.log_det.as_ref().map_or(0.0, |l| l[o])
    }
    fn basis_width(&self) -> f64 {
        self.width
    }
    fn basis_centre(&self, b: usize) -> f64 {
        self.centres[b]
    }
    fn duration(&self) -> Option<f64> {
        self.duration
    }
}

/// Lower-triangular part of `m` times its transpose.
fn l_lt(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = m.len();
    let mut out = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..n {
            for k in 0..=i.min(j) {
                out[i][j] += m[i][k] * m[j][k];
            }
        }
    }
    out
}

/// Determinant by Gaussian elimination with partial pivoting.
pub fn det(m: &[Vec<f64>]) -> f64 {
    let n = m.len();
    let mut a = m.to_vec();
    let mut det = 1.0;
    for col in 0..n {
        let piv = (col..n).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap();
        if a[piv][col] == 0.0 {
            return 0.0;
        }
        if piv != col {
            a.swap(piv, col);
            det = -det;
        }
        det *= a[col][col];
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            for c in col..n {
                a[r][c] -= f * a[col][c];
            }
        }
    }
    det
}

impl RefModel {
    /// ln N(c | mean_o, P_o^-1) with the precision P formed explicitly.
    pub fn context_log_density(&self, o: usize, ctx: &[f64]) -> f64 {
        let p = l_lt(&self.prec_chol[o]);
        let diff: Vec<f64> = ctx.iter().zip(&self.mean[o]).map(|(a, b)| a - b).collect();
        let mut quad = 0.0;
        for i in 0..self.c {
            for j in 0..self.c {
                quad += diff[i] * p[i][j] * diff[j];
            }
        }
        let two_pi = 2.0 * std::f64::consts::PI;
        0.5 * det(&p).ln() - 0.5 * self.c as f64 * two_pi.ln() - 0.5 * quad
    }

    /// p(o|c) by the textbook formula (with a max shift so it does not underflow).
    pub fn gating(&self, ctx: &[f64]) -> Vec<f64> {
        let logs: Vec<f64> = (0..self.k)
            .map(|o| match self.gating {
                Gating::Softmax => {
                    self.gate_w[o][self.c]
                        + (0..self.c).map(|i| self.gate_w[o][i] * ctx[i]).sum::<f64>()
                }
                _ => self.prior[o].ln() + self.context_log_density(o, ctx),
            })
            .collect();
        let max = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let e: Vec<f64> = logs.iter().map(|l| (l - max).exp()).collect();
        let s: f64 = e.iter().sum();
        e.iter().map(|x| x / s).collect()
    }

    /// 1/2 ln |S_o| from the covariance formed explicitly, else as stored.
    pub fn half_log_det(&self, o: usize) -> Option<f64> {
        if self.s > 0 {
            Some(0.5 * det(&l_lt(&self.cov_chol[o])).ln())
        } else {
            self.log_det.as_ref().map(|l| l[o])
        }
    }

    /// The highest-peak component: argmax ln p(o|c) - 1/2 ln |S_o|, and the margin to the
    /// runner-up (so tests can skip near-ties that rounding may flip).
    pub fn highest_peak(&self, ctx: &[f64]) -> Option<(usize, f64)> {
        let g = self.gating(ctx);
        let mut scores: Vec<(usize, f64)> = (0..self.k)
            .map(|o| Some((o, g[o].ln() - self.half_log_det(o)?)))
            .collect::<Option<_>>()?;
        scores.sort_by(|a, b| b.1.total_cmp(&a.1));
        let margin = if self.k > 1 { scores[0].1 - scores[1].1 } else { f64::INFINITY };
        Some((scores[0].0, margin))
    }

    pub fn expert_mean(&self, o: usize, ctx: &[f64]) -> Vec<f64> {
        (0..self.w)
            .map(|j| {
                let mut y = self.expert[o][self.c][j];
                for i in 0..self.c {
                    y += self.expert[o][i][j] * ctx[i];
                }
                y
            })
            .collect()
    }

    /// Basis values at z, straight from the definition.
    pub fn basis(&self, z: f64) -> Vec<f64> {
        let raw: Vec<f64> =
            self.centres.iter().map(|c| (-(z - c) * (z - c) / (2.0 * self.width)).exp()).collect();
        let s: f64 = raw.iter().sum();
        raw.iter().map(|r| r / s).collect()
    }

    pub fn positions(&self, z: f64, weights: &[f64]) -> Vec<f64> {
        let phi = self.basis(z.clamp(0.0, 1.0));
        (0..self.d).map(|j| (0..self.b).map(|b| phi[b] * weights[j * self.b + b]).sum()).collect()
    }

    /// Sample given a component and standard normals: mean + L z.
    pub fn sample(&self, o: usize, ctx: &[f64], z: &[f64]) -> Vec<f64> {
        let mut y = self.expert_mean(o, ctx);
        for i in 0..self.s {
            for j in 0..=i {
                y[i] += self.cov_chol[o][i][j] * z[j];
            }
        }
        y
    }
}

/// A small deterministic pseudo-random sequence (the tests must not depend on the crate's RNG).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// A random valid model of the given shape.
pub fn random_model(
    seed: u64,
    kind: ModelKind,
    k: usize,
    c: usize,
    d: usize,
    b: usize,
    with_cov: bool,
) -> RefModel {
    let mut r = Lcg(seed);
    let w = d * b;
    let s = if with_cov { w } else { 0 };
    let raw: Vec<f64> = (0..k).map(|_| r.range(0.2, 1.0)).collect();
    let total: f64 = raw.iter().sum();
    let chol = |r: &mut Lcg, n: usize| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if j == i {
                            r.range(0.3, 2.0)
                        } else if j < i {
                            r.range(-0.5, 0.5)
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect()
    };
    let (d, b) = if kind == ModelKind::Vector { (0, 0) } else { (d, b) };
    RefModel {
        kind,
        gating: Gating::Context,
        k,
        c,
        w,
        s,
        d,
        b,
        prior: raw.iter().map(|x| x / total).collect(),
        lower: vec![-3.0; c],
        upper: vec![3.0; c],
        mean: (0..k).map(|_| (0..c).map(|_| r.range(-2.0, 2.0)).collect()).collect(),
        prec_chol: (0..k).map(|_| chol(&mut r, c)).collect(),
        expert: (0..k)
            .map(|_| (0..=c).map(|_| (0..w).map(|_| r.range(-2.0, 2.0)).collect()).collect())
            .collect(),
        cov_chol: (0..k).map(|_| chol(&mut r, s)).collect(),
        log_det: None,
        width: 0.02,
        centres: (0..b).map(|i| -0.1 + 1.2 * i as f64 / (b.max(2) - 1) as f64).collect(),
        duration: if kind == ModelKind::ProMp { Some(1.5) } else { None },
        gate_w: (0..k).map(|_| (0..=c).map(|_| r.range(-2.0, 2.0)).collect()).collect(),
    }
}
