//! Whole files, as they come: the core's decoders must reject or accept, never panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_core::{JointLimits, Mixture, ProMpModel, Rule, read_header};

fuzz_target!(|data: &[u8]| {
    let _ = read_header(data);
    let mut promp = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed());
    if promp.decode_into(data).is_ok() {
        // Whatever a file that decodes holds, choosing a component must not panic either.
        for context in [[0.0f32, 0.0], [1e30, -1e30], [-3.5, 2.25]] {
            let _ = promp.mixture().choose(&context, Rule::MostLikely);
            let _ = promp.mixture().choose(&context, Rule::HighestPeak);
            let _ = promp.mixture().ranked_by(&context, Rule::HighestPeak);
            // Nor the limits guard, which evaluates every component's trajectory.
            let limits = JointLimits::new([-1.0; 2], [1.0; 2], [2.0; 2]).unwrap();
            let mut w = [0.0f32; 8];
            let _ =
                promp.weights_within_limits(&context, Rule::MostLikely, None, 9, &limits, &mut w);
        }
    }
    let mut vector = Box::new(Mixture::<f64, 2, 3, 4, 5, 5>::zeroed());
    if vector.decode_into(data).is_ok() {
        for context in [[0.0, 0.0, 0.0], [1e300, -1e300, 1.0]] {
            let _ = vector.choose(&context, Rule::HighestPeak);
        }
    }
});
