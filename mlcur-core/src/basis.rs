//! Normalised Gaussian radial basis functions over the phase z in [0, 1]: the one definition used
//! by the trainer (to project demonstrations) and by the firmware (to play them back).
//!
//! b_i(z) = exp(-(z - c_i)^2 / (2 h)),  phi_i(z) = b_i(z) / sum_j b_j(z)
//!
//! with centres c_i and one shared width h (a variance, in phase units). The exponents are shifted by
//! their maximum before `exp`, so the nearest centre has b = 1 and the normalisation never divides
//! by zero, however narrow the basis or far the phase.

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
    let spacing = if count > 1 {
        (T::ONE + margin + margin) / T::from_usize(count - 1)
    } else {
        T::ONE
    };
    spacing * spacing / factor
}

/// Checks basis settings: width finite and > 0, centres finite.
pub fn check_settings<T: Real>(centres: &[T], width: T) -> Result<(), ModelError> {
    if !(width.is_finite() && width > T::ZERO) {
        return Err(ModelError::InvalidSetting {
            field: Field::BasisWidth,
        });
    }
    for (index, c) in centres.iter().enumerate() {
        if !c.is_finite() {
            return Err(ModelError::NonFinite {
                field: Field::BasisCentres,
                component: 0,
                index,
            });
        }
    }
    Ok(())
}

/// `1 / (2 h)`, the factor in the exponent.
#[inline]
pub(crate) fn exponent_scale<T: Real>(width: T) -> T {
    T::HALF / width
}

/// Basis values at phase `z` into `values` (same length as `centres`), and the derivatives
/// d phi_i / dz into `derivatives` when given. `scale` is 1 / (2 h). `z` is used as given.
///
/// Slices of mismatched lengths are an error; the const-generic [`Basis`] cannot mismatch.
pub fn evaluate<T: Real>(
    centres: &[T],
    scale: T,
    z: T,
    values: &mut [T],
    derivatives: Option<&mut [T]>,
) -> Result<(), InputError> {
    let n = centres.len();
    if values.len() != n {
        return Err(InputError::LengthMismatch {
            expected: n,
            found: values.len(),
        });
    }
    if let Some(d) = &derivatives {
        if d.len() != n {
            return Err(InputError::LengthMismatch {
                expected: n,
                found: d.len(),
            });
        }
    }
    evaluate_same_len(centres, scale, z, values, derivatives);
    Ok(())
}

/// The kernel behind [`evaluate`]; the slices have equal lengths (zip keeps it panic-free anyway).
#[inline]
pub(crate) fn evaluate_same_len<T: Real>(
    centres: &[T],
    scale: T,
    z: T,
    values: &mut [T],
    derivatives: Option<&mut [T]>,
) {
    // Exponents, and their maximum (the nearest centre).
    let mut max = -T::MAX;
    for (v, &c) in values.iter_mut().zip(centres) {
        let d = z - c;
        let e = -(d * d) * scale;
        *v = e;
        if e > max {
            max = e;
        }
    }
    let mut sum = T::ZERO;
    for v in values.iter_mut() {
        let b = (*v - max).exp();
        *v = b;
        sum += b;
    }
    // sum >= 1: the maximum contributes exp(0).
    let inv = T::ONE / sum;
    for v in values.iter_mut() {
        *v *= inv;
    }
    if let Some(derivs) = derivatives {
        // d phi_i/dz = phi_i (e'_i - sum_j phi_j e'_j), with e'_i = -2 scale (z - c_i).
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis<T, const B: usize> {
    pub(crate) centres: [T; B],
    pub(crate) width: T,
    pub(crate) scale: T,
}

impl<T: Real, const B: usize> Basis<T, B> {
    const NON_EMPTY: () = assert!(B > 0, "a basis needs at least one function");

    /// An all-zero basis (width 0 means every function is equal). Only a placeholder, e.g. the
    /// initial value of a `static` before a model file is decoded into it.
    pub const fn zeroed() -> Self {
        Basis {
            centres: [T::ZERO; B],
            width: T::ZERO,
            scale: T::ZERO,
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
    pub fn new(centres: [T; B], width: T) -> Result<Self, ModelError> {
        let () = Self::NON_EMPTY;
        check_settings(&centres, width)?;
        Ok(Basis {
            centres,
            width,
            scale: exponent_scale(width),
        })
    }

    /// `B` centres spread over [-margin, 1 + margin] with width h = spacing^2 / `factor`.
    pub fn uniform(margin: T, factor: T) -> Result<Self, ModelError> {
        let () = Self::NON_EMPTY;
        let mut centres = [T::ZERO; B];
        uniform_centres(margin, &mut centres);
        Self::new(centres, width_from_spacing(B, margin, factor))
    }

    /// The centres.
    pub fn centres(&self) -> &[T; B] {
        &self.centres
    }

    /// The width h (variance in phase units).
    pub fn width(&self) -> T {
        self.width
    }

    /// Normalised basis values at phase `z` (used as given; callers clamp).
    #[inline]
    pub fn values(&self, z: T, values: &mut [T; B]) {
        evaluate_same_len(&self.centres, self.scale, z, values, None);
    }

    /// Normalised basis values and their derivatives with respect to the phase.
    #[inline]
    pub fn values_and_derivatives(&self, z: T, values: &mut [T; B], derivatives: &mut [T; B]) {
        evaluate_same_len(&self.centres, self.scale, z, values, Some(derivatives));
    }
}
