//! The Franka Panda obstacle task, defined once for the trainer, the simulator and firmware.
//!
//! The context is c = (y_1, y_2, y_3, y_goal) in metres. Three upright cylinders stand at
//! x = [`OBSTACLE_X`] with y = y_k, from the floor to [`OBSTACLE_TOP`]; the end effector must
//! end within [`GOAL_TOLERANCE`] of the goal at (x, y, z) = ([`GOAL_X`], y_goal, [`HEIGHT`]).
//! The model is a mixture over ProMP weights: [`JOINTS`] joints with [`BASIS`] basis functions
//! each. The robot's collision geometry comes from the MuJoCo model and is generated into the
//! firmware as data.

use crate::clearance::Goal;
use crate::error::{GeometryError, LimitsError};
use crate::limits::JointLimits;
use crate::model::ProMpModel;
use crate::real::Real;
use crate::solid::Cylinder;

/// The arm's joints (the fingers are held, not learned).
pub const JOINTS: usize = 7;
/// Basis functions per joint.
pub const BASIS: usize = 20;
/// ProMP weights per trajectory, D * B.
pub const WEIGHTS: usize = JOINTS * BASIS;
/// Context dimension: three obstacle positions and the goal's.
pub const CONTEXT: usize = 4;
/// Components of the paper's model.
pub const COMPONENTS: usize = 12;

/// A Panda model in the core: scalar `T`, `K` components, no expert covariances.
pub type Model<T, const K: usize> = ProMpModel<T, K, CONTEXT, 5, JOINTS, BASIS, WEIGHTS, 0>;

/// x of the three obstacles (m).
pub const OBSTACLE_X: [f64; 3] = [0.41, 0.525, 0.64];
/// Range of each obstacle's y (m), the first three context entries.
pub const OBSTACLE_Y: [f64; 2] = [-0.12, 0.12];
/// Range of the goal's y (m), the last context entry.
pub const GOAL_Y: [f64; 2] = [-0.15, 0.15];
/// x of the goal (m).
pub const GOAL_X: f64 = 0.74;
/// Height of the end-effector path and of the goal (m).
pub const HEIGHT: f64 = 0.25;
/// Obstacle radius (m).
pub const OBSTACLE_RADIUS: f64 = 0.02;
/// Obstacle top (m): above the fingers and the hand, so going over them is no way around.
pub const OBSTACLE_TOP: f64 = 0.38;
/// Distance from the goal (m) within which a movement must end.
pub const GOAL_TOLERANCE: f64 = 0.02;
/// Distance (m) the firmware's check keeps from the obstacles: half a millimetre, for the f32
/// rounding of the kinematics and of the obstacles' positions.
pub const SAFETY: f64 = 5e-4;

/// Position range of each arm joint (rad), as the MuJoCo Menagerie model states it.
pub const JOINT_RANGE: [[f64; 2]; JOINTS] = [
    [-2.8973, 2.8973],
    [-1.7628, 1.7628],
    [-2.8973, 2.8973],
    [-3.0718, -0.0698],
    [-2.8973, 2.8973],
    [-0.0175, 3.7525],
    [-2.8973, 2.8973],
];
/// Velocity limits of the arm joints (rad/s, Franka's datasheet).
pub const VELOCITY_LIMIT: [f64; JOINTS] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
/// How far inside the joint ranges the check's limits sit (rad): their f32 rounding must not
/// cross the model's ranges.
pub const RANGE_INSET: f64 = 1e-4;
/// Share of the velocity limits the check allows: it samples the velocity at the control steps,
/// while a simulator measures the finite differences between them.
pub const SPEED_SHARE: f64 = 0.95;

/// The joint limits a controller checks a trajectory against: [`JOINT_RANGE`] pulled in by
/// [`RANGE_INSET`], [`SPEED_SHARE`] of [`VELOCITY_LIMIT`].
///
/// # Errors
///
/// [`LimitsError`] only if the task's constants were edited into invalid limits; the shipped ones
/// are valid (a unit test checks it).
pub fn limits<T: Real>() -> Result<JointLimits<T, JOINTS>, LimitsError> {
    let lower = JOINT_RANGE.map(|r| T::from_f64(r[0] + RANGE_INSET));
    let upper = JOINT_RANGE.map(|r| T::from_f64(r[1] - RANGE_INSET));
    let speed = VELOCITY_LIMIT.map(|v| T::from_f64(SPEED_SHARE * v));
    JointLimits::new(lower, upper, speed)
}

/// The obstacles of `context`, their radius grown by `safety` (m).
///
/// # Errors
///
/// [`GeometryError::InvalidObstacle`] when a context entry or `safety` makes a cylinder that is not
/// finite, or whose radius is negative.
pub fn obstacles<T: Real>(
    context: &[T; CONTEXT],
    safety: f64,
) -> Result<[Cylinder<T>; 3], GeometryError> {
    let cylinder = |k: usize| {
        Cylinder::new(
            T::from_f64(OBSTACLE_X[k]),
            context[k],
            T::from_f64(OBSTACLE_RADIUS + safety),
            T::ZERO,
            T::from_f64(OBSTACLE_TOP),
        )
    };
    Ok([cylinder(0)?, cylinder(1)?, cylinder(2)?])
}

/// The goal of `context`, with [`GOAL_TOLERANCE`].
pub fn goal<T: Real>(context: &[T; CONTEXT]) -> Goal<T> {
    Goal {
        point: [T::from_f64(GOAL_X), context[3], T::from_f64(HEIGHT)],
        tolerance: T::from_f64(GOAL_TOLERANCE),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::{GeometryError, LimitsError};

    #[test]
    fn the_task_builds_and_bad_obstacles_are_refused() {
        let checked = limits::<f32>().unwrap();
        assert_eq!(checked.lower()[3], -3.0717);
        assert_eq!(checked.speed()[6], 2.4795);
        assert!(obstacles(&[0.0f32; 4], SAFETY).is_ok());
        assert_eq!(obstacles(&[0.0, f32::NAN, 0.0, 0.0], 0.0), Err(GeometryError::InvalidObstacle));
        assert_eq!(obstacles(&[0.0f64; 4], -1.0), Err(GeometryError::InvalidObstacle));
        let g = goal(&[0.0f32, 0.0, 0.0, 0.1]);
        assert_eq!((g.point, g.tolerance), ([0.74, 0.1, 0.25], 0.02));
        let _: Result<JointLimits<f64, JOINTS>, LimitsError> = limits();
    }
}
