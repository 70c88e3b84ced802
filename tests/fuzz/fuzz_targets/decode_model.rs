//! Whole files, as they come: the core's decoders must reject or accept, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_core::{Mixture, ProMpModel, read_header};

fuzz_target!(|data: &[u8]| {
    let _ = read_header(data);
    let mut promp = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed());
    let _ = promp.decode_into(data);
    let mut vector = Box::new(Mixture::<f64, 2, 3, 4, 5, 5>::zeroed());
    let _ = vector.decode_into(data);
});
