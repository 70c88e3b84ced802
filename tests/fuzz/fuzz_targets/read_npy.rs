//! numpy `.npy` bytes: a typed error or an array, never a panic or a huge allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(a) = mlcur_train::data::npy::read_npy_bytes(data, "fuzz.npy".as_ref(), "x") {
        let _ = a.into_matrix("fuzz.npy".as_ref(), "x");
    }
});
