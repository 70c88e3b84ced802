//! A task's demonstration in `mlcur-train`'s form, shared by the tasks' demonstrators.

use faer::Mat;
use mlcur_train::Demonstration;

/// The joint trajectory (one row of `D` joints per sample, evenly spaced) and its context.
pub fn demonstration<const D: usize>(trajectory: &[[f64; D]], context: &[f64]) -> Demonstration {
    Demonstration {
        trajectory: Mat::from_fn(trajectory.len(), D, |t, j| trajectory[t][j]),
        timestamps: None,
        context: context.to_vec(),
    }
}
