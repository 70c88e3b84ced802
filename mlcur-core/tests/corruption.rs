//! Every single-bit flip and every truncation of the golden model files (both versions) is rejected with a typed
//! error, and a rejected file leaves the model as it was: a corrupted file can never be accepted.

use std::path::PathBuf;

use mlcur_core::{DecodeError, Mixture, ProMpModel};

fn golden(name: &str) -> Vec<u8> {
    std::fs::read(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models").join(name)).unwrap()
}

/// Runs `decode` on every corruption of `good`; returns how many variants were tried.
fn every_corruption(
    good: &[u8],
    decode: &mut dyn FnMut(&[u8]) -> Result<(), DecodeError>,
) -> usize {
    assert_eq!(decode(good), Ok(()));
    let mut tried = 0;
    let mut bytes = good.to_vec();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            bytes[i] ^= 1 << bit;
            let result = decode(&bytes);
            assert!(result.is_err(), "flipping bit {bit} of byte {i} was accepted");
            bytes[i] ^= 1 << bit;
            tried += 1;
        }
    }
    for len in 0..good.len() {
        assert!(decode(&good[..len]).is_err(), "the first {len} bytes were accepted");
        tried += 1;
    }
    tried
}

/// Decodes the golden file `name` into `fresh`, then every corruption of it into a copy of the
/// result, asserting each is rejected and leaves the copy unchanged.
fn check<M: Clone + PartialEq>(
    name: &str,
    mut fresh: M,
    decode: fn(&mut M, &[u8]) -> Result<(), DecodeError>,
) {
    let good = golden(name);
    decode(&mut fresh, &good).unwrap();
    let reference = fresh.clone();
    let tried = every_corruption(&good, &mut |b| {
        let r = decode(&mut fresh, b);
        // Whatever was rejected, the model still holds the good file's values.
        assert!(r.is_ok() || fresh == reference, "a rejected file changed the model");
        r
    });
    assert_eq!(tried, good.len() * 9);
}

#[test]
fn every_bit_flip_and_truncation_of_the_promp_files_is_rejected() {
    // Version 1, and version 2 with stored log-determinants.
    for name in ["golden-promp-f32.mlcur", "golden-promp-f32-log-det.mlcur"] {
        check(name, Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed()), |m, b| {
            m.decode_into(b)
        });
    }
}

#[test]
fn every_bit_flip_and_truncation_of_the_vector_file_is_rejected() {
    check("golden-vector-f64.mlcur", Box::new(Mixture::<f64, 2, 3, 4, 5, 5>::zeroed()), |m, b| {
        m.decode_into(b)
    });
}
