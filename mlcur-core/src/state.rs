//! One time step of a trajectory, the unit that playback yields and every check reads.

/// Positions and velocities of all joints at one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct State<T, const D: usize> {
    /// Joint positions.
    pub position: [T; D],
    /// Joint velocities (position units per second when the duration is in seconds).
    pub velocity: [T; D],
}
