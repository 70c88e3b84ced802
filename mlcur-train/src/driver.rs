//! The loop ML-Cur and EM share: `n_init` independent restarts, each iterated until its
//! objective converges, and the best kept. Restarts run in parallel where cores allow; restart r
//! is seeded with seed + r and started as [`Init::for_restart`] says, so the result does not
//! depend on the thread count.

use rayon::prelude::*;

use crate::error::TrainError;
use crate::params::{CommonParams, Init};
use crate::report::{FitReport, Iteration, Observer};

/// What a restart hands back for the choice.
pub(crate) trait Restart {
    /// The objective its final iteration reached (higher is better).
    fn objective(&self) -> f64;
}

/// One restart's iterations, as a learner runs them.
pub(crate) trait Iterations {
    /// Runs iteration `iteration` (1-based) and returns its trace entry.
    fn iteration(&mut self, iteration: usize) -> Result<Iteration, TrainError>;
}

/// A restart's trace and whether it converged.
#[derive(Debug, Clone)]
pub(crate) struct Trace {
    /// One entry per iteration.
    pub iterations: Vec<Iteration>,
    /// The objective's relative change fell to `tol` before `max_iter`.
    pub converged: bool,
}

impl Trace {
    /// The final objective (-inf before the first iteration).
    pub fn objective(&self) -> f64 {
        self.iterations.last().map_or(f64::NEG_INFINITY, |t| t.objective)
    }
}

/// Iterates until the objective's relative change is at most `tol`, or for `max_iter`
/// iterations; `observer` sees every iteration. A non-finite `objective` (named `what` in the
/// error) stops the restart.
pub(crate) fn iterate(
    learner: &mut impl Iterations,
    common: &CommonParams,
    restart: usize,
    observer: &dyn Observer,
    what: &str,
) -> Result<Trace, TrainError> {
    let mut iterations: Vec<Iteration> = Vec::new();
    let mut previous = f64::NAN;
    for iteration in 1..=common.max_iter {
        let it = learner.iteration(iteration)?;
        let objective = it.objective;
        observer.iteration(restart, &it);
        iterations.push(it);
        if !objective.is_finite() {
            return Err(TrainError::Infeasible(format!(
                "the {what} became non-finite at iteration {iteration} (data with extreme \
                 magnitudes? try standardising it, or a larger --reg-covar)"
            )));
        }
        if (objective - previous).abs() <= common.tol * objective.abs().max(1.0) {
            return Ok(Trace { iterations, converged: true });
        }
        previous = objective;
    }
    Ok(Trace { iterations, converged: false })
}

/// The restarts, and the best of them.
pub(crate) struct Restarts<R> {
    /// The kept restart.
    pub best: R,
    /// Its index.
    pub best_index: usize,
    /// Final objective of every restart (-inf for one that failed).
    pub objectives: Vec<f64>,
    /// How every restart started.
    pub kinds: Vec<Init>,
    /// Restarts that failed while others succeeded.
    pub warnings: Vec<String>,
}

impl<R> Restarts<R> {
    /// The fit's report: the kept restart's `trace`, every restart's outcome, and the warnings
    /// (the restarts' first, then `warnings`).
    pub fn report(
        &self,
        common: &CommonParams,
        trace: Trace,
        n_eff: Option<f64>,
        warnings: Vec<String>,
    ) -> FitReport {
        FitReport {
            n_iter: trace.iterations.len(),
            trace: trace.iterations,
            converged: trace.converged,
            best_init: self.best_index,
            init_objectives: self.objectives.clone(),
            init_kinds: self.kinds.clone(),
            seed: common.seed,
            n_eff,
            warnings: self.warnings.iter().cloned().chain(warnings).collect(),
            gating: None,
        }
    }
}

/// Runs the restarts of `common` with `fit(init, seed, restart)` and keeps the highest
/// objective (the first of equal ones). Fails only when every restart fails, with the first
/// restart's error.
pub(crate) fn best_of<R, F>(common: &CommonParams, fit: F) -> Result<Restarts<R>, TrainError>
where
    R: Restart + Send,
    F: Fn(Init, u64, usize) -> Result<R, TrainError> + Sync,
{
    let kinds: Vec<Init> = (0..common.n_init).map(|r| common.init.for_restart(r)).collect();
    let outcomes: Vec<Result<R, TrainError>> = kinds
        .par_iter()
        .enumerate()
        .map(|(r, &kind)| fit(kind, common.seed.wrapping_add(r as u64), r))
        .collect();
    let objectives: Vec<f64> =
        outcomes.iter().map(|o| o.as_ref().map_or(f64::NEG_INFINITY, |r| r.objective())).collect();
    let mut best_index = None;
    for (r, o) in outcomes.iter().enumerate() {
        let better = best_index.is_none_or(|b: usize| objectives[r] > objectives[b]);
        if o.is_ok() && better {
            best_index = Some(r);
        }
    }
    let mut warnings = Vec::new();
    let mut first_error = None;
    let mut kept = None;
    for (r, o) in outcomes.into_iter().enumerate() {
        match o {
            Ok(run) if Some(r) == best_index => kept = Some(run),
            Ok(_) => {}
            Err(e) => {
                warnings.push(format!("restart {} ({:?} start) failed: {e}", r + 1, kinds[r]));
                first_error.get_or_insert(e);
            }
        }
    }
    match (kept, best_index) {
        (Some(best), Some(best_index)) => {
            Ok(Restarts { best, best_index, objectives, kinds, warnings })
        }
        _ => Err(first_error.unwrap_or_else(|| TrainError::Infeasible("no restart ran".into()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Fake(f64);

    impl Restart for Fake {
        fn objective(&self) -> f64 {
            self.0
        }
    }

    fn common(n_init: usize) -> CommonParams {
        CommonParams { n_init, init: Init::Mixed, seed: 5, ..crate::MlCurParams::new(2).common }
    }

    #[test]
    fn the_first_best_restart_is_kept_and_failures_are_reported() {
        // Seeds 5..9: objectives 1, 3, fail, 3, 2.
        let fit = |_: Init, seed: u64, _: usize| match seed {
            7 => Err(TrainError::Infeasible("diverged".into())),
            s => Ok(Fake([1.0, 3.0, 0.0, 3.0, 2.0][(s - 5) as usize])),
        };
        let r = best_of(&common(5), fit).unwrap();
        assert_eq!(r.best_index, 1);
        assert_eq!(r.best.0, 3.0);
        assert_eq!(r.objectives, vec![1.0, 3.0, f64::NEG_INFINITY, 3.0, 2.0]);
        assert_eq!(r.kinds[..2], [Init::KMeansPlusPlus, Init::Random]);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("restart 3 (KMeansPlusPlus start) failed: diverged"));
    }

    #[test]
    fn when_every_restart_fails_the_first_error_is_returned() {
        let fit = |_: Init, seed: u64, _: usize| {
            Err::<Fake, _>(TrainError::Infeasible(format!("restart seed {seed}")))
        };
        match best_of(&common(3), fit) {
            Err(TrainError::Infeasible(m)) => assert_eq!(m, "restart seed 5"),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("no restart succeeded"),
        }
    }
}
