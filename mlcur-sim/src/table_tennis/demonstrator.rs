//! A demonstrator that returns the ball in more than one way: a forehand (the racket's front face)
//! or a backhand (its back face), from one of several arm configurations, at a hit time drawn
//! from the ball's rising flight after its bounce, with a flight time back to the target drawn
//! too. Where more than one works, the choice is random, so the data is multi-modal.
//!
//! One demonstration:
//! 1. the ball's flight is predicted in the physics (the arm held at its start);
//! 2. the outgoing velocity that lands the ball at an aim point gives the racket's normal (the
//!    direction the ball's velocity changes in) and its speed along it (a restitution model);
//! 3. inverse kinematics puts the racket face there, with that normal; the racket's velocity
//!    gives the joints' velocities at the hit;
//! 4. a joint trajectory runs from the start at rest through the hitting state (quintic pieces)
//!    and slows to a stop;
//! 5. corrections in simulation: the reference is shifted by the tracking error of the
//!    environment's PD controller a few times, and the aim point by the landing error.
//!
//! A demonstration is kept only if its final reference, played in the physics with that
//! controller, is a valid strike.

use mlcur_core::table_tennis::{
    BASIS, CONTEXT, CONTEXT_HIGH, CONTEXT_LOW, FRAME_SKIP, GRAVITY, JOINT_HIGH, JOINT_LOW, JOINTS,
    START, TABLE_HEIGHT, launch, launch_is_valid,
};
use mujoco_rs::prelude::*;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use super::episode::{Reference, Sample, Strike, pd_action, play};
use super::racket::{dot, racket, solve_pose};
use super::scene::Scene;
use super::smoother::Smoother;
use crate::ik::dls_step;

/// The ball's radius (m).
const BALL_RADIUS: f64 = 0.025;
/// Half the thickness of the racket's front face, and the back face's outer side (m).
const FACE_OFFSET: [f64; 2] = [0.005, 0.0051];
/// Control steps of every demonstration (1.2 s at the control rate).
pub const STEPS: usize = 150;
/// Contexts [`TableTennisDemonstrator::generate`] tries per demonstration asked for, at most.
pub const MAX_CONTEXTS: usize = 20;

/// How a demonstration strikes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Stroke {
    /// The racket's front face (`bat`).
    Forehand,
    /// The racket's back face (`bat_back`).
    Backhand,
}

/// One kept demonstration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableTennisDemo {
    /// Launch x, y and target x, y.
    pub context: [f64; CONTEXT],
    /// The joint reference at every control step, [`STEPS`] of them.
    pub trajectory: Vec<[f64; JOINTS]>,
    /// How it strikes.
    pub stroke: Stroke,
    /// Its outcome, played in the physics.
    pub strike: Strike,
}

/// The random choices of one attempt.
#[derive(Debug, Clone, Copy)]
struct Plan {
    stroke: Stroke,
    /// Control step of the hit.
    hit: usize,
    /// Flight time back to the aim point (s).
    time: f64,
    /// Control step the movement starts at.
    begin: usize,
    /// Where inverse kinematics starts.
    guess: [f64; JOINTS],
}

/// The restitution the racket's speed is planned with; the aim corrections absorb its error.
const RESTITUTION: f64 = 0.85;
/// Control steps from the hit to rest.
const SETTLE: usize = 20;

/// The demonstrator's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TableTennisDemonstrator {
    /// Tracking corrections of the reference.
    pub tracking_corrections: usize,
    /// Aim corrections from the landing error.
    pub aim_corrections: usize,
    /// Plans tried per context before it is given up.
    pub attempts: usize,
}

impl Default for TableTennisDemonstrator {
    fn default() -> Self {
        TableTennisDemonstrator { tracking_corrections: 4, aim_corrections: 3, attempts: 6 }
    }
}

/// The control period (s).
pub fn control_period(scene: &Scene) -> f64 {
    scene.model.opt().timestep * FRAME_SKIP as f64
}

/// The random stream of candidate `i` of `seed`.
pub fn candidate_rng(seed: u64, i: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(i as u64);
    rng
}

/// A random context whose launch the environment uses.
pub fn random_context(rng: &mut ChaCha8Rng) -> [f64; CONTEXT] {
    loop {
        let c: [f64; CONTEXT] =
            std::array::from_fn(|i| rng.random_range(CONTEXT_LOW[i]..=CONTEXT_HIGH[i]));
        let (p, v) = launch(&c);
        if launch_is_valid(p, v) {
            return c;
        }
    }
}

/// The ball's position and velocity at every control step, the arm held at its start.
fn predict_flight(scene: &Scene, context: &[f64; CONTEXT]) -> Vec<([f64; 3], [f64; 3])> {
    let mut data = scene.data();
    scene.reset(&mut data, context);
    let mut out = Vec::with_capacity(STEPS);
    for _ in 0..STEPS {
        let (q, qd) = scene.arm_state(&data);
        let action = pd_action(&(START, [0.0; JOINTS]), &q, &qd);
        data.ctrl_mut()[..JOINTS].copy_from_slice(&action);
        for _ in 0..FRAME_SKIP {
            data.step();
        }
        let qvel = data.qvel();
        out.push((scene.ball_position(&data), scene.ball.map(|(_, d)| qvel[d])));
    }
    out
}

/// A quintic from (p0, v0, a = 0) to (p1, v1, a = 0) over `duration`, at time `t`: position
/// and velocity.
fn quintic(p0: f64, v0: f64, p1: f64, v1: f64, duration: f64, t: f64) -> (f64, f64) {
    let s = (t / duration).clamp(0.0, 1.0);
    let d = duration;
    // Hermite quintic basis with zero end accelerations.
    let (s2, s3, s4, s5) = (s * s, s * s * s, s * s * s * s, s * s * s * s * s);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let dh0 = (-30.0 * s2 + 60.0 * s3 - 30.0 * s4) / d;
    let dh1 = (1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4) / d;
    let dh4 = (-12.0 * s2 + 28.0 * s3 - 15.0 * s4) / d;
    let dh5 = -dh0;
    (
        h0 * p0 + h1 * d * v0 + h4 * d * v1 + h5 * p1,
        dh0 * p0 + dh1 * d * v0 + dh4 * d * v1 + dh5 * p1,
    )
}

/// The reference: still at the start until `begin`, to the hitting state at `hit` (control
/// steps), then to rest over `settle` steps, still after.
fn reference(
    begin: usize,
    hit: usize,
    settle: usize,
    q_hit: &[f64; JOINTS],
    qd_hit: &[f64; JOINTS],
    period: f64,
) -> Vec<Sample> {
    let stop: [f64; JOINTS] =
        std::array::from_fn(|j| q_hit[j] + 0.5 * qd_hit[j] * settle as f64 * period);
    (0..STEPS)
        .map(|k| {
            let mut q = [0.0; JOINTS];
            let mut qd = [0.0; JOINTS];
            for j in 0..JOINTS {
                (q[j], qd[j]) = if k <= begin {
                    (START[j], 0.0)
                } else if k <= hit {
                    let t = (k - begin) as f64 * period;
                    quintic(START[j], 0.0, q_hit[j], qd_hit[j], (hit - begin) as f64 * period, t)
                } else {
                    let t = (k - hit) as f64 * period;
                    quintic(q_hit[j], qd_hit[j], stop[j], 0.0, settle as f64 * period, t)
                };
            }
            (q, qd)
        })
        .collect()
}

/// The arm's joint positions at every control step when it tracks `reference` (the ball parked
/// far away, so it cannot interfere).
fn track(scene: &Scene, reference: &Reference) -> Vec<[f64; JOINTS]> {
    let mut data = scene.data();
    scene.reset(&mut data, &[-1.0, 0.0, -1.0, 0.0]);
    {
        let qpos = data.qpos_mut();
        qpos[scene.ball[0].0] = -5.0;
    }
    data.forward();
    let mut out = Vec::with_capacity(reference.len());
    for r in reference {
        let (q, qd) = scene.arm_state(&data);
        let action = pd_action(r, &q, &qd);
        data.ctrl_mut()[..JOINTS].copy_from_slice(&action);
        for _ in 0..FRAME_SKIP {
            data.step();
        }
        out.push(scene.arm_state(&data).0);
    }
    out
}

/// The plan's reference shifted by the tracking error `rounds` times: the executed positions
/// then follow the plan closely despite the controller's low gains and gravity.
fn corrected(scene: &Scene, plan: &Reference, rounds: usize, smoother: &Smoother) -> Vec<Sample> {
    let mut r = plan.to_vec();
    smoother.smooth(&mut r);
    for _ in 0..rounds {
        let executed = track(scene, &r);
        for (k, rk) in r.iter_mut().enumerate() {
            // The state reached after control step k answers the reference of step k.
            let want = plan[(k + 1).min(plan.len() - 1)].0;
            for j in 0..JOINTS {
                rk.0[j] = (rk.0[j] + want[j] - executed[k][j])
                    .clamp(JOINT_LOW[j] + 1e-3, JOINT_HIGH[j] - 1e-3);
            }
        }
        smoother.smooth(&mut r);
    }
    r
}

/// The outgoing velocity that lands the ball at `aim` (x, y on the table) from `p` in `time`.
fn outgoing(p: &[f64; 3], aim: &[f64; 2], time: f64) -> [f64; 3] {
    let landing = TABLE_HEIGHT + BALL_RADIUS;
    [
        (aim[0] - p[0]) / time,
        (aim[1] - p[1]) / time,
        (landing - p[2] + 0.5 * GRAVITY * time * time) / time,
    ]
}

impl TableTennisDemonstrator {
    /// Tries to demonstrate a strike for `context`; `None` if no attempt gives a valid one.
    pub fn demonstrate(
        &self,
        scene: &Scene,
        context: &[f64; CONTEXT],
        smoother: &Smoother,
        rng: &mut ChaCha8Rng,
    ) -> Option<TableTennisDemo> {
        let flight = predict_flight(scene, context);
        // After the bounce, while the ball rises towards the robot and is within its reach.
        let bounce =
            (1..flight.len()).find(|&k| flight[k].1[2] > 0.0 && flight[k - 1].1[2] <= 0.0)?;
        let window: Vec<usize> = (bounce..flight.len())
            .filter(|&k| (1.05..=1.4).contains(&flight[k].0[0]) && flight[k].0[2] > 1.2)
            .collect();
        if window.is_empty() {
            return None;
        }
        let mut data = scene.data();
        scene.reset(&mut data, context);
        for _ in 0..self.attempts {
            let stroke = if rng.random_bool(0.5) { Stroke::Forehand } else { Stroke::Backhand };
            let hit = window[rng.random_range(0..window.len())];
            let plan = Plan {
                stroke,
                hit,
                time: rng.random_range(0.45..0.7),
                begin: rng.random_range(6..=19),
                guess: std::array::from_fn(|j| {
                    // The racket turned over for the other face: the last joint half a turn on.
                    let turn = if stroke == Stroke::Forehand && j == JOINTS - 1 {
                        -std::f64::consts::PI
                    } else {
                        0.0
                    };
                    (START[j] + turn + rng.random_range(-0.6..0.6))
                        .clamp(JOINT_LOW[j], JOINT_HIGH[j])
                }),
            };
            let attempt = self.attempt(scene, &mut data, context, flight[hit], &plan, smoother);
            if let Some(demo) = attempt {
                return Some(demo);
            }
        }
        None
    }

    /// One plan's strike with its corrections; `None` if the pose cannot be reached or no
    /// correction gives a valid strike.
    fn attempt(
        &self,
        scene: &Scene,
        data: &mut MjData<&MjModel>,
        context: &[f64; CONTEXT],
        (p_ball, v_in): ([f64; 3], [f64; 3]),
        plan: &Plan,
        smoother: &Smoother,
    ) -> Option<TableTennisDemo> {
        let period = smoother.period;
        let mut aim = [context[2], context[3]];
        let mut best: Option<(Vec<Sample>, Strike)> = None;
        let mut guess = plan.guess;
        for _ in 0..=self.aim_corrections {
            let v_out = outgoing(&p_ball, &aim, plan.time);
            let dv = [v_out[0] - v_in[0], v_out[1] - v_in[1], v_out[2] - v_in[2]];
            let norm = dot(&dv, &dv).sqrt();
            let n = [dv[0] / norm, dv[1] / norm, dv[2] / norm];
            let speed = dot(&v_in, &n) + dot(&dv, &n) / (1.0 + RESTITUTION);
            let (side, offset) = match plan.stroke {
                Stroke::Forehand => (1.0, FACE_OFFSET[0]),
                Stroke::Backhand => (-1.0, FACE_OFFSET[1]),
            };
            let centre: [f64; 3] =
                std::array::from_fn(|i| p_ball[i] - (BALL_RADIUS + offset) * n[i]);
            let axis = n.map(|v| side * v);
            let q_hit = solve_pose(scene, data, &centre, &axis, guess)?;
            guess = q_hit;
            let (_, _, jac) = racket(scene, data, &q_hit);
            let twist = [speed * n[0], speed * n[1], speed * n[2], 0.0, 0.0, 0.0];
            let qd = dls_step(&jac, &twist, 1e-4)?;
            let qd_hit: [f64; JOINTS] = std::array::from_fn(|j| qd[j]);
            // The hit is at the end of control step `hit`: the reference reaches it one step
            // earlier, as the state after step k answers reference k.
            let hit = plan.hit.saturating_sub(1);
            let planned = reference(plan.begin, hit, SETTLE, &q_hit, &qd_hit, period);
            let r = corrected(scene, &planned, self.tracking_corrections, smoother);
            let strike = play(scene, context, &r);
            let better = best
                .as_ref()
                .is_none_or(|(_, b)| (strike.valid, -strike.distance) > (b.valid, -b.distance));
            if better {
                best = Some((r, strike));
            }
            match strike.landing {
                Some(l) if strike.hit => {
                    aim[0] += context[2] - l[0];
                    aim[1] += context[3] - l[1];
                }
                _ => break,
            }
        }
        let (r, strike) = best.filter(|(_, s)| s.valid)?;
        let trajectory = r.iter().map(|(q, _)| *q).collect();
        Some(TableTennisDemo { context: *context, trajectory, stroke: plan.stroke, strike })
    }

    /// Up to `n` demonstrations at random valid contexts, seeded: candidate i draws its
    /// context and its choices from its own stream (seed, i), candidates run in parallel in
    /// batches, and the first `n` that give a valid strike are kept, in candidate order, so
    /// the result does not depend on the thread count. At most [`MAX_CONTEXTS`] times `n`
    /// candidates are tried; the count tried is returned too.
    pub fn generate(
        &self,
        scene: &Scene,
        n: usize,
        seed: u64,
    ) -> anyhow::Result<(Vec<TableTennisDemo>, usize)> {
        self.generate_watched(scene, n, seed, &|_| {})
    }

    /// [`generate`](Self::generate), calling `kept` with the number of demonstrations each
    /// batch of candidates added (progress bars).
    pub fn generate_watched(
        &self,
        scene: &Scene,
        n: usize,
        seed: u64,
        kept: &(dyn Fn(usize) + Sync),
    ) -> anyhow::Result<(Vec<TableTennisDemo>, usize)> {
        use rayon::prelude::*;
        let smoother = Smoother::new(BASIS, control_period(scene))?;
        let mut out = Vec::with_capacity(n);
        let mut tried = 0;
        let batch = 4 * rayon::current_num_threads().max(1);
        while out.len() < n && tried < MAX_CONTEXTS * n {
            let found: Vec<Option<TableTennisDemo>> = (tried..tried + batch)
                .into_par_iter()
                .map(|i| {
                    let mut rng = candidate_rng(seed, i);
                    let context = random_context(&mut rng);
                    self.demonstrate(scene, &context, &smoother, &mut rng)
                })
                .collect();
            let before = out.len();
            for d in found {
                if out.len() == n {
                    break;
                }
                tried += 1;
                out.extend(d);
            }
            kept(out.len() - before);
        }
        Ok((out, tried))
    }
}
