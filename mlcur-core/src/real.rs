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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    /// Sine (radians).
    fn sin(self) -> Self;
    /// Cosine (radians).
    fn cos(self) -> Self;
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
    fn sin(self) -> Self {
        libm::sinf(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cosf(self)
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
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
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
