//! Decoding model files. Fixed-size models decode in place (constant stack, whatever the model
//! size) in two passes over the payload: the first checks every value, the second stores them, so
//! a rejected file leaves the model it was decoded into untouched. Host tools with run-time sizes
//! read the same payload through [`read`] / [`read_f64`].

use serde::Deserialize;

use crate::dims::Dims;
use crate::error::{DecodeError, Field};
use crate::format::{self, Header, Slot, Validator, for_each_slot};
use crate::real::Real;

/// Checks header, lengths and checksum of a model file; the payload values are not checked.
///
/// # Errors
///
/// [`DecodeError`] when the bytes are too short for a header, the magic or version is unknown, the
/// dimensions are invalid, or the stated length does not match.
pub fn read_header(bytes: &[u8]) -> Result<Header, DecodeError> {
    format::parse(bytes, None).map(|(header, _)| header)
}

/// Streams the payload, calling `f` with each value (the duration slot only when present).
/// `f` is a trait object so the checking and the storing pass share one copy of the layout walk
/// (firmware flash).
fn stream<T: Real>(
    header: &Header,
    payload: &[u8],
    f: &mut dyn FnMut(&Slot, T) -> Result<(), DecodeError>,
) -> Result<(), DecodeError> {
    let mut de = postcard::Deserializer::from_bytes(payload);
    for_each_slot(&header.dims, |slot| {
        if slot.field == Field::Duration {
            let value =
                Option::<T>::deserialize(&mut de).map_err(|_| DecodeError::MalformedPayload)?;
            if value.is_some() != header.has_duration {
                return Err(DecodeError::MalformedPayload);
            }
            match value {
                Some(v) => f(&slot, v),
                None => Ok(()),
            }
        } else {
            let value = T::deserialize(&mut de).map_err(|_| DecodeError::MalformedPayload)?;
            f(&slot, value)
        }
    })?;
    match de.finalize() {
        Ok([]) => Ok(()),
        _ => Err(DecodeError::MalformedPayload),
    }
}

/// Parses, checks every rule, then hands each value to `store`.
pub(crate) fn decode_checked<T: Real>(
    bytes: &[u8],
    typed: Option<&Dims>,
    mut store: impl FnMut(&Slot, T),
) -> Result<Header, DecodeError> {
    let (header, payload) = format::parse(bytes, typed.map(|d| (T::TYPE, d)))?;
    if header.scalar != T::TYPE {
        return Err(DecodeError::ScalarMismatch { expected: T::TYPE, found: header.scalar });
    }
    let mut validator = Validator::<T>::new(&header.dims);
    stream::<T>(&header, payload, &mut |slot, v| {
        validator.check(slot, v).map_err(DecodeError::from)
    })?;
    validator.finish()?;
    stream::<T>(&header, payload, &mut |slot, v| {
        store(slot, v);
        Ok(())
    })?;
    Ok(header)
}

/// Reads a whole model file of scalar type `T` with run-time dimensions: checks it fully (the
/// same checks as the fixed-size decoders), then calls `visit` with every value in file order.
///
/// # Errors
///
/// [`DecodeError`] for any fault of the file: header, length, CRC-32, a non-finite or out-of-range
/// value, a context bound, a Cholesky factor that is not positive; `visit` has seen every value
/// only when this returns `Ok`.
pub fn read<T: Real>(bytes: &[u8], visit: impl FnMut(&Slot, T)) -> Result<Header, DecodeError> {
    decode_checked::<T>(bytes, None, visit)
}

#[cfg(feature = "host")]
/// [`read`] for a file of either scalar type, with values widened to `f64`.
///
/// # Errors
///
/// [`DecodeError`] as [`read`]: any fault of the header, the length, the CRC-32 or the values.
pub fn read_f64(bytes: &[u8], mut visit: impl FnMut(&Slot, f64)) -> Result<Header, DecodeError> {
    match read_header(bytes)?.scalar {
        crate::real::ScalarType::F32 => read::<f32>(bytes, |s, v| visit(s, f64::from(v))),
        crate::real::ScalarType::F64 => read::<f64>(bytes, visit),
    }
}
