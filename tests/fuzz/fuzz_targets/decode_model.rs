//! Whole files, as they come. A rejected decode leaves the model it was decoded into unchanged;
//! an accepted one evaluates to finite numbers at every context and phase tried; encode, decode,
//! encode gives the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = mlcur_core::read_header(data);
    mlcur_fuzz::check_decoders(data);
});
