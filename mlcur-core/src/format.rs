//! The model file format, version 2 (specified in `docs/model-format.md`): a fixed 44-byte
//! little-endian header, a postcard payload whose layout is fully determined by the header, and a
//! CRC-32 over everything before it. The payload order is defined once, by [`for_each_slot`], and
//! used by the encoder, the validating decoder and the host-side visitor alike.
//!
//! Version 2 adds one optional per-component value, 1/2 ln |S_o| ([`Field::ExpertLogDet`]),
//! announced by a header flag. A file without it is written as version 1, byte for byte what
//! version-1 readers expect, so firmware that predates the flag keeps reading such files.

use crate::dims::{Dimension, Dims, Gating, ModelKind};
use crate::error::{DecodeError, Field, ModelError};
use crate::real::{Real, ScalarType};
use crate::{basis, promp};

/// First 8 bytes of every model file. The high byte catches 7-bit transfers and the CR LF
/// catches line-ending conversion (the PNG trick).
pub const MAGIC: [u8; 8] = [0x89, b'M', b'L', b'C', b'U', b'R', b'\r', b'\n'];
/// Newest format version this crate writes and reads (it reads every version from 1 up).
pub const VERSION: u16 = 2;
/// Header flag (byte 13, bit 0, version 2): each component stores [`Field::ExpertLogDet`].
const FLAG_EXPERT_LOG_DET: u8 = 1;
/// Header length in bytes.
pub const HEADER_LEN: usize = 44;
/// Checksum length in bytes (after the payload).
pub const CHECKSUM_LEN: usize = 4;

/// CRC-32/ISO-HDLC: the CRC of zlib, PNG and Ethernet, so any tool can check a file.
pub(crate) const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The model file's checksum of `bytes` (CRC-32/ISO-HDLC), for the other files that carry one
/// (the trainer's host models), so the project has one checksum.
pub fn checksum(bytes: &[u8]) -> u32 {
    CRC.checksum(bytes)
}

impl Dims {
    /// Length of the whole file, or `None` on overflow.
    pub fn file_len(&self, scalar: ScalarType, has_duration: bool) -> Option<usize> {
        self.payload_len(scalar, has_duration)?.checked_add(HEADER_LEN + CHECKSUM_LEN)
    }

    /// Compares against the dimensions a decoder was instantiated with (the gating and whether
    /// log-determinants are stored are kept in the model, so either decodes into the same type).
    pub(crate) fn expect(&self, expected: &Dims) -> Result<(), DecodeError> {
        if self.kind != expected.kind {
            return Err(DecodeError::KindMismatch { expected: expected.kind, found: self.kind });
        }
        let pairs = [
            (Dimension::Components, expected.components, self.components),
            (Dimension::Context, expected.context, self.context),
            (Dimension::Output, expected.output, self.output),
            (Dimension::Covariance, expected.covariance, self.covariance),
            (Dimension::Joints, expected.joints, self.joints),
            (Dimension::Basis, expected.basis, self.basis),
        ];
        for (dimension, expected, found) in pairs {
            if expected != found {
                return Err(DecodeError::DimensionMismatch { dimension, expected, found });
            }
        }
        Ok(())
    }
}

/// A parsed and checked header.
///
/// ```
/// use mlcur_core::{ModelKind, ScalarType, read_header};
///
/// let header = read_header(include_bytes!("../../models/golden-promp-f32.mlcur"))?;
/// assert_eq!((header.version, header.scalar), (1, ScalarType::F32));
/// assert_eq!((header.dims.kind, header.dims.components, header.dims.joints), (ModelKind::ProMp, 3, 2));
/// # Ok::<(), mlcur_core::DecodeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Header {
    /// Format version, 1 to [`VERSION`]: 1 when the file uses nothing newer.
    pub version: u16,
    /// Scalar type of every value.
    pub scalar: ScalarType,
    /// Dimensions.
    pub dims: Dims,
    /// Payload length in bytes.
    pub payload_len: usize,
    /// Whether a ProMP model stores its movement duration.
    pub has_duration: bool,
    /// The CRC-32 stored at the end of the file.
    pub checksum: u32,
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Writes a header for `dims` into `out[..HEADER_LEN]`.
#[cfg(feature = "host")]
pub(crate) fn write_header(
    out: &mut [u8; HEADER_LEN],
    scalar: ScalarType,
    dims: &Dims,
    payload_len: u32,
) {
    out.fill(0);
    out[0..8].copy_from_slice(&MAGIC);
    // The lowest version that holds the model, so older readers keep reading what they can.
    let version: u16 = if dims.expert_log_det { 2 } else { 1 };
    out[8..10].copy_from_slice(&version.to_le_bytes());
    out[10] = scalar.tag();
    out[11] = dims.kind.tag();
    out[12] = dims.gating.tag();
    out[13] = if dims.expert_log_det { FLAG_EXPERT_LOG_DET } else { 0 };
    // 14..16 reserved (zero).
    let fields =
        [dims.components, dims.context, dims.output, dims.covariance, dims.joints, dims.basis];
    for (i, v) in fields.iter().enumerate() {
        // `Dims::is_valid` was checked by the caller: every value fits in u32.
        let v = u32::try_from(*v).unwrap_or(u32::MAX);
        out[16 + 4 * i..20 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    out[40..44].copy_from_slice(&payload_len.to_le_bytes());
}

/// Parses and checks the header, the lengths and the checksum of a model file. On success the
/// returned payload slice is exactly the bytes the header announces and passed the CRC.
///
/// `typed` is the scalar type and dimensions a fixed-size decoder needs, checked before the
/// lengths so a good file of another shape is named as such rather than as truncated.
pub(crate) fn parse<'a>(
    bytes: &'a [u8],
    typed: Option<(ScalarType, &Dims)>,
) -> Result<(Header, &'a [u8]), DecodeError> {
    let head = bytes.get(..MAGIC.len().min(bytes.len())).unwrap_or(&[]);
    if head != &MAGIC[..head.len()] {
        return Err(DecodeError::BadMagic);
    }
    if bytes.len() < HEADER_LEN {
        return Err(DecodeError::Truncated { needed: HEADER_LEN, available: bytes.len() });
    }
    let version = u16_at(bytes, 8);
    if !(1..=VERSION).contains(&version) {
        return Err(DecodeError::VersionMismatch { expected: VERSION, found: version });
    }
    let scalar = ScalarType::from_tag(bytes[10])
        .ok_or(DecodeError::UnknownScalarType { found: bytes[10] })?;
    let kind =
        ModelKind::from_tag(bytes[11]).ok_or(DecodeError::UnknownKind { found: bytes[11] })?;
    let gating =
        Gating::from_tag(bytes[12]).ok_or(DecodeError::UnknownGating { found: bytes[12] })?;
    let defined_flags = if version >= 2 { FLAG_EXPERT_LOG_DET } else { 0 };
    if bytes[13] & !defined_flags != 0 || bytes[14..16] != [0; 2] {
        return Err(DecodeError::ReservedNotZero);
    }
    let dim = |i: usize| u32_at(bytes, 16 + 4 * i) as usize;
    let dims = Dims {
        kind,
        gating,
        components: dim(0),
        context: dim(1),
        output: dim(2),
        covariance: dim(3),
        joints: dim(4),
        basis: dim(5),
        expert_log_det: bytes[13] & FLAG_EXPERT_LOG_DET != 0,
    };
    if let Some((expected_scalar, expected_dims)) = typed {
        if scalar != expected_scalar {
            return Err(DecodeError::ScalarMismatch { expected: expected_scalar, found: scalar });
        }
        dims.expect(expected_dims)?;
    }
    if !dims.is_valid() {
        return Err(DecodeError::InvalidDimensions);
    }
    let payload_len = u32_at(bytes, 40) as usize;
    let without = dims.payload_len(scalar, false).ok_or(DecodeError::InvalidDimensions)?;
    let has_duration = if payload_len == without {
        false
    } else if dims.kind == ModelKind::ProMp && dims.payload_len(scalar, true) == Some(payload_len) {
        true
    } else {
        return Err(DecodeError::PayloadLength { expected: without, found: payload_len });
    };
    let total =
        payload_len.checked_add(HEADER_LEN + CHECKSUM_LEN).ok_or(DecodeError::InvalidDimensions)?;
    if bytes.len() < total {
        return Err(DecodeError::Truncated { needed: total, available: bytes.len() });
    }
    if bytes.len() > total {
        return Err(DecodeError::TrailingBytes { count: bytes.len() - total });
    }
    let checksum = u32_at(bytes, HEADER_LEN + payload_len);
    let computed = CRC.checksum(&bytes[..HEADER_LEN + payload_len]);
    if checksum != computed {
        return Err(DecodeError::ChecksumMismatch { stored: checksum, computed });
    }
    let header = Header { version, scalar, dims, payload_len, has_duration, checksum };
    Ok((header, &bytes[HEADER_LEN..HEADER_LEN + payload_len]))
}

/// One value of the payload, in file order.
///
/// ```
/// use mlcur_core::{Field, read};
///
/// // Every value of a file with the slot it fills, after every check passed.
/// let mut centres = 0;
/// read::<f32>(include_bytes!("../../models/golden-promp-f32.mlcur"), |slot, _value| {
///     centres += usize::from(slot.field == Field::BasisCentres);
/// })?;
/// assert_eq!(centres, 4);
/// # Ok::<(), mlcur_core::DecodeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Slot {
    /// Which part of the model.
    pub field: Field,
    /// Component index (0 for fields without components).
    pub component: usize,
    /// Running index of the value inside (field, component).
    pub index: usize,
    /// Row: context dimension, Cholesky row, expert input (C = bias) or basis index.
    pub row: usize,
    /// Column: Cholesky column, expert output, or 0/1 for lower/upper context bound.
    pub col: usize,
}

/// Calls `f` for every payload value in file order. The [`Field::Duration`] slot stands for the
/// optional duration (a postcard `Option`). This is the single definition of the payload layout.
///
/// # Errors
///
/// The first error `f` returns; the walk stops there.
pub fn for_each_slot<E>(dims: &Dims, mut f: impl FnMut(Slot) -> Result<(), E>) -> Result<(), E> {
    let slot = |field, component, index, row, col| Slot { field, component, index, row, col };
    let context_gating = dims.gating == Gating::Context;
    if context_gating {
        for o in 0..dims.components {
            f(slot(Field::Prior, o, 0, 0, 0))?;
        }
    }
    for i in 0..dims.context {
        f(slot(Field::ContextBounds, 0, 2 * i, i, 0))?;
        f(slot(Field::ContextBounds, 0, 2 * i + 1, i, 1))?;
    }
    for o in 0..dims.components {
        if context_gating {
            for i in 0..dims.context {
                f(slot(Field::ContextMean, o, i, i, 0))?;
            }
            let mut index = 0;
            for r in 0..dims.context {
                for c in 0..=r {
                    f(slot(Field::ContextPrecision, o, index, r, c))?;
                    index += 1;
                }
            }
        } else {
            for i in 0..=dims.context {
                f(slot(Field::GatingWeights, o, i, i, 0))?;
            }
        }
        let mut index = 0;
        for j in 0..dims.output {
            for i in 0..=dims.context {
                f(slot(Field::ExpertMean, o, index, i, j))?;
                index += 1;
            }
        }
        let mut index = 0;
        for r in 0..dims.covariance {
            for c in 0..=r {
                f(slot(Field::ExpertCovariance, o, index, r, c))?;
                index += 1;
            }
        }
        if dims.expert_log_det {
            f(slot(Field::ExpertLogDet, o, 0, 0, 0))?;
        }
    }
    if dims.kind == ModelKind::ProMp {
        f(slot(Field::BasisWidth, 0, 0, 0, 0))?;
        for b in 0..dims.basis {
            f(slot(Field::BasisCentres, 0, b, b, 0))?;
        }
        f(slot(Field::Duration, 0, 0, 0, 0))?;
    }
    Ok(())
}

/// The value rules of a model, applied while streaming over the slots (by the encoder before
/// anything is written, by the decoder before anything is stored).
#[derive(Debug)]
pub(crate) struct Validator<T> {
    prior_sum: f64,
    lower: T,
    gating: Gating,
    /// The basis width, and the centre farthest from 0 (the basis' derived quantities are
    /// checked once all of it is known).
    width: T,
    reach: T,
    /// The basis slope bound, once the last centre is in.
    slope: Option<T>,
    basis_left: usize,
}

impl<T: Real> Validator<T> {
    pub(crate) fn new(dims: &Dims) -> Self {
        Validator {
            prior_sum: 0.0,
            lower: T::ZERO,
            gating: dims.gating,
            width: T::ZERO,
            reach: T::ZERO,
            slope: None,
            basis_left: dims.basis,
        }
    }

    pub(crate) fn check(&mut self, slot: &Slot, value: T) -> Result<(), ModelError> {
        let Slot { field, component, index, row, col } = *slot;
        // Every comparison below relies on this check: no NaN gets past it.
        if !value.is_finite() {
            return Err(ModelError::NonFinite { field, component, index });
        }
        match field {
            Field::Prior => {
                if value <= T::ZERO {
                    return Err(ModelError::PriorNotPositive { component });
                }
                self.prior_sum += value.to_f64();
            }
            Field::ContextBounds => {
                if col == 0 {
                    self.lower = value;
                } else if self.lower > value {
                    return Err(ModelError::InvalidBounds { dim: row });
                }
            }
            Field::ContextPrecision | Field::ExpertCovariance => {
                if row == col && value <= T::ZERO {
                    return Err(ModelError::NonPositiveDiagonal { field, component, row });
                }
            }
            Field::BasisWidth | Field::Duration => {
                if value <= T::ZERO {
                    return Err(ModelError::InvalidSetting { field });
                }
                if field == Field::BasisWidth {
                    self.width = value;
                    if self.basis_left == 0 {
                        self.slope = Some(basis::check_derived::<T>(&[], value)?);
                    }
                } else {
                    // The duration follows the whole basis in the layout.
                    let slope = self.slope.unwrap_or(T::ZERO);
                    promp::check_duration_derived(slope, value)?;
                }
            }
            Field::BasisCentres => {
                if value.abs() > self.reach {
                    self.reach = value.abs();
                }
                self.basis_left = self.basis_left.saturating_sub(1);
                if self.basis_left == 0 {
                    self.slope = Some(basis::check_derived(&[self.reach], self.width)?);
                }
            }
            // Any finite 1/2 ln |S_o| is a covariance's: very sharp experts make it very negative.
            Field::ContextMean | Field::ExpertMean | Field::ExpertLogDet | Field::GatingWeights => {
            }
        }
        Ok(())
    }

    pub(crate) fn finish(&self) -> Result<(), ModelError> {
        if self.gating != Gating::Context {
            return Ok(());
        }
        let tolerance = T::PRIOR_TOLERANCE.to_f64();
        if (self.prior_sum - 1.0).abs() > tolerance {
            return Err(ModelError::PriorNotNormalised { sum: self.prior_sum });
        }
        Ok(())
    }
}
