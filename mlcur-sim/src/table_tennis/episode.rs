//! One episode as the environment plays it: the arm tracks a joint reference with the
//! environment's PD law (on the motors' control scale, recomputed every control step of
//! [`FRAME_SKIP`] physics steps, clamped to the motors' range by MuJoCo), and the ball's
//! contacts decide the strike.
//!
//! The environment's rules: the strike is over when the ball touches the floor before any hit,
//! or at its first contact with the table or the floor after the racket touched it; the strike
//! is valid when that first contact is the table at x < 0. A reference outside the joint bounds
//! is not executed (the environment rejects it). After its last sample the reference holds
//! still, until the strike is over or the episode's [`EPISODE_STEPS`] control steps ran out.

use mlcur_core::table_tennis::{
    CONTEXT, D_GAINS, EPISODE_STEPS, FRAME_SKIP, JOINTS, P_GAINS, within_bounds,
};
use mujoco_rs::prelude::*;
use serde::Serialize;

use super::scene::Scene;
use crate::physics;

/// One control step of a joint reference: positions and velocities.
pub type Sample = ([f64; JOINTS], [f64; JOINTS]);
/// A joint reference: a sample at every control step.
pub type Reference = [Sample];

/// What one episode did with the ball.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Strike {
    /// The reference stayed within the joint bounds (otherwise nothing ran).
    pub within_bounds: bool,
    /// The racket touched the ball.
    pub hit: bool,
    /// The ball's centre at its first contact with the table or the floor after the hit.
    pub landing: Option<[f64; 3]>,
    /// The hit, then that first contact on the table at x < 0.
    pub valid: bool,
    /// Distance in the table's plane from the landing point to the target (m); infinite
    /// without a landing after a hit.
    pub distance: f64,
    /// The physics refused a control or went unstable ([`physics::failed`]): the episode
    /// stopped there, without a strike.
    pub physics_failed: bool,
    /// Control steps run.
    pub steps: usize,
}

impl Strike {
    const REJECTED: Strike = Strike {
        within_bounds: false,
        hit: false,
        landing: None,
        valid: false,
        distance: f64::INFINITY,
        physics_failed: false,
        steps: 0,
    };
}

/// The environment's controller: P (q_ref - q) + D (qd_ref - qd), per joint.
pub fn pd_action(reference: &Sample, q: &[f64; JOINTS], qd: &[f64; JOINTS]) -> [f64; JOINTS] {
    std::array::from_fn(|j| {
        P_GAINS[j] * (reference.0[j] - q[j]) + D_GAINS[j] * (reference.1[j] - qd[j])
    })
}

/// Plays `reference` for `context` and reports the strike; `watch` sees the state after every
/// physics step (ball paths, the racket's state at the hit).
pub fn play_watched(
    scene: &Scene,
    context: &[f64; CONTEXT],
    reference: &Reference,
    watch: &mut dyn FnMut(&MjData<&MjModel>),
) -> Strike {
    if reference.is_empty() || !reference.iter().all(|(q, _)| within_bounds(q)) {
        return Strike::REJECTED;
    }
    let mut data = scene.data();
    scene.reset(&mut data, context);
    let mut strike = Strike { within_bounds: true, ..Strike::REJECTED };
    let last = reference.len() - 1;
    let hold = (reference[last].0, [0.0; JOINTS]);
    for step in 0..EPISODE_STEPS {
        let target = if step <= last { reference[step] } else { hold };
        let (q, qd) = scene.arm_state(&data);
        let action = pd_action(&target, &q, &qd);
        data.ctrl_mut()[..JOINTS].copy_from_slice(&action);
        strike.steps = step + 1;
        for _ in 0..FRAME_SKIP {
            data.step();
            if physics::failed(&data) {
                // Whatever the ball does next is not the reference's doing.
                strike.physics_failed = true;
                return strike;
            }
            watch(&data);
            let ball = scene.ball_geom;
            if !strike.hit {
                strike.hit = scene.touching(&data, ball, scene.bat)
                    || scene.touching(&data, ball, scene.bat_back);
                if !strike.hit && scene.touching(&data, ball, scene.floor) {
                    return strike;
                }
            }
            if strike.hit {
                let on_floor = scene.touching(&data, ball, scene.floor);
                let on_table = !on_floor && scene.touching(&data, ball, scene.table);
                if on_floor || on_table {
                    let p = data.geom_xpos()[ball];
                    strike.landing = Some(p);
                    strike.valid = on_table && p[0] < 0.0;
                    strike.distance = (p[0] - context[2]).hypot(p[1] - context[3]);
                    return strike;
                }
            }
        }
    }
    strike
}

/// [`play_watched`] without a watcher.
pub fn play(scene: &Scene, context: &[f64; CONTEXT], reference: &Reference) -> Strike {
    play_watched(scene, context, reference, &mut |_| {})
}
