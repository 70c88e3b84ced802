//! A robot's collision geometry and a task's obstacles, for the check a controller runs before it
//! starts a movement.
//!
//! In a task like the Panda's, the context *is* where the obstacles stand, so the controller knows
//! them when it asks the model for a trajectory. [`Chain`] places the robot's solids by forward
//! kinematics at a joint configuration and tests them against upright [`Cylinder`]s;
//! [`Clearance`] adds the joint limits and the goal, and with
//! [`crate::ProMpModel::weights_clear`] the controller falls back through the components until
//! one's whole trajectory passes.
//!
//! A solid is the convex hull of its vertices (MuJoCo collides meshes by their hulls), tested
//! against a cylinder exactly by GJK (Gilbert, Johnson and Keerthi's separating-direction search
//! on the Minkowski difference). Two cheap enclosures fitted around the hull, a box and a capsule,
//! rule most pairs out first. Whenever the test cannot prove the two apart it reports a contact,
//! so every contact is found; near misses closer than rounding (about a micrometre in f32) may be
//! reported too.

use crate::chain::Chain;
use crate::limits::JointLimits;
use crate::pose::{dot, sub};
use crate::real::Real;
use crate::solid::Cylinder;
use crate::state::State;

/// How often [`Clearance::admits_movement`] halves a piece of a step whose sweep may touch: at
/// most into 2^5 = 32 pieces, each then checked with 1/32 of the step's sweep margins.
pub const SWEEP_DEPTH: u32 = 5;

/// Where the last state of a movement must bring the tool: within `tolerance` of `point`.
///
/// ```
/// use mlcur_core::{Goal, panda};
///
/// // The Panda task's goal for a context: 2 cm around (0.74, y_goal, 0.25) m.
/// let goal: Goal<f64> = panda::goal(&[0.0, 0.05, -0.05, 0.1]);
/// assert_eq!(goal.point[1], 0.1);
/// assert_eq!(goal.tolerance, panda::GOAL_TOLERANCE);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Goal<T> {
    /// The target (world frame).
    pub point: [T; 3],
    /// Largest distance allowed.
    pub tolerance: T,
}

/// Everything a controller checks a trajectory against before it moves: the joint limits at
/// every state, the chain clear of the obstacles at every state, and optionally the goal at the
/// last one. [`crate::ProMpModel::weights_clear`] falls back through the components with it.
///
/// ```
/// use mlcur_core::{Chain, Clearance, Cylinder, Goal, JointLimits, Pose, Solid, State};
///
/// // A one-joint arm: a 0.4 m bar along x, turning about the base's z axis.
/// let bar = [[0.0, -0.01, -0.01], [0.4, -0.01, -0.01], [0.0, 0.01, -0.01], [0.4, 0.01, -0.01],
///            [0.0, -0.01, 0.01], [0.4, -0.01, 0.01], [0.0, 0.01, 0.01], [0.4, 0.01, 0.01]];
/// let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let solid = Solid::around(1, &bar, &axes, [0, 8], 0.0); // on joint 1's frame, hull = bar[0..8]
/// let chain = Chain::new(Pose::identity(), [Pose::identity()], [solid], &bar, 1, [0.4, 0.0, 0.0])?;
/// let post = [Cylinder::new(0.3, 0.0, 0.02, -1.0, 1.0)?];
/// let limits = JointLimits::new([-3.0], [3.0], [10.0])?;
/// let goal = Some(Goal { point: [0.0, 0.4, 0.0], tolerance: 0.01 });
/// let clearance = Clearance { limits: &limits, chain: &chain, obstacles: &post, goal };
/// let across = State { position: [0.0], velocity: [0.0] };
/// let away = State { position: [std::f64::consts::FRAC_PI_2], velocity: [0.0] };
/// assert!(!clearance.admits(0, 10, &across)); // touches the post
/// assert!(clearance.admits(9, 10, &away));    // clear, and the last state reaches the goal
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Clearance<'a, T, const D: usize, const S: usize> {
    /// Position ranges and speed bounds.
    pub limits: &'a JointLimits<T, D>,
    /// The robot.
    pub chain: &'a Chain<'a, T, D, S>,
    /// The obstacles, grown by the controller's safety distance.
    pub obstacles: &'a [Cylinder<T>],
    /// The goal, if the movement must reach one.
    pub goal: Option<Goal<T>>,
}

impl<T: Real, const D: usize, const S: usize> Clearance<'_, T, D, S> {
    /// Whether `state`, step `step` of a movement of `steps` states, passes every check, at
    /// that state only ([`Clearance::admits_movement`] covers the motion between states).
    pub fn admits(&self, step: usize, steps: usize, state: &State<T, D>) -> bool {
        self.limits.first_broken(state).is_none()
            && matches!(self.chain.first_contact(&state.position, self.obstacles), Ok(None))
            && self.reaches_goal(step, steps, state)
    }

    /// Whether a whole movement passes: every state keeps the joint limits and the goal check,
    /// and the robot stays clear of the obstacles at every configuration it is commanded
    /// through, between the states as well as at them.
    ///
    /// A controller moves from one state to the next along the straight line in joint space
    /// (the reference interpolated linearly between control samples). Each such step is
    /// checked at its middle against the obstacles grown, solid by solid, by
    /// [`Chain::sweep_margins`] of half the step, which covers the whole step. Where that
    /// may touch, the piece is halved and each half checked the same way, down to
    /// 2^[`SWEEP_DEPTH`] pieces; a piece that still may touch refuses the movement. Far from
    /// the obstacles a step costs one check, as a state did; near them only the pieces that
    /// need it are refined. Positions between two states lie between theirs, so the joint
    /// ranges hold between states too.
    pub fn admits_movement(
        &self,
        mut states: impl Iterator<Item = State<T, D>>,
        steps: usize,
    ) -> bool {
        let Some(mut current) = states.next() else { return true };
        let mut step = 0;
        loop {
            if self.limits.first_broken(&current).is_some() {
                return false;
            }
            let Some(next) = states.next() else {
                // The last step covered this state; a movement of one state has none.
                return if step > 0 {
                    self.reaches_goal(step, steps, &current)
                } else {
                    self.admits(step, steps, &current)
                };
            };
            if !self.step_clear(&current.position, &next.position) {
                return false;
            }
            current = next;
            step += 1;
        }
    }

    /// Whether the straight joint-space step from `a` to `b` is clear: depth-first halving of
    /// the pieces whose sweep may touch ([`Clearance::admits_movement`]). Pieces are in units
    /// of 1 / 2^[`SWEEP_DEPTH`] of the step.
    fn step_clear(&self, a: &[T; D], b: &[T; D]) -> bool {
        let whole = 1u32 << SWEEP_DEPTH;
        let unit = T::ONE / T::from_usize(whole as usize);
        // Depth-first, each popped piece pushes at most two: never more than depth + 1 waiting.
        let mut pieces = [(0u32, 0u32); SWEEP_DEPTH as usize + 2];
        pieces[0] = (0, whole);
        let mut waiting = 1;
        while waiting > 0 {
            waiting -= 1;
            let (lo, hi) = pieces[waiting];
            let u = T::from_usize((lo + hi) as usize) * T::HALF * unit;
            let width = T::from_usize((hi - lo) as usize) * T::HALF * unit;
            let mut q = *a;
            let mut half = [T::ZERO; D];
            for j in 0..D {
                let d = b[j] - a[j];
                q[j] = a[j] + u * d;
                half[j] = width * d.abs();
            }
            match self.chain.first_contact_within(&q, self.obstacles, Some(&half)) {
                Ok(None) => {}
                Ok(Some(_)) if hi - lo > 1 => {
                    let mid = (lo + hi) / 2;
                    pieces[waiting] = (mid, hi);
                    pieces[waiting + 1] = (lo, mid);
                    waiting += 2;
                }
                _ => return false,
            }
        }
        true
    }

    /// The goal check: only the last state of a movement must reach it.
    fn reaches_goal(&self, step: usize, steps: usize, state: &State<T, D>) -> bool {
        match self.goal {
            Some(goal) if step + 1 >= steps => {
                let tool = self.chain.tool(&state.position);
                let gap = sub(&tool, &goal.point);
                dot(&gap, &gap) <= goal.tolerance * goal.tolerance
            }
            _ => true,
        }
    }
}
