//! numpy `.npz` archives: every array in them, read as the trainer reads its inputs.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path: &std::path::Path = "fuzz.npz".as_ref();
    if let Ok(mut npz) = mlcur_train::data::npy::Npz::from_bytes(data.to_vec(), path) {
        for name in npz.names() {
            if let Ok(a) = npz.array(&name) {
                let _ = a.into_matrix(path, &name);
            }
        }
    }
});
