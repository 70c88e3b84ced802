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
use crate::driver::{Iterations, Restart, Trace, best_of, iterate};
use crate::error::TrainError;
use crate::export::to_model;
use crate::fastexp::log_sum_exp;
use crate::init::{require_samples, start};
use crate::model::MixtureModel;
use crate::params::{EmValidParams, Init};
use crate::report::{FitReport, Iteration, Observer, Step, Unobserved, timed};

/// A sample's responsibility for its own k-means++ cluster in the start's gating fit, and the
/// share the other clusters split (the reference's smoothing; 1 - 0.95 is not 0.05 in f64).
const CLUSTER_SHARE: f64 = 0.95;
const OTHER_CLUSTERS_SHARE: f64 = 0.05;

/// Responsibilities summing to at most this leave a component empty.
const EMPTY: f64 = 1e-300;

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
pub(crate) fn fit_gating(x: &Mat<f64>, gamma: &[Vec<f64>], l2: f64, start: Vec<f64>) -> Vec<f64> {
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
///
/// # Errors
///
/// [`TrainError::Infeasible`] when the data cannot support K components (too few samples, a
/// degenerate dimension); [`TrainError::Memory`] when the fit's buffers would pass the memory
/// limit.
pub fn fit(data: &SampleSet, params: &EmValidParams) -> Result<EmFit, TrainError> {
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
    params: &EmValidParams,
    observer: &dyn Observer,
) -> Result<EmFit, TrainError> {
    // On a worker thread of rayon's pool, the parallel loops of every iteration start without
    // waking the pool from outside (which costs more than a small fit's loops).
    rayon::scope(|_| fit_on_worker(data, params, observer))
}

fn fit_on_worker(
    data: &SampleSet,
    params: &EmValidParams,
    observer: &dyn Observer,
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
    let runs = best_of(&p.common, |init, seed, restart| {
        let mut run = EmRun::start(&prepared, params, init, seed, restart, observer)?;
        let trace = iterate(&mut run, &p.common, restart, observer, "log-likelihood")?;
        Ok(Finished { run, trace })
    })?;
    let report = runs.report(&p.common, runs.best.trace.clone(), None, Vec::new());
    let Finished { run, .. } = runs.best;
    let cols = data.context_dim() + 1;
    let weights = Mat::from_fn(k, cols, |o, j| run.gating[o * cols + j]);
    let model = to_model(data, &run.components, Some(weights), p.common.store_covariance)?;
    Ok(EmFit { model, report })
}

/// A restart, iterated to its end.
struct Finished<'a> {
    run: EmRun<'a>,
    trace: Trace,
}

impl Restart for Finished<'_> {
    fn objective(&self) -> f64 {
        self.trace.objective()
    }
}

/// The state of one restart.
struct EmRun<'a> {
    prepared: &'a Prepared<'a>,
    params: &'a EmValidParams,
    observer: &'a dyn Observer,
    restart: usize,
    components: Vec<Component>,
    /// Softmax gating weights, K rows of C + 1, row-major.
    gating: Vec<f64>,
}

impl<'a> EmRun<'a> {
    /// The start: components from k-means++ or a random draw; the gating uniform, or fitted
    /// to the clusters' responsibilities.
    fn start(
        prepared: &'a Prepared<'a>,
        params: &'a EmValidParams,
        init: Init,
        seed: u64,
        restart: usize,
        observer: &'a dyn Observer,
    ) -> Result<Self, TrainError> {
        let prm = params.get();
        let (k, n) = (prm.common.n_components, prepared.data.len());
        let cols = prepared.data.context_dim() + 1;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let begin = timed(observer, restart, Step::Start, || {
            start(prepared, init, k, n / k, prm.common.reg_covar, &mut rng)
        })?;
        let mut gating = vec![0.0; k * cols];
        if let Some(labels) = begin.labels {
            let other = OTHER_CLUSTERS_SHARE / (k.max(2) - 1) as f64;
            let gamma: Vec<Vec<f64>> = (0..k)
                .map(|o| {
                    labels.iter().map(|&l| if l == o { CLUSTER_SHARE } else { other }).collect()
                })
                .collect();
            gating = fit_gating(&prepared.design, &gamma, prm.gating_l2, gating);
        }
        Ok(EmRun { prepared, params, observer, restart, components: begin.components, gating })
    }

    /// The E-step: the responsibilities gamma_oi = p(o | c_i, w_i) and the mean log-likelihood.
    fn e_step(&self) -> (Vec<Vec<f64>>, f64) {
        let p = self.prepared;
        let (k, n) = (self.components.len(), p.data.len());
        let cols = p.data.context_dim() + 1;
        let g = &self.gating;
        let expert: Vec<Vec<f64>> =
            p.log_densities(&self.components).into_iter().map(|(e, _)| e).collect();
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
        (gamma, total / n as f64)
    }

    /// The M-step: the experts with normalised responsibilities, then the gating. Returns the
    /// responsibilities' sums.
    fn m_step(&mut self, gamma: &[Vec<f64>]) -> Result<Vec<f64>, TrainError> {
        let prm = self.params.get();
        let n = self.prepared.data.len();
        let sums: Vec<f64> = gamma.iter().map(|row| row.iter().sum::<f64>()).collect();
        let weights: Vec<Vec<f64>> = gamma
            .iter()
            .zip(&sums)
            .map(|(row, &s)| {
                if s > EMPTY {
                    row.iter().map(|v| v / s).collect()
                } else {
                    vec![1.0 / n as f64; n] // an empty component restarts from all data
                }
            })
            .collect();
        let rows: Vec<&[f64]> = weights.iter().map(Vec::as_slice).collect();
        self.components = self.prepared.fit(&rows, prm.common.reg_covar)?;
        let previous = std::mem::take(&mut self.gating);
        self.gating = fit_gating(&self.prepared.design, gamma, prm.gating_l2, previous);
        Ok(sums)
    }
}

impl Iterations for EmRun<'_> {
    fn iteration(&mut self, iteration: usize) -> Result<Iteration, TrainError> {
        let (observer, restart) = (self.observer, self.restart);
        let (gamma, objective) = timed(observer, restart, Step::Densities, || self.e_step());
        // A non-finite likelihood stops before the M-step fits to it.
        if !objective.is_finite() {
            return Ok(Iteration {
                iteration,
                objective,
                avg_log_likelihood: objective,
                effective_samples: Vec::new(),
                alpha: Vec::new(),
                alpha_at_bound: Vec::new(),
            });
        }
        let sums = timed(observer, restart, Step::MStep, || self.m_step(&gamma))?;
        Ok(Iteration {
            iteration,
            objective,
            avg_log_likelihood: objective,
            effective_samples: sums,
            alpha: Vec::new(),
            alpha_at_bound: Vec::new(),
        })
    }
}
