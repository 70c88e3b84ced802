//! Restarts: every learner runs `n_init` independent fits and keeps the one with the best
//! objective. They run in parallel where cores allow; restart r is seeded with seed + r and
//! started as [`Init::for_restart`] says, so the result does not depend on the thread count.

use std::sync::Mutex;

use rayon::prelude::*;

use crate::error::TrainError;
use crate::params::{CommonParams, Init};
use crate::report::{Iteration, StepTimes};

/// What a restart hands back for the choice.
pub(crate) trait Restart {
    /// The objective its final iteration reached (higher is better).
    fn objective(&self) -> f64;
    /// Where it spent its time.
    fn times(&self) -> StepTimes {
        StepTimes::default()
    }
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
    /// Time per step, summed over the restarts that succeeded.
    pub times: StepTimes,
}

/// Runs the restarts of `common` with `fit(init, seed, observe)` and keeps the highest
/// objective (the first of equal ones). Fails only when every restart fails, with the first
/// restart's error.
pub(crate) fn best_of<R, F>(
    common: &CommonParams,
    observe: &mut (dyn FnMut(usize, &Iteration) + Send),
    fit: F,
) -> Result<Restarts<R>, TrainError>
where
    R: Restart + Send,
    F: Fn(Init, u64, &mut dyn FnMut(&Iteration)) -> Result<R, TrainError> + Sync,
{
    let observe = Mutex::new(observe);
    let kinds: Vec<Init> = (0..common.n_init).map(|r| common.init.for_restart(r)).collect();
    let outcomes: Vec<Result<R, TrainError>> = kinds
        .par_iter()
        .enumerate()
        .map(|(r, &kind)| {
            let seed = common.seed.wrapping_add(r as u64);
            fit(kind, seed, &mut |it| {
                if let Ok(mut o) = observe.lock() {
                    o(r, it)
                }
            })
        })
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
    let mut times = StepTimes::default();
    for (r, o) in outcomes.into_iter().enumerate() {
        if let Ok(run) = &o {
            times.add(&run.times());
        }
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
            Ok(Restarts { best, best_index, objectives, kinds, warnings, times })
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
        let fit = |_: Init, seed: u64, _: &mut dyn FnMut(&Iteration)| match seed {
            7 => Err(TrainError::Infeasible("diverged".into())),
            s => Ok(Fake([1.0, 3.0, 0.0, 3.0, 2.0][(s - 5) as usize])),
        };
        let r = best_of(&common(5), &mut |_, _| {}, fit).unwrap();
        assert_eq!(r.best_index, 1);
        assert_eq!(r.best.0, 3.0);
        assert_eq!(r.objectives, vec![1.0, 3.0, f64::NEG_INFINITY, 3.0, 2.0]);
        assert_eq!(r.kinds[..2], [Init::KMeansPlusPlus, Init::Random]);
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("restart 3 (KMeansPlusPlus start) failed: diverged"));
    }

    #[test]
    fn when_every_restart_fails_the_first_error_is_returned() {
        let fit = |_: Init, seed: u64, _: &mut dyn FnMut(&Iteration)| {
            Err::<Fake, _>(TrainError::Infeasible(format!("restart seed {seed}")))
        };
        match best_of(&common(3), &mut |_, _| {}, fit) {
            Err(TrainError::Infeasible(m)) => assert_eq!(m, "restart seed 5"),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("no restart succeeded"),
        }
    }
}
