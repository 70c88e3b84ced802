//! Probabilistic Movement Primitive playback: joint positions and velocities from ProMP weights.
//!
//! Weights are joint-major: joint `j` uses `w[j * B .. (j + 1) * B]`. Position of joint j at phase
//! z is `sum_b phi_b(z) w[j B + b]`; its velocity is `sum_b phi'_b(z) w[j B + b] / duration`
//! (the phase runs from 0 to 1 over the movement, so dz/dt = 1 / duration).

use crate::basis::Basis;
use crate::error::{Field, InputError, ModelError};
use crate::limits::{JointLimits, Violation};
use crate::real::Real;
use crate::state::State;

/// Clamps a finite phase to [0, 1]; NaN and infinities are an error.
///
/// # Errors
///
/// [`InputError::NonFinitePhase`] for a NaN or infinite phase.
#[inline]
pub fn clamp_phase<T: Real>(z: T) -> Result<T, InputError> {
    if !z.is_finite() {
        return Err(InputError::NonFinitePhase);
    }
    Ok(if z < T::ZERO {
        T::ZERO
    } else if z > T::ONE {
        T::ONE
    } else {
        z
    })
}

/// Checks a movement duration: finite and > 0.
///
/// # Errors
///
/// [`InputError::InvalidDuration`] when the duration is not finite and > 0.
#[inline]
pub fn check_duration<T: Real>(duration: T) -> Result<T, InputError> {
    if duration.is_finite() && duration > T::ZERO {
        Ok(duration)
    } else {
        Err(InputError::InvalidDuration)
    }
}

/// Checks ProMP settings as the decoder does: the basis ([`crate::basis::check_settings`]) and,
/// when given, the duration, with every quantity playback derives from them finite in `T`.
/// The trainer calls it before a fit, so settings its file could not hold fail early.
///
/// # Errors
///
/// [`InputError::InvalidDuration`] for a duration that is not finite and > 0,
/// [`InputError::Overflow`] for weights that would overflow a position or velocity over it.
pub fn check_playback<T: Real>(
    centres: &[T],
    width: T,
    duration: Option<T>,
) -> Result<(), ModelError> {
    crate::basis::check_settings(centres, width)?;
    let slope = crate::basis::check_derived(centres, width)?;
    match duration {
        Some(d) if !(d.is_finite() && d > T::ZERO) => {
            Err(ModelError::InvalidSetting { field: Field::Duration })
        }
        Some(d) => check_duration_derived(slope, d).map(|_| ()),
        None => Ok(()),
    }
}

/// Checks what playback derives from a stored duration: 1 / duration finite, and the basis
/// slope bound over the duration finite (so a velocity is finite for any representable weights
/// the weight check lets through).
pub(crate) fn check_duration_derived<T: Real>(slope: T, duration: T) -> Result<T, ModelError> {
    let inv = T::ONE / duration;
    if duration >= T::MIN_POSITIVE && inv.is_finite() && (slope * inv).is_finite() {
        Ok(duration)
    } else {
        Err(ModelError::Unevaluable { field: Field::Duration })
    }
}

/// Refuses weights whose playback could overflow. Positions are convex combinations of the
/// weights (|q| <= max |w|); a velocity is at most half the basis slope bound times max |w|,
/// before and after the division by the duration.
#[inline(never)]
pub(crate) fn check_weights<T: Real>(
    slope: T,
    weights: &[T],
    inv_duration: T,
) -> Result<(), InputError> {
    let mut largest = T::ZERO;
    for &w in weights {
        if !w.is_finite() {
            return Err(InputError::Overflow);
        }
        if w.abs() > largest {
            largest = w.abs();
        }
    }
    let velocity = slope * largest;
    let ok = (largest + largest).is_finite()
        && velocity.is_finite()
        && (velocity * inv_duration).is_finite();
    if ok { Ok(()) } else { Err(InputError::Overflow) }
}

/// Phase of step `t` of a trajectory of `steps` samples: t / (steps - 1), 0 for one step.
#[inline]
pub fn phase_of_step<T: Real>(t: usize, steps: usize) -> T {
    if steps <= 1 { T::ZERO } else { T::from_usize(t) / T::from_usize(steps - 1) }
}

/// Control steps of a movement of `duration` (s) at `rate` (Hz), both ends included: the
/// duration in control periods, rounded half away from zero, plus one. A duration or rate that
/// is not finite and positive gives one step.
pub fn steps_at_rate(duration: f64, rate: f64) -> usize {
    let periods = libm::round(duration * rate);
    // `as` saturates; the check keeps NaN and negative values at one step.
    if periods > 0.0 { (periods as usize).saturating_add(1) } else { 1 }
}

/// `out[j] = sum_b basis[b] * weights[j * B + b]` for every joint j, where B = basis.len() and the
/// number of joints is out.len(). The one combination rule shared by trainer and firmware.
///
/// # Errors
///
/// [`InputError::LengthMismatch`] when `weights` does not hold `basis.len()` values per entry of
/// `out`.
pub fn combine<T: Real>(basis: &[T], weights: &[T], out: &mut [T]) -> Result<(), InputError> {
    let expected = basis.len() * out.len();
    if weights.len() != expected || basis.is_empty() {
        return Err(InputError::LengthMismatch { expected, found: weights.len() });
    }
    combine_same_len(basis, weights, out);
    Ok(())
}

#[inline]
fn combine_same_len<T: Real>(basis: &[T], weights: &[T], out: &mut [T]) {
    for (o, w) in out.iter_mut().zip(weights.chunks_exact(basis.len())) {
        let mut acc = T::ZERO;
        for (&p, &wb) in basis.iter().zip(w) {
            acc += p * wb;
        }
        *o = acc;
    }
}

/// Positions `sum_b phi_b w[j B + b]` and velocities `sum_b dphi_b w[j B + b] / duration` of
/// every joint j (the one playback rule of [`ProMp`] and [`ProMpRef`]). Basis-major: each basis
/// value is loaded once and the 2 D sums stay in registers, while every joint still adds its
/// terms in basis order, as [`combine`] does. The slices come with matching lengths (B basis
/// values, D B weights, D outputs); the iterators stop at the shortest, so nothing panics.
#[inline(always)]
fn combine_state<T: Real>(
    phi: &[T],
    dphi: &[T],
    weights: &[T],
    inv_duration: T,
    position: &mut [T],
    velocity: &mut [T],
) {
    let b_count = phi.len();
    position.fill(T::ZERO);
    velocity.fill(T::ZERO);
    for (b, (&p, &dp)) in phi.iter().zip(dphi).enumerate() {
        let joints = position.iter_mut().zip(velocity.iter_mut());
        for ((q, qd), w) in joints.zip(weights.iter().skip(b).step_by(b_count.max(1))) {
            *q += p * *w;
            *qd += dp * *w;
        }
    }
    for v in velocity.iter_mut() {
        *v *= inv_duration;
    }
}

/// A ProMP whose sizes are known only at run time, borrowing its basis: what a host (the
/// trainer, a simulator) plays a model file's weights with. It computes every step exactly as
/// [`ProMp`] does, so a trajectory here has the bits of the same trajectory in firmware.
///
/// ```
/// use mlcur_core::promp::ProMpRef;
/// // Two joints, three basis functions: weights joint-major.
/// let centres = [0.0f64, 0.5, 1.0];
/// let promp = ProMpRef::new(&centres, 0.05, 2.0)?;
/// let weights = [0.0, 1.0, 2.0, -1.0, -1.0, -1.0];
/// let (mut q, mut qd, mut scratch) = ([0.0; 2 * 5], [0.0; 2 * 5], [0.0; 6]);
/// promp.trajectory(&weights, &mut scratch, &mut q, &mut qd)?;
/// assert!((q[2 * 4 + 1] + 1.0).abs() < 1e-12); // joint 1 holds -1 throughout
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct ProMpRef<'a, T> {
    centres: &'a [T],
    scale: T,
    slope: T,
    spacing: Option<crate::basis::Spacing<T>>,
    inv_duration: T,
}

impl<'a, T: Real> ProMpRef<'a, T> {
    /// A ProMP over the basis `centres` and `width` (checked as the decoder checks a model
    /// file's), for a movement of `duration` seconds.
    ///
    /// # Errors
    ///
    /// [`ModelError`] when the centres and width fail [`crate::basis::check_settings`], or the
    /// duration is not finite and > 0.
    pub fn new(centres: &'a [T], width: T, duration: T) -> Result<Self, ModelError> {
        if centres.is_empty() {
            return Err(ModelError::InvalidSetting { field: Field::BasisCentres });
        }
        crate::basis::check_settings(centres, width)?;
        let slope = crate::basis::check_derived(centres, width)?;
        if !(duration.is_finite() && duration > T::ZERO) {
            return Err(ModelError::InvalidSetting { field: Field::Duration });
        }
        let duration = check_duration_derived(slope, duration)?;
        let scale = crate::basis::exponent_scale(width);
        let spacing = crate::basis::detect_spacing(centres, scale);
        Ok(ProMpRef { centres, scale, slope, spacing, inv_duration: T::ONE / duration })
    }

    /// Basis functions per joint B.
    pub fn basis_len(&self) -> usize {
        self.centres.len()
    }

    /// Length of the scratch [`ProMpRef::trajectory`] takes: the B basis values and their B
    /// derivatives.
    pub fn scratch_len(&self) -> usize {
        2 * self.centres.len()
    }

    /// Positions and velocities (D values each) of joint-major `weights` at phase `z`
    /// (finite; clamped to [0, 1]), e.g. at a recorded demonstration's time stamps. `scratch`
    /// holds at least [`ProMpRef::scratch_len`] values.
    ///
    /// # Errors
    ///
    /// [`InputError::NonFinitePhase`] for a NaN or infinite phase; [`InputError::LengthMismatch`]
    /// when the weights, the outputs or the scratch do not fit the basis; [`InputError::Overflow`]
    /// when the weights would overflow a position or velocity.
    pub fn state(
        &self,
        z: T,
        weights: &[T],
        scratch: &mut [T],
        position: &mut [T],
        velocity: &mut [T],
    ) -> Result<(), InputError> {
        let z = clamp_phase(z)?;
        let b = self.centres.len();
        if weights.len() != position.len() * b || position.is_empty() {
            let expected = position.len().max(1) * b;
            return Err(InputError::LengthMismatch { expected, found: weights.len() });
        }
        if velocity.len() != position.len() {
            let expected = position.len();
            return Err(InputError::LengthMismatch { expected, found: velocity.len() });
        }
        let (phi, dphi) = self.split_scratch(scratch)?;
        check_weights(self.slope, weights, self.inv_duration)?;
        crate::basis::kernel(self.centres, self.spacing.as_ref(), self.scale, z, phi, Some(dphi));
        combine_state(phi, dphi, weights, self.inv_duration, position, velocity);
        Ok(())
    }

    fn split_scratch<'s>(
        &self,
        scratch: &'s mut [T],
    ) -> Result<(&'s mut [T], &'s mut [T]), InputError> {
        let b = self.centres.len();
        let short = InputError::LengthMismatch { expected: 2 * b, found: scratch.len() };
        let (phi, rest) = scratch.split_at_mut_checked(b).ok_or(short)?;
        let dphi = rest.get_mut(..b).ok_or(short)?;
        Ok((phi, dphi))
    }

    /// The trajectory of joint-major `weights` (D B values): `positions` and `velocities`, each
    /// `steps x D` row by row, at the phases [`phase_of_step`]`(t, steps)`, where D is
    /// `weights.len() / B` and `steps` is `positions.len() / D`. `scratch` holds at least
    /// [`ProMpRef::scratch_len`] values (the caller owns the memory: no heap here).
    ///
    /// # Errors
    ///
    /// [`InputError::LengthMismatch`] when the weights, the outputs or the scratch do not fit the
    /// basis and each other; [`InputError::Overflow`] when the weights would overflow a position or
    /// velocity.
    pub fn trajectory(
        &self,
        weights: &[T],
        scratch: &mut [T],
        positions: &mut [T],
        velocities: &mut [T],
    ) -> Result<(), InputError> {
        let b = self.centres.len();
        let joints = weights.len() / b.max(1);
        if joints == 0 || weights.len() != joints * b {
            let expected = joints.max(1) * b;
            return Err(InputError::LengthMismatch { expected, found: weights.len() });
        }
        if !positions.len().is_multiple_of(joints) {
            let expected = positions.len() / joints * joints;
            return Err(InputError::LengthMismatch { expected, found: positions.len() });
        }
        if velocities.len() != positions.len() {
            let expected = positions.len();
            return Err(InputError::LengthMismatch { expected, found: velocities.len() });
        }
        let (phi, dphi) = self.split_scratch(scratch)?;
        check_weights(self.slope, weights, self.inv_duration)?;
        let steps = positions.len() / joints;
        let rows = positions.chunks_exact_mut(joints).zip(velocities.chunks_exact_mut(joints));
        for (t, (q, qd)) in rows.enumerate() {
            let z = phase_of_step(t, steps);
            let spacing = self.spacing.as_ref();
            crate::basis::kernel(self.centres, spacing, self.scale, z, phi, Some(dphi));
            combine_state(phi, dphi, weights, self.inv_duration, q, qd);
        }
        Ok(())
    }
}

/// A ProMP with `D` joints, `B` basis functions per joint and `W = D * B` weights.
///
/// ```
/// use mlcur_core::{Basis, ProMp};
///
/// // One joint (D = 1) on three basis functions (W = 3 weights), a movement of 2 s.
/// let promp = ProMp::<f64, 1, 3, 3>::new(Basis::new([0.0, 0.5, 1.0], 0.05)?, Some(2.0))?;
/// let weights = [0.0, 0.5, 1.0];
/// let (start, middle) = (promp.state(0.0, &weights, None)?, promp.state(0.5, &weights, None)?);
/// assert!(start.position[0] < middle.position[0] && middle.velocity[0] > 0.0);
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ProMp<T, const D: usize, const B: usize, const W: usize> {
    pub(crate) basis: Basis<T, B>,
    /// Duration of the demonstrations in seconds; 0 when unknown.
    pub(crate) duration: T,
}

impl<T: Real, const D: usize, const B: usize, const W: usize> ProMp<T, D, B, W> {
    pub(crate) const SHAPE: () = {
        assert!(D > 0, "a ProMP needs at least one joint");
        assert!(B > 0, "a ProMP needs at least one basis function");
        assert!(W == D * B, "W must equal D * B");
    };

    /// All-zero placeholder (see [`Basis::zeroed`]).
    pub const fn zeroed() -> Self {
        ProMp { basis: Basis::zeroed(), duration: T::ZERO }
    }

    /// A ProMP over `basis`, with the movement duration if known.
    ///
    /// # Errors
    ///
    /// [`ModelError`] when the duration is given and is not finite and > 0.
    pub fn new(basis: Basis<T, B>, duration: Option<T>) -> Result<Self, ModelError> {
        let () = Self::SHAPE;
        let duration = match duration {
            Some(d) if d.is_finite() && d > T::ZERO => check_duration_derived(basis.slope, d)?,
            Some(_) => {
                return Err(ModelError::InvalidSetting { field: Field::Duration });
            }
            None => T::ZERO,
        };
        Ok(ProMp { basis, duration })
    }

    /// The basis.
    pub fn basis(&self) -> &Basis<T, B> {
        &self.basis
    }

    /// Movement duration stored with the model, if known.
    pub fn duration(&self) -> Option<T> {
        if self.duration > T::ZERO { Some(self.duration) } else { None }
    }

    fn resolve_duration(&self, duration: Option<T>) -> Result<T, InputError> {
        match duration {
            Some(d) => check_duration(d),
            None => self.duration().ok_or(InputError::DurationUnknown),
        }
    }

    /// Joint positions at phase `z` (finite; clamped to [0, 1]).
    ///
    /// # Errors
    ///
    /// [`InputError::NonFinitePhase`] for a NaN or infinite phase; [`InputError::Overflow`] for
    /// weights that are not finite.
    pub fn position(
        &self,
        z: T,
        weights: &[T; W],
        position: &mut [T; D],
    ) -> Result<(), InputError> {
        let z = clamp_phase(z)?;
        check_weights(T::ZERO, weights, T::ZERO)?;
        let mut phi = [T::ZERO; B];
        self.basis.values(z, &mut phi);
        combine_same_len(&phi, weights, position);
        Ok(())
    }

    /// Joint positions and velocities at phase `z` (clamped to [0, 1]) for a movement of
    /// `duration` seconds (`None`: the duration stored in the model). The B basis values are
    /// computed once and shared by all joints.
    ///
    /// # Errors
    ///
    /// [`InputError::NonFinitePhase`] for a NaN or infinite phase; [`InputError::DurationUnknown`]
    /// or [`InputError::InvalidDuration`] for the duration; [`InputError::Overflow`] for weights
    /// that would overflow a position or velocity.
    pub fn state(
        &self,
        z: T,
        weights: &[T; W],
        duration: Option<T>,
    ) -> Result<State<T, D>, InputError> {
        let z = clamp_phase(z)?;
        let inv_duration = T::ONE / self.resolve_duration(duration)?;
        check_weights(self.basis.slope, weights, inv_duration)?;
        Ok(self.state_unchecked_inputs(z, weights, inv_duration))
    }

    #[inline]
    fn state_unchecked_inputs(&self, z: T, weights: &[T; W], inv_duration: T) -> State<T, D> {
        let mut phi = [T::ZERO; B];
        let mut dphi = [T::ZERO; B];
        self.basis.values_and_derivatives(z, &mut phi, &mut dphi);
        let mut state = State { position: [T::ZERO; D], velocity: [T::ZERO; D] };
        combine_state(&phi, &dphi, weights, inv_duration, &mut state.position, &mut state.velocity);
        state
    }

    /// The whole trajectory: `position.len()` equally spaced steps from phase 0 to 1, written into
    /// the caller's slices (which must have equal lengths).
    ///
    /// # Errors
    ///
    /// [`InputError::LengthMismatch`] for slices of different lengths; otherwise as
    /// [`ProMp::steps`].
    pub fn trajectory(
        &self,
        weights: &[T; W],
        duration: Option<T>,
        position: &mut [[T; D]],
        velocity: &mut [[T; D]],
    ) -> Result<(), InputError> {
        if position.len() != velocity.len() {
            return Err(InputError::LengthMismatch {
                expected: position.len(),
                found: velocity.len(),
            });
        }
        for (state, (p, v)) in
            self.steps(weights, duration, position.len())?.zip(position.iter_mut().zip(velocity))
        {
            *p = state.position;
            *v = state.velocity;
        }
        Ok(())
    }

    /// Iterator over `steps` equally spaced states from phase 0 to 1: what a control loop calls
    /// once per tick. Each step costs the same: B basis values, then 2 D B multiply-adds.
    ///
    /// # Errors
    ///
    /// [`InputError::DurationUnknown`] when `duration` is `None` and the model stores none,
    /// [`InputError::InvalidDuration`] when it is not finite and > 0, [`InputError::Overflow`] for
    /// weights that would overflow a position or velocity.
    pub fn steps<'a>(
        &'a self,
        weights: &'a [T; W],
        duration: Option<T>,
        steps: usize,
    ) -> Result<Steps<'a, T, D, B, W>, InputError> {
        let inv_duration = T::ONE / self.resolve_duration(duration)?;
        check_weights(self.basis.slope, weights, inv_duration)?;
        Ok(Steps { promp: self, weights, inv_duration, next: 0, steps })
    }

    /// The first step of the trajectory of `weights` (`steps` states, as [`ProMp::steps`] plays
    /// them) that breaks `limits`, or `None` when every step respects them. It evaluates the
    /// same states the control loop will, at the cost of the whole trajectory: call it once per
    /// new context, before the movement starts.
    ///
    /// # Errors
    ///
    /// As [`ProMp::steps`].
    pub fn first_violation(
        &self,
        weights: &[T; W],
        duration: Option<T>,
        steps: usize,
        limits: &JointLimits<T, D>,
    ) -> Result<Option<Violation>, InputError> {
        for (step, state) in self.steps(weights, duration, steps)?.enumerate() {
            if let Some((joint, limit)) = limits.first_broken(&state) {
                return Ok(Some(Violation { step, joint, limit }));
            }
        }
        Ok(None)
    }
}

/// Step-by-step playback of a ProMP trajectory; see [`ProMp::steps`].
///
/// ```
/// use mlcur_core::{Basis, ProMp};
///
/// let promp = ProMp::<f64, 1, 3, 3>::new(Basis::new([0.0, 0.5, 1.0], 0.05)?, Some(2.0))?;
/// let weights = [0.0, 0.5, 1.0];
/// // 101 control ticks over the movement, both ends included: one state per tick.
/// let steps = promp.steps(&weights, None, 101)?;
/// assert_eq!(steps.len(), 101);
/// for state in steps {
///     // send state.position and state.velocity to the joint controllers
///     assert!(state.position[0].is_finite());
/// }
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct Steps<'a, T, const D: usize, const B: usize, const W: usize> {
    promp: &'a ProMp<T, D, B, W>,
    weights: &'a [T; W],
    inv_duration: T,
    next: usize,
    steps: usize,
}

impl<T: Real, const D: usize, const B: usize, const W: usize> Iterator for Steps<'_, T, D, B, W> {
    type Item = State<T, D>;

    fn next(&mut self) -> Option<State<T, D>> {
        if self.next >= self.steps {
            return None;
        }
        let z = phase_of_step(self.next, self.steps);
        self.next += 1;
        Some(self.promp.state_unchecked_inputs(z, self.weights, self.inv_duration))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.steps - self.next;
        (left, Some(left))
    }
}

impl<T: Real, const D: usize, const B: usize, const W: usize> ExactSizeIterator
    for Steps<'_, T, D, B, W>
{
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same trajectory through the const-generic ProMP and the slice one, bit for bit.
    fn same_bits<T: Real + core::fmt::Debug>(centres: [T; 4], width: T) {
        const D: usize = 3;
        const STEPS: usize = 9;
        let weights: [T; 12] = core::array::from_fn(|i| T::from_f64((i as f64 * 0.37).sin()));
        let duration = T::from_f64(1.5);
        let fixed =
            ProMp::<T, D, 4, 12>::new(Basis::new(centres, width).unwrap(), Some(duration)).unwrap();
        let (mut q, mut qd) = ([[T::ZERO; D]; STEPS], [[T::ZERO; D]; STEPS]);
        fixed.trajectory(&weights, None, &mut q, &mut qd).unwrap();
        let view = ProMpRef::new(&centres, width, duration).unwrap();
        let (mut q2, mut qd2, mut scratch) =
            ([T::ZERO; D * STEPS], [T::ZERO; D * STEPS], [T::ZERO; 8]);
        view.trajectory(&weights, &mut scratch, &mut q2, &mut qd2).unwrap();
        assert_eq!(q.as_flattened(), &q2[..]);
        assert_eq!(qd.as_flattened(), &qd2[..]);
        let (mut q3, mut qd3) = ([T::ZERO; D], [T::ZERO; D]);
        view.state(phase_of_step(5, STEPS), &weights, &mut scratch, &mut q3, &mut qd3).unwrap();
        assert_eq!((q3, qd3), (q[5], qd[5]));
    }

    #[test]
    fn the_slice_promp_plays_the_bits_of_the_fixed_one() {
        // Evenly spaced centres take the recurrence, the others the direct path.
        same_bits::<f32>([-0.05, 0.35, 0.75, 1.15], 0.04);
        same_bits::<f64>([-0.05, 0.35, 0.75, 1.15], 0.04);
        same_bits::<f64>([0.0, 0.1, 0.7, 1.0], 0.02);
    }

    #[test]
    fn the_slice_promp_refuses_mismatched_slices_and_settings() {
        let centres = [0.0, 0.5, 1.0];
        assert!(ProMpRef::new(&centres, 0.05, 0.0).is_err());
        assert!(ProMpRef::new(&centres, f64::NAN, 1.0).is_err());
        assert!(ProMpRef::<f64>::new(&[], 0.05, 1.0).is_err());
        let p = ProMpRef::new(&centres, 0.05, 1.0).unwrap();
        let (mut q, mut qd, mut s) = ([0.0; 4], [0.0; 4], [0.0; 6]);
        let mismatch = |r: Result<(), InputError>| {
            assert!(matches!(r, Err(InputError::LengthMismatch { .. })), "{r:?}")
        };
        mismatch(p.trajectory(&[0.0; 5], &mut s, &mut q, &mut qd));
        mismatch(p.trajectory(&[0.0; 6], &mut s, &mut q, &mut qd[..2]));
        mismatch(p.trajectory(&[0.0; 6], &mut s, &mut q[..3], &mut qd[..3]));
        mismatch(p.trajectory(&[0.0; 6], &mut s[..5], &mut q, &mut qd));
        let r = p.trajectory(&[f64::MAX, 0.0, 0.0, 0.0, 0.0, 0.0], &mut s, &mut q, &mut qd);
        assert_eq!(r, Err(InputError::Overflow));
        assert_eq!(p.trajectory(&[1.0; 6], &mut s, &mut q, &mut qd), Ok(()));
        let (mut q1, mut qd1) = ([0.0; 2], [0.0; 2]);
        mismatch(p.state(0.5, &[0.0; 5], &mut s, &mut q1, &mut qd1));
        mismatch(p.state(0.5, &[0.0; 6], &mut s, &mut q1, &mut qd1[..1]));
        assert_eq!(
            p.state(f64::NAN, &[0.0; 6], &mut s, &mut q1, &mut qd1),
            Err(InputError::NonFinitePhase)
        );
        assert!(q.iter().all(|&v| (v - 1.0).abs() < 1e-12) && qd.iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn control_steps_round_half_away_from_zero_and_never_vanish() {
        assert_eq!(steps_at_rate(2.0, 50.0), 101);
        assert_eq!(steps_at_rate(0.01, 50.0), 2);
        assert_eq!(steps_at_rate(0.009, 50.0), 1);
        assert_eq!(steps_at_rate(f64::NAN, 50.0), 1);
        assert_eq!(steps_at_rate(-1.0, 50.0), 1);
        assert_eq!(steps_at_rate(1e300, 1e300), usize::MAX);
        assert_eq!(phase_of_step::<f64>(3, 7), 0.5);
        assert_eq!(phase_of_step::<f32>(0, 1), 0.0);
    }
}
