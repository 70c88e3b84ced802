//! The Panda task end to end: demonstrations in MuJoCo, ProMP projection and ML-Cur / EM fits
//! through `mlcur-train`, model files decoded by `mlcur-core` in f32 (the firmware's type and code
//! path) and played back step by step in MuJoCo, with 1-NN, 10-NN and the demonstrations as
//! reference rows.

use std::time::Instant;

use faer::Mat;
use mlcur_core::{Clearance, InputError, JointLimits, Rule, ScalarType};
use mlcur_train::knn::Knn;
use mlcur_train::promp_fit::{BasisSpec, Projection, ProjectionParams, project};
use mlcur_train::{
    Alpha, Demonstration, EffectiveSamples, EmParams, Init, MixtureModel, MlCurParams, Overcommit,
    em, mlcur,
};
use serde::Serialize;

use super::demonstrator::{PandaDemo, PandaDemonstrator};
use super::geometry::{self, PandaChain};
use super::scene::{GOAL_X, HEIGHT, JOINTS, Scene, SceneError, VELOCITY_LIMIT};
use crate::evaluate::{Metrics, Outcome, Row};

pub use mlcur_core::panda::{
    BASIS, COMPONENTS as K, GOAL_TOLERANCE, Model as PandaModel, SAFETY, WEIGHTS,
    limits as core_limits,
};
/// Components of the model behind the firmware's collision check. The check discards every
/// component whose trajectory does not fit the context, so more, narrower components pay off
/// (BENCHMARKS.md: a safe one at 99 % of the training contexts, against 93 to 97 % with 12).
pub const K_CHECKED: usize = 24;
/// Minimum effective samples per component of that model (0.9 N / K = 8.6 is the most the
/// entropy constraint allows with 228 demonstrations).
pub const N_EFF_CHECKED: usize = 8;
/// The model type firmware embeds: f32, the paper's 12 components.
pub type FirmwareModel = PandaModel<f32, K>;
/// The same model in f64, for the host comparison.
pub type HostModel = PandaModel<f64, K>;

/// Sizes and seeds of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaConfig {
    /// Training demonstrations (the paper: 228).
    pub n_train: usize,
    /// Components of the mixtures (the paper: 12).
    pub components: usize,
    /// Test contexts (the paper: 50).
    pub n_test: usize,
    /// Seed of the demonstrations and the fits.
    pub seed: u64,
    /// ML-Cur's minimum effective samples per component.
    pub n_eff: usize,
    /// Iteration limit of both fits.
    pub max_iter: usize,
    /// Playback rate (Hz).
    pub rate: f64,
    /// How the trajectories are executed.
    pub execution: Execution,
    /// How both mixtures start (kind, restarts), or `None` for the learners' default. The
    /// shipped models were trained from one k-means++ start, which the default keeps so that
    /// they, and the firmware checks built on them, stay as shipped.
    pub start: Option<(Init, usize)>,
}

/// The start the shipped Panda models were trained from.
pub const SHIPPED_START: (Init, usize) = (Init::KMeansPlusPlus, 1);

impl Default for PandaConfig {
    fn default() -> Self {
        PandaConfig {
            n_train: 228,
            components: K,
            n_test: 50,
            seed: 0,
            n_eff: 15,
            max_iter: 50,
            rate: 50.0,
            execution: Execution::Kinematic,
            start: Some(SHIPPED_START),
        }
    }
}

/// Demonstrations in `mlcur-train`'s form.
pub fn to_demonstrations(demos: &[PandaDemo]) -> Vec<Demonstration> {
    demos
        .iter()
        .map(|d| Demonstration {
            trajectory: Mat::from_fn(d.trajectory.len(), JOINTS, |t, j| d.trajectory[t][j]),
            timestamps: None,
            context: d.context.to_vec(),
        })
        .collect()
}

/// ProMP projection of the demonstrations (20 basis functions per joint).
pub fn projection(demos: &[PandaDemo], rate: f64) -> anyhow::Result<Projection> {
    let params = ProjectionParams {
        basis: BasisSpec { count: BASIS, ..BasisSpec::default() },
        sample_period: Some(1.0 / rate),
        ..ProjectionParams::default()
    };
    Ok(project(&to_demonstrations(demos), &params)?)
}

/// A trained model and its fit time.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The model, with the ProMP settings.
    pub model: MixtureModel,
    /// Wall-clock fit time.
    pub fit_seconds: f64,
    /// ML-Cur's curricula: per component, the weight of every training sample (empty for EM).
    pub curricula: Vec<Vec<f64>>,
}

impl Trained {
    /// A fitted model over `p`'s ProMP weights, as firmware stores it: no covariances, only their
    /// log-determinants (for the highest-peak rule).
    fn new(
        model: MixtureModel,
        p: &Projection,
        fit_seconds: f64,
        curricula: Vec<Vec<f64>>,
    ) -> Self {
        let mut model = model.without_covariance();
        model.promp = Some(p.settings.clone());
        Trained { model, fit_seconds, curricula }
    }
}

/// ML-Cur with `cfg.components` components, autotuned alpha from `n_eff`.
pub fn fit_ml_cur(p: &Projection, cfg: &PandaConfig) -> anyhow::Result<Trained> {
    let mut params = MlCurParams::new(cfg.components)
        .alpha(Alpha::Auto(EffectiveSamples::Count(cfg.n_eff)))
        .overcommit(Overcommit::Adjust)
        .max_iter(cfg.max_iter)
        .seed(cfg.seed);
    if let Some((init, n_init)) = cfg.start {
        params = params.init(init).n_init(n_init);
    }
    let params = params.check()?;
    let t = Instant::now();
    let fit = mlcur::fit(&p.samples, &params)?;
    let fit_seconds = t.elapsed().as_secs_f64();
    Ok(Trained::new(fit.model, p, fit_seconds, fit.weights))
}

/// EM for the softmax-gated mixture with `cfg.components` components.
pub fn fit_em(p: &Projection, cfg: &PandaConfig) -> anyhow::Result<Trained> {
    let mut params = EmParams::new(cfg.components).max_iter(cfg.max_iter).seed(cfg.seed);
    if let Some((init, n_init)) = cfg.start {
        params = params.init(init).n_init(n_init);
    }
    let params = params.check()?;
    let t = Instant::now();
    let model = em::fit(&p.samples, &params)?.model;
    Ok(Trained::new(model, p, t.elapsed().as_secs_f64(), Vec::new()))
}

/// Decodes a model file into the firmware's type (f32, `K` components).
pub fn firmware_model<const K: usize>(bytes: &[u8]) -> anyhow::Result<Box<PandaModel<f32, K>>> {
    let mut m = Box::new(PandaModel::<f32, K>::zeroed());
    m.decode_into(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(m)
}

/// A played-back trajectory's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Playback {
    /// Distance of the final end-effector position to the goal (m).
    pub distance: f64,
    /// Contact with an obstacle at any step.
    pub obstacle_contact: bool,
    /// A joint outside its range at any step.
    pub out_of_range: bool,
    /// Largest joint speed relative to its limit (1 = at the limit).
    pub peak_speed: f64,
    /// Largest distance of a joint from the reference in the physics (rad); 0 when the joint
    /// positions are set directly.
    pub lag: f64,
}

impl Playback {
    /// Nothing executed yet: infinitely far, no contact, no violation.
    const NOTHING: Playback = Playback {
        distance: f64::INFINITY,
        obstacle_contact: false,
        out_of_range: false,
        peak_speed: 0.0,
        lag: 0.0,
    };

    /// The task's outcome: a collision is an obstacle contact or a joint-limit violation.
    pub fn outcome(&self) -> Outcome {
        Outcome {
            distance: self.distance,
            collided: self.obstacle_contact || self.out_of_range,
            refused: false,
        }
    }
}

/// Kinematic playback of joint positions in the scene placed for `context`.
pub fn play(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
    rate: f64,
) -> Playback {
    let mut data = scene.data();
    scene.place(&mut data, context);
    let mut out = Playback::NOTHING;
    let mut last = None;
    for (i, q) in trajectory.iter().enumerate() {
        let c = scene.check(&mut data, q);
        out.obstacle_contact |= c.obstacle_contact;
        out.out_of_range |= c.out_of_range;
        if i > 0 {
            let p: &[f64; JOINTS] = &trajectory[i - 1];
            for j in 0..JOINTS {
                out.peak_speed = out.peak_speed.max((q[j] - p[j]).abs() * rate / VELOCITY_LIMIT[j]);
            }
        }
        last = Some(c.ee);
    }
    if let Some(e) = last {
        out.distance = goal_distance(&e, context);
    }
    out
}

/// How a trajectory is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Execution {
    /// Joint positions set directly, step by step (kinematic playback).
    Kinematic,
    /// The physics: the Panda's position actuators track the trajectory (PD with the
    /// Menagerie gains; gravity compensated, as the Franka controller does), then hold the last
    /// point for half a second. The reference moves at every physics step (linear between the
    /// trajectory's samples) and leads by kv/kp times its velocity, so the actuators' damping
    /// does not pull against the motion (see [`track`]).
    Tracked,
}

/// Executes `trajectory` in the scene placed for `context`, the chosen way.
pub fn execute(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
    rate: f64,
    how: Execution,
) -> Playback {
    match how {
        Execution::Kinematic => play(scene, context, trajectory, rate),
        Execution::Tracked => track(scene, context, trajectory, rate),
    }
}

/// PD tracking in the physics (see [`Execution::Tracked`]).
///
/// A Menagerie position actuator applies kp (ctrl - q) - kv qdot, so with ctrl = q_ref its
/// damping brakes the arm in proportion to the speed; with kv = 200 on the wrist joints and
/// their 12 Nm force range that saturates, and the arm lags by up to 0.14 rad (16 of 100
/// demonstrations then collided). ctrl = q_ref + (kv / kp) qdot_ref cancels the damping at the
/// reference, and the reference updated at every physics step avoids a staircase: the lag
/// falls to 2 to 3 mrad (2 of 100 collide).
pub fn track(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
    rate: f64,
) -> Playback {
    let mut out = Playback::NOTHING;
    let Some(first) = trajectory.first() else { return out };
    if trajectory.iter().flatten().any(|v| !v.is_finite()) {
        out.out_of_range = true;
        return out;
    }
    let mut data = scene.data();
    scene.place(&mut data, context);
    scene.check(&mut data, first);
    let substeps = ((1.0 / rate) / scene.model.opt().timestep).round().max(1.0) as usize;
    let hold = (0.5 * rate).round() as usize;
    let target = |i: usize| &trajectory[i.min(trajectory.len() - 1)];
    // kv / kp of each arm actuator (bias -kp q - kv qdot; the first JOINTS actuators drive the
    // arm joints in order).
    let bias = scene.model.actuator_biasprm();
    let lead: [f64; JOINTS] =
        std::array::from_fn(|j| if bias[j][1] != 0.0 { bias[j][2] / bias[j][1] } else { 0.0 });
    for i in 0..trajectory.len() + hold {
        let (a, b) = (target(i), target(i + 1));
        // The reference at fraction u of this control period, and its velocity.
        let reference = |j: usize, u: f64| a[j] + u * (b[j] - a[j]);
        let velocity: [f64; JOINTS] = std::array::from_fn(|j| (b[j] - a[j]) * rate);
        for s in 0..substeps {
            let u = s as f64 / substeps as f64;
            {
                let ctrl = data.ctrl_mut();
                for j in 0..JOINTS {
                    ctrl[j] = reference(j, u) + lead[j] * velocity[j];
                }
                ctrl[JOINTS] = 255.0; // gripper open
            }
            data.step();
            out.obstacle_contact |= scene.obstacle_contact(&data);
            let qpos = data.qpos();
            let q: [f64; JOINTS] = std::array::from_fn(|j| qpos[scene.qpos[j]]);
            out.out_of_range |= scene.out_of_range(&q);
            // Against the reference at the time the step reached.
            let u = (s + 1) as f64 / substeps as f64;
            for j in 0..JOINTS {
                out.lag = out.lag.max((q[j] - reference(j, u)).abs());
            }
            let qvel = data.qvel();
            for j in 0..JOINTS {
                out.peak_speed = out.peak_speed.max(qvel[scene.qpos[j]].abs() / VELOCITY_LIMIT[j]);
            }
        }
    }
    out.distance = goal_distance(&data.site_xpos()[scene.ee], context);
    out
}

/// The trajectory of ProMP weights `w` as firmware evaluates it: the core's f32 ProMP, step by
/// step, over the model's duration at `rate` Hz. Non-finite weights give NaN positions.
pub fn core_trajectory<const K: usize>(
    model: &PandaModel<f32, K>,
    w: &[f32; WEIGHTS],
    rate: f64,
) -> Vec<[f64; JOINTS]> {
    let steps = steps_at(model, rate);
    match model.promp().steps(w, None, steps) {
        Ok(it) => it.map(|s| s.position.map(f64::from)).collect(),
        Err(_) => vec![[f64::NAN; JOINTS]; steps],
    }
}

/// Samples of a movement over the model's duration at `rate` Hz, both ends included.
pub fn steps_at<const K: usize>(model: &PandaModel<f32, K>, rate: f64) -> usize {
    mlcur_core::promp::steps_at_rate(f64::from(model.promp().duration().unwrap_or(1.0)), rate)
}

/// The trajectory firmware computes for `context`: the core's f32 gating picks the component by
/// `rule`, then [`core_trajectory`]. A rejected input gives NaN positions.
pub fn firmware_trajectory<const K: usize>(
    model: &PandaModel<f32, K>,
    context: &[f64; 4],
    rule: Rule,
    rate: f64,
) -> Vec<[f64; JOINTS]> {
    let mut w = [0.0f32; WEIGHTS];
    match model.mixture().predict_by(&context32(context), rule, &mut w) {
        Ok(_) => core_trajectory(model, &w, rate),
        Err(_) => vec![[f64::NAN; JOINTS]],
    }
}

/// The trajectory firmware runs when it guards the limits
/// ([`ProMpModel::weights_within_limits`]): the first component in `rule`'s order whose
/// trajectory stays within `limits`, and that trajectory; `None` when no component's does (the
/// controller does not move).
pub fn guarded_trajectory<const K: usize>(
    model: &PandaModel<f32, K>,
    context: &[f64; 4],
    rule: Rule,
    limits: &JointLimits<f32, JOINTS>,
    rate: f64,
) -> Option<(usize, Vec<[f64; JOINTS]>)> {
    picked_trajectory(model, context, rate, |c, steps, w| {
        model.weights_within_limits(c, rule, None, steps, limits, w)
    })
}

/// The trajectory firmware runs when the controller checks every state before it moves
/// ([`ProMpModel::weights_passing`]), with the scene standing in for the robot's own check: each
/// state within `limits` and free of the obstacles, the last one within 2 cm of the goal. The
/// first component in `rule`'s order that passes, and its trajectory; `None` when none does.
pub fn checked_trajectory<const K: usize>(
    scene: &Scene,
    model: &PandaModel<f32, K>,
    context: &[f64; 4],
    rule: Rule,
    limits: &JointLimits<f32, JOINTS>,
    rate: f64,
) -> Option<(usize, Vec<[f64; JOINTS]>)> {
    let mut data = scene.data();
    scene.place(&mut data, context);
    picked_trajectory(model, context, rate, |c, steps, w| {
        model.weights_passing(c, rule, None, steps, w, |step, state| {
            let check = scene.check(&mut data, &state.position.map(f64::from));
            let on_goal = step + 1 < steps || goal_distance(&check.ee, context) < GOAL_TOLERANCE;
            limits.first_broken(state).is_none() && !check.obstacle_contact && on_goal
        })
    })
}

/// The trajectory firmware runs when it checks every state itself before it moves: within
/// `limits`, the Panda's [`PandaChain`] clear of the context's obstacles grown by `safety` (m),
/// and the last state's tool point within 2 cm of the goal. All of it is the core's f32 code, as
/// on the controller. The first component in `rule`'s order that passes, and its trajectory;
/// `None` when none does.
pub fn firmware_checked_trajectory<const K: usize>(
    model: &PandaModel<f32, K>,
    chain: &PandaChain<'_>,
    context: &[f64; 4],
    rule: Rule,
    limits: &JointLimits<f32, JOINTS>,
    safety: f64,
    rate: f64,
) -> Option<(usize, Vec<[f64; JOINTS]>)> {
    let context32 = context.map(|v| v as f32);
    let obstacles = mlcur_core::panda::obstacles(&context32, safety).ok()?;
    let clearance = Clearance {
        limits,
        chain,
        obstacles: &obstacles,
        goal: Some(mlcur_core::panda::goal(&context32)),
    };
    picked_trajectory(model, context, rate, |c, steps, w| {
        model.weights_clear(c, rule, None, steps, &clearance, w)
    })
}

/// The component `pick` chooses for `context` over the movement's steps (writing its weights),
/// and the core's trajectory of it; `None` when `pick` refuses.
fn picked_trajectory<const K: usize>(
    model: &PandaModel<f32, K>,
    context: &[f64; 4],
    rate: f64,
    pick: impl FnOnce(&[f32; 4], usize, &mut [f32; WEIGHTS]) -> Result<usize, InputError>,
) -> Option<(usize, Vec<[f64; JOINTS]>)> {
    let mut w = [0.0f32; WEIGHTS];
    let o = pick(&context32(context), steps_at(model, rate), &mut w).ok()?;
    Some((o, core_trajectory(model, &w, rate)))
}

/// The smallest distance (m) between the robot and the obstacles over `trajectory` in the scene
/// placed for `context`, by MuJoCo's distance query (up to `limit`).
pub fn nearest_approach(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
    limit: f64,
) -> f64 {
    let mut data = scene.data();
    scene.place(&mut data, context);
    let mut nearest = limit;
    for q in trajectory {
        scene.check(&mut data, q);
        nearest = nearest.min(scene.obstacle_distance(&mut data, limit));
    }
    nearest
}

/// The configurations a controller that interpolates linearly between the states of
/// `trajectory` is commanded through: every state, and `between` evenly spaced points on the
/// straight joint-space line from each state to the next.
pub fn interpolated(trajectory: &[[f64; JOINTS]], between: usize) -> Vec<[f64; JOINTS]> {
    let mut out = Vec::with_capacity(trajectory.len() * (between + 1));
    for pair in trajectory.windows(2) {
        for i in 0..=between {
            let u = i as f64 / (between + 1) as f64;
            out.push(std::array::from_fn(|j| pair[0][j] + u * (pair[1][j] - pair[0][j])));
        }
    }
    out.extend(trajectory.last());
    out
}

/// Points [`mujoco_passes`] looks at between two 50 Hz states.
pub const BETWEEN: usize = 7;

/// How much closer than [`SAFETY`] plus this (m) a step may come to an obstacle before the
/// firmware check may refuse it: the check grows the obstacles by the sweep margins of the
/// finest pieces it halves a step into (`Clearance::admits_movement`), a bound, not the
/// distance, so it refuses some steps that keep a little more than [`SAFETY`].
pub const SWEEP_ALLOWANCE: f64 = 2e-3;

/// Whether MuJoCo finds `trajectory` passing what the firmware check requires, with room to
/// spare: no contact, the joint ranges and 95 % of the speed limits kept (the check's limits,
/// [`firmware_limits`]), the end within [`GOAL_TOLERANCE`] of the goal, and no obstacle nearer
/// than [`SAFETY`] + [`SWEEP_ALLOWANCE`] at the states or between them ([`interpolated`]).
/// Where the check refuses, no component's trajectory should pass this.
pub fn mujoco_passes(
    scene: &Scene,
    context: &[f64; 4],
    trajectory: &[[f64; JOINTS]],
    rate: f64,
) -> bool {
    let r = play(scene, context, trajectory, rate);
    let commanded = interpolated(trajectory, BETWEEN);
    !r.obstacle_contact
        && !r.out_of_range
        && r.peak_speed <= 0.95
        && r.distance < GOAL_TOLERANCE
        && nearest_approach(scene, context, &commanded, 0.01) >= SAFETY + SWEEP_ALLOWANCE
}

/// Distance of an end-effector position to the goal of `context` (m).
fn goal_distance(ee: &[f64; 3], context: &[f64; 4]) -> f64 {
    ((ee[0] - GOAL_X).powi(2) + (ee[1] - context[3]).powi(2) + (ee[2] - HEIGHT).powi(2)).sqrt()
}

fn weights32(w: &[f64]) -> [f32; WEIGHTS] {
    let mut out = [f32::NAN; WEIGHTS];
    for (o, v) in out.iter_mut().zip(w) {
        *o = *v as f32;
    }
    out
}

fn context32(c: &[f64; 4]) -> [f32; 4] {
    c.map(|v| v as f32)
}

/// Everything one run produced.
#[derive(Debug)]
pub struct PandaRun {
    /// Training demonstrations.
    pub train: Vec<PandaDemo>,
    /// Test demonstrations (their contexts are the test contexts).
    pub test: Vec<PandaDemo>,
    /// One row per method.
    pub rows: Vec<Row>,
    /// ML-Cur's model file (f32, firmware type).
    pub ml_cur: Vec<u8>,
    /// The model file behind the firmware check ([`K_CHECKED`] components, f32).
    pub ml_cur_checked: Vec<u8>,
    /// EM's model file (f32, firmware type).
    pub em: Vec<u8>,
    /// RMSE of the ProMP reconstruction of the training demonstrations (rad).
    pub projection_rmse: f64,
}

fn row(method: &str, outcomes: &[Outcome], fit_seconds: Option<f64>) -> Row {
    Row { method: method.into(), mode: Metrics::from_outcomes(outcomes), sample: None, fit_seconds }
}

/// Generates the data, fits every method, plays every prediction back in MuJoCo.
pub fn run(scene: &Scene, cfg: &PandaConfig) -> anyhow::Result<PandaRun> {
    let demonstrator = PandaDemonstrator { rate: cfg.rate, ..PandaDemonstrator::default() };
    let train = demonstrator.generate(scene, cfg.n_train, cfg.seed);
    let test = demonstrator.generate(scene, cfg.n_test, cfg.seed.wrapping_add(0x5EED_0000));
    let p = projection(&train, cfg.rate)?;
    let cur = fit_ml_cur(&p, cfg)?;
    let em_fit = fit_em(&p, cfg)?;
    let ml_cur = cur.model.to_bytes(ScalarType::F32)?;
    let em_bytes = em_fit.model.to_bytes(ScalarType::F32)?;
    let cur_core = firmware_model::<K>(&ml_cur)?;
    let em_core = firmware_model::<K>(&em_bytes)?;
    // Every method's trajectory at every test context, executed in the scene; `None` where the
    // controller declines to move.
    let outcomes = |trajectory: &dyn Fn(&PandaDemo) -> Option<Vec<[f64; JOINTS]>>| -> Vec<Outcome> {
        test.iter()
            .map(|d| match trajectory(d) {
                Some(t) => execute(scene, &d.context, &t, cfg.rate, cfg.execution).outcome(),
                None => Outcome::REFUSED,
            })
            .collect()
    };
    let mut rows = vec![row("demonstrations", &outcomes(&|d| Some(d.trajectory.clone())), None)];
    for k in [1, 10] {
        let knn = Knn::fit(&p.samples, k)?;
        let o = outcomes(&|d| {
            Some(core_trajectory(&cur_core, &weights32(&knn.predict(&d.context)), cfg.rate))
        });
        rows.push(row(&format!("{k}-NN"), &o, None));
    }
    // The firmware's code path: the core decodes the f32 file, picks the component by the rule,
    // and evaluates the ProMP step by step.
    for (name, model, rule, fit) in [
        (format!("EM K={K}"), &em_core, Rule::MostLikely, Some(em_fit.fit_seconds)),
        (format!("ML-Cur K={K}"), &cur_core, Rule::MostLikely, Some(cur.fit_seconds)),
        (format!("EM K={K} peak"), &em_core, Rule::HighestPeak, None),
        (format!("ML-Cur K={K} peak"), &cur_core, Rule::HighestPeak, None),
    ] {
        let o = outcomes(&|d| Some(firmware_trajectory(model, &d.context, rule, cfg.rate)));
        rows.push(row(&name, &o, fit));
    }
    // The peak rule behind the firmware's limits guard; where no component is within the limits
    // the robot does not move.
    let limits = core_limits::<f32>()?;
    let o = outcomes(&|d| {
        guarded_trajectory(&cur_core, &d.context, Rule::HighestPeak, &limits, cfg.rate)
            .map(|(_, t)| t)
    });
    rows.push(row(&format!("ML-Cur K={K} peak, limits guard"), &o, None));
    // The firmware's own check of every state (limits, the chain clear of the obstacles, the
    // goal): with the paper's model, and with the model made for it.
    let geometry = geometry::PandaGeometry::from_scene(scene)?;
    let chain = geometry.chain()?;
    let o = outcomes(&|d| {
        firmware_checked_trajectory(
            &cur_core,
            &chain,
            &d.context,
            Rule::HighestPeak,
            &limits,
            SAFETY,
            cfg.rate,
        )
        .map(|(_, t)| t)
    });
    rows.push(row(&format!("ML-Cur K={K} peak, firmware check"), &o, None));
    let wide = PandaConfig { components: K_CHECKED, n_eff: N_EFF_CHECKED, ..cfg.clone() };
    let checked_fit = fit_ml_cur(&p, &wide)?;
    let ml_cur_checked = checked_fit.model.to_bytes(ScalarType::F32)?;
    let checked_core = firmware_model::<K_CHECKED>(&ml_cur_checked)?;
    let o = outcomes(&|d| {
        firmware_checked_trajectory(
            &checked_core,
            &chain,
            &d.context,
            Rule::HighestPeak,
            &limits,
            SAFETY,
            cfg.rate,
        )
        .map(|(_, t)| t)
    });
    rows.push(row(
        &format!("ML-Cur K={K_CHECKED} peak, firmware check"),
        &o,
        Some(checked_fit.fit_seconds),
    ));
    Ok(PandaRun {
        train,
        test,
        rows,
        ml_cur,
        ml_cur_checked,
        em: em_bytes,
        projection_rmse: p.rmse_overall(),
    })
}

/// Loads the scene, with the setup hint if MuJoCo or the model is missing.
pub fn scene() -> Result<Scene, SceneError> {
    Scene::load()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// One method over many seeds: mean and std of the collision rate and of the mean distance of
/// the collision-free trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedSummary {
    /// Method.
    pub method: String,
    /// Seeds.
    pub seeds: usize,
    /// Collision rate, mean and std over seeds.
    pub collision_rate: [f64; 2],
    /// Share of contexts where the controller declined to move, mean and std over seeds.
    pub refusal_rate: [f64; 2],
    /// Mean distance of collision-free trajectories (m), mean and std over seeds.
    pub distance_collision_free: [f64; 2],
}

/// [`run`] for `seeds` seeds, summarised per method.
pub fn compare(
    scene: &Scene,
    base: &PandaConfig,
    seeds: usize,
) -> anyhow::Result<Vec<SeedSummary>> {
    /// One method's figures, one per seed.
    #[derive(Default)]
    struct PerSeed {
        method: String,
        collision: Vec<f64>,
        refusal: Vec<f64>,
        distance: Vec<f64>,
    }
    let mut per: Vec<PerSeed> = Vec::new();
    for s in 0..seeds as u64 {
        let r = run(scene, &PandaConfig { seed: base.seed.wrapping_add(s), ..base.clone() })?;
        for row in r.rows {
            let i = match per.iter().position(|e| e.method == row.method) {
                Some(i) => i,
                None => {
                    per.push(PerSeed { method: row.method.clone(), ..PerSeed::default() });
                    per.len() - 1
                }
            };
            let entry = &mut per[i];
            entry.collision.push(row.mode.collision_rate);
            entry.refusal.push(row.mode.refusal_rate);
            if row.mode.mean_distance_collision_free.is_finite() {
                entry.distance.push(row.mode.mean_distance_collision_free);
            }
        }
    }
    let stats = |v: &[f64]| {
        let m = mean(v);
        [m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()]
    };
    Ok(per
        .into_iter()
        .map(|e| SeedSummary {
            method: e.method,
            seeds,
            collision_rate: stats(&e.collision),
            refusal_rate: stats(&e.refusal),
            distance_collision_free: stats(&e.distance),
        })
        .collect())
}
