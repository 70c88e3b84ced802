//! CSV tables as the trainer reads contexts, samples and demonstrations (with and without a
//! `file` text column); a table that reads becomes a sample set (first column the context)
//! and a tiny one is fitted.
#![no_main]

use faer::Mat;
use libfuzzer_sys::fuzz_target;
use mlcur_train::SampleSet;
use mlcur_train::data::csv;

fuzz_target!(|data: &[u8]| {
    mlcur_fuzz::limit_memory();
    let path: &std::path::Path = "fuzz.csv".as_ref();
    let _ = csv::parse_table_with(data, path, Some("file"));
    let Ok(t) = csv::parse_table(data, path) else { return };
    let (n, m) = (t.rows(), t.cols);
    if m < 2 {
        return;
    }
    let contexts = Mat::from_fn(n, 1, |i, _| t.data[i * m]);
    let samples = Mat::from_fn(n, m - 1, |i, j| t.data[i * m + 1 + j]);
    if let Ok(set) = SampleSet::new(contexts, samples, path) {
        mlcur_fuzz::fit_tiny(&set);
    }
});
