//! Normalised Gaussian radial basis functions over the phase z in [0, 1]: the one definition used
//! by the trainer (to project demonstrations) and by the firmware (to play them back).
//!
//! b_i(z) = exp(-(z - c_i)^2 / (2 h)),  phi_i(z) = b_i(z) / sum_j b_j(z)
//!
//! with centres c_i and one shared width h (a variance, in phase units). Values are computed
//! relative to the nearest centre (its b is 1), so the normalisation never divides by zero,
//! however narrow the basis or far the phase.
//!
//! Evenly spaced centres (the usual layout) take a fast path with two `exp` per evaluation
//! instead of B: with spacing `step`, consecutive exponent differences fall by the constant
//! 2 step^2 / (2 h), so each value is the previous one times a ratio that is itself updated by a
//! constant factor. Both paths agree to a few ulp; trainer and firmware run the same one.

use crate::error::{Field, InputError, ModelError};
use crate::real::Real;

/// Centres spread evenly over [-margin, 1 + margin] (`margin` > 0 puts the first and last centres
/// a little outside [0, 1], as common ProMP libraries do, so the ends of the movement are not
/// represented by a single half basis). One centre sits at 0.5.
pub fn uniform_centres<T: Real>(margin: T, centres: &mut [T]) {
    let n = centres.len();
    if n <= 1 {
        if let Some(c) = centres.first_mut() {
            *c = T::HALF;
        }
        return;
    }
    let span = T::ONE + margin + margin;
    let last = T::from_usize(n - 1);
    for (i, c) in centres.iter_mut().enumerate() {
        *c = -margin + span * T::from_usize(i) / last;
    }
}

/// Width h = (centre spacing)^2 / factor for `count` uniform centres with `margin`: the
/// "bandwidth factor" convention of common ProMP libraries (factor 2 to 3 gives smooth overlap).
pub fn width_from_spacing<T: Real>(count: usize, margin: T, factor: T) -> T {
    let spacing =
        if count > 1 { (T::ONE + margin + margin) / T::from_usize(count - 1) } else { T::ONE };
    spacing * spacing / factor
}

/// Checks basis settings: width finite and > 0, centres finite, and what evaluation derives
/// from them finite (a normal exponent scale, centres near enough for the width).
///
/// # Errors
///
/// [`ModelError::InvalidSetting`] for a width that is not finite and > 0,
/// [`ModelError::NonFinite`] naming the first centre that is not finite,
/// [`ModelError::Unevaluable`] when the width is too small for the centres' range.
pub fn check_settings<T: Real>(centres: &[T], width: T) -> Result<(), ModelError> {
    if !(width.is_finite() && width > T::ZERO) {
        return Err(ModelError::InvalidSetting { field: Field::BasisWidth });
    }
    for (index, c) in centres.iter().enumerate() {
        if !c.is_finite() {
            return Err(ModelError::NonFinite { field: Field::BasisCentres, component: 0, index });
        }
    }
    check_derived(centres, width).map(|_| ())
}

/// What evaluation derives from a basis, checked finite in its own scalar type, so that every
/// phase in [0, 1] gives finite values and derivatives: the exponent scale 1 / (2 h) (a normal
/// number), the largest exponent (max |c_i| + 1)^2 / (2 h), and the slope bound `4 (max |c_i|
/// + 1) / (2 h)`, twice the largest |d phi_i / dz| / phi_i. Returns the slope bound.
// One copy in flash: the decoder, `Basis::new` and `derive` share it.
#[inline(never)]
pub(crate) fn check_derived<T: Real>(centres: &[T], width: T) -> Result<T, ModelError> {
    let scale = exponent_scale(width);
    if !(width >= T::MIN_POSITIVE && scale.is_finite() && scale >= T::MIN_POSITIVE) {
        return Err(ModelError::Unevaluable { field: Field::BasisWidth });
    }
    let mut reach = T::ZERO;
    for &c in centres {
        if c.abs() > reach {
            reach = c.abs();
        }
    }
    let reach = reach + T::ONE;
    let exponent = reach * reach * scale;
    let slope = T::from_usize(4) * reach * scale;
    if !(exponent.is_finite() && slope.is_finite()) {
        return Err(ModelError::Unevaluable { field: Field::BasisCentres });
    }
    Ok(slope)
}

/// `1 / (2 h)`, the factor in the exponent.
#[inline]
pub(crate) fn exponent_scale<T: Real>(width: T) -> T {
    T::HALF / width
}

/// Even spacing of the centres, when they have it: first centre, step, and the constant factor
/// exp(-2 scale step^2) by which consecutive value ratios shrink.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Spacing<T> {
    first: T,
    step: T,
    decay: T,
}

/// Detects evenly spaced, increasing centres (to a few ulp), at least two of them.
pub(crate) fn detect_spacing<T: Real>(centres: &[T], scale: T) -> Option<Spacing<T>> {
    let n = centres.len();
    let (&first, &last) = (centres.first()?, centres.last()?);
    let finite = first.is_finite() && last.is_finite() && scale.is_finite();
    if n < 2 || !finite || last <= first || scale <= T::ZERO {
        return None;
    }
    let step = (last - first) / T::from_usize(n - 1);
    let tolerance = T::from_usize(16) * T::EPSILON;
    for (i, &c) in centres.iter().enumerate() {
        let ideal = first + step * T::from_usize(i);
        let magnitude = T::ONE + ideal.abs();
        if (c - ideal).abs() > tolerance * magnitude {
            return None;
        }
    }
    let decay = (-(scale + scale) * step * step).exp();
    Some(Spacing { first, step, decay })
}

/// Basis values at phase `z` into `values` (same length as `centres`), and the derivatives
/// d phi_i / dz into `derivatives` when given. `z` is used as given (callers clamp).
///
/// Slices of mismatched lengths are an error; the const-generic [`Basis`] cannot mismatch.
///
/// # Errors
///
/// [`ModelError`] when the centres and the width fail [`check_settings`], or the output slices do
/// not hold one value per centre.
pub fn evaluate<T: Real>(
    centres: &[T],
    width: T,
    z: T,
    values: &mut [T],
    derivatives: Option<&mut [T]>,
) -> Result<(), InputError> {
    let n = centres.len();
    if values.len() != n {
        return Err(InputError::LengthMismatch { expected: n, found: values.len() });
    }
    if let Some(d) = &derivatives
        && d.len() != n
    {
        return Err(InputError::LengthMismatch { expected: n, found: d.len() });
    }
    let scale = exponent_scale(width);
    let spacing = detect_spacing(centres, scale);
    kernel(centres, spacing.as_ref(), scale, z, values, derivatives);
    Ok(())
}

/// Unnormalised values relative to the nearest centre, by the even-spacing recurrence.
#[inline]
fn relative_values_evenly_spaced<T: Real>(s: &Spacing<T>, scale: T, z: T, values: &mut [T]) {
    let n = values.len();
    // Nearest centre; `as` saturates, so no input can index out of range.
    let pos = (z - s.first) / s.step + T::HALF;
    let m = pos.to_index().min(n - 1);
    let offset = z - (s.first + s.step * T::from_usize(m));
    let a = scale * s.step;
    // e_{m+1} - e_m and e_{m-1} - e_m; both <= 0 as m is the nearest centre. Rounding can
    // make one slightly positive halfway between two centres, and with a very narrow basis
    // (a huge) its exp overflows and the recurrence gives NaN (found by fuzzing): clamped.
    let clamp = |e: T| if e > T::ZERO { T::ZERO } else { e };
    let up = clamp(a * (offset + offset - s.step)).exp();
    let down = clamp(-a * (offset + offset + s.step)).exp();
    let (below, rest) = values.split_at_mut(m);
    if let Some((at, above)) = rest.split_first_mut() {
        *at = T::ONE;
        fill_tail(above.iter_mut(), up, s.decay);
    }
    fill_tail(below.iter_mut().rev(), down, s.decay);
}

/// Values below this (relative to the nearest centre's 1) are set to 0: they cannot change a
/// result by more than eps^2, and stopping there keeps the arithmetic out of subnormal numbers
/// (slow on x86, and a needless difference between FPUs).
#[inline]
fn cutoff<T: Real>() -> T {
    T::EPSILON * T::EPSILON
}

/// b_1 = ratio, b_{i+1} = b_i * ratio * decay^i, until the values drop below the cutoff.
#[inline]
fn fill_tail<'a, T: Real + 'a>(values: impl Iterator<Item = &'a mut T>, mut ratio: T, decay: T) {
    let mut b = T::ONE;
    for v in values {
        b *= ratio;
        if b < cutoff() {
            b = T::ZERO;
        }
        *v = b;
        ratio *= decay;
    }
}

/// Unnormalised values relative to the largest, one `exp` each.
#[inline]
fn relative_values_direct<T: Real>(centres: &[T], scale: T, z: T, values: &mut [T]) {
    let mut max = -T::MAX;
    for (v, &c) in values.iter_mut().zip(centres) {
        let d = z - c;
        let e = -(d * d) * scale;
        *v = e;
        if e > max {
            max = e;
        }
    }
    let ln_cutoff = cutoff::<T>().ln();
    for v in values.iter_mut() {
        let e = *v - max;
        *v = if e < ln_cutoff { T::ZERO } else { e.exp() };
    }
}

/// The kernel behind [`evaluate`] and [`Basis`]; the slices have equal lengths (zip and split
/// keep it panic-free anyway).
#[inline]
pub(crate) fn kernel<T: Real>(
    centres: &[T],
    spacing: Option<&Spacing<T>>,
    scale: T,
    z: T,
    values: &mut [T],
    derivatives: Option<&mut [T]>,
) {
    if values.is_empty() {
        return;
    }
    match spacing {
        Some(s) => relative_values_evenly_spaced(s, scale, z, values),
        None => relative_values_direct(centres, scale, z, values),
    }
    let mut sum = T::ZERO;
    for &v in values.iter() {
        sum += v;
    }
    // sum >= 1: the nearest centre contributes exactly 1.
    let inv = T::ONE / sum;
    for v in values.iter_mut() {
        *v *= inv;
    }
    if let Some(derivs) = derivatives {
        // d phi_i/dz = phi_i (e'_i - sum_j phi_j e'_j), with e'_i = 2 scale (c_i - z).
        let two_scale = scale + scale;
        let mut mean = T::ZERO;
        for ((d, &c), &v) in derivs.iter_mut().zip(centres).zip(values.iter()) {
            let de = two_scale * (c - z);
            *d = de;
            mean += v * de;
        }
        for (d, &v) in derivs.iter_mut().zip(values.iter()) {
            *d = v * (*d - mean);
        }
    }
}

/// A basis of `B` normalised Gaussian RBFs with fixed size, for firmware.
///
/// ```
/// use mlcur_core::Basis;
///
/// // Three normalised Gaussians over the phase [0, 1]: at every phase they sum to one.
/// let basis = Basis::<f64, 3>::new([0.0, 0.5, 1.0], 0.05)?;
/// let mut phi = [0.0; 3];
/// basis.values(0.5, &mut phi);
/// assert!(phi[1] > phi[0] && (phi.iter().sum::<f64>() - 1.0).abs() < 1e-12);
/// # Ok::<(), mlcur_core::ModelError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Basis<T, const B: usize> {
    pub(crate) centres: [T; B],
    pub(crate) width: T,
    pub(crate) scale: T,
    /// Twice the largest |d phi_i / dz| / phi_i over phases in [0, 1] (see [`check_derived`]).
    pub(crate) slope: T,
    /// Even spacing of the centres (the fast path), derived from them.
    pub(crate) spacing: Option<Spacing<T>>,
}

impl<T: Real, const B: usize> Basis<T, B> {
    const NON_EMPTY: () = assert!(B > 0, "a basis needs at least one function");

    /// A placeholder basis (width 0 makes every function equal), e.g. the initial value of a
    /// `static` before a model file is decoded into it.
    pub const fn zeroed() -> Self {
        Basis {
            centres: [T::ZERO; B],
            width: T::ZERO,
            scale: T::ZERO,
            slope: T::ZERO,
            spacing: None,
        }
    }

    /// A basis with the given centres and width h (variance in phase units).
    ///
    /// ```
    /// use mlcur_core::Basis;
    /// let basis = Basis::<f32, 3>::new([0.0, 0.5, 1.0], 0.05)?;
    /// let mut phi = [0.0; 3];
    /// basis.values(0.5, &mut phi);
    /// assert!((phi.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    /// # Ok::<(), mlcur_core::ModelError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// [`ModelError`] when [`check_settings`] refuses the centres and the width: a width that is
    /// not finite and > 0, a centre that is not finite, or a width too small for the centres.
    pub fn new(centres: [T; B], width: T) -> Result<Self, ModelError> {
        let () = Self::NON_EMPTY;
        check_settings(&centres, width)?;
        let mut basis = Basis { centres, width, scale: T::ZERO, slope: T::ZERO, spacing: None };
        basis.derive();
        Ok(basis)
    }

    /// `B` centres spread over [-margin, 1 + margin] with width h = spacing^2 / `factor`.
    ///
    /// # Errors
    ///
    /// [`ModelError`] when the margin or the width factor give centres or a width that
    /// [`check_settings`] refuses (not finite, or a width <= 0).
    pub fn uniform(margin: T, factor: T) -> Result<Self, ModelError> {
        let () = Self::NON_EMPTY;
        let mut centres = [T::ZERO; B];
        uniform_centres(margin, &mut centres);
        Self::new(centres, width_from_spacing(B, margin, factor))
    }

    /// Recomputes the derived fields from centres and width.
    pub(crate) fn derive(&mut self) {
        self.scale = exponent_scale(self.width);
        // Checked before any basis is stored; the placeholder's slope stays 0.
        self.slope = check_derived(&self.centres, self.width).unwrap_or(T::ZERO);
        self.spacing = detect_spacing(&self.centres, self.scale);
    }

    /// The centres.
    pub fn centres(&self) -> &[T; B] {
        &self.centres
    }

    /// The width h (variance in phase units).
    pub fn width(&self) -> T {
        self.width
    }

    /// Whether the centres are evenly spaced (two `exp` per evaluation instead of B).
    pub fn is_evenly_spaced(&self) -> bool {
        self.spacing.is_some()
    }

    /// Normalised basis values at phase `z` (used as given; callers clamp).
    #[inline]
    pub fn values(&self, z: T, values: &mut [T; B]) {
        kernel(&self.centres, self.spacing.as_ref(), self.scale, z, values, None);
    }

    /// Normalised basis values and their derivatives with respect to the phase.
    #[inline]
    pub fn values_and_derivatives(&self, z: T, values: &mut [T; B], derivatives: &mut [T; B]) {
        kernel(&self.centres, self.spacing.as_ref(), self.scale, z, values, Some(derivatives));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn direct(centres: &[f64], width: f64, z: f64) -> std::vec::Vec<f64> {
        let mut v = std::vec![0.0; centres.len()];
        kernel(centres, None, exponent_scale(width), z, &mut v, None);
        v
    }

    #[test]
    fn even_spacing_fast_path_agrees_with_direct_exps() {
        for &n in &[2usize, 3, 7, 20, 35] {
            for &width in &[1e-4, 0.002, 0.01, 0.5, 10.0] {
                let mut centres = std::vec![0.0; n];
                uniform_centres(0.1, &mut centres);
                let spacing = detect_spacing(&centres, exponent_scale(width));
                assert!(spacing.is_some());
                for k in 0..=200 {
                    let z = -0.3 + 1.6 * k as f64 / 200.0;
                    let mut fast = std::vec![0.0; n];
                    kernel(&centres, spacing.as_ref(), exponent_scale(width), z, &mut fast, None);
                    let slow = direct(&centres, width, z);
                    for (a, b) in fast.iter().zip(&slow) {
                        assert!((a - b).abs() < 1e-12, "n={n} h={width} z={z}: {a} vs {b}");
                    }
                    assert!((fast.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn uneven_centres_take_the_direct_path() {
        let centres = [0.0, 0.1, 0.5, 1.0];
        assert!(detect_spacing(&centres, 10.0).is_none());
        let mut out = [0.0; 4];
        evaluate(&centres, 0.05, 0.3, &mut out, None).unwrap();
        assert_eq!(out.to_vec(), direct(&centres, 0.05, 0.3));
    }

    #[test]
    fn narrow_basis_far_phase_never_nan() {
        let basis = Basis::<f32, 20>::uniform(0.1, 2.0).unwrap();
        let narrow = Basis::<f32, 20>::new(*basis.centres(), 1e-7).unwrap();
        for z in [-1e30f32, -5.0, 0.0, 0.4999, 1.0, 7.0, 1e30] {
            for b in [&basis, &narrow] {
                let (mut v, mut d) = ([0.0; 20], [0.0; 20]);
                b.values_and_derivatives(z, &mut v, &mut d);
                assert!(v.iter().chain(&d).all(|x| x.is_finite()), "z = {z}");
                assert!((v.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            }
        }
    }

    /// Halfway between two centres of a very narrow basis, rounding made the recurrence's
    /// exponent positive and huge, and the values NaN (found by fuzzing).
    #[test]
    fn narrow_basis_halfway_between_centres_is_finite() {
        let basis = Basis::<f32, 4>::new([-0.1000001, 0.3, 0.7, 1.1], 1.2681066e-21).unwrap();
        assert!(basis.is_evenly_spaced());
        for z in [0.1f32, 0.5, 0.9, 0.3, 0.0, 1.0] {
            let (mut v, mut d) = ([0.0; 4], [0.0; 4]);
            basis.values_and_derivatives(z, &mut v, &mut d);
            assert!(v.iter().chain(&d).all(|x| x.is_finite()), "z = {z}: {v:?} {d:?}");
            assert!((v.iter().sum::<f32>() - 1.0).abs() < 1e-6, "z = {z}: {v:?}");
        }
    }

    #[test]
    fn slice_api_checks_lengths() {
        let mut out = [0.0; 2];
        assert_eq!(
            evaluate(&[0.0, 0.5, 1.0], 0.1, 0.5, &mut out, None),
            Err(InputError::LengthMismatch { expected: 3, found: 2 })
        );
    }
}
