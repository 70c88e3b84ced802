//! What a fit reports: the per-iteration trace and the outcome, like scikit-learn's
//! `converged_` / `n_iter_`.

/// One iteration of a fit.
#[derive(Debug, Clone, PartialEq)]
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

/// Where a fit spent its time (summed over iterations and restarts).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTimes {
    /// The start: k-means++ (or the random draw) and the first fit of the components.
    pub init: std::time::Duration,
    /// Log-densities of every sample under every component (the r_oi).
    pub densities: std::time::Duration,
    /// The alpha step (the dual, per component).
    pub alpha: std::time::Duration,
    /// The weight step and objective.
    pub weights: std::time::Duration,
    /// The M-step (weighted fits of context Gaussians and experts).
    pub m_step: std::time::Duration,
}

impl StepTimes {
    /// Adds `other`'s times to these.
    pub fn add(&mut self, other: &StepTimes) {
        self.init += other.init;
        self.densities += other.densities;
        self.alpha += other.alpha;
        self.weights += other.weights;
        self.m_step += other.m_step;
    }
}

/// The outcome of a fit.
#[derive(Debug, Clone, PartialEq)]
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
    /// Time per step of the algorithm.
    pub times: StepTimes,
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
