//! EM for the standard mixture of experts (softmax gating p(o|c) on [c; 1], linear-Gaussian
//! experts): the maximum-likelihood baseline of the paper. The gating M-step is a weighted
//! softmax regression solved with argmin's L-BFGS, warm-started from the previous gating. With a
//! 0-dimensional context it is EM for a plain Gaussian mixture over the samples.

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use faer::Mat;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use crate::component::{Component, Prepared};
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::export::to_model;
use crate::fastexp::log_sum_exp;
use crate::init::{require_samples, start};
use crate::model::MixtureModel;
use crate::params::{EmValidParams, Init};
use crate::report::{FitReport, Iteration};
use crate::restarts::{Restart, best_of};

/// A fitted EM model with its report.
#[derive(Debug, Clone)]
pub struct EmFit {
    /// The model (softmax gating), ready to save.
    pub model: MixtureModel,
    /// Trace and outcome.
    pub report: FitReport,
}

/// Weighted softmax regression: minimise -(1/N) sum_i sum_o gamma_io ln softmax_o(G x_i)
/// + (l2 / 2) |G|^2 over G (K x (C + 1), row-major in the parameter vector).
struct SoftmaxRegression<'a> {
    x: &'a Mat<f64>,
    gamma: &'a [Vec<f64>],
    l2: f64,
    /// Evaluations so far. argmin's L-BFGS runs its line search without an iteration limit,
    /// which on extreme data never ends (found by fuzzing), so the problem sets its own.
    evaluations: std::cell::Cell<usize>,
}

/// Cost evaluations one gating fit may take (100 L-BFGS iterations of a few line-search steps
/// each need far fewer).
const MAX_EVALUATIONS: usize = 5_000;

impl SoftmaxRegression<'_> {
    fn cost_and_gradient(&self, g: &[f64]) -> (f64, Vec<f64>) {
        let (n, p) = self.x.shape();
        let k = self.gamma.len();
        let mut cost = 0.0;
        let mut grad = vec![0.0; k * p];
        let mut logits = vec![0.0; k];
        for i in 0..n {
            for (o, l) in logits.iter_mut().enumerate() {
                *l = (0..p).map(|j| g[o * p + j] * self.x[(i, j)]).sum();
            }
            let z = log_sum_exp(&logits);
            for o in 0..k {
                let lp = logits[o] - z;
                cost -= self.gamma[o][i] * lp;
                let diff = lp.exp() - self.gamma[o][i];
                for j in 0..p {
                    grad[o * p + j] += diff * self.x[(i, j)];
                }
            }
        }
        let inv_n = 1.0 / n as f64;
        cost *= inv_n;
        for (gr, gv) in grad.iter_mut().zip(g) {
            *gr = *gr * inv_n + self.l2 * gv;
        }
        cost += 0.5 * self.l2 * g.iter().map(|v| v * v).sum::<f64>();
        (cost, grad)
    }
}

impl SoftmaxRegression<'_> {
    /// [`SoftmaxRegression::cost_and_gradient`], as an error past the evaluation budget: that
    /// ends the solver, and the gating keeps its start.
    fn checked(&self, g: &[f64]) -> Result<(f64, Vec<f64>), argmin::core::Error> {
        let n = self.evaluations.get() + 1;
        self.evaluations.set(n);
        if n > MAX_EVALUATIONS {
            return Err(argmin::core::Error::msg("gating fit: evaluation budget spent"));
        }
        Ok(self.cost_and_gradient(g))
    }
}

impl CostFunction for SoftmaxRegression<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, g: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        self.checked(g).map(|c| c.0)
    }
}

impl Gradient for SoftmaxRegression<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, g: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        self.checked(g).map(|c| c.1)
    }
}

/// Fits the softmax gating to responsibilities `gamma` (K rows of N), from `start`.
fn fit_gating(x: &Mat<f64>, gamma: &[Vec<f64>], l2: f64, start: Vec<f64>) -> Vec<f64> {
    let problem = SoftmaxRegression { x, gamma, l2, evaluations: std::cell::Cell::new(0) };
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7).with_tolerance_grad(1e-8);
    let fallback = start.clone();
    solver
        .ok()
        .and_then(|s| {
            Executor::new(problem, s).configure(|st| st.param(start).max_iters(100)).run().ok()
        })
        .and_then(|res| res.state().get_best_param().cloned())
        .filter(|g| g.iter().all(|v| v.is_finite()))
        .unwrap_or(fallback)
}

/// Fits EM to `data`.
pub fn fit(data: &SampleSet, params: &EmValidParams) -> Result<EmFit, TrainError> {
    fit_observed(data, params, &mut |_, _| {})
}

/// [`fit`], calling `observe(restart, iteration)` after every iteration (progress bars, logs).
pub fn fit_observed(
    data: &SampleSet,
    params: &EmValidParams,
    observe: &mut (dyn FnMut(usize, &Iteration) + Send),
) -> Result<EmFit, TrainError> {
    // On a worker thread of rayon's pool, the parallel loops of every iteration start without
    // waking the pool from outside (which costs more than a small fit's loops).
    rayon::scope(|_| fit_on_worker(data, params, observe))
}

fn fit_on_worker(
    data: &SampleSet,
    params: &EmValidParams,
    observe: &mut (dyn FnMut(usize, &Iteration) + Send),
) -> Result<EmFit, TrainError> {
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
        softmax_gating: true,
    }
    .check()?;
    let prepared = Prepared::new(data);
    let runs = best_of(&p.common, observe, |init, seed, observe| {
        run(&prepared, params, init, seed, observe)
    })?;
    let EmRun { components, gating: g, trace, converged, .. } = runs.best;
    let cols = data.context_dim() + 1;
    let weights = Mat::from_fn(k, cols, |o, j| g[o * cols + j]);
    let model = to_model(data, &components, Some(weights), p.common.store_covariance)?;
    Ok(EmFit {
        model,
        report: FitReport {
            n_iter: trace.len(),
            trace,
            converged,
            best_init: runs.best_index,
            init_objectives: runs.objectives,
            init_kinds: runs.kinds,
            seed: p.common.seed,
            n_eff: None,
            warnings: runs.warnings,
            times: Default::default(),
        },
    })
}

/// One restart's result.
struct EmRun {
    objective: f64,
    components: Vec<Component>,
    gating: Vec<f64>,
    trace: Vec<Iteration>,
    converged: bool,
}

impl Restart for EmRun {
    fn objective(&self) -> f64 {
        self.objective
    }
}

fn run(
    p: &Prepared<'_>,
    params: &EmValidParams,
    init: Init,
    seed: u64,
    observe: &mut dyn FnMut(&Iteration),
) -> Result<EmRun, TrainError> {
    let prm = params.get();
    let (k, n) = (prm.common.n_components, p.data.len());
    let cols = p.data.context_dim() + 1;
    let reg = prm.common.reg_covar;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let begin = start(p, init, k, n / k, reg, &mut rng)?;
    let mut components = begin.components;
    // The gating starts uniform, or from the clusters' responsibilities.
    let mut g = vec![0.0; k * cols];
    if let Some(labels) = begin.labels {
        let other = 0.05 / (k.max(2) - 1) as f64;
        let gamma: Vec<Vec<f64>> = (0..k)
            .map(|o| labels.iter().map(|&l| if l == o { 0.95 } else { other }).collect())
            .collect();
        g = fit_gating(&p.design, &gamma, prm.gating_l2, g);
    }
    let mut trace = Vec::new();
    let mut converged = false;
    let mut previous = f64::NAN;
    let mut objective = f64::NEG_INFINITY;
    for iteration in 1..=prm.common.max_iter {
        // E-step.
        let expert: Vec<Vec<f64>> =
            p.log_densities(&components).into_iter().map(|(e, _)| e).collect();
        let mut gamma = vec![vec![0.0; n]; k];
        let mut total = 0.0;
        let mut logits = vec![0.0; k];
        for i in 0..n {
            for (o, l) in logits.iter_mut().enumerate() {
                *l = (0..cols).map(|j| g[o * cols + j] * p.design[(i, j)]).sum();
            }
            let zg = log_sum_exp(&logits);
            let joint: Vec<f64> = (0..k).map(|o| logits[o] - zg + expert[o][i]).collect();
            let ll = log_sum_exp(&joint);
            total += ll;
            for o in 0..k {
                gamma[o][i] = (joint[o] - ll).exp();
            }
        }
        objective = total / n as f64;
        if !objective.is_finite() {
            return Err(TrainError::Infeasible(format!(
                "the log-likelihood became non-finite at iteration {iteration} (try standardising the data or a \
                 larger --reg-covar)"
            )));
        }
        // M-step: experts with normalised responsibilities, then the gating.
        let sums: Vec<f64> = gamma.iter().map(|row| row.iter().sum::<f64>()).collect();
        let weights: Vec<Vec<f64>> = gamma
            .iter()
            .zip(&sums)
            .map(|(row, &s)| {
                if s > 1e-300 {
                    row.iter().map(|v| v / s).collect()
                } else {
                    vec![1.0 / n as f64; n] // an empty component restarts from all data
                }
            })
            .collect();
        let rows: Vec<&[f64]> = weights.iter().map(Vec::as_slice).collect();
        components = p.fit(&rows, reg)?;
        g = fit_gating(&p.design, &gamma, prm.gating_l2, g);
        trace.push(Iteration {
            iteration,
            objective,
            avg_log_likelihood: objective,
            effective_samples: sums,
            alpha: Vec::new(),
            alpha_at_bound: Vec::new(),
        });
        if let Some(last) = trace.last() {
            observe(last);
        }
        if (objective - previous).abs() <= prm.common.tol * objective.abs().max(1.0) {
            converged = true;
            break;
        }
        previous = objective;
    }
    Ok(EmRun { objective, components, gating: g, trace, converged })
}
