//! Host-model files (safetensors with an mlcur header: the MDN and the flow), decoded as
//! `mlcur-train predict` reads them: what decodes re-encodes to a file that decodes to the same
//! bytes again, and predicts (mode and a sample) at its training range's centre without a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_train::nn::HostModel;
use mlcur_train::predict::Choice;

fuzz_target!(|data: &[u8]| {
    mlcur_fuzz::limit_memory();
    let Ok(model) = HostModel::from_bytes(data) else { return };
    let bytes = model.to_bytes().expect("a decoded host model encodes");
    let again = HostModel::from_bytes(&bytes).expect("an encoded host model decodes");
    assert!(again.to_bytes().expect("encodes") == bytes, "the round trip changed the file");
    let d = model.domain();
    let centre: Vec<f64> = d.context_bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    let contexts = faer::Mat::from_fn(2, d.context_dim, |_, j| centre[j]);
    for choice in [Choice::Mode, Choice::Sample { seed: 1 }] {
        if let Ok(p) = model.predict_all(&contexts, choice) {
            assert_eq!(p.weights.ncols(), d.output_dim);
        }
    }
});
