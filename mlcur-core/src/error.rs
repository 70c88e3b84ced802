//! Typed errors. Small `Copy` enums without strings, so firmware can match on them and log a code.

use core::fmt;

use crate::dims::{Dimension, ModelKind};
use crate::real::ScalarType;

/// Which part of a [`crate::Chain`] description is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ChainPart {
    /// The base pose.
    Base,
    /// The fixed pose of joint `j` (0-based).
    Joint(usize),
    /// Solid `s`: a value not finite, a frame past the last joint, a negative radius, or box
    /// edges that are not mutually orthogonal.
    Solid(usize),
    /// The tool point.
    Tool,
}

/// A part of a model, named in errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Field {
    /// The categorical prior p(o).
    Prior,
    /// The per-dimension training range of the context.
    ContextBounds,
    /// Mean of a context Gaussian p(c|o).
    ContextMean,
    /// Cholesky factor of the precision of a context Gaussian.
    ContextPrecision,
    /// Softmax gating weights g_o (slopes, then bias).
    GatingWeights,
    /// Expert matrix A_o (slopes and bias).
    ExpertMean,
    /// Cholesky factor of an expert covariance.
    ExpertCovariance,
    /// Half the log-determinant of an expert covariance, 1/2 ln |S_o| (format version 2, files
    /// without covariance): what the highest-peak rule needs of the covariance.
    ExpertLogDet,
    /// ProMP basis width (variance in phase units).
    BasisWidth,
    /// ProMP basis centres.
    BasisCentres,
    /// ProMP movement duration.
    Duration,
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Field::Prior => "prior p(o)",
            Field::ContextBounds => "context bounds",
            Field::ContextMean => "context mean",
            Field::ContextPrecision => "context precision Cholesky factor",
            Field::GatingWeights => "softmax gating weights",
            Field::ExpertMean => "expert matrix",
            Field::ExpertCovariance => "expert covariance Cholesky factor",
            Field::ExpertLogDet => "expert half log-determinant",
            Field::BasisWidth => "basis width",
            Field::BasisCentres => "basis centres",
            Field::Duration => "duration",
        })
    }
}

/// A model value that breaks an invariant. Raised by the decoder and, for the same rules, by the
/// encoder: no file that the decoder would reject can be written.
///
/// ```
/// use mlcur_core::{Basis, ModelError};
///
/// let err = Basis::<f64, 3>::new([0.0, 0.5, 1.0], 0.0).unwrap_err(); // a width of zero
/// assert!(matches!(err, ModelError::InvalidSetting { .. }));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum ModelError {
    /// A NaN or infinity.
    NonFinite {
        /// Where.
        field: Field,
        /// Component index (0 for fields without components).
        component: usize,
        /// Index of the value inside the field, in file order.
        index: usize,
    },
    /// A prior probability that is not strictly positive.
    PriorNotPositive {
        /// Component index.
        component: usize,
    },
    /// Prior probabilities that do not sum to 1 (within the scalar's tolerance).
    PriorNotNormalised {
        /// The sum found.
        sum: f64,
    },
    /// A Cholesky factor with a diagonal entry that is not strictly positive.
    NonPositiveDiagonal {
        /// Which factor.
        field: Field,
        /// Component index.
        component: usize,
        /// Row of the diagonal entry.
        row: usize,
    },
    /// Context bounds with lower > upper.
    InvalidBounds {
        /// Context dimension.
        dim: usize,
    },
    /// A setting outside its domain (basis width <= 0, duration <= 0).
    InvalidSetting {
        /// Which setting.
        field: Field,
    },
    /// A setting whose derived quantities overflow the scalar type: a basis width so small
    /// that 1 / (2 h) is not a normal number, centres too far out for the width, or a duration
    /// whose inverse times the basis slope is not finite.
    Unevaluable {
        /// Which setting.
        field: Field,
    },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ModelError::NonFinite { field, component, index } => {
                write!(f, "non-finite value in {field} of component {component} at index {index}")
            }
            ModelError::PriorNotPositive { component } => {
                write!(f, "prior of component {component} is not strictly positive")
            }
            ModelError::PriorNotNormalised { sum } => {
                write!(f, "prior probabilities sum to {sum}, not 1")
            }
            ModelError::NonPositiveDiagonal { field, component, row } => {
                write!(
                    f,
                    "{field} of component {component} has a non-positive diagonal at row {row}"
                )
            }
            ModelError::InvalidBounds { dim } => {
                write!(f, "context bounds of dimension {dim} have lower > upper")
            }
            ModelError::InvalidSetting { field } => write!(f, "{field} must be finite and > 0"),
            ModelError::Unevaluable { field } => write!(
                f,
                "{field} cannot be evaluated in this scalar type (a derived quantity such as \
                 1 / (2 width), the centres' exponent or 1 / duration overflows)"
            ),
        }
    }
}

impl core::error::Error for ModelError {}

/// Why a model file was rejected. Each check has its own variant; decoding never panics.
///
/// ```
/// use mlcur_core::{DecodeError, ProMpModel};
///
/// let mut file = include_bytes!("../../models/golden-promp-f32.mlcur").to_vec();
/// let last = file.len() - 1;
/// file[last] ^= 1; // one flipped bit
/// let mut model = ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed();
/// let err = model.decode_into(&file).unwrap_err();
/// assert!(matches!(err, DecodeError::ChecksumMismatch { .. }));
/// assert_eq!(model, ProMpModel::zeroed()); // nothing was stored
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DecodeError {
    /// The input ends before the header or the payload announced by the header.
    Truncated {
        /// Bytes the file needs.
        needed: usize,
        /// Bytes given.
        available: usize,
    },
    /// The file does not start with the model file magic bytes.
    BadMagic,
    /// The file has a format version this decoder does not read.
    VersionMismatch {
        /// Newest version this decoder reads (it reads every version from 1 up to it).
        expected: u16,
        /// Version in the file.
        found: u16,
    },
    /// The scalar tag is not one this format defines.
    UnknownScalarType {
        /// The tag byte.
        found: u8,
    },
    /// The file's scalar type is not the one the model was instantiated with.
    ScalarMismatch {
        /// The model's scalar type.
        expected: ScalarType,
        /// The file's scalar type.
        found: ScalarType,
    },
    /// The model kind byte is not one this format defines.
    UnknownKind {
        /// The kind byte.
        found: u8,
    },
    /// A vector model was read as a ProMP model or the other way round.
    KindMismatch {
        /// The kind being decoded.
        expected: ModelKind,
        /// The kind in the file.
        found: ModelKind,
    },
    /// A dimension differs from the const generics of the model being decoded into.
    DimensionMismatch {
        /// Which dimension.
        dimension: Dimension,
        /// Value of the const generic.
        expected: usize,
        /// Value in the file.
        found: usize,
    },
    /// The gating byte is not one this format defines.
    UnknownGating {
        /// The gating byte.
        found: u8,
    },
    /// The header's dimensions describe no valid model (K = 0, W = 0, S not 0 or W, W != D B,
    /// or a size that overflows).
    InvalidDimensions,
    /// Reserved header bytes, or flag bits the file's version does not define, are not zero.
    ReservedNotZero,
    /// The payload length in the header does not match the dimensions.
    PayloadLength {
        /// Length implied by the dimensions.
        expected: usize,
        /// Length in the header.
        found: usize,
    },
    /// Bytes follow the checksum.
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// The CRC-32 over header and payload does not match: the file is corrupted.
    ChecksumMismatch {
        /// Checksum stored in the file.
        stored: u32,
        /// Checksum computed over the bytes.
        computed: u32,
    },
    /// The payload is not valid postcard for this layout.
    MalformedPayload,
    /// A value breaks a model invariant.
    Invalid(ModelError),
}

impl From<ModelError> for DecodeError {
    fn from(e: ModelError) -> Self {
        DecodeError::Invalid(e)
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DecodeError::Truncated { needed, available } => {
                write!(f, "model file truncated: needs {needed} bytes, got {available}")
            }
            DecodeError::BadMagic => f.write_str("not an mlcur model file (bad magic bytes)"),
            DecodeError::VersionMismatch { expected, found } => {
                write!(f, "model format version {found}, this build reads versions 1 to {expected}")
            }
            DecodeError::UnknownScalarType { found } => {
                write!(f, "unknown scalar type tag {found}")
            }
            DecodeError::ScalarMismatch { expected, found } => {
                write!(f, "model file holds {found} values, expected {expected}")
            }
            DecodeError::UnknownKind { found } => write!(f, "unknown model kind {found}"),
            DecodeError::KindMismatch { expected, found } => {
                write!(f, "model file is a {found} model, expected a {expected} model")
            }
            DecodeError::DimensionMismatch { dimension, expected, found } => {
                write!(f, "model file has {dimension} = {found}, expected {expected}")
            }
            DecodeError::UnknownGating { found } => write!(f, "unknown gating kind {found}"),
            DecodeError::InvalidDimensions => {
                f.write_str("header dimensions describe no valid model")
            }
            DecodeError::ReservedNotZero => {
                f.write_str("reserved header bytes or undefined flag bits are not zero")
            }
            DecodeError::PayloadLength { expected, found } => {
                write!(f, "payload length {found} does not match the dimensions ({expected})")
            }
            DecodeError::TrailingBytes { count } => {
                write!(f, "{count} unexpected bytes after the checksum")
            }
            DecodeError::ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): file corrupted"
            ),
            DecodeError::MalformedPayload => f.write_str("malformed payload"),
            DecodeError::Invalid(e) => write!(f, "invalid model: {e}"),
        }
    }
}

impl core::error::Error for DecodeError {}

/// Why a model could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall {
        /// Bytes the file needs.
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// The dimensions are not a valid model shape (K = 0, W = 0, S not 0 or W, W != D * B, ...).
    InvalidDimensions,
    /// A value breaks a model invariant.
    Invalid(ModelError),
}

impl From<ModelError> for EncodeError {
    fn from(e: ModelError) -> Self {
        EncodeError::Invalid(e)
    }
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferTooSmall { needed, available } => {
                write!(f, "output buffer too small: needs {needed} bytes, has {available}")
            }
            EncodeError::InvalidDimensions => f.write_str("invalid model dimensions"),
            EncodeError::Invalid(e) => write!(f, "cannot encode an invalid model: {e}"),
        }
    }
}

impl core::error::Error for EncodeError {}

/// A run-time input the model cannot evaluate. Inputs are checked; a valid input never gives NaN.
///
/// ```
/// use mlcur_core::{InputError, ProMpModel};
///
/// let mut model = ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed();
/// model.decode_into(include_bytes!("../../models/golden-promp-f32.mlcur"))?;
/// let mut weights = [0.0f32; 8];
/// let err = model.weights(&[f32::NAN, 0.0], &mut weights).unwrap_err();
/// assert_eq!(err, InputError::NonFiniteContext { index: 0 });
/// # Ok::<(), mlcur_core::DecodeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum InputError {
    /// A context entry is NaN or infinite.
    NonFiniteContext {
        /// Context dimension.
        index: usize,
    },
    /// The context is so far from the model that no likelihood, or no expert mean, is
    /// representable in the scalar type.
    ContextOutOfRange,
    /// The phase is NaN or infinite (finite phases outside [0, 1] are clamped).
    NonFinitePhase,
    /// The movement duration is not finite and > 0.
    InvalidDuration,
    /// The model file stores no duration and none was given.
    DurationUnknown,
    /// Output slices of different lengths, or a slice of the wrong length.
    LengthMismatch {
        /// Length required.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// The uniform number for sampling is NaN or infinite (finite values are clamped to [0, 1)).
    NonFiniteUniform,
    /// A standard-normal number for sampling is NaN or infinite.
    NonFiniteNoise {
        /// Index of the number.
        index: usize,
    },
    /// A component index >= K.
    ComponentOutOfRange {
        /// Index given.
        component: usize,
        /// Number of components.
        count: usize,
    },
    /// [`Rule::HighestPeak`](crate::Rule::HighestPeak) on a model that knows no 1/2 ln |S_o|:
    /// its file stores neither covariances nor log-determinants.
    LogDetUnknown,
    /// No component's trajectory passes the check (the joint limits, or the caller's) at this
    /// context.
    NoComponentPasses,
    /// A joint position given to [`crate::Chain`] is NaN, infinite or beyond 10,000 rad.
    InvalidPosition {
        /// The first such joint.
        joint: usize,
    },
    /// Weights that are not finite, or weights (or a duration) that would make a position or
    /// velocity overflow the scalar type.
    Overflow,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            InputError::NonFiniteContext { index } => {
                write!(f, "context entry {index} is not finite")
            }
            InputError::ContextOutOfRange => {
                f.write_str("context too far from every component to evaluate")
            }
            InputError::NonFinitePhase => f.write_str("phase is not finite"),
            InputError::InvalidDuration => f.write_str("duration must be finite and > 0"),
            InputError::DurationUnknown => f.write_str("model stores no duration; pass one"),
            InputError::LengthMismatch { expected, found } => {
                write!(f, "slice length {found}, expected {expected}")
            }
            InputError::NonFiniteUniform => f.write_str("uniform sample is not finite"),
            InputError::NonFiniteNoise { index } => {
                write!(f, "standard-normal sample {index} is not finite")
            }
            InputError::ComponentOutOfRange { component, count } => {
                write!(f, "component {component} out of range (model has {count})")
            }
            InputError::LogDetUnknown => f.write_str(
                "the highest-peak rule needs the experts' log-determinants, which this model \
                 file does not store (export it with covariances or log-determinants)",
            ),
            InputError::NoComponentPasses => f.write_str(
                "no component's trajectory passes the check (the joint limits, or the caller's) at \
                 this context; do not start the movement",
            ),
            InputError::InvalidPosition { joint } => {
                write!(f, "joint position {joint} is not finite or beyond 10,000 rad")
            }
            InputError::Overflow => f.write_str(
                "the weights are not finite, or too large for this basis and duration: a position \
                 or velocity would overflow",
            ),
        }
    }
}

impl core::error::Error for InputError {}

/// A robot or world description the collision check cannot use: found once, when the controller
/// builds its [`crate::Chain`] and obstacles, never during a movement.
///
/// ```
/// use mlcur_core::{Cylinder, GeometryError};
///
/// assert_eq!(Cylinder::new(0.5, f64::NAN, 0.02, 0.0, 0.4), Err(GeometryError::InvalidObstacle));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum GeometryError {
    /// A [`crate::Chain`] description with an invalid part.
    InvalidChain {
        /// The first invalid part.
        part: ChainPart,
    },
    /// An obstacle with a value that is not finite, a negative radius or `bottom > top`.
    InvalidObstacle,
}

impl fmt::Display for GeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            GeometryError::InvalidChain { part } => match part {
                ChainPart::Base => f.write_str("chain base: not a finite rotation and translation"),
                ChainPart::Joint(j) => {
                    write!(f, "chain joint {j}: not a finite rotation and translation")
                }
                ChainPart::Solid(s) => write!(
                    f,
                    "chain solid {s}: values must be finite, the frame at most the joint count, \
                     the radius >= 0 and the box edges orthogonal"
                ),
                ChainPart::Tool => f.write_str(
                    "chain tool: the point must be finite and its frame at most the joint count",
                ),
            },
            GeometryError::InvalidObstacle => {
                f.write_str("obstacle: values must be finite, with radius >= 0 and bottom <= top")
            }
        }
    }
}

impl core::error::Error for GeometryError {}

/// Joint limits a controller cannot check against, found when it builds its
/// [`crate::JointLimits`].
///
/// ```
/// use mlcur_core::{JointLimits, LimitsError};
///
/// let err = JointLimits::new([0.0, 1.0], [1.0, 0.5], [1.0, 1.0]).unwrap_err(); // joint 1: lower > upper
/// assert!(matches!(err, LimitsError::InvalidLimits { .. }));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum LimitsError {
    /// Joint limits with a bound that is not finite, `lower > upper`, or a speed bound <= 0.
    InvalidLimits {
        /// The first joint whose bounds are invalid.
        joint: usize,
    },
}

impl fmt::Display for LimitsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LimitsError::InvalidLimits { joint } => write!(
                f,
                "joint {joint}: limits must be finite, with lower <= upper and a speed bound > 0"
            ),
        }
    }
}

impl core::error::Error for LimitsError {}
