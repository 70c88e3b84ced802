//! ML-Cur for the mixture of linear experts with Gaussian context components (Li et al. 2023),
//! in the reference's iteration order: alpha step, weight step, M-step. With a 0-dimensional
//! context it is ML-Cur for a plain Gaussian mixture over the samples.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;

use crate::component::{Component, Prepared};
use crate::data::SampleSet;
use crate::dual;
use crate::error::TrainError;
use crate::export::to_model;
use crate::fastexp::{exp, exp_in_place, log_sum_exp};
use crate::fastln::{ln, ln_in_place};
use crate::init::{require_samples, start};
use crate::model::MixtureModel;
use crate::params::{Ablation, Alpha, Init, MlCurValidParams, Overcommit};
use crate::report::{FitReport, Iteration, StepTimes};
use crate::restarts::{Restart, best_of};
use crate::wide::{LANES, lane_sum, lanes};

/// Log-weights are kept above this (about 1e-300), so no weight is ever exactly 0 and every
/// responsibility stays defined.
const LOG_FLOOR: f64 = -690.0;

/// A fitted ML-Cur model with its report.
#[derive(Debug, Clone)]
pub struct MlCurFit {
    /// The model, ready to save.
    pub model: MixtureModel,
    /// Trace and outcome.
    pub report: FitReport,
    /// Final per-component data weights nu_o (K rows of N, each summing to 1).
    pub weights: Vec<Vec<f64>>,
}

/// State of one restart.
struct Run {
    times: StepTimes,
    components: Vec<Component>,
    nu: Vec<Vec<f64>>,
    trace: Vec<Iteration>,
    converged: bool,
}

impl Restart for Run {
    fn objective(&self) -> f64 {
        self.trace.last().map_or(f64::NEG_INFINITY, |t| t.objective)
    }

    fn times(&self) -> StepTimes {
        self.times
    }
}

/// What one component's task of an iteration returns.
struct ComponentStep {
    /// The new alpha_o.
    alpha: f64,
    /// alpha_o ended at a bound of the dual.
    at_bound: bool,
    /// sum_i nu_oi r_oi.
    lik: f64,
    /// The constraint entropy's share, -sum_i nu_oi (ln nu_oi - ln nu~_oi).
    ent: f64,
    /// Time of the r pass, the alpha step and the weight step.
    spent: [std::time::Duration; 3],
}

/// Fits ML-Cur to `data`.
pub fn fit(data: &SampleSet, params: &MlCurValidParams) -> Result<MlCurFit, TrainError> {
    fit_observed(data, params, &mut |_, _| {})
}

/// [`fit`], calling `observe(restart, iteration)` after every iteration (progress bars, logs).
pub fn fit_observed(
    data: &SampleSet,
    params: &MlCurValidParams,
    observe: &mut (dyn FnMut(usize, &Iteration) + Send),
) -> Result<MlCurFit, TrainError> {
    // On a worker thread of rayon's pool, the parallel loops of every iteration start without
    // waking the pool from outside (which costs more than a small fit's loops).
    rayon::scope(|_| fit_on_worker(data, params, observe))
}

fn fit_on_worker(
    data: &SampleSet,
    params: &MlCurValidParams,
    observe: &mut (dyn FnMut(usize, &Iteration) + Send),
) -> Result<MlCurFit, TrainError> {
    let p = params.get();
    let k = p.common.n_components;
    let n = data.len();
    require_samples(n, k)?;
    crate::memory::FitShape {
        n,
        c: data.context_dim(),
        w: data.sample_dim(),
        k,
        n_init: p.common.n_init,
        softmax_gating: false,
    }
    .check()?;
    let mut warnings = Vec::new();
    let n_eff = match p.alpha {
        Alpha::Auto(e) => {
            let mut n_eff = e.resolve(n);
            if n_eff < 1.0 {
                warnings.push(format!(
                    "n_eff = {n_eff:.3} samples ({e:?} of N = {n}) raised to 1, the fewest a \
                     component can keep"
                ));
                n_eff = 1.0;
            }
            if k as f64 * n_eff > n as f64 {
                let adjusted = (0.9 * n as f64 / k as f64).max(1.0);
                match p.overcommit {
                    Overcommit::Error => {
                        return Err(TrainError::Infeasible(format!(
                            "K x n_eff = {k} x {n_eff} exceeds N = {n}: the entropy constraint cannot hold for every \
                             component (the curricula collapse into one plain linear fit). Use n_eff <= N/K = {:.1} \
                             (e.g. --n-eff {}), fewer components, or --adjust-n-eff",
                            n as f64 / k as f64,
                            adjusted.floor()
                        )));
                    }
                    Overcommit::Adjust => {
                        warnings.push(format!(
                            "n_eff lowered from {n_eff} to {adjusted:.1} = 0.9 N / K, since K x n_eff exceeded N = {n}"
                        ));
                        n_eff = adjusted;
                    }
                }
            }
            Some(n_eff)
        }
        Alpha::Static(_) => None,
    };
    // n_eff = N (only possible with K = 1) asks for every sample weighted equally: the weights
    // are kept uniform rather than approached through an unbounded alpha.
    let uniform = n_eff.is_some_and(|e| e >= n as f64);
    let prepared = Prepared::new(data);
    let runs = best_of(&p.common, observe, |init, seed, observe| {
        run(&prepared, params, init, n_eff, uniform, seed, observe)
    })?;
    warnings.extend(runs.warnings);
    let run = runs.best;
    if let Some(last) = run.trace.last() {
        let bound: Vec<String> = (0..k)
            .filter(|&o| last.alpha_at_bound.get(o) == Some(&true))
            .map(|o| format!("{o} (alpha {:.0e})", last.alpha[o]))
            .collect();
        if !bound.is_empty() {
            warnings.push(match n_eff {
                Some(n_eff) => format!(
                    "alpha at its upper bound for component(s) {}: they keep fewer than n_eff = {n_eff:.1} \
                     effective samples, since their share of the data is too small for the constraint \
                     (lower --n-eff or use fewer components)",
                    bound.join(", ")
                ),
                None => format!("alpha at a bound for component(s) {}", bound.join(", ")),
            });
        }
    }
    let weights = run.nu;
    let model = to_model(data, &run.components, None, p.common.store_covariance)?;
    let report = FitReport {
        n_iter: run.trace.len(),
        trace: run.trace,
        converged: run.converged,
        best_init: runs.best_index,
        init_objectives: runs.objectives,
        init_kinds: runs.kinds,
        seed: p.common.seed,
        n_eff,
        warnings,
        times: runs.times,
    };
    Ok(MlCurFit { model, report, weights })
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

fn run(
    p: &Prepared<'_>,
    params: &MlCurValidParams,
    init: Init,
    n_eff: Option<f64>,
    uniform: bool,
    seed: u64,
    observe: &mut dyn FnMut(&Iteration),
) -> Result<Run, TrainError> {
    let prm = params.get();
    let (k, n) = (prm.common.n_components, p.data.len());
    let reg = prm.common.reg_covar;
    let ablation =
        Ablation { no_data_weights: prm.ablation.no_data_weights || uniform, ..prm.ablation };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let started = std::time::Instant::now();
    // A local start takes n_eff samples per component (N / K with a static alpha).
    let local_size = n_eff.map_or(n / k, |e| e.round() as usize);
    let begin = start(p, init, k, local_size, reg, &mut rng)?;
    let init_time = started.elapsed();
    let mut components = begin.components;
    let mut maps = p.maps(&components);
    let mut log_nu: Vec<Vec<f64>> =
        begin.weights.iter().map(|row| row.iter().map(|x| x.ln()).collect()).collect();
    if ablation.no_data_weights {
        log_nu = vec![vec![-(n as f64).ln(); n]; k];
    }
    let mut nu = log_nu.clone();
    nu.iter_mut().for_each(|row| exp_in_place(row));
    let h_min = n_eff.map(f64::ln);
    let log_prior = -(k as f64).ln();
    let mut alpha = vec![1.0; k];
    let mut trace = Vec::new();
    let mut converged = false;
    let mut previous = f64::NAN;
    let mut times = StepTimes { init: init_time, ..StepTimes::default() };
    // ln nu~ (all 0 without responsibilities), refilled every iteration.
    let mut log_resp = vec![vec![0.0; n]; k];
    // The log-densities, refilled every iteration.
    let mut terms = Vec::new();
    // ln sum_o nu_oi (0 without responsibilities), refilled every iteration.
    let mut log_total = vec![0.0; n];
    for iteration in 1..=prm.common.max_iter {
        // Log-densities of the current parameters.
        let t0 = std::time::Instant::now();
        p.log_densities_of(&maps, &mut terms);
        let avg_log_likelihood = conditional_log_likelihood(&terms);
        // ln nu~_{o|i}: the previous weights normalised over components (nu >= e^-690 > 0,
        // so the sum's logarithm is finite).
        if !ablation.no_responsibilities {
            log_total.par_chunks_mut(4096).enumerate().for_each(|(b, total)| {
                pulp::Arch::new().dispatch(LogTotal { nu: &nu, lo: b * 4096, total });
            });
        }
        let t1 = std::time::Instant::now();
        times.densities += t1 - t0;
        // Per component, in one parallel task each (one parallel region instead of three, which
        // counts at small sizes): see [`ComponentTask`].
        let context = !ablation.no_context_components;
        let steps: Vec<ComponentStep> = terms
            .par_iter_mut()
            .zip(log_resp.par_iter_mut())
            .zip(log_nu.par_iter_mut())
            .zip(nu.par_iter_mut())
            .zip(alpha.par_iter())
            .map(|((((terms, lr), log_nu), nu), &alpha_o)| {
                pulp::Arch::new().dispatch(ComponentTask {
                    terms,
                    lr,
                    log_nu,
                    nu,
                    alpha_o,
                    log_total: &log_total,
                    log_prior,
                    context,
                    ablation,
                    alpha: prm.alpha,
                    h_min,
                    uniform,
                    k,
                })
            })
            .collect();
        // The region's time, split between the steps as their summed task times are.
        let region = t1.elapsed();
        let spent: [f64; 3] =
            std::array::from_fn(|s| steps.iter().map(|st| st.spent[s].as_secs_f64()).sum::<f64>());
        let total: f64 = spent.iter().sum();
        let share = |s: usize| {
            if total > 0.0 { region.mul_f64(spent[s] / total) } else { region / 3 }
        };
        times.densities += share(0);
        times.alpha += share(1);
        times.weights += share(2);
        let mut objective = 0.0;
        let mut effective = Vec::with_capacity(k);
        let at_bound: Vec<bool> = steps.iter().map(|st| st.at_bound).collect();
        for (a, st) in alpha.iter_mut().zip(&steps) {
            *a = st.alpha;
            // Uniform weights by construction leave no entropy term to trade.
            let entropy_term = if uniform { 0.0 } else { st.alpha * st.ent };
            objective += (st.lik + entropy_term) / k as f64;
            effective.push(st.ent.exp());
        }
        let t3 = std::time::Instant::now();
        // M-step.
        let rows: Vec<&[f64]> = nu.iter().map(Vec::as_slice).collect();
        (components, maps) = p.fit_with_maps(&rows, reg)?;
        times.m_step += t3.elapsed();
        trace.push(Iteration {
            iteration,
            objective,
            avg_log_likelihood,
            effective_samples: effective,
            alpha: alpha.clone(),
            alpha_at_bound: at_bound,
        });
        if let Some(last) = trace.last() {
            observe(last);
        }
        if !objective.is_finite() {
            return Err(TrainError::Infeasible(format!(
                "the objective became non-finite at iteration {iteration} (data with extreme magnitudes? try \
                 standardising it, or a larger --reg-covar)"
            )));
        }
        if (objective - previous).abs() <= prm.common.tol * objective.abs().max(1.0) {
            converged = true;
            break;
        }
        previous = objective;
    }
    Ok(Run { times, components, nu, trace, converged })
}

/// One range of ln sum_o nu_oi, compiled for the best instruction set pulp finds (plain loops
/// over buffers, which vectorise; the sums run over the components in order).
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

/// One component's share of an iteration, compiled for the best instruction set pulp finds
/// (its loops over samples vectorise; as plain closure code they ran on two-lane SSE2): r_oi
/// (in place of the expert term) and ln nu~_{o|i}; the alpha step (the dual); the weight step,
/// then the component's shares of the objective (the Lagrangian at the new weights) and of the
/// constraint entropy (each in eight lanes of samples, added in a fixed tree).
struct ComponentTask<'a> {
    terms: &'a mut (Vec<f64>, Vec<f64>),
    lr: &'a mut Vec<f64>,
    log_nu: &'a mut Vec<f64>,
    nu: &'a mut Vec<f64>,
    alpha_o: f64,
    log_total: &'a [f64],
    log_prior: f64,
    context: bool,
    ablation: Ablation,
    alpha: Alpha,
    h_min: Option<f64>,
    uniform: bool,
    k: usize,
}

impl pulp::WithSimd for ComponentTask<'_> {
    type Output = ComponentStep;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> ComponentStep {
        let ComponentTask {
            terms,
            lr,
            log_nu,
            nu,
            alpha_o,
            log_total,
            log_prior,
            context,
            ablation,
            alpha,
            h_min,
            uniform,
            k,
        } = self;
        let start = std::time::Instant::now();
        let (r, c) = (&mut terms.0, &terms.1);
        if context {
            for (r, &c) in r.iter_mut().zip(c) {
                *r = *r + c + log_prior;
            }
        } else {
            // + 0.0 for the context term, so both arms round alike (even for -0).
            for r in r.iter_mut() {
                *r = *r + 0.0 + log_prior;
            }
        }
        if !ablation.no_responsibilities {
            for ((lr, &nu), &total) in lr.iter_mut().zip(&*log_nu).zip(log_total) {
                *lr = nu - total;
            }
        }
        let terms_done = std::time::Instant::now();
        let (alpha_o, at_bound, scale) = match alpha {
            Alpha::Auto(_) if uniform => (dual::ALPHA_MAX, false, 0.0),
            Alpha::Auto(_) => {
                let s = dual::solve(r, lr, h_min.unwrap_or(0.0), alpha_o);
                (s.alpha, s.at_bound && s.alpha >= dual::ALPHA_MAX, 1.0 / s.alpha)
            }
            // nu ~ p^(K / alpha): per component that is alpha_o = alpha / K.
            Alpha::Static(a) => (a / k as f64, false, k as f64 / a),
        };
        let alpha_done = std::time::Instant::now();
        if !ablation.no_data_weights {
            for ((l, &r), &lr) in log_nu.iter_mut().zip(&*r).zip(&*lr) {
                *l = r * scale + lr;
            }
            normalise(log_nu);
            for (nu, &l) in nu.iter_mut().zip(&*log_nu) {
                *nu = exp(l);
            }
        }
        // Eight lanes of partial sums (sample i in lane i mod 8), added in a fixed tree: one
        // sequential chain each waited on the adder's latency (same bits on every instruction
        // set, like the kernels).
        let (mut lik, mut ent) = ([0.0f64; LANES], [0.0f64; LANES]);
        let (nu, r, log_nu, lr) = (&nu[..], &r[..], &log_nu[..], &lr[..]);
        let whole = nu.len() / LANES * LANES;
        for at in (0..whole).step_by(LANES) {
            let (n8, r8, l8, lr8) = (lanes(nu, at), lanes(r, at), lanes(log_nu, at), lanes(lr, at));
            for j in 0..LANES {
                lik[j] += n8[j] * r8[j];
                ent[j] -= n8[j] * (l8[j] - lr8[j]);
            }
        }
        for i in whole..nu.len() {
            lik[i - whole] += nu[i] * r[i];
            ent[i - whole] -= nu[i] * (log_nu[i] - lr[i]);
        }
        let (lik, ent) = (lane_sum(&lik), lane_sum(&ent));
        ComponentStep {
            alpha: alpha_o,
            at_bound,
            lik,
            ent,
            spent: [terms_done - start, alpha_done - terms_done, alpha_done.elapsed()],
        }
    }
}

/// Mean over samples of ln p(w_i | c_i) = ln sum_o p(o) p(c_i|o) p(w_i|c_i,o) - ln p(c_i) (the
/// uniform prior cancels): two log-sum-exps over the components per sample, each shifted by its
/// maximum, run across samples so the exponentials vectorise; ranges of samples in parallel,
/// their partial sums added in order.
fn conditional_log_likelihood(terms: &[(Vec<f64>, Vec<f64>)]) -> f64 {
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
