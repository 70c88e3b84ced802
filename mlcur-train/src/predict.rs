//! Predictions for many contexts at once: the component each takes, the gating p(o|c), the
//! ProMP weights and, for models over ProMP weights, the trajectories the core plays from
//! them. The CLI and the Python package both call these, so they give the same bits.

use faer::Mat;
use mlcur_core::promp::ProMpRef;
use rand::SeedableRng;
use serde::Serialize;

use crate::data::npy::{self, Named, Values};
use crate::error::TrainError;
use crate::model::{MixtureModel, ProMpSettings};
use crate::prepared::{Prepared, Scratch};

/// How a prediction picks its component and its weights, for one context.
#[derive(Debug)]
pub enum Rule<'r> {
    /// The mean of the most likely component (the paper's rule).
    Mode,
    /// The mean of the component with the highest peak, ln p(o|c) - 1/2 ln |S_o|.
    Peak,
    /// A draw: o ~ p(o|c), then w ~ N(A_o^T [c; 1], S_o).
    Sample(&'r mut rand::rngs::ChaCha8Rng),
}

/// How [`predict_all`] and [`trajectories`] pick, for a batch of contexts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Choice {
    /// [`Rule::Mode`].
    Mode,
    /// [`Rule::Peak`].
    Peak,
    /// [`Rule::Sample`], every draw from one ChaCha8 stream seeded with `seed`, context by
    /// context in order.
    Sample {
        /// The seed of the stream.
        seed: u64,
    },
}

/// One context's prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The component the weights come from.
    pub component: usize,
    /// p(o|c) for every component.
    pub gating: Vec<f64>,
    /// The weights (W values; joint-major ProMP weights for a ProMP model).
    pub weights: Vec<f64>,
}

/// One context's prediction played as a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The prediction it plays.
    pub prediction: Prediction,
    /// Joints D.
    pub joints: usize,
    /// Duration of the movement in seconds.
    pub duration: f64,
    /// Joint positions, steps x D, row by row.
    pub positions: Vec<f64>,
    /// Joint velocities (per second), steps x D, row by row.
    pub velocities: Vec<f64>,
}

impl MixtureModel {
    /// Checks a context's length and values before a prediction.
    fn check_context(&self, context: &[f64]) -> Result<(), TrainError> {
        if context.len() != self.context_dim {
            return Err(TrainError::Shape(format!(
                "a context has {} values, the model expects {}",
                context.len(),
                self.context_dim
            )));
        }
        if let Some(j) = context.iter().position(|v| !v.is_finite()) {
            return Err(TrainError::Shape(format!(
                "context value {j} is {} (must be finite)",
                context[j]
            )));
        }
        Ok(())
    }

    /// Whether the model can predict by `choice`: the highest peak needs the experts'
    /// log-determinants, a sample their covariances.
    ///
    /// # Errors
    ///
    /// [`TrainError::Infeasible`] saying why: the highest peak needs log-determinants, sampling
    /// needs expert covariances.
    pub fn supports(&self, choice: Choice) -> Result<(), TrainError> {
        match choice {
            Choice::Peak if self.experts.iter().any(|e| e.half_log_det.is_none()) => {
                Err(TrainError::Infeasible(
                    "the highest-peak rule compares the experts' covariance log-determinants, and \
                     this model has neither covariances nor log-determinants (a version-1 file: \
                     fit it again, or convert the model it came from keeping the log-determinants)"
                        .into(),
                ))
            }
            Choice::Sample { .. } if self.experts.iter().any(|e| e.covariance_cholesky.is_none()) => {
                Err(TrainError::Infeasible(
                    "sampling draws the weights from each expert's Gaussian, and this model has no \
                     expert covariances (written without them): sample from the model it came \
                     from, or predict the mode or the highest peak"
                        .into(),
                ))
            }
            _ => Ok(()),
        }
    }

    /// The prediction for one context under `rule`.
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] for a context of the wrong length or with a non-finite value;
    /// [`TrainError::Infeasible`] when the model cannot predict by `rule` (see
    /// [`MixtureModel::supports`]).
    pub fn predict_with(&self, context: &[f64], rule: Rule<'_>) -> Result<Prediction, TrainError> {
        let choice = match rule {
            Rule::Mode => Choice::Mode,
            Rule::Peak => Choice::Peak,
            Rule::Sample(_) => Choice::Sample { seed: 0 },
        };
        self.supports(choice)?;
        let prepared = Prepared::new(self);
        let mut scratch = prepared.scratch();
        let mut row = Row::new(self);
        self.predict_prepared(&prepared, &mut scratch, context, rule, &mut row)?;
        Ok(Prediction { component: row.component, gating: row.gating, weights: row.weights })
    }

    /// [`Self::predict_with`] on a prepared model into `row`, `supports` checked by the
    /// caller.
    fn predict_prepared(
        &self,
        prepared: &Prepared,
        scratch: &mut Scratch,
        context: &[f64],
        rule: Rule<'_>,
        row: &mut Row,
    ) -> Result<(), TrainError> {
        self.check_context(context)?;
        prepared.log_gating(context, scratch, &mut row.log_gating);
        for (g, l) in row.gating.iter_mut().zip(&row.log_gating) {
            *g = l.exp();
        }
        row.component = match rule {
            Rule::Mode => prepared.mode(&row.log_gating),
            // `supports` checked the log-determinants.
            Rule::Peak => prepared.peak(&row.log_gating, scratch).unwrap_or(0),
            Rule::Sample(rng) => {
                let (g, w) = (&mut row.log_gating, &mut row.weights);
                row.component = prepared.sample(context, g, rng, scratch, w);
                return Ok(());
            }
        };
        prepared.expert_mean(row.component, context, &mut row.weights);
        Ok(())
    }

    /// The ProMP this model's weights play on, for a movement of `duration` seconds (`None`:
    /// the duration stored in the model).
    fn playback(&self, duration: Option<f64>) -> Result<(ProMpRef<'_, f64>, f64), TrainError> {
        playback(self.promp.as_ref(), duration)
    }

    /// The prediction for one context under `rule`, played by the core's ProMP as `steps`
    /// equally spaced states from phase 0 to 1 over `duration` seconds (`None`: the model's).
    ///
    /// # Errors
    ///
    /// As [`MixtureModel::predict_with`]; and [`TrainError::Infeasible`] for a model without a
    /// ProMP or without a duration, [`TrainError::InvalidParameter`] for a duration or step count
    /// out of range.
    pub fn predict_trajectory(
        &self,
        context: &[f64],
        steps: usize,
        duration: Option<f64>,
        rule: Rule<'_>,
    ) -> Result<Trajectory, TrainError> {
        let (promp, duration) = self.playback(duration)?;
        check_steps(steps)?;
        let prediction = self.predict_with(context, rule)?;
        play(&promp, duration, steps, prediction)
    }
}

/// The ProMP a model's weights play on, for a movement of `duration` seconds (`None`: the
/// duration stored with the settings).
fn playback(
    promp: Option<&ProMpSettings>,
    duration: Option<f64>,
) -> Result<(ProMpRef<'_, f64>, f64), TrainError> {
    let Some(p) = promp else {
        return Err(TrainError::Infeasible(
            "the model predicts plain vectors, not ProMP weights, so it has no trajectory \
             (fit it on demonstrations to get one)"
                .into(),
        ));
    };
    let duration = duration.or(p.duration).ok_or_else(|| {
        TrainError::Infeasible(
            "the model stores no movement duration (its demonstrations had no timestamps and \
             no sample period): give the duration in seconds (`--duration` in the CLI, \
             `duration=` in Python)"
                .into(),
        )
    })?;
    if !(duration.is_finite() && duration > 0.0) {
        return Err(TrainError::param(
            "duration",
            format!("{duration} must be a finite number of seconds > 0"),
        ));
    }
    let promp = ProMpRef::new(&p.centres, p.width, duration)
        .map_err(|e| TrainError::Infeasible(format!("the model's ProMP cannot be played: {e}")))?;
    Ok((promp, duration))
}

/// Plays predictions made elsewhere (a host model's, [`crate::nn::HostModel`]) as
/// trajectories of `steps` states over `duration` seconds (`None`: the settings') on the
/// ProMP of `promp`, as [`trajectories`] plays a mixture's.
///
/// # Errors
///
/// [`TrainError::Infeasible`] without ProMP settings or a duration;
/// [`TrainError::InvalidParameter`] for a duration or step count out of range;
/// [`TrainError::Memory`] when the output would pass the memory limit.
pub fn play_predictions(
    promp: Option<&ProMpSettings>,
    predictions: Predictions,
    steps: usize,
    duration: Option<f64>,
) -> Result<Trajectories, TrainError> {
    let (player, duration) = playback(promp, duration)?;
    check_steps(steps)?;
    let joints = promp.map_or(0, |p| p.joints);
    let n = predictions.component.len();
    let per = steps * joints;
    crate::memory::check(
        || format!("{n} trajectories of {steps} states x {joints} joints"),
        (n as u64).checked_mul(2 * per as u64).and_then(crate::memory::f64s),
    )?;
    let mut positions = vec![0.0; n * per];
    let mut velocities = vec![0.0; n * per];
    let mut scratch = vec![0.0; player.scratch_len()];
    let mut weights = vec![0.0; predictions.weights.ncols()];
    for i in 0..n {
        for (j, v) in weights.iter_mut().enumerate() {
            *v = predictions.weights[(i, j)];
        }
        let (q, qd) =
            (&mut positions[i * per..(i + 1) * per], &mut velocities[i * per..(i + 1) * per]);
        play_into(&player, &weights, &mut scratch, q, qd).map_err(|e| at_row(e, i))?;
    }
    Ok(Trajectories { predictions, steps, joints, duration, positions, velocities })
}

/// Plays a prediction's weights as `steps` states over `duration` seconds.
fn play(
    promp: &ProMpRef<'_, f64>,
    duration: f64,
    steps: usize,
    prediction: Prediction,
) -> Result<Trajectory, TrainError> {
    let joints = prediction.weights.len() / promp.basis_len();
    let mut positions = vec![0.0; steps * joints];
    let mut velocities = vec![0.0; steps * joints];
    let mut scratch = vec![0.0; promp.scratch_len()];
    play_into(promp, &prediction.weights, &mut scratch, &mut positions, &mut velocities)?;
    Ok(Trajectory { prediction, joints, duration, positions, velocities })
}

fn play_into(
    promp: &ProMpRef<'_, f64>,
    weights: &[f64],
    scratch: &mut [f64],
    positions: &mut [f64],
    velocities: &mut [f64],
) -> Result<(), TrainError> {
    promp
        .trajectory(weights, scratch, positions, velocities)
        .map_err(|e| TrainError::Infeasible(format!("the predicted weights cannot be played: {e}")))
}

/// One context's prediction in buffers reused from context to context.
struct Row {
    component: usize,
    log_gating: Vec<f64>,
    gating: Vec<f64>,
    weights: Vec<f64>,
}

impl Row {
    fn new(model: &MixtureModel) -> Self {
        let k = model.components();
        Row {
            component: 0,
            log_gating: vec![0.0; k],
            gating: vec![0.0; k],
            weights: vec![0.0; model.output_dim],
        }
    }
}

/// The most states a trajectory may have.
pub const MAX_STEPS: usize = 1_000_000;

fn check_steps(steps: usize) -> Result<(), TrainError> {
    if steps == 0 || steps > MAX_STEPS {
        return Err(TrainError::param("steps", format!("{steps}: give 1 to {MAX_STEPS} states")));
    }
    Ok(())
}

/// Predictions for N contexts, as arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Predictions {
    /// The component of every context (N).
    pub component: Vec<usize>,
    /// p(o|c), N x K.
    pub gating: Mat<f64>,
    /// The weights, N x W.
    pub weights: Mat<f64>,
}

/// Trajectories for N contexts, as arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    /// The predictions they play.
    pub predictions: Predictions,
    /// States per trajectory T.
    pub steps: usize,
    /// Joints D.
    pub joints: usize,
    /// Duration of every movement in seconds.
    pub duration: f64,
    /// Joint positions, N x T x D, row-major (numpy's C order).
    pub positions: Vec<f64>,
    /// Joint velocities (per second), N x T x D, row-major.
    pub velocities: Vec<f64>,
}

impl Predictions {
    /// An `.npz` archive: `weights` (N x W), `component` (N, int64) and `gating` (N x K).
    pub fn to_npz_bytes(&self) -> Vec<u8> {
        self.npz_with(&[])
    }

    fn npz_with(&self, extra: &[Named<'_>]) -> Vec<u8> {
        let component: Vec<i64> = self.component.iter().map(|&c| c as i64).collect();
        let (weights, gating) = (row_major(&self.weights), row_major(&self.gating));
        let n = self.component.len();
        let (weights_shape, component_shape, gating_shape) =
            ([n, self.weights.ncols()], [n], [n, self.gating.ncols()]);
        let mut arrays = vec![
            Named { name: "weights", shape: &weights_shape, values: Values::F64(&weights) },
            Named { name: "component", shape: &component_shape, values: Values::I64(&component) },
            Named { name: "gating", shape: &gating_shape, values: Values::F64(&gating) },
        ];
        arrays.extend_from_slice(extra);
        npy::npz_arrays_bytes(&arrays)
    }
}

/// A matrix's values row by row (numpy's C order).
pub(crate) fn row_major(m: &Mat<f64>) -> Vec<f64> {
    (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect()
}

impl Trajectories {
    /// An `.npz` archive: the predictions' arrays ([`Predictions::to_npz_bytes`]), then
    /// `positions` and `velocities` (N x T x D) and `times` (T, seconds).
    pub fn to_npz_bytes(&self) -> Vec<u8> {
        let shape = [self.predictions.component.len(), self.steps, self.joints];
        let times = self.times();
        self.predictions.npz_with(&[
            Named { name: "positions", shape: &shape, values: Values::F64(&self.positions) },
            Named { name: "velocities", shape: &shape, values: Values::F64(&self.velocities) },
            Named { name: "times", shape: &[self.steps], values: Values::F64(&times) },
        ])
    }

    /// The times of the T states in seconds.
    pub fn times(&self) -> Vec<f64> {
        (0..self.steps)
            .map(|t| self.duration * mlcur_core::promp::phase_of_step::<f64>(t, self.steps))
            .collect()
    }
}

fn check_batch(model: &MixtureModel, contexts: &Mat<f64>, per_row: u64) -> Result<(), TrainError> {
    if contexts.ncols() != model.context_dim {
        return Err(TrainError::Shape(format!(
            "contexts have {} columns, the model expects {}",
            contexts.ncols(),
            model.context_dim
        )));
    }
    crate::memory::check(
        || format!("{} predictions of {} values", contexts.nrows(), per_row),
        (contexts.nrows() as u64).checked_mul(per_row).and_then(crate::memory::f64s),
    )
}

/// One prediction per row of `contexts` under `choice`.
///
/// # Errors
///
/// As [`MixtureModel::predict_with`], for the first context that fails.
pub fn predict_all(
    model: &MixtureModel,
    contexts: &Mat<f64>,
    choice: Choice,
) -> Result<Predictions, TrainError> {
    let (k, w) = (model.components() as u64, model.output_dim as u64);
    check_batch(model, contexts, 2 * (k + w))?;
    let mut out = Predictions::with_rows(model, contexts.nrows());
    each_row(model, contexts, choice, |i, row| {
        out.set(i, row);
        Ok(())
    })?;
    Ok(out)
}

impl Predictions {
    fn with_rows(model: &MixtureModel, n: usize) -> Self {
        Predictions {
            component: vec![0; n],
            gating: Mat::zeros(n, model.components()),
            weights: Mat::zeros(n, model.output_dim),
        }
    }

    fn set(&mut self, i: usize, p: &Row) {
        self.component[i] = p.component;
        for (o, g) in p.gating.iter().enumerate() {
            self.gating[(i, o)] = *g;
        }
        for (j, v) in p.weights.iter().enumerate() {
            self.weights[(i, j)] = *v;
        }
    }
}

/// Calls `f(i, row)` for every row i of `contexts`, in order, with the model prepared
/// once; a sample's draws all come from one ChaCha8 stream seeded with the choice's seed.
/// Errors name the row.
fn each_row(
    model: &MixtureModel,
    contexts: &Mat<f64>,
    choice: Choice,
    mut f: impl FnMut(usize, &Row) -> Result<(), TrainError>,
) -> Result<(), TrainError> {
    model.supports(choice)?;
    let prepared = Prepared::new(model);
    let mut scratch = prepared.scratch();
    let seed = if let Choice::Sample { seed } = choice { seed } else { 0 };
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    let mut context = vec![0.0; contexts.ncols()];
    let mut row = Row::new(model);
    for i in 0..contexts.nrows() {
        let rule = match choice {
            Choice::Mode => Rule::Mode,
            Choice::Peak => Rule::Peak,
            Choice::Sample { .. } => Rule::Sample(&mut rng),
        };
        for (j, c) in context.iter_mut().enumerate() {
            *c = contexts[(i, j)];
        }
        model
            .predict_prepared(&prepared, &mut scratch, &context, rule, &mut row)
            .and_then(|()| f(i, &row))
            .map_err(|e| at_row(e, i))?;
    }
    Ok(())
}

fn at_row(e: TrainError, i: usize) -> TrainError {
    match e {
        TrainError::Shape(m) => TrainError::Shape(format!("contexts row {i}: {m}")),
        TrainError::Infeasible(m) => TrainError::Infeasible(format!("contexts row {i}: {m}")),
        e => e,
    }
}

/// One trajectory of `steps` states per row of `contexts` under `choice`, over `duration`
/// seconds (`None`: the model's), as [`MixtureModel::predict_trajectory`] plays each.
///
/// # Errors
///
/// As [`MixtureModel::predict_trajectory`], for the first context that fails;
/// [`TrainError::Memory`] when the output would pass the memory limit.
pub fn trajectories(
    model: &MixtureModel,
    contexts: &Mat<f64>,
    steps: usize,
    duration: Option<f64>,
    choice: Choice,
) -> Result<Trajectories, TrainError> {
    let (promp, duration) = model.playback(duration)?;
    check_steps(steps)?;
    let joints = model.promp.as_ref().map_or(0, |p| p.joints);
    let (k, w) = (model.components() as u64, model.output_dim as u64);
    let per_row = (steps as u64).saturating_mul(2 * joints as u64).saturating_add(2 * (k + w));
    check_batch(model, contexts, per_row)?;
    let n = contexts.nrows();
    let mut predictions = Predictions::with_rows(model, n);
    let per = steps * joints;
    let mut positions = vec![0.0; n * per];
    let mut velocities = vec![0.0; n * per];
    let mut scratch = vec![0.0; promp.scratch_len()];
    each_row(model, contexts, choice, |i, row| {
        let (q, qd) =
            (&mut positions[i * per..(i + 1) * per], &mut velocities[i * per..(i + 1) * per]);
        play_into(&promp, &row.weights, &mut scratch, q, qd)?;
        predictions.set(i, row);
        Ok(())
    })?;
    Ok(Trajectories { predictions, steps, joints, duration, positions, velocities })
}
