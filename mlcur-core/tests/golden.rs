//! Golden model files in `models/`: the bytes are pinned (a change of the format or the encoder
//! shows up here), and so are their predictions, against the independent reference.
//! Regenerate deliberately with `MLCUR_BLESS=1 cargo test -p mlcur-core --test golden`.

mod reference;

use std::path::PathBuf;

use mlcur_core::{Mixture, ModelKind, ModelSource, ProMpModel, Real, encode, encoded_len};
use reference::{RefModel, random_model};

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn check_bytes<T: Real>(name: &str, m: &RefModel) -> Vec<u8> {
    let mut bytes = vec![0u8; encoded_len::<T>(m).unwrap()];
    encode::<T>(m, &mut bytes).unwrap();
    let path = models_dir().join(name);
    if std::env::var_os("MLCUR_BLESS").is_some() {
        std::fs::write(&path, &bytes).unwrap();
    }
    let shipped = std::fs::read(&path).unwrap();
    assert!(shipped == bytes, "{} differs from its definition", path.display());
    shipped
}

/// The golden ProMP model: K=3, C=2, D=2, B=4, f32, no covariance.
fn promp_definition() -> RefModel {
    random_model(2026, ModelKind::ProMp, 3, 2, 2, 4, false)
}

/// The golden vector model: K=2, C=3, W=5, f64, with expert covariance.
fn vector_definition() -> RefModel {
    random_model(7, ModelKind::Vector, 2, 3, 5, 1, true)
}

#[test]
fn golden_promp_f32_bytes_header_and_predictions() {
    let def = promp_definition();
    let bytes = check_bytes::<f32>("golden-promp-f32.mlcur", &def);
    // The header, field by field, as docs/model-format.md specifies it.
    assert_eq!(&bytes[0..8], &[0x89, b'M', b'L', b'C', b'U', b'R', b'\r', b'\n']);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 1, "version");
    assert_eq!(bytes[10], 4, "f32");
    assert_eq!(bytes[11], 1, "ProMP kind");
    assert_eq!(&bytes[12..16], &[0; 4], "reserved");
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!(
        [u32_at(16), u32_at(20), u32_at(24), u32_at(28), u32_at(32), u32_at(36)],
        [3, 2, 8, 0, 2, 4]
    );
    // K + 2C + K (C + C(C+1)/2 + (C+1) W) + B + 1 scalars, plus the Option tag of the duration.
    let payload = (3 + 4 + 3 * (2 + 3 + 3 * 8) + 4 + 1 + 1) * 4 + 1;
    assert_eq!(u32_at(40) as usize, payload);
    assert_eq!(bytes.len(), 44 + payload + 4);

    let mut m = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed());
    m.decode_into(&bytes).unwrap();
    for ctx in [[0.0, 0.0], [1.5, -0.5], [-2.0, 2.5], [40.0, -40.0]] {
        let c32 = [ctx[0] as f32, ctx[1] as f32];
        let mut g = [0.0f32; 3];
        let best = m.mixture().gating(&c32, &mut g).unwrap();
        let expected = def.gating(&ctx);
        for o in 0..3 {
            assert!((g[o] as f64 - expected[o]).abs() < 2e-5, "{ctx:?}: {g:?} vs {expected:?}");
        }
        let mut w = [0.0f32; 8];
        assert_eq!(m.weights(&c32, &mut w).unwrap(), best);
        let ew = def.expert_mean(best, &ctx);
        for t in 0..=10 {
            let z = t as f64 / 10.0;
            let mut q = [0.0f32; 2];
            m.promp().position(z as f32, &w, &mut q).unwrap();
            let eq = def.positions(z, &ew);
            for j in 0..2 {
                assert!(
                    (q[j] as f64 - eq[j]).abs() < 1e-3 * (1.0 + eq[j].abs()),
                    "{q:?} vs {eq:?}"
                );
            }
        }
    }
}

#[test]
fn golden_vector_f64_bytes_and_predictions() {
    let def = vector_definition();
    let bytes = check_bytes::<f64>("golden-vector-f64.mlcur", &def);
    assert_eq!(bytes[10], 8, "f64");
    assert_eq!(bytes[11], 0, "vector kind");
    let mut m = Box::new(Mixture::<f64, 2, 3, 4, 5, 5>::zeroed());
    m.decode_into(&bytes).unwrap();
    assert_eq!(ModelSource::dims(&*m), def.dims());
    for ctx in [[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [-3.0, 2.0, 2.0]] {
        let mut g = [0.0; 2];
        let best = m.gating(&ctx, &mut g).unwrap();
        let expected = def.gating(&ctx);
        for o in 0..2 {
            assert!((g[o] - expected[o]).abs() < 1e-12);
        }
        let z = [0.5, -1.0, 0.25, 2.0, -0.75];
        let mut w = [0.0; 5];
        // u = 0 draws the first component with positive probability.
        let o = m.sample(&ctx, 0.0, &z, &mut w).unwrap();
        assert_eq!(o, 0);
        let ew = def.sample(0, &ctx, &z);
        for j in 0..5 {
            assert!((w[j] - ew[j]).abs() < 1e-12);
        }
        m.predict(&ctx, &mut w).unwrap();
        let em = def.expert_mean(best, &ctx);
        for j in 0..5 {
            assert!((w[j] - em[j]).abs() < 1e-12);
        }
    }
}

/// The golden version-2 file: the ProMP definition with per-component log-determinants instead
/// of covariances, as firmware files are written.
fn log_det_definition() -> RefModel {
    RefModel { log_det: Some(vec![-4.0, -9.5, -1.25]), ..promp_definition() }
}

#[test]
fn golden_promp_f32_log_det_bytes_header_and_rule() {
    let def = log_det_definition();
    let bytes = check_bytes::<f32>("golden-promp-f32-log-det.mlcur", &def);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 2, "version");
    assert_eq!(bytes[13], 1, "log-determinant flag");
    assert_eq!(&bytes[14..16], &[0; 2], "reserved");
    // The version-1 file's payload plus one scalar per component.
    let v1 = std::fs::read(models_dir().join("golden-promp-f32.mlcur")).unwrap();
    assert_eq!(bytes.len(), v1.len() + 3 * 4);
    let mut m = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 0>::zeroed());
    m.decode_into(&bytes).unwrap();
    let mut differ = 0;
    for ctx in [[0.0, 0.0], [1.5, -0.5], [-2.0, 2.5], [0.5, 1.0], [-1.0, -1.0]] {
        let c32 = [ctx[0] as f32, ctx[1] as f32];
        let (expected, margin) = def.highest_peak(&ctx).unwrap();
        let got = m.mixture().choose(&c32, mlcur_core::Rule::HighestPeak).unwrap();
        assert!(margin > 1e-3, "a near-tie at {ctx:?}: pick other contexts");
        assert_eq!(got, expected, "{ctx:?}");
        let mut g = [0.0f32; 3];
        if m.mixture().gating(&c32, &mut g).unwrap() != got {
            differ += 1;
        }
    }
    // The definition's log-determinants are uneven enough that the rules disagree somewhere.
    assert!(differ > 0);
}
