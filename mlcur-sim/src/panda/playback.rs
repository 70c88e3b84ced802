//! Playing a Panda trajectory back in MuJoCo: kinematically or tracked by the position
//! actuators, and the checks a host runs on the result.

use mlcur_core::panda::{GOAL_TOLERANCE, SAFETY, WEIGHTS};
use serde::Serialize;

use super::scene::{GOAL_X, HEIGHT, JOINTS, Scene, VELOCITY_LIMIT};
use crate::evaluate::Outcome;
use crate::physics;
use mlcur_core::panda::Model as PandaModel;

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
    /// The physics refused a control or went unstable ([`physics::failed`]): the motion was
    /// not executed.
    pub physics_failed: bool,
}

impl Playback {
    /// Nothing executed yet: infinitely far, no contact, no violation.
    const NOTHING: Playback = Playback {
        distance: f64::INFINITY,
        obstacle_contact: false,
        out_of_range: false,
        peak_speed: 0.0,
        lag: 0.0,
        physics_failed: false,
    };

    /// The task's outcome: a collision is an obstacle contact or a joint-limit violation; a
    /// motion the physics could not execute counts as one.
    pub fn outcome(&self) -> Outcome {
        Outcome {
            distance: self.distance,
            collided: self.obstacle_contact || self.out_of_range || self.physics_failed,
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
/// their 12 Nm force range that saturates, and the arm lags far enough behind for tracked
/// demonstrations to collide. ctrl = q_ref + (kv / kp) qdot_ref cancels the damping at the
/// reference, and the reference updated at every physics step avoids a staircase: the lag
/// falls to a few mrad (BENCHMARKS.md, the Panda's tracked execution).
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
            if physics::failed(&data) {
                out.physics_failed = true;
                return out;
            }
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
/// [`mlcur_core::panda::limits`]), the end within [`GOAL_TOLERANCE`] of the goal, and no obstacle nearer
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
pub(crate) fn goal_distance(ee: &[f64; 3], context: &[f64; 4]) -> f64 {
    ((ee[0] - GOAL_X).powi(2) + (ee[1] - context[3]).powi(2) + (ee[2] - HEIGHT).powi(2)).sqrt()
}

/// ProMP weights rounded to f32, as the firmware holds them (missing entries NaN).
pub fn weights32(w: &[f64]) -> [f32; WEIGHTS] {
    let mut out = [f32::NAN; WEIGHTS];
    for (o, v) in out.iter_mut().zip(w) {
        *o = *v as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::scene::HOME;

    #[test]
    fn a_held_pose_runs_and_a_non_finite_trajectory_is_refused_before_the_physics() {
        let scene = Scene::load().expect("run bash tests/scripts/setup.sh");
        let context = [0.1, -0.1, 0.1, 0.0];
        let still = vec![HOME; 20];
        let held = track(&scene, &context, &still, 100.0);
        assert!(!held.physics_failed && !held.outcome().collided, "{held:?}");
        assert!(held.distance.is_finite());
        let mut bad = still;
        bad[10][1] = f64::NAN;
        let refused = track(&scene, &context, &bad, 100.0);
        assert!(refused.out_of_range && !refused.physics_failed, "{refused:?}");
        assert!(refused.outcome().collided);
    }
}
