//! The curriculum: each component's weights over the samples, and the per-component equations
//! of one iteration (paper, "Optimizing the MoE" and "Autotuned Entropy Scaling"). Each function
//! is one equation over the samples of one component, as plain loops; [`super::kernels`] runs
//! them for every component in parallel, compiled for the best instruction set.

use crate::dual;
use crate::fastexp::{exp, log_sum_exp};
use crate::params::Alpha;
use crate::wide::{LANES, lane_sum, lanes};

/// Log-weights are kept above this (about 1e-300), so no weight is ever exactly 0 and every
/// responsibility stays defined.
const LOG_FLOOR: f64 = -690.0;

/// The curriculum weights nu_oi (paper eq. 7): per component o, a distribution over the N
/// training samples, the share of each sample in that component's fit. A component ignores the
/// samples it cannot represent by giving them (almost) no weight.
#[derive(Debug, Clone, PartialEq)]
pub struct CurriculumWeights {
    rows: Vec<Vec<f64>>,
}

impl CurriculumWeights {
    /// Weights from K rows over the N samples (each summing to 1).
    pub(crate) fn from_rows(rows: Vec<Vec<f64>>) -> Self {
        CurriculumWeights { rows }
    }

    /// Components K.
    pub fn components(&self) -> usize {
        self.rows.len()
    }

    /// Component `o`'s weights over the samples, or `None` past the last component.
    pub fn component(&self, o: usize) -> Option<&[f64]> {
        self.rows.get(o).map(Vec::as_slice)
    }

    /// All rows, component by component.
    pub fn rows(&self) -> &[Vec<f64>] {
        &self.rows
    }

    /// The rows, K vectors of N weights.
    pub fn into_rows(self) -> Vec<Vec<f64>> {
        self.rows
    }

    /// The rows as slices, for the weighted fits.
    pub(crate) fn slices(&self) -> Vec<&[f64]> {
        self.rows.iter().map(Vec::as_slice).collect()
    }

    pub(crate) fn rows_mut(&mut self) -> &mut [Vec<f64>] {
        &mut self.rows
    }
}

/// How the alpha step runs, the same for every component of a fit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AlphaSettings {
    /// Autotuned from n_eff, or static.
    pub alpha: Alpha,
    /// H_min = ln n_eff (autotuned alpha only).
    pub h_min: Option<f64>,
    /// n_eff = N: the weights stay uniform rather than approached through an unbounded alpha.
    pub uniform: bool,
    /// K.
    pub k: usize,
}

/// A component's alpha after the alpha step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AlphaStep {
    /// alpha_o.
    pub alpha: f64,
    /// alpha_o ended at the dual's upper bound: the constraint cannot hold for this component.
    pub at_bound: bool,
    /// The exponent the weight step raises the joint density to: 1 / alpha_o (K / alpha for a
    /// static alpha, 0 for uniform weights).
    pub scale: f64,
}

/// r_oi = ln p(w_i|c_i,o) + ln p(c_i|o) + ln p(o): each sample's log-joint under component o,
/// what eq. 9 raises to the power 1/alpha_o. Written over `expert`, the expert term. Without
/// context components (an ablation) the context term is left out.
#[inline(always)]
pub(crate) fn log_joint(expert: &mut [f64], context: &[f64], log_prior: f64, with_context: bool) {
    if with_context {
        for (r, &c) in expert.iter_mut().zip(context) {
            *r = *r + c + log_prior;
        }
    } else {
        // + 0.0 for the context term, so both arms round alike (even for -0).
        for r in expert.iter_mut() {
            *r = *r + 0.0 + log_prior;
        }
    }
}

/// ln nu~_{o|i} = ln nu_oi - ln sum_o' nu_o'i: the previous weights normalised over the
/// components, the responsibilities of the lower bound (eq. 8).
#[inline(always)]
pub(crate) fn log_responsibilities(log_resp: &mut [f64], log_nu: &[f64], log_total: &[f64]) {
    for ((lr, &nu), &total) in log_resp.iter_mut().zip(log_nu).zip(log_total) {
        *lr = nu - total;
    }
}

/// The alpha step: alpha_o minimising the dual of the entropy constraint H(nu_o) >= H_min
/// (eq. 10 and its dual), warm-started from the previous alpha_o. A static alpha is shared:
/// nu ~ p^(K / alpha), so per component alpha_o = alpha / K.
#[inline(always)]
pub(crate) fn alpha_step(
    r: &[f64],
    log_resp: &[f64],
    previous: f64,
    s: &AlphaSettings,
) -> AlphaStep {
    match s.alpha {
        Alpha::Auto(_) if s.uniform => {
            AlphaStep { alpha: dual::ALPHA_MAX, at_bound: false, scale: 0.0 }
        }
        Alpha::Auto(_) => {
            let solution = dual::solve(r, log_resp, s.h_min.unwrap_or(0.0), previous);
            AlphaStep {
                alpha: solution.alpha,
                at_bound: solution.at_bound && solution.alpha >= dual::ALPHA_MAX,
                scale: 1.0 / solution.alpha,
            }
        }
        Alpha::Static(a) => {
            AlphaStep { alpha: a / s.k as f64, at_bound: false, scale: s.k as f64 / a }
        }
    }
}

/// The weight step (eq. 9, with 1/alpha_o from the alpha step): ln nu_oi = r_oi / alpha_o +
/// ln nu~_{o|i}, normalised over the samples.
#[inline(always)]
pub(crate) fn weight_step(
    log_nu: &mut [f64],
    nu: &mut [f64],
    r: &[f64],
    log_resp: &[f64],
    scale: f64,
) {
    for ((l, &r), &lr) in log_nu.iter_mut().zip(r).zip(log_resp) {
        *l = r * scale + lr;
    }
    normalise(log_nu);
    for (nu, &l) in nu.iter_mut().zip(&*log_nu) {
        *nu = exp(l);
    }
}

/// Normalises log-weights (log-sum-exp), then floors them at [`LOG_FLOOR`] so no weight is 0.
#[inline(always)]
fn normalise(row: &mut [f64]) {
    let z = log_sum_exp(row);
    // A comparison rather than f64::max, which does not vectorise (same values, NaN included).
    for v in row.iter_mut() {
        let x = *v - z;
        *v = if x > LOG_FLOOR { x } else { LOG_FLOOR };
    }
}

/// A component's two terms of the objective (the Lagrangian of eq. 10 at the new weights):
/// sum_i nu_oi r_oi, and the constraint entropy H(nu_o) = -sum_i nu_oi (ln nu_oi - ln nu~_{o|i}).
#[inline(always)]
pub(crate) fn objective_terms(
    nu: &[f64],
    r: &[f64],
    log_nu: &[f64],
    log_resp: &[f64],
) -> (f64, f64) {
    // Eight lanes of partial sums (sample i in lane i mod 8), added in a fixed tree: one
    // sequential chain each waited on the adder's latency (same bits on every instruction set,
    // like the kernels).
    let (mut lik, mut ent) = ([0.0f64; LANES], [0.0f64; LANES]);
    let whole = nu.len() / LANES * LANES;
    for at in (0..whole).step_by(LANES) {
        let (n8, r8, l8, lr8) =
            (lanes(nu, at), lanes(r, at), lanes(log_nu, at), lanes(log_resp, at));
        for j in 0..LANES {
            lik[j] += n8[j] * r8[j];
            ent[j] -= n8[j] * (l8[j] - lr8[j]);
        }
    }
    for i in whole..nu.len() {
        lik[i - whole] += nu[i] * r[i];
        ent[i - whole] -= nu[i] * (log_nu[i] - log_resp[i]);
    }
    (lane_sum(&lik), lane_sum(&ent))
}
