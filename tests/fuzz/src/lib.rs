//! What the fuzz targets share: the properties every decoded model and every read data set
//! must have, asserted rather than only "no panic".

use mlcur_core::{InputError, Mixture, ProMpModel, Rule};
use mlcur_train::{MixtureModel, SampleSet};

/// The ProMP model shape the decoder targets instantiate.
pub type Promp = ProMpModel<f32, 3, 2, 3, 2, 4, 8, 0>;
/// The vector model shape the decoder targets instantiate.
pub type Vector = Mixture<f64, 2, 3, 4, 5, 5>;

/// Errors a context may get from a valid model; anything else, or an `Ok` holding NaN or
/// infinity, is a defect.
fn allowed(e: InputError) -> bool {
    matches!(e, InputError::ContextOutOfRange | InputError::Overflow | InputError::LogDetUnknown)
}

fn finite<T: mlcur_core::Real>(v: &[T]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The contexts every decoded model is evaluated at: the origin, unit corners, its training
/// range's corners and every component's context mean.
fn contexts<
    T: mlcur_core::Real,
    const K: usize,
    const C: usize,
    const C1: usize,
    const W: usize,
    const S: usize,
>(
    m: &Mixture<T, K, C, C1, W, S>,
) -> Vec<[T; C]> {
    let (lo, hi) = m.context_bounds();
    let mut out = vec![[T::ZERO; C], [T::ONE; C], [-T::ONE; C], *lo, *hi];
    for o in 0..K {
        if let Ok(mean) = m.context_mean(o) {
            out.push(*mean);
        }
    }
    out
}

/// A decoded mixture gives finite numbers or an allowed error, for every rule.
pub fn assert_mixture_finite<
    T: mlcur_core::Real,
    const K: usize,
    const C: usize,
    const C1: usize,
    const W: usize,
    const S: usize,
>(
    m: &Mixture<T, K, C, C1, W, S>,
) {
    for c in contexts(m) {
        let mut g = [T::ZERO; K];
        match m.gating(&c, &mut g) {
            Ok(_) => assert!(finite(&g), "gating not finite at {c:?}"),
            Err(e) => assert!(allowed(e), "gating: {e:?}"),
        }
        for rule in [Rule::MostLikely, Rule::HighestPeak] {
            let mut w = [T::ZERO; W];
            match m.predict_by(&c, rule, &mut w) {
                Ok(_) => assert!(finite(&w), "mean not finite at {c:?}"),
                Err(e) => assert!(allowed(e), "predict: {e:?}"),
            }
        }
        let mut w = [T::ZERO; W];
        match m.sample(&c, T::HALF, &[T::ONE; S], &mut w) {
            Ok(_) => assert!(finite(&w), "sample not finite at {c:?}"),
            Err(e) => assert!(allowed(e), "sample: {e:?}"),
        }
    }
}

/// A decoded ProMP model gives finite gating, means, positions and velocities at every phase.
pub fn assert_promp_finite(m: &Promp) {
    assert_mixture_finite(m.mixture());
    for c in contexts(m.mixture()) {
        let mut w = [0.0f32; 8];
        if m.weights(&c, &mut w).is_err() {
            continue;
        }
        for k in 0..=8 {
            let z = k as f32 / 8.0;
            for duration in [None, Some(1.0)] {
                match m.promp().state(z, &w, duration) {
                    Ok(s) => assert!(
                        finite(&s.position) && finite(&s.velocity),
                        "state not finite at {c:?}, phase {z}: {s:?}"
                    ),
                    Err(e) => {
                        assert!(allowed(e) || e == InputError::DurationUnknown, "state: {e:?}")
                    }
                }
            }
        }
    }
}

/// Encode, decode, encode gives the same bytes (the trainer's model as the encoder's source).
pub fn assert_round_trip(bytes: &[u8]) {
    let Ok(header) = mlcur_core::read_header(bytes) else { return };
    let Ok(first) = MixtureModel::from_bytes(bytes) else { return };
    let once = first.to_bytes(header.scalar).expect("a decoded model encodes");
    let again = MixtureModel::from_bytes(&once).expect("an encoded model decodes");
    let twice = again.to_bytes(header.scalar).expect("it encodes again");
    assert_eq!(once, twice, "encode, decode, encode changed the bytes");
}

/// Decodes `bytes` into models that already hold the golden files: a rejected decode leaves
/// them unchanged, an accepted one evaluates to finite numbers.
pub fn check_decoders(bytes: &[u8]) {
    let mut promp = Box::new(Promp::zeroed());
    promp.decode_into(GOLDEN_PROMP).expect("the golden ProMP file decodes");
    let before = promp.clone();
    match promp.decode_into(bytes) {
        Ok(()) => assert_promp_finite(&promp),
        Err(_) => assert_eq!(*promp, *before, "a rejected decode changed the model"),
    }
    let mut vector = Box::new(Vector::zeroed());
    vector.decode_into(GOLDEN_VECTOR).expect("the golden vector file decodes");
    let before = vector.clone();
    match vector.decode_into(bytes) {
        Ok(()) => assert_mixture_finite(&vector),
        Err(_) => assert_eq!(*vector, *before, "a rejected decode changed the model"),
    }
    assert_round_trip(bytes);
}

/// The golden files of `models/`.
pub const GOLDEN_PROMP: &[u8] = include_bytes!("../../../models/golden-promp-f32.mlcur");
/// The golden vector model.
pub const GOLDEN_VECTOR: &[u8] = include_bytes!("../../../models/golden-vector-f64.mlcur");
/// The golden ProMP model with stored log-determinants.
pub const GOLDEN_LOG_DET: &[u8] = include_bytes!("../../../models/golden-promp-f32-log-det.mlcur");

/// Trains on what a reader built, when it is tiny: one iteration of ML-Cur and of EM, one
/// start. A reader's output must be something the learners take or refuse with an error.
pub fn fit_tiny(set: &SampleSet) {
    if set.len() > 64 || set.context_dim() > 4 || set.sample_dim() > 8 {
        return;
    }
    let k = if set.len() >= 4 { 2 } else { 1 };
    if let Ok(p) = mlcur_train::MlCurParams::new(k).max_iter(1).n_init(1).check()
        && let Ok(fit) = mlcur_train::mlcur::fit(set, &p)
    {
        assert_eq!(fit.model.components(), k);
    }
    if let Ok(p) = mlcur_train::EmParams::new(k).max_iter(1).n_init(1).check() {
        let _ = mlcur_train::em::fit(set, &p);
    }
}

/// The memory limit the reader targets run under: far below libFuzzer's RSS limit, so a size
/// check that fails shows as a crash, not as the limit refusing.
pub fn limit_memory() {
    mlcur_train::memory::set_limit(Some(64 << 20)).unwrap();
}
