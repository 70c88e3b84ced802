//! ML-Cur (Li et al., "Curriculum-Based Imitation of Versatile Skills", ICRA 2023): a mixture
//! of linear experts with a Gaussian context distribution per component, each component fitted to
//! its own curriculum of the data. One iteration, in the reference's order:
//!
//! 1. the densities r_oi = ln p(w_i|c_i,o) + ln p(c_i|o) + ln p(o) of the current parameters;
//! 2. the curriculum step, per component: the responsibilities nu~_{o|i} (eq. 8), the alpha
//!    step (the dual of eq. 10's entropy constraint), the weight step (eq. 9), the objective;
//! 3. the M-step: each component's expert and context Gaussian fitted to its curriculum by
//!    weighted maximum likelihood.
//!
//! With a 0-dimensional context it is ML-Cur for a plain Gaussian mixture over the samples. The
//! equations are the functions of `mlcur/curriculum.rs`; `mlcur/kernels.rs` runs them. An
//! option outside the paper refits the gating to the experts after the fit (`mlcur/gating.rs`).

mod curriculum;
mod gating;
mod kernels;

pub use curriculum::CurriculumWeights;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use crate::batch::Whitening;
use crate::component::{Component, Prepared};
use crate::data::SampleSet;
use crate::driver::{Iterations, Restart, Trace, best_of, iterate};
use crate::error::TrainError;
use crate::export::to_model;
use crate::fastexp::exp_in_place;
use crate::init::{require_samples, start};
use crate::model::MixtureModel;
use crate::params::{
    Ablation, Alpha, GatingFit, Init, MlCurValidParams, Overcommit, WIDENING_SHARE,
};
use crate::report::{FitReport, Iteration, Observer, Step, Unobserved, timed};
use curriculum::AlphaSettings;
use kernels::{
    ComponentStep, CurriculumBuffers, conditional_log_likelihood, curriculum_step, log_totals,
};

/// A fitted ML-Cur model with its report.
#[derive(Debug, Clone)]
pub struct MlCurFit {
    /// The model, ready to save.
    pub model: MixtureModel,
    /// Trace and outcome.
    pub report: FitReport,
    /// The final curriculum weights nu_oi.
    pub weights: CurriculumWeights,
}

/// Fits ML-Cur to `data`.
///
/// # Errors
///
/// [`TrainError::Infeasible`] when the data cannot support the fit (K times n_eff above N, too few
/// samples, a degenerate dimension); [`TrainError::Memory`] when the fit's buffers would pass the
/// memory limit.
pub fn fit(data: &SampleSet, params: &MlCurValidParams) -> Result<MlCurFit, TrainError> {
    fit_observed(data, params, &Unobserved)
}

/// [`fit`] under `observer`: it sees every iteration (progress bars, logs) and every step (a
/// [`crate::StepTimer`] times them).
///
/// # Errors
///
/// As [`fit`].
pub fn fit_observed(
    data: &SampleSet,
    params: &MlCurValidParams,
    observer: &dyn Observer,
) -> Result<MlCurFit, TrainError> {
    // On a worker thread of rayon's pool, the parallel loops of every iteration start without
    // waking the pool from outside (which costs more than a small fit's loops).
    rayon::scope(|_| fit_on_worker(data, params, observer))
}

fn fit_on_worker(
    data: &SampleSet,
    params: &MlCurValidParams,
    observer: &dyn Observer,
) -> Result<MlCurFit, TrainError> {
    let p = params.get();
    let (k, n) = (p.common.n_components, data.len());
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
    let n_eff = effective_samples(params, n, &mut warnings)?;
    // n_eff = N (only possible with K = 1) asks for every sample weighted equally: the weights
    // are kept uniform rather than approached through an unbounded alpha.
    let uniform = n_eff.is_some_and(|e| e >= n as f64);
    let settings = AlphaSettings { alpha: p.alpha, h_min: n_eff.map(f64::ln), uniform, k };
    let prepared = Prepared::new(data);
    let runs = best_of(&p.common, |init, seed, restart| {
        let mut run =
            Run::start(&prepared, params, init, n_eff, settings, seed, restart, observer)?;
        let trace = iterate(&mut run, &p.common, restart, observer, "objective")?;
        Ok(Finished { run, trace })
    })?;
    if let Some(bound) = alpha_at_bound(&runs.best.trace, n_eff) {
        warnings.push(bound);
    }
    let mut report = runs.report(&p.common, runs.best.trace.clone(), n_eff, warnings);
    report.gating = Some(p.gating);
    let Finished { mut run, .. } = runs.best;
    let share = match p.gating {
        GatingFit::Curricula => None,
        GatingFit::Responsibilities => Some(1.0),
        GatingFit::Widened => Some(WIDENING_SHARE),
    };
    if let Some(share) = share {
        gating::refit_to_experts(
            &prepared,
            &mut run.components,
            &run.maps,
            (&run.nu.slices(), share),
            p.common.reg_covar,
            &mut report.warnings,
        )?;
    }
    let model = to_model(data, &run.components, None, p.common.store_covariance)?;
    Ok(MlCurFit { model, report, weights: run.nu })
}

/// Share of N / K that `--adjust-n-eff` lowers n_eff to when K x n_eff exceeds N.
const OVERCOMMIT_SHARE: f64 = 0.9;

/// n_eff, the effective samples each component keeps (autotuned alpha; `None` for a static
/// one), raised to 1 or lowered to 0.9 N / K where the constraint cannot hold as asked.
fn effective_samples(
    params: &MlCurValidParams,
    n: usize,
    warnings: &mut Vec<String>,
) -> Result<Option<f64>, TrainError> {
    let p = params.get();
    let k = p.common.n_components;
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
                let adjusted = (OVERCOMMIT_SHARE * n as f64 / k as f64).max(1.0);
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
    Ok(n_eff)
}

/// The warning for components whose alpha ended at its upper bound, if any.
fn alpha_at_bound(trace: &Trace, n_eff: Option<f64>) -> Option<String> {
    let last = trace.iterations.last()?;
    let bound: Vec<String> = (0..last.alpha.len())
        .filter(|&o| last.alpha_at_bound.get(o) == Some(&true))
        .map(|o| format!("{o} (alpha {:.0e})", last.alpha[o]))
        .collect();
    if bound.is_empty() {
        return None;
    }
    Some(match n_eff {
        Some(n_eff) => format!(
            "alpha at its upper bound for component(s) {}: they keep fewer than n_eff = {n_eff:.1} \
             effective samples, since their share of the data is too small for the constraint \
             (lower --n-eff or use fewer components)",
            bound.join(", ")
        ),
        None => format!("alpha at a bound for component(s) {}", bound.join(", ")),
    })
}

/// A restart, iterated to its end.
struct Finished<'a> {
    run: Run<'a>,
    trace: Trace,
}

impl Restart for Finished<'_> {
    fn objective(&self) -> f64 {
        self.trace.objective()
    }
}

/// The state of one restart.
struct Run<'a> {
    prepared: &'a Prepared<'a>,
    observer: &'a dyn Observer,
    restart: usize,
    reg_covar: f64,
    ablation: Ablation,
    settings: AlphaSettings,
    /// ln p(o) = -ln K.
    log_prior: f64,
    components: Vec<Component>,
    /// The components' maps for the next densities.
    maps: Vec<Whitening>,
    /// The curriculum weights nu_oi.
    nu: CurriculumWeights,
    /// alpha_o of the last alpha step (1 before the first).
    alpha: Vec<f64>,
    buffers: CurriculumBuffers,
    /// (expert, context) log-densities, refilled every iteration; the curriculum step turns the
    /// expert term into r_oi.
    terms: Vec<(Vec<f64>, Vec<f64>)>,
}

impl<'a> Run<'a> {
    /// The start: components and curricula from k-means++ or a random draw (a local start
    /// takes n_eff samples per component, N / K with a static alpha).
    #[allow(clippy::too_many_arguments)]
    fn start(
        prepared: &'a Prepared<'a>,
        params: &MlCurValidParams,
        init: Init,
        n_eff: Option<f64>,
        settings: AlphaSettings,
        seed: u64,
        restart: usize,
        observer: &'a dyn Observer,
    ) -> Result<Self, TrainError> {
        let p = params.get();
        let (k, n) = (p.common.n_components, prepared.data.len());
        let reg_covar = p.common.reg_covar;
        let ablation = Ablation {
            no_data_weights: p.ablation.no_data_weights || settings.uniform,
            ..p.ablation
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let local_size = n_eff.map_or(n / k, |e| e.round() as usize);
        let begin = timed(observer, restart, Step::Start, || {
            start(prepared, init, k, local_size, reg_covar, &mut rng)
        })?;
        let maps = prepared.maps(&begin.components);
        let mut log_nu: Vec<Vec<f64>> =
            begin.weights.iter().map(|row| row.iter().map(|x| x.ln()).collect()).collect();
        if ablation.no_data_weights {
            log_nu = vec![vec![-(n as f64).ln(); n]; k];
        }
        let mut nu = log_nu.clone();
        nu.iter_mut().for_each(|row| exp_in_place(row));
        Ok(Run {
            prepared,
            observer,
            restart,
            reg_covar,
            ablation,
            settings,
            log_prior: -(k as f64).ln(),
            components: begin.components,
            maps,
            nu: CurriculumWeights::from_rows(nu),
            alpha: vec![1.0; k],
            buffers: CurriculumBuffers {
                log_nu,
                log_resp: vec![vec![0.0; n]; k],
                log_total: vec![0.0; n],
            },
            terms: Vec::new(),
        })
    }

    /// Step 1: the log-densities ln p(w_i|c_i,o) and ln p(c_i|o) of eq. 6's mixture at the
    /// current parameters, and the mean conditional log-likelihood ln p(w_i | c_i) they give
    /// (the trace's).
    fn densities(&mut self) -> f64 {
        self.prepared.log_densities_of(&self.maps, &mut self.terms);
        conditional_log_likelihood(&self.terms)
    }

    /// Step 2: the curriculum step of every component: the responsibilities (eq. 8), the
    /// alpha step (the dual of eq. 10), the weight step (eq. 9), with each component's terms of
    /// the objective.
    fn curriculum(&mut self) -> Vec<ComponentStep> {
        if !self.ablation.no_responsibilities {
            log_totals(self.nu.rows(), &mut self.buffers.log_total);
        }
        curriculum_step(
            &mut self.terms,
            self.nu.rows_mut(),
            &mut self.buffers,
            &self.alpha,
            self.log_prior,
            self.ablation,
            &self.settings,
        )
    }

    /// Step 3, the M-step: eq. 7 maximised over the experts and the context Gaussians for the
    /// new weights, i.e. every component's expert and context Gaussian fitted to its curriculum
    /// by weighted maximum likelihood (with the maps for the next densities).
    fn m_step(&mut self) -> Result<(), TrainError> {
        (self.components, self.maps) =
            self.prepared.fit_with_maps(&self.nu.slices(), self.reg_covar)?;
        Ok(())
    }
}

/// The objective at the new weights: the Lagrangian of eq. 10, (1/K) sum_o [sum_i nu_oi r_oi +
/// alpha_o H(nu_o)]. Uniform weights by construction leave no entropy term to trade.
fn objective(steps: &[ComponentStep], uniform: bool) -> f64 {
    let k = steps.len() as f64;
    steps.iter().fold(0.0, |sum, st| {
        let entropy_term = if uniform { 0.0 } else { st.alpha.alpha * st.ent };
        sum + (st.lik + entropy_term) / k
    })
}

impl Iterations for Run<'_> {
    fn iteration(&mut self, iteration: usize) -> Result<Iteration, TrainError> {
        let (observer, restart) = (self.observer, self.restart);
        let avg_log_likelihood = timed(observer, restart, Step::Densities, || self.densities());
        let steps = timed(observer, restart, Step::Curriculum, || self.curriculum());
        let objective = objective(&steps, self.settings.uniform);
        self.alpha = steps.iter().map(|st| st.alpha.alpha).collect();
        timed(observer, restart, Step::MStep, || self.m_step())?;
        Ok(Iteration {
            iteration,
            objective,
            avg_log_likelihood,
            effective_samples: steps.iter().map(|st| st.ent.exp()).collect(),
            alpha: self.alpha.clone(),
            alpha_at_bound: steps.iter().map(|st| st.alpha.at_bound).collect(),
        })
    }
}
