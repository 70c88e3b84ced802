//! Demonstrations for the Panda task. For each context the demonstrator picks a side of every
//! obstacle — mostly the near side (the shorter way), sometimes the far one, so the data is
//! multi-modal — builds a smooth end-effector path at constant height through a via point beside
//! each obstacle, times it with a minimum-jerk profile of a random duration, and follows it by
//! damped least squares on MuJoCo's site Jacobian (position and orientation: the hand keeps
//! pointing down), clamped to the joint ranges. Only demonstrations that stay collision-free,
//! within joint and velocity limits and on the path are kept.

use mujoco_rs::prelude::*;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

use super::scene::{
    GOAL_X, GOAL_Y, HEIGHT, HOME, JOINTS, OBSTACLE_X, OBSTACLE_Y, START, Scene, VELOCITY_LIMIT,
};
use crate::ik::dls_step;

/// Distance the demonstrations keep from every joint limit (rad).
pub const LIMIT_MARGIN: f64 = 0.1;

/// Share of each joint's velocity limit the demonstrations may use.
pub const SPEED_SHARE: f64 = 0.8;

/// Demonstrator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaDemonstrator {
    /// Lateral distance of the path from an obstacle's axis when passing it (m).
    pub clearance: f64,
    /// Probability of passing an obstacle on its near side.
    pub near_side: f64,
    /// Range of movement durations (s).
    pub duration: [f64; 2],
    /// Sample rate of the recorded joint positions (Hz).
    pub rate: f64,
    /// Largest end-effector deviation from the path a demonstration may have (m).
    pub tolerance: f64,
}

impl Default for PandaDemonstrator {
    fn default() -> Self {
        PandaDemonstrator {
            clearance: 0.16,
            near_side: 0.75,
            duration: [2.0, 3.5],
            rate: 50.0,
            tolerance: 0.005,
        }
    }
}

/// One demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaDemo {
    /// (y_1, y_2, y_3, y_goal).
    pub context: [f64; 4],
    /// Joint positions at `rate` Hz.
    pub trajectory: Vec<[f64; JOINTS]>,
    /// Side of each obstacle the path passes: +1 at larger y, -1 at smaller y.
    pub sides: [i8; 3],
}

/// A random context in the task's ranges.
pub fn random_context(rng: &mut ChaCha8Rng) -> [f64; 4] {
    let oy = || OBSTACLE_Y;
    [
        rng.random_range(oy()[0]..oy()[1]),
        rng.random_range(oy()[0]..oy()[1]),
        rng.random_range(oy()[0]..oy()[1]),
        rng.random_range(GOAL_Y[0]..GOAL_Y[1]),
    ]
}

fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// The end-effector path at phase s in [0, 1]: x moves from the start to the goal, y eases
/// between the via points (zero slope at each, so the hand passes every obstacle parallel to x).
pub fn path_point(context: &[f64; 4], sides: &[i8; 3], clearance: f64, s: f64) -> [f64; 3] {
    let x = START[0] + s * (GOAL_X - START[0]);
    let xs = [START[0], OBSTACLE_X[0], OBSTACLE_X[1], OBSTACLE_X[2], GOAL_X];
    let mut ys = [START[1], 0.0, 0.0, 0.0, context[3]];
    for k in 0..3 {
        ys[k + 1] = context[k] + f64::from(sides[k]) * clearance;
    }
    let seg = (0..4).find(|&i| x <= xs[i + 1]).unwrap_or(3);
    let u = (x - xs[seg]) / (xs[seg + 1] - xs[seg]);
    [x, ys[seg] + (ys[seg + 1] - ys[seg]) * smoothstep(u), HEIGHT]
}

/// Minimum-jerk timing: the path phase at time fraction t.
fn min_jerk(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Damped-least-squares iterations moving the end-effector site to `target` with orientation
/// `orientation` (row-major 3 x 3). Returns the remaining position error.
pub fn reach(
    scene: &Scene,
    data: &mut MjData<&MjModel>,
    q: &mut [f64; JOINTS],
    target: [f64; 3],
    orientation: &[f64; 9],
    iterations: usize,
) -> f64 {
    let mut error = f64::INFINITY;
    for it in 0..=iterations {
        let check = scene.check(data, q);
        let p = check.ee;
        error =
            ((target[0] - p[0]).powi(2) + (target[1] - p[1]).powi(2) + (target[2] - p[2]).powi(2))
                .sqrt();
        if it == iterations || error < 1e-5 {
            break;
        }
        let r = data.site_xmat()[scene.ee];
        // Orientation error 0.5 sum_i r_i x rd_i over the columns.
        let col = |m: &[f64; 9], i: usize| [m[i], m[3 + i], m[6 + i]];
        let mut e = vec![target[0] - p[0], target[1] - p[1], target[2] - p[2], 0.0, 0.0, 0.0];
        for i in 0..3 {
            let (a, b) = (col(&r, i), col(orientation, i));
            e[3] += 0.5 * (a[1] * b[2] - a[2] * b[1]);
            e[4] += 0.5 * (a[2] * b[0] - a[0] * b[2]);
            e[5] += 0.5 * (a[0] * b[1] - a[1] * b[0]);
        }
        let (jp, jr) = data.jac_site(true, true, scene.ee);
        let nv = jp.len() / 3;
        let jac = faer::Mat::from_fn(6, JOINTS, |row, j| {
            let dof = scene.qpos[j]; // hinge joints: qpos and dof addresses agree
            if row < 3 { jp[row * nv + dof] } else { jr[(row - 3) * nv + dof] }
        });
        let Some(dq) = dls_step(&jac, &e, 1e-4) else { break };
        for (i, d) in dq.iter().enumerate() {
            // Keep a margin to the limits, as an operator would: learned trajectories then
            // stay inside them too.
            q[i] = (q[i] + d)
                .clamp(scene.range[i][0] + LIMIT_MARGIN, scene.range[i][1] - LIMIT_MARGIN);
        }
    }
    error
}

/// The start configuration (the home posture moved onto [`START`]) and the hand orientation
/// every demonstration keeps: pointing down, fingers opening along y, so the hand is short
/// (about 8 cm) in the direction of travel and about 22 cm wide across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// Joint positions at the start.
    pub q: [f64; JOINTS],
    /// Row-major orientation of the end-effector site.
    pub orientation: [f64; 9],
}

impl Start {
    /// Solves for the start; `None` if the Panda cannot reach it (it can).
    pub fn solve(scene: &Scene, data: &mut MjData<&MjModel>) -> Option<Start> {
        let mut q = HOME;
        scene.check(data, &q);
        let home = data.site_xmat()[scene.ee];
        // Turned 90 degrees about the vertical: the fingers open along y.
        let mut orientation = [0.0; 9];
        for c in 0..3 {
            orientation[c] = -home[3 + c];
            orientation[3 + c] = home[c];
            orientation[6 + c] = home[6 + c];
        }
        (reach(scene, data, &mut q, START, &orientation, 300) < 1e-5)
            .then_some(Start { q, orientation })
    }
}

impl PandaDemonstrator {
    /// The side of each obstacle: near (away from the start-goal line's side) with probability
    /// `near_side`.
    fn sides(&self, context: &[f64; 4], rng: &mut ChaCha8Rng) -> [i8; 3] {
        let mut sides = [1i8; 3];
        for k in 0..3 {
            let line = START[1]
                + (context[3] - START[1]) * (OBSTACLE_X[k] - START[0]) / (GOAL_X - START[0]);
            let near: i8 = if context[k] > line { -1 } else { 1 };
            sides[k] = if rng.random::<f64>() < self.near_side { near } else { -near };
        }
        sides
    }

    /// Follows the path for `context` and `sides`; `None` if the result is not a valid
    /// demonstration.
    pub fn demonstrate(
        &self,
        scene: &Scene,
        data: &mut MjData<&MjModel>,
        start: &Start,
        context: &[f64; 4],
        sides: &[i8; 3],
        duration: f64,
    ) -> Option<Vec<[f64; JOINTS]>> {
        scene.place(data, context);
        let (mut q, down) = (start.q, start.orientation);
        let steps = mlcur_core::promp::steps_at_rate(duration, self.rate);
        let mut trajectory = Vec::with_capacity(steps);
        for i in 0..steps {
            let s = min_jerk(mlcur_core::promp::phase_of_step(i, steps));
            let target = path_point(context, sides, self.clearance, s);
            let error = reach(scene, data, &mut q, target, &down, 8);
            let check = scene.check(data, &q);
            if error > self.tolerance || check.obstacle_contact || check.out_of_range {
                return None;
            }
            if let Some(prev) = trajectory.last() {
                let prev: &[f64; JOINTS] = prev;
                let too_fast = (0..JOINTS)
                    .any(|j| (q[j] - prev[j]).abs() * self.rate > SPEED_SHARE * VELOCITY_LIMIT[j]);
                if too_fast {
                    return None;
                }
            }
            trajectory.push(q);
        }
        Some(trajectory)
    }

    /// `n` valid demonstrations, each for a fresh random context. Seeded.
    pub fn generate(&self, scene: &Scene, n: usize, seed: u64) -> Vec<PandaDemo> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut data = scene.data();
        let mut out = Vec::with_capacity(n);
        let Some(start) = Start::solve(scene, &mut data) else { return out };
        while out.len() < n {
            let context = random_context(&mut rng);
            let sides = self.sides(&context, &mut rng);
            let duration = rng.random_range(self.duration[0]..self.duration[1]);
            if let Some(trajectory) =
                self.demonstrate(scene, &mut data, &start, &context, &sides, duration)
            {
                out.push(PandaDemo { context, trajectory, sides });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demonstrations_are_valid_and_go_both_ways() {
        let scene = Scene::load().unwrap();
        let demos = PandaDemonstrator::default().generate(&scene, 20, 1);
        let mut data = scene.data();
        let lengths: Vec<usize> = demos.iter().map(|d| d.trajectory.len()).collect();
        assert!(lengths.iter().min() != lengths.iter().max(), "durations differ: {lengths:?}");
        for d in &demos {
            scene.place(&mut data, &d.context);
            for q in &d.trajectory {
                let c = scene.check(&mut data, q);
                assert!(!c.obstacle_contact && !c.out_of_range);
            }
            let end = scene.check(&mut data, d.trajectory.last().unwrap()).ee;
            assert!((end[0] - GOAL_X).abs() < 0.005 && (end[1] - d.context[3]).abs() < 0.005);
        }
        // Both sides of the first obstacle occur.
        assert!(demos.iter().any(|d| d.sides[0] > 0) && demos.iter().any(|d| d.sides[0] < 0));
    }
}
