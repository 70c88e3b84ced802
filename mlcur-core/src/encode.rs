//! Encoding a model into a caller-owned buffer. Lives in the core so the trainer and the firmware
//! share one definition of the format.

use serde::Serialize;

use crate::error::{EncodeError, Field};
use crate::format::{self, CHECKSUM_LEN, CRC, HEADER_LEN, Validator, for_each_slot};
use crate::real::Real;
use crate::source::{ModelSource, value_of};

/// Size in bytes of the file [`encode`] writes for `src` with scalar type `T`.
///
/// # Errors
///
/// [`EncodeError`] when the source's dimensions are invalid or its size overflows `usize`.
pub fn encoded_len<T: Real>(src: &impl ModelSource) -> Result<usize, EncodeError> {
    let dims = src.dims();
    if !dims.is_valid() {
        return Err(EncodeError::InvalidDimensions);
    }
    let has_duration = dims.kind == crate::dims::ModelKind::ProMp && src.duration().is_some();
    dims.file_len(T::TYPE, has_duration).ok_or(EncodeError::InvalidDimensions)
}

/// Encodes `src` as a model file with scalar type `T` into `out`; returns the bytes written.
///
/// Every value is rounded to `T` and checked by the same rules the decoder applies, so a file this
/// writes always decodes. On error the contents of `out` are unspecified.
///
/// # Errors
///
/// [`EncodeError`] when the dimensions are invalid, `out` is shorter than [`encoded_len`], or a
/// value is not finite or not representable in `T`; `out` may then hold a partial file and must not
/// be used.
pub fn encode<T: Real>(src: &impl ModelSource, out: &mut [u8]) -> Result<usize, EncodeError> {
    let dims = src.dims();
    let total = encoded_len::<T>(src)?;
    if out.len() < total {
        return Err(EncodeError::BufferTooSmall { needed: total, available: out.len() });
    }
    let payload_len = total - HEADER_LEN - CHECKSUM_LEN;
    let payload_u32 = u32::try_from(payload_len).map_err(|_| EncodeError::InvalidDimensions)?;
    let has_duration = total != dims.file_len(T::TYPE, false).unwrap_or(0);

    let (header, rest) = out.split_at_mut(HEADER_LEN);
    let mut ser = postcard::Serializer {
        output: postcard::ser_flavors::Slice::new(&mut rest[..payload_len]),
    };
    let mut validator = Validator::<T>::new(&dims);
    let written = for_each_slot(&dims, |slot| {
        let value = T::from_f64(value_of(src, &slot));
        let result = if slot.field == Field::Duration {
            let duration = if has_duration {
                validator.check(&slot, value)?;
                Some(value)
            } else {
                None
            };
            duration.serialize(&mut ser)
        } else {
            validator.check(&slot, value)?;
            value.serialize(&mut ser)
        };
        // The buffer was sized from the same layout, so postcard cannot run out of space.
        result.map_err(|_| EncodeError::BufferTooSmall { needed: total, available: total })
    });
    written?;
    validator.finish().map_err(EncodeError::from)?;

    let header: &mut [u8; HEADER_LEN] =
        header.try_into().map_err(|_| EncodeError::InvalidDimensions)?;
    format::write_header(header, T::TYPE, &dims, payload_u32);
    let crc = CRC.checksum(&out[..HEADER_LEN + payload_len]);
    out[HEADER_LEN + payload_len..total].copy_from_slice(&crc.to_le_bytes());
    Ok(total)
}
