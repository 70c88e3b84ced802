//! The kernels behind the curriculum step and the likelihood: each runs its loops under pulp's
//! dispatch (compiled for the best instruction set found at run time; as plain closure code they
//! ran on two-lane SSE2) and in parallel over components or ranges of samples. Sums run in a
//! fixed order, so the bits do not depend on the instruction set or the thread count.

use rayon::prelude::*;

use super::curriculum::{
    AlphaSettings, AlphaStep, alpha_step, log_joint, log_responsibilities, objective_terms,
    weight_step,
};
use crate::fastexp::exp;
use crate::fastln::{ln, ln_in_place};
use crate::params::Ablation;

/// What one component's share of the curriculum step returns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ComponentStep {
    /// The alpha step's result.
    pub alpha: AlphaStep,
    /// sum_i nu_oi r_oi.
    pub lik: f64,
    /// The constraint entropy H(nu_o).
    pub ent: f64,
}

/// The buffers of the curriculum step, one row per component, reused every iteration.
#[derive(Debug)]
pub(crate) struct CurriculumBuffers {
    /// ln nu_oi.
    pub log_nu: Vec<Vec<f64>>,
    /// ln nu~_{o|i} (all 0 without responsibilities).
    pub log_resp: Vec<Vec<f64>>,
    /// ln sum_o nu_oi per sample (0 without responsibilities).
    pub log_total: Vec<f64>,
}

/// Samples per parallel task of [`log_totals`].
const TOTALS_RANGE: usize = 4096;

/// ln sum_o nu_oi for every sample, in ranges of [`TOTALS_RANGE`] in parallel.
pub(crate) fn log_totals(nu: &[Vec<f64>], log_total: &mut [f64]) {
    log_total.par_chunks_mut(TOTALS_RANGE).enumerate().for_each(|(b, total)| {
        pulp::Arch::new().dispatch(LogTotal { nu, lo: b * TOTALS_RANGE, total });
    });
}

/// One range of ln sum_o nu_oi (plain loops over buffers, which vectorise; the sums run over
/// the components in order).
struct LogTotal<'a> {
    nu: &'a [Vec<f64>],
    lo: usize,
    total: &'a mut [f64],
}

impl pulp::WithSimd for LogTotal<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let LogTotal { nu, lo, total } = self;
        total.copy_from_slice(&nu[0][lo..lo + total.len()]);
        for row in &nu[1..] {
            for (t, v) in total.iter_mut().zip(&row[lo..]) {
                *t += v;
            }
        }
        ln_in_place(total);
    }
}

/// Every component's share of the curriculum step, one parallel task each (one parallel region
/// instead of three, which counts at small sizes): the log-joint over the expert term of
/// `terms`, the responsibilities, the alpha step, the weight step, the objective's terms.
pub(crate) fn curriculum_step(
    terms: &mut [(Vec<f64>, Vec<f64>)],
    nu: &mut [Vec<f64>],
    buffers: &mut CurriculumBuffers,
    alpha: &[f64],
    log_prior: f64,
    ablation: Ablation,
    settings: &AlphaSettings,
) -> Vec<ComponentStep> {
    let log_total = &buffers.log_total;
    terms
        .par_iter_mut()
        .zip(buffers.log_resp.par_iter_mut())
        .zip(buffers.log_nu.par_iter_mut())
        .zip(nu.par_iter_mut())
        .zip(alpha.par_iter())
        .map(|((((terms, log_resp), log_nu), nu), &previous)| {
            pulp::Arch::new().dispatch(ComponentTask {
                terms,
                log_resp,
                log_nu,
                nu,
                previous,
                log_total,
                log_prior,
                ablation,
                settings,
            })
        })
        .collect()
}

/// One component's share of [`curriculum_step`], compiled for the best instruction set.
struct ComponentTask<'a> {
    terms: &'a mut (Vec<f64>, Vec<f64>),
    log_resp: &'a mut Vec<f64>,
    log_nu: &'a mut Vec<f64>,
    nu: &'a mut Vec<f64>,
    previous: f64,
    log_total: &'a [f64],
    log_prior: f64,
    ablation: Ablation,
    settings: &'a AlphaSettings,
}

impl pulp::WithSimd for ComponentTask<'_> {
    type Output = ComponentStep;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> ComponentStep {
        let ComponentTask {
            terms,
            log_resp,
            log_nu,
            nu,
            previous,
            log_total,
            log_prior,
            ablation,
            settings,
        } = self;
        let (r, context) = (&mut terms.0, &terms.1);
        log_joint(r, context, log_prior, !ablation.no_context_components);
        if !ablation.no_responsibilities {
            log_responsibilities(log_resp, log_nu, log_total);
        }
        let alpha = alpha_step(r, log_resp, previous, settings);
        if !ablation.no_data_weights {
            weight_step(log_nu, nu, r, log_resp, alpha.scale);
        }
        let (lik, ent) = objective_terms(nu, r, log_nu, log_resp);
        ComponentStep { alpha, lik, ent }
    }
}

/// Mean over samples of ln p(w_i | c_i) = ln sum_o p(o) p(c_i|o) p(w_i|c_i,o) - ln p(c_i) (the
/// uniform prior cancels): two log-sum-exps over the components per sample, each shifted by its
/// maximum, run across samples so the exponentials vectorise; ranges of samples in parallel,
/// their partial sums added in order.
pub(crate) fn conditional_log_likelihood(terms: &[(Vec<f64>, Vec<f64>)]) -> f64 {
    const RANGE: usize = 2048;
    let n = terms.first().map_or(0, |t| t.0.len());
    let partial = |lo: usize| -> f64 {
        pulp::Arch::new().dispatch(RangeLikelihood { terms, lo, hi: (lo + RANGE).min(n) })
    };
    let partials: Vec<f64> =
        (0..n).step_by(RANGE).collect::<Vec<_>>().into_par_iter().map(partial).collect();
    partials.iter().sum::<f64>() / n.max(1) as f64
}

/// One range of samples of [`conditional_log_likelihood`], compiled for the best instruction set
/// pulp finds: every loop is a plain loop over the range's buffers (the form that vectorises,
/// with the exponentials and logarithms inlined).
struct RangeLikelihood<'a> {
    terms: &'a [(Vec<f64>, Vec<f64>)],
    lo: usize,
    hi: usize,
}

impl pulp::WithSimd for RangeLikelihood<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> f64 {
        let RangeLikelihood { terms, lo, hi } = self;
        let m = hi - lo;
        let (mut mj, mut mm) = (vec![f64::NEG_INFINITY; m], vec![f64::NEG_INFINITY; m]);
        for (e, c) in terms {
            // Comparisons rather than f64::max, which does not vectorise (same values: the
            // maxima start at -inf and a NaN never wins).
            for (((mj, mm), &e), &c) in mj.iter_mut().zip(&mut mm).zip(&e[lo..hi]).zip(&c[lo..hi]) {
                let j = c + e;
                *mj = if j > *mj { j } else { *mj };
                *mm = if c > *mm { c } else { *mm };
            }
        }
        let (mut sj, mut sm, mut buf) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        for (e, c) in terms {
            let (e, c) = (&e[lo..hi], &c[lo..hi]);
            for (((b, &c), &e), &mj) in buf.iter_mut().zip(c).zip(e).zip(&mj) {
                *b = c + e - mj;
            }
            for b in buf.iter_mut() {
                *b = exp(*b);
            }
            for (((s, b), &c), &mm) in sj.iter_mut().zip(&mut buf).zip(c).zip(&mm) {
                *s += *b;
                *b = c - mm;
            }
            for b in buf.iter_mut() {
                *b = exp(*b);
            }
            for (s, &b) in sm.iter_mut().zip(&buf) {
                *s += b;
            }
        }
        for ((b, &sj), &sm) in buf.iter_mut().zip(&sj).zip(&sm) {
            *b = ln(sj / sm);
        }
        (0..m).map(|i| mj[i] - mm[i] + buf[i]).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ln p(w_i | c_i) sample by sample, in the same operation order as the vectorised ranges.
    fn direct(terms: &[(Vec<f64>, Vec<f64>)]) -> f64 {
        let n = terms[0].0.len();
        let per_sample = |i: usize| {
            let mj = terms.iter().map(|(e, c)| c[i] + e[i]).fold(f64::NEG_INFINITY, f64::max);
            let mm = terms.iter().map(|(_, c)| c[i]).fold(f64::NEG_INFINITY, f64::max);
            let (mut sj, mut sm) = (0.0, 0.0);
            for (e, c) in terms {
                sj += exp(c[i] + e[i] - mj);
                sm += exp(c[i] - mm);
            }
            mj - mm + ln(sj / sm)
        };
        let ranges: Vec<f64> =
            (0..n).step_by(2048).map(|lo| (lo..(lo + 2048).min(n)).map(per_sample).sum()).collect();
        ranges.iter().sum::<f64>() / n as f64
    }

    #[test]
    fn conditional_log_likelihood_matches_a_direct_sum_bit_for_bit() {
        // One range and several (the last one partial); 3 components with spread terms.
        for n in [100, 5000] {
            let terms: Vec<(Vec<f64>, Vec<f64>)> = (0..3)
                .map(|o| {
                    let e = (0..n).map(|i| -((i * 7 + o * 13) % 29) as f64 * 0.9 - 3.0).collect();
                    let c = (0..n).map(|i| -((i * 5 + o * 3) % 17) as f64 * 1.3 + 0.5).collect();
                    (e, c)
                })
                .collect();
            assert_eq!(conditional_log_likelihood(&terms).to_bits(), direct(&terms).to_bits());
        }
    }
}
