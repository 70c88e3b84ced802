//! CSV tables as the trainer reads contexts, samples and demonstrations.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = mlcur_train::data::csv::parse_table(data, "fuzz.csv".as_ref());
});
