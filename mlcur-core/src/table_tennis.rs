//! The robot table tennis task (the paper's headline experiment), defined once for the trainer,
//! the simulator and firmware. Its facts are those of the MIT-licensed environment of
//! `fancy-gym` 0.3.0 (`table_tennis_env.py`, `table_tennis_utils.py`, `mp_wrapper.py`), whose
//! MuJoCo scene the simulator loads.
//!
//! A Barrett WAM hangs from the ceiling over the robot's end of the table (x > 0). A ball is
//! launched from the opponent's side (x < 0) at height [`LAUNCH_HEIGHT`] with velocity
//! [`LAUNCH_VELOCITY`]; the context is c = (launch x, launch y, target x, target y). A strike is
//! valid when the racket hits the ball and the ball's first contact after the hit is the table
//! on the opponent's side; its error is the distance from that landing point to the target.

use crate::model::ProMpModel;

/// The arm's joints.
pub const JOINTS: usize = 7;
/// Basis functions per joint of the task's models.
pub const BASIS: usize = 25;
/// ProMP weights per trajectory, D * B.
pub const WEIGHTS: usize = JOINTS * BASIS;
/// Context dimension: the ball's launch x, y and the target's x, y.
pub const CONTEXT: usize = 4;
/// A table tennis model in the core: scalar `T`, `K` components, no expert covariances.
pub type Model<T, const K: usize> = ProMpModel<T, K, CONTEXT, 5, JOINTS, BASIS, WEIGHTS, 0>;
/// Lower bounds of the context (m): launch x, launch y, target x, target y.
pub const CONTEXT_LOW: [f64; CONTEXT] = [-1.0, -0.65, -1.0, -0.65];
/// Upper bounds of the context (m).
pub const CONTEXT_HIGH: [f64; CONTEXT] = [-0.2, 0.65, -0.2, 0.65];
/// Height the ball is launched from (m).
pub const LAUNCH_HEIGHT: f64 = 1.75;
/// The ball's launch velocity (m/s).
pub const LAUNCH_VELOCITY: [f64; 3] = [2.5, 0.0, 0.5];
/// Height of the table's playing surface (m), as the environment's launch check takes it.
pub const TABLE_HEIGHT: f64 = 0.77;
/// Height of the net above the table (m), as the launch check takes it.
pub const NET_HEIGHT: f64 = 0.1;
/// The table's x range (m), as the launch check takes it.
pub const TABLE_X: [f64; 2] = [-1.1, 1.1];
/// The table's y range (m), as the launch check takes it.
pub const TABLE_Y: [f64; 2] = [-0.6, 0.6];
/// Gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;
/// Where the arm starts, at rest (rad).
pub const START: [f64; JOINTS] = [0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 1.5];
/// Lower joint bounds (rad): a trajectory outside them is not executed.
pub const JOINT_LOW: [f64; JOINTS] = [-2.6, -2.0, -2.8, -0.9, -4.8, -1.6, -2.2];
/// Upper joint bounds (rad).
pub const JOINT_HIGH: [f64; JOINTS] = [2.6, 2.0, 2.8, 3.1, 1.3, 1.6, 2.2];
/// The tracking controller's proportional gains, on the motors' control scale (-1 to 1).
pub const P_GAINS: [f64; JOINTS] = [0.5, 2.0, 1.0, 2.0, 0.5, 2.0, 0.5];
/// The tracking controller's derivative gains, on the motors' control scale.
pub const D_GAINS: [f64; JOINTS] = [0.05, 0.2, 0.1, 0.2, 0.05, 0.2, 0.05];
/// The scene's physics time step (s).
pub const TIMESTEP: f64 = 0.002;
/// Physics steps per control step (the environment's frame skip).
pub const FRAME_SKIP: usize = 4;
/// Control steps per second: a reference sample every [`FRAME_SKIP`] physics steps.
pub const CONTROL_RATE: f64 = 1.0 / (TIMESTEP * FRAME_SKIP as f64);
/// Control steps an episode lasts at most.
pub const EPISODE_STEPS: usize = 350;
/// Range of a movement's duration (s), as the environment's ProMP settings bound it.
pub const DURATION: [f64; 2] = [0.8, 1.5];
/// Range of the delay before a movement starts (s).
pub const DELAY: [f64; 2] = [0.05, 0.15];
/// Landing error (m) under which the environment counts a valid strike a success.
pub const SUCCESS_DISTANCE: f64 = 0.2;

/// Whether a launch from (x, y, z) with velocity v is one the environment uses: from the
/// opponent's side, towards the robot, over the net, landing on the table (its
/// `is_init_state_valid`, on the ballistic flight without air).
pub fn launch_is_valid(position: [f64; 3], velocity: [f64; 3]) -> bool {
    let [x, y, z] = position;
    let [vx, vy, vz] = velocity;
    let height = z - TABLE_HEIGHT + 0.1;
    if x > -0.2 || vx < 0.0 {
        return false;
    }
    // Times at which the flight comes down to the net's top and to the table.
    let fall = |drop: f64| {
        let disc = 4.0 * vz * vz / (GRAVITY * GRAVITY) + 8.0 * drop / GRAVITY;
        if disc < 0.0 { None } else { Some((2.0 * vz / GRAVITY + libm::sqrt(disc)) / 2.0) }
    };
    let Some(t_net) = fall(height - NET_HEIGHT) else { return false };
    if x + vx * t_net < 0.05 {
        return false;
    }
    let Some(t_land) = fall(height) else { return false };
    let (xl, yl) = (x + vx * t_land, y + vy * t_land);
    xl <= TABLE_X[1] && (TABLE_Y[0]..=TABLE_Y[1]).contains(&yl)
}

/// The launch of context `c`: the ball's position and velocity.
pub fn launch(context: &[f64; CONTEXT]) -> ([f64; 3], [f64; 3]) {
    ([context[0], context[1], LAUNCH_HEIGHT], LAUNCH_VELOCITY)
}

/// Whether every joint of `q` is within [`JOINT_LOW`] and [`JOINT_HIGH`].
pub fn within_bounds(q: &[f64; JOINTS]) -> bool {
    q.iter().zip(JOINT_LOW.iter().zip(&JOINT_HIGH)).all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launches_are_checked_as_the_environment_does() {
        // The default launch of the environment is valid; one from the robot's side is not.
        assert!(launch_is_valid([-0.5, 0.35, 1.75], LAUNCH_VELOCITY));
        assert!(!launch_is_valid([0.1, 0.0, 1.75], LAUNCH_VELOCITY));
        assert!(!launch_is_valid([-0.5, 0.0, 1.75], [-1.0, 0.0, 0.5]));
        // Too fast: it lands past the table's end.
        assert!(!launch_is_valid([-0.2, 0.0, 1.75], [6.0, 0.0, 0.5]));
        // Sideways off the table.
        assert!(!launch_is_valid([-0.5, 0.6, 1.75], [2.5, 1.0, 0.5]));
        assert!(within_bounds(&START));
        assert!(!within_bounds(&[0.0, 0.0, 0.0, 3.2, 0.0, 0.0, 0.0]));
    }
}
