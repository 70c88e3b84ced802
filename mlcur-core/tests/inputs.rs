//! What firmware gets for bad inputs: a non-finite or far-away context, a phase outside [0, 1],
//! a duration of 0 or less. Each has a defined result (a typed error, or a documented clamp) and
//! no output ever holds NaN.

use std::path::PathBuf;

use mlcur_core::{InputError, ProMpModel};

type Model = ProMpModel<f32, 3, 2, 3, 2, 4, 8, 0>;

fn model() -> Box<Model> {
    let bytes = std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/golden-promp-f32.mlcur"),
    )
    .unwrap();
    let mut m = Box::new(Model::zeroed());
    m.decode_into(&bytes).unwrap();
    m
}

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[test]
fn non_finite_contexts_are_errors_and_leave_outputs_alone() {
    let m = model();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for index in 0..2 {
            let mut c = [0.3, 0.4];
            c[index] = bad;
            let mut g = [7.0f32; 3];
            assert_eq!(m.mixture().gating(&c, &mut g), Err(InputError::NonFiniteContext { index }));
            assert_eq!(g, [7.0; 3]);
            let mut w = [7.0f32; 8];
            assert_eq!(m.weights(&c, &mut w), Err(InputError::NonFiniteContext { index }));
            assert_eq!(w, [7.0; 8]);
        }
    }
}

#[test]
fn far_contexts_give_a_distribution_or_a_typed_error_never_nan() {
    let m = model();
    let (lo, hi) = m.mixture().context_bounds();
    assert!(!m.mixture().in_training_range(&[hi[0] + 1.0, lo[1]]));
    for scale in [1e1f32, 1e3, 1e6, 1e12, 1e19, 1e30, f32::MAX] {
        for c in [[scale, 0.0], [-scale, scale], [0.5, -scale]] {
            let mut g = [0.0f32; 3];
            match m.mixture().gating(&c, &mut g) {
                Ok(o) => {
                    assert!(finite(&g) && o < 3, "{c:?}: {g:?}");
                    assert!((g.iter().sum::<f32>() - 1.0).abs() < 1e-5);
                    let mut w = [0.0f32; 8];
                    m.weights(&c, &mut w).unwrap();
                    assert!(finite(&w), "{c:?}: weights {w:?}");
                }
                // Only when every component's log-density overflows f32.
                Err(e) => assert_eq!(e, InputError::ContextOutOfRange, "{c:?}"),
            }
            // The documented alternative: clamp into the training range first.
            let mut clamped = c;
            m.mixture().clamp_to_training_range(&mut clamped);
            assert!(m.mixture().in_training_range(&clamped));
            let mut w = [0.0f32; 8];
            m.weights(&clamped, &mut w).unwrap();
            assert!(finite(&w));
        }
    }
}

#[test]
fn phases_outside_the_movement_are_clamped_and_nan_is_an_error() {
    let m = model();
    let mut w = [0.0f32; 8];
    m.weights(&[0.3, 0.4], &mut w).unwrap();
    let at = |z: f32| {
        let mut p = [0.0f32; 2];
        m.promp().position(z, &w, &mut p).map(|()| p)
    };
    assert_eq!(at(-0.5), at(0.0));
    assert_eq!(at(-1e30), at(0.0));
    assert_eq!(at(1.5), at(1.0));
    assert_eq!(at(1e30), at(1.0));
    assert!(finite(&at(1.0).unwrap()));
    assert_eq!(at(f32::NAN), Err(InputError::NonFinitePhase));
    assert_eq!(at(f32::INFINITY), Err(InputError::NonFinitePhase));
    assert_eq!(m.promp().state(f32::NAN, &w, Some(1.0)), Err(InputError::NonFinitePhase));
}

#[test]
fn durations_must_be_finite_and_positive() {
    let m = model();
    let mut w = [0.0f32; 8];
    m.weights(&[0.3, 0.4], &mut w).unwrap();
    for bad in [0.0f32, -0.0, -1.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_eq!(
            m.promp().state(0.5, &w, Some(bad)).err(),
            Some(InputError::InvalidDuration),
            "{bad}"
        );
        assert!(m.promp().steps(&w, Some(bad), 10).is_err(), "{bad}");
    }
    // Tiny but positive durations give huge but finite velocities.
    let s = m.promp().state(0.5, &w, Some(1e-30)).unwrap();
    assert!(finite(&s.position));
    // Zero or one step: an empty iterator, or the start.
    assert_eq!(m.promp().steps(&w, Some(1.0), 0).unwrap().count(), 0);
    let one: Vec<_> = m.promp().steps(&w, Some(1.0), 1).unwrap().collect();
    assert_eq!(one.len(), 1);
    assert!(finite(&one[0].position) && finite(&one[0].velocity));
}
