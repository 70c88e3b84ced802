//! The scalar type: `f32` for firmware, `f64` on the host.
//!
//! Every transcendental function goes through `libm`, on the host too, so a model evaluated on a
//! workstation gives bit-identical results to the same model on a Cortex-M4F.

use core::fmt::{Debug, Display};
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use serde::{Deserialize, Serialize};

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// Scalar type tag stored in a model file header.
///
/// ```
/// use mlcur_core::ScalarType;
///
/// assert_eq!(ScalarType::F32.size(), 4);
/// assert_eq!(ScalarType::from_tag(ScalarType::F64.tag()), Some(ScalarType::F64));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ScalarType {
    /// IEEE 754 binary32.
    F32,
    /// IEEE 754 binary64.
    F64,
}

impl ScalarType {
    /// The tag byte written to a model file (the size of the scalar in bytes).
    pub const fn tag(self) -> u8 {
        match self {
            ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// Parses a tag byte; `None` for an unknown tag.
    pub const fn from_tag(tag: u8) -> Option<Self> {
        match tag {
            4 => Some(ScalarType::F32),
            8 => Some(ScalarType::F64),
            _ => None,
        }
    }

    /// Size of one scalar in bytes.
    pub const fn size(self) -> usize {
        self.tag() as usize
    }
}

impl Display for ScalarType {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        })
    }
}

/// Floating-point scalar the core computes in. Implemented for `f32` and `f64` only.
pub trait Real:
    sealed::Sealed
    + nalgebra::Scalar
    + Copy
    + Default
    + PartialOrd
    + Debug
    + Display
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Serialize
    + for<'de> Deserialize<'de>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// 0.5.
    const HALF: Self;
    /// ln(2 pi).
    const LN_2PI: Self;
    /// Largest finite value.
    const MAX: Self;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Smallest positive normal value.
    const MIN_POSITIVE: Self;
    /// The header tag of this type.
    const TYPE: ScalarType;
    /// Allowed |sum(prior) - 1| when a model file is decoded (rounding of K values).
    const PRIOR_TOLERANCE: Self;

    /// e^self.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Sine and cosine (radians).
    fn sin_cos(self) -> (Self, Self);
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// Nearest representable value of an `f64`.
    fn from_f64(x: f64) -> Self;
    /// Exact widening (f32) or identity (f64).
    fn to_f64(self) -> f64;
    /// A count as a scalar.
    fn from_usize(n: usize) -> Self;
    /// Truncation towards zero to an index, saturating (NaN and negatives give 0).
    fn to_index(self) -> usize;
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const LN_2PI: Self = 1.837_877_1;
    const MAX: Self = f32::MAX;
    const EPSILON: Self = f32::EPSILON;
    const MIN_POSITIVE: Self = f32::MIN_POSITIVE;
    const TYPE: ScalarType = ScalarType::F32;
    const PRIOR_TOLERANCE: Self = 1e-4;

    #[inline]
    fn exp(self) -> Self {
        libm::expf(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::logf(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos_f32(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn from_usize(n: usize) -> Self {
        n as f32
    }
    #[inline]
    fn to_index(self) -> usize {
        self as usize
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const LN_2PI: Self = 1.837_877_066_409_345_5;
    const MAX: Self = f64::MAX;
    const EPSILON: Self = f64::EPSILON;
    const MIN_POSITIVE: Self = f64::MIN_POSITIVE;
    const TYPE: ScalarType = ScalarType::F64;
    const PRIOR_TOLERANCE: Self = 1e-9;

    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::log(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        (libm::sin(self), libm::cos(self))
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn from_usize(n: usize) -> Self {
        n as f64
    }
    #[inline]
    fn to_index(self) -> usize {
        self as usize
    }
}

/// Sine and cosine in single precision only. libm's `sinf` and `cosf` evaluate in double
/// precision, which a Cortex-M4F emulates in software (most of the forward kinematics' time and
/// a large share of the flash, docs/design-notes.md); this reduces by pi/2 in three f32 parts (Cody
/// and Waite) and uses Cephes' minimax polynomials on [-pi/4, pi/4]: within 2e-7 of the true
/// values for |x| <= [`MAX_ANGLE`]. Joint angles are a few radians; beyond that, and for NaN,
/// both are NaN (the chain rejects such positions before it gets here).
fn sin_cos_f32(x: f32) -> (f32, f32) {
    if x.is_nan() || x.abs() > MAX_ANGLE as f32 {
        return (f32::NAN, f32::NAN);
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // pi/2 = P1 + P2 + P3, P1 and P2 with trailing zero bits so k * P1 and k * P2 are exact.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    let k = libm::roundf(x * FRAC_2_PI);
    let r = ((x - k * P1) - k * P2) - k * P3;
    let z = r * r;
    let sin = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let cos = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    match (k as i32) & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

/// Largest |angle| (rad) whose sine and cosine the f32 path computes.
pub(crate) const MAX_ANGLE: f64 = 1e4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_precision_sin_cos_is_within_2e7() {
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 5e-5; // [-10, 10]
            let (s, c) = sin_cos_f32(x);
            let (es, ec) = (f64::from(x).sin(), f64::from(x).cos());
            worst = worst.max((f64::from(s) - es).abs()).max((f64::from(c) - ec).abs());
        }
        assert!(worst < 2e-7, "largest error {worst}");
        for x in [1e4f32, -9999.5, 3000.25] {
            let (s, c) = sin_cos_f32(x);
            assert!((f64::from(s) - f64::from(x).sin()).abs() < 1e-3, "{x}");
            assert!((f64::from(c) - f64::from(x).cos()).abs() < 1e-3, "{x}");
        }
        for x in [f32::NAN, 1.0001e4, -1e9, f32::INFINITY] {
            let (s, c) = sin_cos_f32(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
    }
}
