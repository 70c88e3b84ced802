//! Every way a model file is rejected, each reached by a test.

mod reference;

use mlcur_core::format::{CHECKSUM_LEN, HEADER_LEN, for_each_slot};
use mlcur_core::{
    DecodeError, Dimension, EncodeError, Field, Mixture, ModelError, ModelKind, ModelSource,
    ProMpModel, ScalarType, Slot, encode, encoded_len, read_f64, read_header,
};
use reference::{RefModel, random_model};

type Model = ProMpModel<f32, 2, 2, 3, 2, 3, 6, 0>;

fn bytes_of<T: mlcur_core::Real>(m: &impl ModelSource) -> Vec<u8> {
    let mut buf = vec![0u8; encoded_len::<T>(m).unwrap()];
    encode::<T>(m, &mut buf).unwrap();
    buf
}

fn model() -> RefModel {
    random_model(3, ModelKind::ProMp, 2, 2, 2, 3, false)
}

fn good() -> Vec<u8> {
    bytes_of::<f32>(&model())
}

fn decode(bytes: &[u8]) -> Result<(), DecodeError> {
    let mut m = Box::new(Model::zeroed());
    m.decode_into(bytes)
}

/// Recomputes the CRC, so a test reaches the checks behind it.
fn fix_crc(bytes: &mut [u8]) {
    let n = bytes.len() - CHECKSUM_LEN;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

/// Byte offset of the first value of `field` in component `component`.
fn offset(m: &RefModel, field: Field, component: usize, index: usize) -> usize {
    let mut at = HEADER_LEN;
    let mut found = None;
    for_each_slot(&m.dims(), |s: Slot| {
        if s.field == field && s.component == component && s.index == index {
            found = Some(at);
            return Err(());
        }
        at += if s.field == Field::Duration { 1 } else { 4 };
        Ok(())
    })
    .ok();
    found.expect("slot exists")
}

/// Overwrites one f32 value and fixes the CRC.
fn patched(field: Field, component: usize, index: usize, value: f32) -> Vec<u8> {
    let m = model();
    let mut b = good();
    let at = offset(&m, field, component, index);
    b[at..at + 4].copy_from_slice(&value.to_le_bytes());
    fix_crc(&mut b);
    b
}

#[test]
fn good_file_decodes() {
    decode(&good()).unwrap();
}

#[test]
fn truncated_header_and_payload() {
    let b = good();
    assert_eq!(decode(&b[..10]), Err(DecodeError::Truncated { needed: HEADER_LEN, available: 10 }));
    assert_eq!(decode(&[]), Err(DecodeError::Truncated { needed: HEADER_LEN, available: 0 }));
    assert_eq!(
        decode(&b[..b.len() - 1]),
        Err(DecodeError::Truncated { needed: b.len(), available: b.len() - 1 })
    );
}

#[test]
fn bad_magic() {
    let mut b = good();
    b[1] = b'X';
    assert_eq!(decode(&b), Err(DecodeError::BadMagic));
    assert_eq!(decode(b"MLCUR"), Err(DecodeError::BadMagic));
}

#[test]
fn other_version() {
    for v in [0u16, 3, 0x100] {
        let mut b = good();
        b[8..10].copy_from_slice(&v.to_le_bytes());
        assert_eq!(decode(&b), Err(DecodeError::VersionMismatch { expected: 2, found: v }));
    }
    // Version 1 files are version 2 files without the flag: a v2 header over them reads too.
    let mut b = good();
    assert_eq!(u16::from_le_bytes([b[8], b[9]]), 1);
    b[8] = 2;
    fix_crc(&mut b);
    decode(&b).unwrap();
}

#[test]
fn the_log_det_flag_is_version_2_only_and_needs_its_values() {
    let with = RefModel { log_det: Some(vec![-3.0, 4.5]), ..model() };
    let v2 = bytes_of::<f32>(&with);
    assert_eq!((u16::from_le_bytes([v2[8], v2[9]]), v2[13]), (2, 1));
    assert_eq!(v2.len(), good().len() + 2 * 4, "one f32 per component");
    decode(&v2).unwrap();
    // The same flag in a version-1 header is a bit that version does not define.
    let mut b = v2.clone();
    b[8] = 1;
    assert_eq!(decode(&b), Err(DecodeError::ReservedNotZero));
    // Undefined flag bits.
    let mut b = v2.clone();
    b[13] |= 2;
    assert_eq!(decode(&b), Err(DecodeError::ReservedNotZero));
    // The flag on a file without the values: the payload is one value per component short.
    let mut b = good();
    b[8] = 2;
    b[13] = 1;
    assert!(matches!(decode(&b), Err(DecodeError::PayloadLength { .. })));
    // With covariances the log-determinants follow from the factors: storing both is invalid,
    // for the encoder and in a header.
    let cov = RefModel {
        log_det: Some(vec![0.0; 2]),
        ..random_model(3, ModelKind::ProMp, 2, 2, 2, 3, true)
    };
    let mut buf = vec![0u8; 4096];
    assert_eq!(encode::<f32>(&cov, &mut buf), Err(EncodeError::InvalidDimensions));
    let mut b = bytes_of::<f32>(&random_model(3, ModelKind::ProMp, 2, 2, 2, 3, true));
    b[8] = 2;
    b[13] = 1;
    assert_eq!(read_header(&b), Err(DecodeError::InvalidDimensions));
    // Non-finite values are rejected like every other field's.
    let at = offset(&with, Field::ExpertLogDet, 1, 0);
    let mut b = v2;
    b[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    fix_crc(&mut b);
    assert_eq!(
        decode(&b),
        Err(DecodeError::Invalid(ModelError::NonFinite {
            field: Field::ExpertLogDet,
            component: 1,
            index: 0
        }))
    );
}

#[test]
fn unknown_and_other_scalar_type() {
    let mut b = good();
    b[10] = 3;
    assert_eq!(decode(&b), Err(DecodeError::UnknownScalarType { found: 3 }));
    let b64 = bytes_of::<f64>(&model());
    assert_eq!(
        decode(&b64),
        Err(DecodeError::ScalarMismatch { expected: ScalarType::F32, found: ScalarType::F64 })
    );
}

#[test]
fn unknown_and_other_kind() {
    let mut b = good();
    b[11] = 7;
    assert_eq!(decode(&b), Err(DecodeError::UnknownKind { found: 7 }));
    let vector = random_model(3, ModelKind::Vector, 2, 2, 2, 3, false);
    assert_eq!(
        decode(&bytes_of::<f32>(&vector)),
        Err(DecodeError::KindMismatch { expected: ModelKind::ProMp, found: ModelKind::Vector })
    );
    let mut mixture = Box::new(Mixture::<f32, 2, 2, 3, 6, 0>::zeroed());
    assert_eq!(
        mixture.decode_into(&good()),
        Err(DecodeError::KindMismatch { expected: ModelKind::Vector, found: ModelKind::ProMp })
    );
    mixture.decode_into(&bytes_of::<f32>(&vector)).unwrap();
}

#[test]
fn every_dimension_mismatch() {
    let cases = [
        (random_model(3, ModelKind::ProMp, 3, 2, 2, 3, false), Dimension::Components, 2, 3),
        (random_model(3, ModelKind::ProMp, 2, 1, 2, 3, false), Dimension::Context, 2, 1),
        (random_model(3, ModelKind::ProMp, 2, 2, 2, 3, true), Dimension::Covariance, 0, 6),
        (random_model(3, ModelKind::ProMp, 2, 2, 3, 2, false), Dimension::Joints, 2, 3),
    ];
    for (m, dimension, expected, found) in cases {
        assert_eq!(
            decode(&bytes_of::<f32>(&m)),
            Err(DecodeError::DimensionMismatch { dimension, expected, found }),
            "{dimension}"
        );
    }
    let wider = random_model(3, ModelKind::ProMp, 2, 2, 2, 4, false);
    assert_eq!(
        decode(&bytes_of::<f32>(&wider)),
        Err(DecodeError::DimensionMismatch { dimension: Dimension::Output, expected: 6, found: 8 })
    );
    // Same W = 6 with another split into joints and basis functions.
    let mut split = random_model(3, ModelKind::ProMp, 2, 2, 1, 6, false);
    split.d = 1;
    assert_eq!(
        decode(&bytes_of::<f32>(&split)),
        Err(DecodeError::DimensionMismatch { dimension: Dimension::Joints, expected: 2, found: 1 })
    );
    let mut m = Box::new(ProMpModel::<f32, 2, 2, 3, 1, 6, 6, 0>::zeroed());
    m.decode_into(&bytes_of::<f32>(&split)).unwrap();
    // B differs with D and W equal only in a header that breaks W = D * B.
    let mut b = good();
    b[36..40].copy_from_slice(&2u32.to_le_bytes());
    assert_eq!(
        decode(&b),
        Err(DecodeError::DimensionMismatch { dimension: Dimension::Basis, expected: 3, found: 2 })
    );
    assert_eq!(read_header(&b), Err(DecodeError::InvalidDimensions));
}

#[test]
fn invalid_dimensions_reserved_and_payload_length() {
    let mut b = good();
    b[16..20].copy_from_slice(&0u32.to_le_bytes());
    assert_eq!(read_header(&b), Err(DecodeError::InvalidDimensions));
    let mut b = good();
    b[13] = 1;
    assert_eq!(decode(&b), Err(DecodeError::ReservedNotZero));
    let mut b = good();
    b[12] = 9;
    assert_eq!(decode(&b), Err(DecodeError::UnknownGating { found: 9 }));
    let mut b = good();
    let len = u32::from_le_bytes(b[40..44].try_into().unwrap());
    b[40..44].copy_from_slice(&(len + 4).to_le_bytes());
    assert_eq!(
        decode(&b),
        Err(DecodeError::PayloadLength { expected: len as usize - 4, found: len as usize + 4 })
    );
}

#[test]
fn trailing_bytes() {
    let mut b = good();
    b.extend_from_slice(&[0, 0, 0]);
    assert_eq!(decode(&b), Err(DecodeError::TrailingBytes { count: 3 }));
}

#[test]
fn bad_checksum() {
    let mut b = good();
    b[HEADER_LEN + 5] ^= 0x10;
    assert!(matches!(decode(&b), Err(DecodeError::ChecksumMismatch { .. })));
    let mut b = good();
    let n = b.len();
    b[n - 1] ^= 1;
    assert!(matches!(decode(&b), Err(DecodeError::ChecksumMismatch { .. })));
}

#[test]
fn malformed_payload() {
    // The duration's Option tag is the byte after the centres; 2 is no Option variant.
    let m = model();
    let mut b = good();
    let at = offset(&m, Field::Duration, 0, 0);
    b[at] = 2;
    fix_crc(&mut b);
    assert_eq!(decode(&b), Err(DecodeError::MalformedPayload));
    // A tag saying "no duration" where the length says there is one.
    let mut b = good();
    b[at] = 0;
    fix_crc(&mut b);
    assert_eq!(decode(&b), Err(DecodeError::MalformedPayload));
}

#[test]
fn non_finite_values() {
    for (field, component, index) in [
        (Field::Prior, 1, 0),
        (Field::ContextBounds, 0, 3),
        (Field::ContextMean, 1, 1),
        (Field::ContextPrecision, 0, 1),
        (Field::ExpertMean, 1, 17),
        (Field::BasisWidth, 0, 0),
        (Field::BasisCentres, 0, 2),
    ] {
        for v in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(
                decode(&patched(field, component, index, v)),
                Err(DecodeError::Invalid(ModelError::NonFinite { field, component, index })),
                "{field} {v}"
            );
        }
    }
}

#[test]
fn prior_rules() {
    assert_eq!(
        decode(&patched(Field::Prior, 0, 0, 0.0)),
        Err(DecodeError::Invalid(ModelError::PriorNotPositive { component: 0 }))
    );
    assert_eq!(
        decode(&patched(Field::Prior, 1, 0, -0.5)),
        Err(DecodeError::Invalid(ModelError::PriorNotPositive { component: 1 }))
    );
    let m = model();
    let sum = m.prior[0] as f32 as f64 + 0.9f64 as f32 as f64;
    match decode(&patched(Field::Prior, 1, 0, 0.9)) {
        Err(DecodeError::Invalid(ModelError::PriorNotNormalised { sum: s })) => {
            assert!((s - sum).abs() < 1e-6)
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn non_positive_cholesky_diagonals() {
    // Packed lower triangle row by row: index 0 is (0,0), 2 is (1,1).
    assert_eq!(
        decode(&patched(Field::ContextPrecision, 1, 2, 0.0)),
        Err(DecodeError::Invalid(ModelError::NonPositiveDiagonal {
            field: Field::ContextPrecision,
            component: 1,
            row: 1
        }))
    );
    // An off-diagonal entry may be anything.
    decode(&patched(Field::ContextPrecision, 1, 1, -3.0)).unwrap();
    let cov = random_model(3, ModelKind::ProMp, 2, 2, 2, 3, true);
    let mut b = bytes_of::<f32>(&cov);
    let at = offset(&cov, Field::ExpertCovariance, 0, 5);
    b[at..at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
    fix_crc(&mut b);
    let mut m = Box::new(ProMpModel::<f32, 2, 2, 3, 2, 3, 6, 6>::zeroed());
    assert_eq!(
        m.decode_into(&b),
        Err(DecodeError::Invalid(ModelError::NonPositiveDiagonal {
            field: Field::ExpertCovariance,
            component: 0,
            row: 2
        }))
    );
}

#[test]
fn bounds_and_settings() {
    // Lower bound of dimension 1 above its upper bound (3.0).
    assert_eq!(
        decode(&patched(Field::ContextBounds, 0, 2, 5.0)),
        Err(DecodeError::Invalid(ModelError::InvalidBounds { dim: 1 }))
    );
    assert_eq!(
        decode(&patched(Field::BasisWidth, 0, 0, 0.0)),
        Err(DecodeError::Invalid(ModelError::InvalidSetting { field: Field::BasisWidth }))
    );
    let m = model();
    let mut b = good();
    let at = offset(&m, Field::Duration, 0, 0) + 1;
    b[at..at + 4].copy_from_slice(&(-2.0f32).to_le_bytes());
    fix_crc(&mut b);
    assert_eq!(
        decode(&b),
        Err(DecodeError::Invalid(ModelError::InvalidSetting { field: Field::Duration }))
    );
}

#[test]
fn rejected_file_leaves_the_model_untouched() {
    let mut m = Box::new(Model::zeroed());
    m.decode_into(&good()).unwrap();
    let before = m.clone();
    // The bad value sits at the very end of the payload, after everything else was read.
    assert!(m.decode_into(&patched(Field::BasisCentres, 0, 2, f32::NAN)).is_err());
    assert_eq!(*m, *before);
}

#[test]
fn encoder_refuses_what_the_decoder_rejects() {
    let mut m = model();
    m.expert[0][1][2] = f64::NAN;
    let mut buf = vec![0u8; 4096];
    assert_eq!(
        encode::<f32>(&m, &mut buf),
        Err(EncodeError::Invalid(ModelError::NonFinite {
            field: Field::ExpertMean,
            component: 0,
            index: 7
        }))
    );
    let mut m = model();
    m.prior[0] = 0.7;
    m.prior[1] = 0.7;
    assert!(matches!(
        encode::<f32>(&m, &mut buf),
        Err(EncodeError::Invalid(ModelError::PriorNotNormalised { .. }))
    ));
    let m = model();
    assert_eq!(
        encode::<f32>(&m, &mut buf[..10]),
        Err(EncodeError::BufferTooSmall { needed: encoded_len::<f32>(&m).unwrap(), available: 10 })
    );
    let mut m = model();
    m.d = 4;
    assert_eq!(encode::<f32>(&m, &mut buf), Err(EncodeError::InvalidDimensions));
    let mut m = model();
    m.duration = Some(0.0);
    assert_eq!(
        encode::<f32>(&m, &mut buf),
        Err(EncodeError::Invalid(ModelError::InvalidSetting { field: Field::Duration }))
    );
}

#[test]
fn run_time_reader_sees_every_value() {
    let m = model();
    let b = bytes_of::<f32>(&m);
    let mut count = 0;
    let header = read_f64(&b, |slot, v| {
        count += 1;
        if slot.field == Field::ExpertMean && slot.component == 1 && slot.row == 2 && slot.col == 5
        {
            assert_eq!(v, m.expert[1][2][5] as f32 as f64);
        }
    })
    .unwrap();
    assert_eq!(header.dims, m.dims());
    assert!(header.has_duration);
    assert_eq!(count, header.dims.scalar_count().unwrap() + 1);
}

/// Files whose values are each finite but whose derived quantities are not, in f32: the
/// decoder refuses them, so no decoded model can give NaN or infinity from a phase.
#[test]
fn derived_quantities_that_overflow_are_rejected() {
    let unevaluable = |field| Err(DecodeError::Invalid(ModelError::Unevaluable { field }));
    // A subnormal width (1 / (2 h) overflows), what `--bandwidth-factor 1e39` gave in f32.
    for width in [1.3e-40f32, 1e-45, 1e-39] {
        assert_eq!(
            decode(&patched(Field::BasisWidth, 0, 0, width)),
            unevaluable(Field::BasisWidth),
            "{width}"
        );
    }
    // A centre so far out that its exponent overflows for a phase in [0, 1].
    assert_eq!(decode(&patched(Field::BasisCentres, 0, 1, 3e38)), unevaluable(Field::BasisCentres));
    // A duration whose inverse (or the slope over it) is not finite.
    let m = model();
    for d in [1e-45f32, 1e-38] {
        let mut b = good();
        let at = offset(&m, Field::Duration, 0, 0) + 1;
        b[at..at + 4].copy_from_slice(&d.to_le_bytes());
        fix_crc(&mut b);
        assert_eq!(decode(&b), unevaluable(Field::Duration), "{d}");
    }
    // The encoder applies the same rules.
    let mut m = model();
    m.width = 1e-42;
    let mut buf = vec![0u8; 4096];
    assert_eq!(
        encode::<f32>(&m, &mut buf),
        Err(EncodeError::Invalid(ModelError::Unevaluable { field: Field::BasisWidth }))
    );
    // Widths and durations near the limits that do decode evaluate to finite numbers at every
    // phase, positions and velocities alike.
    for (width, d) in [(1e-30f32, 1.0f32), (1e-3, 1e-20), (1e30, 1e20)] {
        let mut b = patched(Field::BasisWidth, 0, 0, width);
        let at = offset(&model(), Field::Duration, 0, 0) + 1;
        b[at..at + 4].copy_from_slice(&d.to_le_bytes());
        fix_crc(&mut b);
        let mut m = Box::new(Model::zeroed());
        if m.decode_into(&b).is_err() {
            continue;
        }
        let mut w = [0.0f32; 6];
        m.weights(&[0.5, 0.5], &mut w).unwrap();
        for k in 0..=20 {
            let s = m.promp().state(k as f32 / 20.0, &w, None).unwrap();
            assert!(s.position.iter().chain(&s.velocity).all(|v| v.is_finite()), "{width} {d}");
        }
    }
}
