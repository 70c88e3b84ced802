//! What a fit reports: the per-iteration trace and the outcome, like scikit-learn's
//! `converged_` / `n_iter_`.

/// One iteration of a fit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Iteration {
    /// 1-based iteration number.
    pub iteration: usize,
    /// The objective: ML-Cur's Lagrangian (1/K) sum_o [sum_i nu_oi r_oi + alpha_o H(nu_o)], or
    /// EM's mean log-likelihood.
    pub objective: f64,
    /// Mean ln p(w_i | c_i) of the training data under the model entering this iteration.
    pub avg_log_likelihood: f64,
    /// Per-component effective sample count exp(H(nu_o)) (ML-Cur; EM: sum of responsibilities).
    pub effective_samples: Vec<f64>,
    /// Per-component entropy scale alpha_o (ML-Cur; empty for EM).
    pub alpha: Vec<f64>,
    /// Per component, whether alpha_o ended at its upper bound [`crate::ALPHA_MAX`]: the
    /// component cannot keep n_eff effective samples (ML-Cur with autotuned alpha; empty
    /// otherwise).
    pub alpha_at_bound: Vec<bool>,
}

/// A step of a fit, as an [`Observer`] sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The start: k-means++ (or the random draw) and the first fit of the components.
    Start,
    /// Log-densities of every sample under every component (ML-Cur's r_oi; EM's E-step).
    Densities,
    /// ML-Cur's curriculum step: the responsibilities, the alpha step and the weight step, with
    /// the objective (one parallel task per component).
    Curriculum,
    /// The M-step: weighted fits of the experts and the context Gaussians (EM: and the gating).
    MStep,
}

/// Watches a fit: after every iteration, and around every step. Restarts run in parallel, so
/// both are called from several threads. Every method has a default that does nothing more.
pub trait Observer: Sync {
    /// After iteration `it` of restart `restart` (0-based).
    fn iteration(&self, restart: usize, it: &Iteration) {
        let _ = (restart, it);
    }

    /// Runs `step` of restart `restart` by calling `run` once; a timer measures it.
    fn step(&self, restart: usize, step: Step, run: &mut dyn FnMut()) {
        let _ = (restart, step);
        run();
    }
}

/// A closure called after every iteration (progress bars, logs).
impl<F: Fn(usize, &Iteration) + Sync> Observer for F {
    fn iteration(&self, restart: usize, it: &Iteration) {
        self(restart, it);
    }
}

/// Observes nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unobserved;

impl Observer for Unobserved {}

/// Runs `f` as `step` of `restart` under `observer`, and returns what it gives.
pub(crate) fn timed<R>(
    observer: &dyn Observer,
    restart: usize,
    step: Step,
    f: impl FnOnce() -> R,
) -> R {
    let (mut f, mut out) = (Some(f), None);
    observer.step(restart, step, &mut || {
        if let Some(f) = f.take() {
            out = Some(f());
        }
    });
    match (out, f) {
        (Some(v), _) => v,
        // An observer that did not run the step: it runs here.
        (None, Some(f)) => f(),
        (None, None) => unreachable!("a step taken out of its closure has run"),
    }
}

/// Where a fit spent its time, summed over iterations and restarts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTimes {
    /// [`Step::Start`].
    pub init: std::time::Duration,
    /// [`Step::Densities`].
    pub densities: std::time::Duration,
    /// [`Step::Curriculum`].
    pub curriculum: std::time::Duration,
    /// [`Step::MStep`].
    pub m_step: std::time::Duration,
}

impl StepTimes {
    /// The time of `step`.
    pub fn of(&mut self, step: Step) -> &mut std::time::Duration {
        match step {
            Step::Start => &mut self.init,
            Step::Densities => &mut self.densities,
            Step::Curriculum => &mut self.curriculum,
            Step::MStep => &mut self.m_step,
        }
    }
}

/// An [`Observer`] that times every step: pass it to `fit_observed`, then read
/// [`StepTimer::times`].
#[derive(Debug, Default)]
pub struct StepTimer {
    times: std::sync::Mutex<StepTimes>,
}

impl StepTimer {
    /// The times so far.
    pub fn times(&self) -> StepTimes {
        *self.times.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Observer for StepTimer {
    fn step(&self, _: usize, step: Step, run: &mut dyn FnMut()) {
        let started = std::time::Instant::now();
        run();
        let spent = started.elapsed();
        *self.times.lock().unwrap_or_else(|e| e.into_inner()).of(step) += spent;
    }
}

/// The outcome of a fit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// Trace of the kept restart.
    pub trace: Vec<Iteration>,
    /// Whether the objective's relative change fell below `tol` before `max_iter`.
    pub converged: bool,
    /// Iterations run by the kept restart.
    pub n_iter: usize,
    /// Index of the kept restart.
    pub best_init: usize,
    /// Final objective of every restart (-inf for one that failed).
    pub init_objectives: Vec<f64>,
    /// How every restart started.
    pub init_kinds: Vec<crate::params::Init>,
    /// The seed used.
    pub seed: u64,
    /// n_eff actually used (after any reported adjustment), for autotuned ML-Cur.
    pub n_eff: Option<f64>,
    /// Adjustments and conditions the user should know about.
    pub warnings: Vec<String>,
    /// What ML-Cur's context Gaussians were fitted to (`None` for the other learners).
    pub gating: Option<crate::params::GatingFit>,
}

impl FitReport {
    /// Final objective of the kept restart.
    pub fn objective(&self) -> f64 {
        self.trace.last().map_or(f64::NAN, |t| t.objective)
    }

    /// The trace as CSV text (one row per iteration; per-component columns numbered).
    pub fn trace_csv(&self) -> String {
        let k = self.trace.first().map_or(0, |t| t.effective_samples.len());
        let mut out = String::from("iteration,objective,avg_log_likelihood");
        for o in 0..k {
            out.push_str(&format!(",n_eff_{o}"));
        }
        for o in 0..self.trace.first().map_or(0, |t| t.alpha.len()) {
            out.push_str(&format!(",alpha_{o}"));
        }
        for o in 0..self.trace.first().map_or(0, |t| t.alpha_at_bound.len()) {
            out.push_str(&format!(",alpha_at_bound_{o}"));
        }
        out.push('\n');
        for t in &self.trace {
            out.push_str(&format!("{},{},{}", t.iteration, t.objective, t.avg_log_likelihood));
            for v in t.effective_samples.iter().chain(&t.alpha) {
                out.push_str(&format!(",{v}"));
            }
            for &b in &t.alpha_at_bound {
                out.push_str(if b { ",1" } else { ",0" });
            }
            out.push('\n');
        }
        out
    }
}
