//! How well predictions match held-out data: in weight space (the prediction error and the
//! likelihood of test samples) and in joint space (test demonstrations against the
//! trajectories the core plays from the predicted weights).

use faer::Mat;
use serde::Serialize;

use crate::data::{Demonstration, SampleSet};
use crate::error::TrainError;
use crate::nn::AnyModel;
use crate::predict::Choice;

/// Scores in weight space.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WeightScores {
    /// Test samples.
    pub n: usize,
    /// Mean Euclidean distance between prediction and test sample.
    pub mean_error: f64,
    /// Median of that distance.
    pub median_error: f64,
    /// Mean ln p(w|c) of the test samples, when the model has covariances.
    pub mean_log_likelihood: Option<f64>,
    /// Median ln p(w|c).
    pub median_log_likelihood: Option<f64>,
}

/// The mean of `values`, summed in order (the one mean `eval` and the Python package's `score`
/// report, so they agree to the bit).
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// [`WeightScores`] of `predictions` (one row per test sample) against `test`, with the test
/// samples' log-likelihoods if known.
pub fn weight_scores(
    predictions: &Mat<f64>,
    test: &SampleSet,
    log_likelihood: Option<Vec<f64>>,
) -> WeightScores {
    let errors: Vec<f64> = (0..test.len())
        .map(|i| {
            (0..test.sample_dim())
                .map(|j| (predictions[(i, j)] - test.samples[(i, j)]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let n = errors.len();
    let mean_error = mean(&errors);
    let mean_log_likelihood = log_likelihood.as_deref().map(mean);
    WeightScores {
        n,
        mean_error,
        median_error: median(errors),
        mean_log_likelihood,
        median_log_likelihood: log_likelihood.map(median),
    }
}

/// Scores in joint space: every test demonstration against the trajectory of the mode
/// prediction for its context, evaluated at the demonstration's own phases.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointScores {
    /// Test demonstrations.
    pub n_demos: usize,
    /// Root mean square position error of each joint over every state of every
    /// demonstration (the demonstrations' units, e.g. rad).
    pub rmse_per_joint: Vec<f64>,
    /// The same over all joints.
    pub rmse: f64,
    /// Mean over the demonstrations of the Euclidean norm of the final position's error.
    pub final_position_error_mean: f64,
    /// Median of that norm.
    pub final_position_error_median: f64,
}

/// [`JointScores`] of `model` (over ProMP weights) on `demos`; `sample_period` as the
/// projection took it (phases come from timestamps where recorded).
///
/// # Errors
///
/// As [`crate::MixtureModel::predict_trajectory`]; and [`TrainError::Shape`] when the demonstrations do
/// not match the model.
pub fn joint_scores(
    model: &AnyModel,
    demos: &[Demonstration],
    sample_period: Option<f64>,
) -> Result<JointScores, TrainError> {
    let Some(settings) = model.shape().2 else {
        return Err(TrainError::Infeasible(
            "the model predicts plain vectors, not ProMP weights: joint-space scores need a \
             model fitted on demonstrations"
                .into(),
        ));
    };
    let d = settings.joints;
    // Phases and positions only: velocities scale with any duration > 0.
    let promp = mlcur_core::promp::ProMpRef::new(&settings.centres, settings.width, 1.0)
        .map_err(|e| TrainError::Infeasible(format!("the model's ProMP cannot be played: {e}")))?;
    let mut scratch = vec![0.0; promp.scratch_len()];
    let (mut q, mut qd) = (vec![0.0; d], vec![0.0; d]);
    let mut squares = vec![0.0; d];
    let mut states = 0usize;
    let mut finals = Vec::with_capacity(demos.len());
    for (i, demo) in demos.iter().enumerate() {
        let at = |m: String| TrainError::Shape(format!("demonstration {i}: {m}"));
        if demo.trajectory.ncols() != d {
            return Err(at(format!("{} joints, the model has {d}", demo.trajectory.ncols())));
        }
        let c = faer::Mat::from_fn(1, demo.context.len(), |_, j| demo.context[j]);
        let w = model.predict_all(&c, Choice::Mode).map_err(|e| at(e.to_string()))?;
        let w = crate::predict::row_major(&w.weights);
        let (phases, _) = crate::promp_fit::phases(demo, sample_period);
        let mut last = 0.0;
        for (k, &z) in phases.iter().enumerate() {
            promp
                .state(z, &w, &mut scratch, &mut q, &mut qd)
                .map_err(|e| at(format!("the predicted weights cannot be played: {e}")))?;
            let mut sq = 0.0;
            for j in 0..d {
                let e = q[j] - demo.trajectory[(k, j)];
                squares[j] += e * e;
                sq += e * e;
            }
            last = sq.sqrt();
        }
        states += phases.len();
        finals.push(last);
    }
    let n = demos.len();
    if n == 0 {
        return Err(TrainError::Infeasible("no test demonstrations".into()));
    }
    let rmse_per_joint: Vec<f64> = squares.iter().map(|s| (s / states as f64).sqrt()).collect();
    let rmse = (squares.iter().sum::<f64>() / (states * d) as f64).sqrt();
    Ok(JointScores {
        n_demos: n,
        rmse_per_joint,
        rmse,
        final_position_error_mean: finals.iter().sum::<f64>() / n as f64,
        final_position_error_median: median(finals),
    })
}
