//! Structure-aware model files: a valid header and a payload of exactly the right length for
//! one of the decoder targets' shapes, whose values `arbitrary` chooses slot by slot (kept,
//! small, tiny, huge, negative or raw bits), with the CRC fixed. Every input reaches the value
//! checks; the properties of `decode_model` are asserted on each.
#![no_main]

use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use mlcur_core::format::{CHECKSUM_LEN, HEADER_LEN, for_each_slot};
use mlcur_core::{Field, ScalarType, read_header};
use mlcur_train::synthetic::{Shape, random_model};

#[derive(Arbitrary, Debug, Clone, Copy)]
enum Value {
    Keep,
    Small(i16),
    Tiny(u8),
    Huge(u8),
    Negate,
    Bits(u64),
}

#[derive(Arbitrary, Debug)]
struct Input {
    vector: bool,
    seed: u8,
    duration: Option<bool>,
    values: Vec<(u16, Value)>,
}

fn apply(old: f64, v: Value) -> f64 {
    match v {
        Value::Keep => old,
        Value::Small(s) => f64::from(s) / 256.0,
        Value::Tiny(e) => 10f64.powi(-i32::from(e % 80)) * 1.5,
        Value::Huge(e) => 10f64.powi(i32::from(e % 80)) * 1.5,
        Value::Negate => -old,
        Value::Bits(b) => f64::from_bits(b),
    }
}

fuzz_target!(|input: Input| {
    // The decoder targets' shapes: ProMP f32 K=3 C=2 D=2 B=4, vector f64 K=2 C=3 W=5 with
    // covariances.
    let (shape, scalar) = if input.vector {
        (
            Shape { components: 2, context: 3, joints: 5, basis: 0, covariance: true },
            ScalarType::F64,
        )
    } else {
        (
            Shape { components: 3, context: 2, joints: 2, basis: 4, covariance: false },
            ScalarType::F32,
        )
    };
    let mut model = random_model(shape, u64::from(input.seed));
    if let (Some(p), Some(keep)) = (model.promp.as_mut(), input.duration) {
        p.duration = keep.then_some(1.5);
    }
    let Ok(mut bytes) = model.to_bytes(scalar) else { return };
    let header = read_header(&bytes).expect("the encoder's header parses");
    // Value offsets in file order.
    let size = scalar.size();
    let mut slots = Vec::new();
    let mut at = HEADER_LEN;
    for_each_slot(&header.dims, |s| {
        if s.field == Field::Duration {
            if header.has_duration {
                slots.push(at + 1);
                at += 1 + size;
            } else {
                at += 1;
            }
        } else {
            slots.push(at);
            at += size;
        }
        Ok::<(), ()>(())
    })
    .unwrap();
    for &(slot, v) in &input.values {
        let at = slots[usize::from(slot) % slots.len()];
        match scalar {
            ScalarType::F32 => {
                let old = f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
                let new = match v {
                    Value::Bits(b) => f32::from_bits(b as u32),
                    _ => apply(f64::from(old), v) as f32,
                };
                bytes[at..at + 4].copy_from_slice(&new.to_le_bytes());
            }
            _ => {
                let old = f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
                bytes[at..at + 8].copy_from_slice(&apply(old, v).to_le_bytes());
            }
        }
    }
    let n = bytes.len() - CHECKSUM_LEN;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
    mlcur_fuzz::check_decoders(&bytes);
});
