//! numpy `.npy` bytes: a typed error or an array, never a panic, a hang or an allocation past
//! the memory limit. An array that reads becomes a sample set (first column the context) and
//! a tiny one is fitted.
#![no_main]

use faer::Mat;
use libfuzzer_sys::fuzz_target;
use mlcur_train::SampleSet;

fuzz_target!(|data: &[u8]| {
    mlcur_fuzz::limit_memory();
    let path: &std::path::Path = "fuzz.npy".as_ref();
    let Ok(a) = mlcur_train::data::npy::read_npy_bytes(data, path, "x") else { return };
    let Ok((n, m, v)) = a.into_matrix(path, "x") else { return };
    if m < 2 {
        return;
    }
    let contexts = Mat::from_fn(n, 1, |i, _| v[i * m]);
    let samples = Mat::from_fn(n, m - 1, |i, j| v[i * m + 1 + j]);
    if let Ok(set) = SampleSet::new(contexts, samples, path) {
        mlcur_fuzz::fit_tiny(&set);
    }
});
