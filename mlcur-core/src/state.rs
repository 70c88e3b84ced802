//! One time step of a trajectory, the unit that playback yields and every check reads.

/// Positions and velocities of all joints at one time step.
///
/// ```
/// use mlcur_core::{JointLimits, State};
///
/// let state = State { position: [0.2f32, -0.1], velocity: [0.5, 0.0] };
/// let limits = JointLimits::new([-1.0, -1.0], [1.0, 1.0], [1.0, 1.0])?;
/// assert_eq!(limits.first_broken(&state), None);
/// # Ok::<(), mlcur_core::LimitsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct State<T, const D: usize> {
    /// Joint positions.
    pub position: [T; D],
    /// Joint velocities (position units per second when the duration is in seconds).
    pub velocity: [T; D],
}
