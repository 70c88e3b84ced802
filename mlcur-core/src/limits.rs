//! Joint limits a trajectory must respect before a controller executes it.
//!
//! A linear expert extrapolates: at a context near the edge of its curriculum it can ask for a
//! joint position past the robot's range or a speed past its bound. The check below runs the
//! trajectory through the same step-by-step evaluation the control loop uses, so a trajectory it
//! accepts is exactly the one the loop will play; [`crate::ProMpModel::weights_within_limits`]
//! falls back through the components in the order a rule prefers them.

use crate::error::LimitsError;
use crate::real::Real;
use crate::state::State;

/// Which bound a trajectory breaks.
///
/// ```
/// use mlcur_core::{JointLimits, Limit, State};
///
/// let limits = JointLimits::new([-1.0], [1.0], [0.5])?;
/// let too_fast = State { position: [0.0], velocity: [0.8] };
/// assert_eq!(limits.first_broken(&too_fast), Some((0, Limit::Speed)));
/// # Ok::<(), mlcur_core::LimitsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Limit {
    /// Position below the joint's lower bound (or not finite).
    Lower,
    /// Position above the joint's upper bound.
    Upper,
    /// Speed |velocity| above the joint's bound (or not finite).
    Speed,
}

/// The first step at which a trajectory breaks a limit.
///
/// ```
/// use mlcur_core::{Basis, JointLimits, Limit, ProMp, Violation};
///
/// let promp = ProMp::<f64, 1, 3, 3>::new(Basis::new([0.0, 0.5, 1.0], 0.05)?, Some(2.0))?;
/// let limits = JointLimits::new([-1.0], [0.5], [10.0])?;
/// // The position climbs to 1: past the upper bound of 0.5 before the end.
/// let v = promp.first_violation(&[0.0, 0.5, 1.0], None, 101, &limits)?;
/// assert!(matches!(v, Some(Violation { joint: 0, limit: Limit::Upper, step }) if step > 0 && step < 100));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Violation {
    /// Step index, as [`crate::ProMp::steps`] counts them.
    pub step: usize,
    /// Joint index.
    pub joint: usize,
    /// The bound broken.
    pub limit: Limit,
}

/// Per-joint position range [lower, upper] and speed bound, in the units of the trajectory
/// (positions as the model's weights give them; speeds per second of the movement duration).
///
/// ```
/// use mlcur_core::{JointLimits, Limit, State};
///
/// // Two joints: position ranges (rad) and speed bounds (rad/s).
/// let limits = JointLimits::new([-1.0, -2.0], [1.0, 2.0], [0.5, 0.5])?;
/// let state = State { position: [0.2, 2.5], velocity: [0.1, 0.0] };
/// assert_eq!(limits.first_broken(&state), Some((1, Limit::Upper)));
/// assert!(JointLimits::new([1.0], [-1.0], [0.5]).is_err()); // lower above upper
/// # Ok::<(), mlcur_core::LimitsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct JointLimits<T, const D: usize> {
    lower: [T; D],
    upper: [T; D],
    speed: [T; D],
}

impl<T: Real, const D: usize> JointLimits<T, D> {
    /// Limits from per-joint bounds. Every bound must be finite, `lower <= upper` and
    /// `speed > 0`; otherwise [`LimitsError::InvalidLimits`] names the first joint that is not.
    ///
    /// # Errors
    ///
    /// [`LimitsError::InvalidLimits`] naming the first joint whose bounds are not finite, whose
    /// lower bound is not below its upper one, or whose speed bound is not finite and > 0.
    pub fn new(lower: [T; D], upper: [T; D], speed: [T; D]) -> Result<Self, LimitsError> {
        for joint in 0..D {
            let (lo, hi, s) = (lower[joint], upper[joint], speed[joint]);
            let finite = lo.is_finite() && hi.is_finite() && s.is_finite();
            if !(finite && lo <= hi && s > T::ZERO) {
                return Err(LimitsError::InvalidLimits { joint });
            }
        }
        Ok(JointLimits { lower, upper, speed })
    }

    /// Lower position bounds.
    pub fn lower(&self) -> &[T; D] {
        &self.lower
    }

    /// Upper position bounds.
    pub fn upper(&self) -> &[T; D] {
        &self.upper
    }

    /// Speed bounds.
    pub fn speed(&self) -> &[T; D] {
        &self.speed
    }

    /// The first joint of `state` that breaks a bound, and which bound. A position or velocity
    /// that is not finite breaks it too.
    pub fn first_broken(&self, state: &State<T, D>) -> Option<(usize, Limit)> {
        for joint in 0..D {
            let (p, v) = (state.position[joint], state.velocity[joint]);
            if !p.is_finite() || p < self.lower[joint] {
                return Some((joint, Limit::Lower));
            }
            if p > self.upper[joint] {
                return Some((joint, Limit::Upper));
            }
            if !v.is_finite() || v.abs() > self.speed[joint] {
                return Some((joint, Limit::Speed));
            }
        }
        None
    }
}
