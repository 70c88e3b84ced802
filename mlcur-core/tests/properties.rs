//! Property tests of the core against the independent f64 reference in `reference/`.

mod reference;

use mlcur_core::{InputError, ModelKind, ModelSource, ProMpModel, Rule, encode, encoded_len};
use proptest::prelude::*;
use reference::{RefModel, random_model};

type Host = ProMpModel<f64, 3, 2, 3, 2, 4, 8, 8>;
type Firmware = ProMpModel<f32, 3, 2, 3, 2, 4, 8, 0>;

fn to_bytes<T: mlcur_core::Real>(m: &impl ModelSource) -> Vec<u8> {
    let mut buf = vec![0u8; encoded_len::<T>(m).unwrap()];
    let n = encode::<T>(m, &mut buf).unwrap();
    assert_eq!(n, buf.len());
    buf
}

fn host(seed: u64) -> (RefModel, Box<Host>) {
    let r = random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, true);
    let mut m = Box::new(Host::zeroed());
    m.decode_into(&to_bytes::<f64>(&r)).unwrap();
    (r, m)
}

fn rel_close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn gating_sums_to_one_and_matches_reference(seed in any::<u64>(), c0 in -4.0..4.0f64, c1 in -4.0..4.0f64) {
        let (r, m) = host(seed);
        let mut g = [0.0; 3];
        let best = m.mixture().gating(&[c0, c1], &mut g).unwrap();
        let expected = r.gating(&[c0, c1]);
        prop_assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for o in 0..3 {
            prop_assert!(rel_close(g[o], expected[o], 1e-9), "{g:?} vs {expected:?}");
        }
        prop_assert!(g[best] >= g.iter().cloned().fold(0.0, f64::max));
        // Log-space gating agrees with the probabilities.
        let mut lg = [0.0; 3];
        m.mixture().log_gating(&[c0, c1], &mut lg).unwrap();
        for o in 0..3 {
            prop_assert!(rel_close(lg[o].exp(), g[o], 1e-9));
        }
    }

    #[test]
    fn softmax_gating_matches_reference(seed in any::<u64>(), c0 in -40.0..40.0f64, c1 in -40.0..40.0f64) {
        let r = RefModel { gating: mlcur_core::Gating::Softmax, ..random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, true) };
        let mut m = Box::new(Host::zeroed());
        m.decode_into(&to_bytes::<f64>(&r)).unwrap();
        prop_assert_eq!(m.mixture().gating_kind(), mlcur_core::Gating::Softmax);
        prop_assert_eq!(m.mixture().prior(0), None);
        let mut g = [0.0; 3];
        m.mixture().gating(&[c0, c1], &mut g).unwrap();
        let expected = r.gating(&[c0, c1]);
        for o in 0..3 {
            prop_assert!(rel_close(g[o], expected[o], 1e-9), "{g:?} vs {expected:?}");
        }
        // Round trip keeps the gating kind and weights.
        prop_assert_eq!(to_bytes::<f64>(&*m), to_bytes::<f64>(&r));
    }

    #[test]
    fn far_contexts_still_give_a_distribution(seed in any::<u64>(), scale in 1e3..1e12f64, dir in 0.0..std::f64::consts::TAU) {
        let (_, m) = host(seed);
        let ctx = [scale * dir.cos(), scale * dir.sin()];
        let mut g = [0.0; 3];
        m.mixture().gating(&ctx, &mut g).unwrap();
        prop_assert!(g.iter().all(|p| p.is_finite() && *p >= 0.0));
        prop_assert!((g.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        prop_assert!(g.iter().any(|p| *p > 0.0));
    }

    #[test]
    fn expert_mean_matches_reference(seed in any::<u64>(), c0 in -4.0..4.0f64, c1 in -4.0..4.0f64, o in 0usize..3) {
        let (r, m) = host(seed);
        let mut w = [0.0; 8];
        m.mixture().expert_mean(o, &[c0, c1], &mut w).unwrap();
        let expected = r.expert_mean(o, &[c0, c1]);
        for j in 0..8 {
            prop_assert!(rel_close(w[j], expected[j], 1e-12));
        }
    }

    #[test]
    fn sample_is_mean_plus_cholesky_noise(seed in any::<u64>(), u in 0.0..1.0f64, z in prop::array::uniform8(-3.0..3.0f64)) {
        let (r, m) = host(seed);
        let ctx = [0.3, -0.7];
        let mut w = [0.0; 8];
        let o = m.mixture().sample(&ctx, u, &z, &mut w).unwrap();
        // The component is the inverse CDF of u under the gating.
        let g = r.gating(&ctx);
        let mut cum = 0.0;
        let pick = (0..3).find(|&i| { cum += g[i]; u < cum }).unwrap_or(2);
        prop_assert_eq!(o, pick);
        let expected = r.sample(o, &ctx, &z);
        for j in 0..8 {
            prop_assert!(rel_close(w[j], expected[j], 1e-12));
        }
    }

    #[test]
    fn promp_positions_match_reference(seed in any::<u64>(), z in -0.2..1.2f64, weights in prop::array::uniform8(-5.0..5.0f64)) {
        let (r, m) = host(seed);
        let mut pos = [0.0; 2];
        m.promp().position(z, &weights, &mut pos).unwrap();
        let expected = r.positions(z, &weights);
        for j in 0..2 {
            prop_assert!(rel_close(pos[j], expected[j], 1e-12), "{pos:?} {expected:?}");
        }
        // Normalised basis: constant weights give that constant.
        m.promp().position(z, &[2.5; 8], &mut pos).unwrap();
        prop_assert!(pos.iter().all(|p| (p - 2.5).abs() < 1e-12));
    }

    #[test]
    fn velocity_is_the_finite_difference_of_positions(seed in any::<u64>(), z in 0.01..0.99f64, weights in prop::array::uniform8(-5.0..5.0f64), duration in 0.1..10.0f64) {
        let (_, m) = host(seed);
        let h = 1e-6;
        let (mut lo, mut hi) = ([0.0; 2], [0.0; 2]);
        m.promp().position(z - h, &weights, &mut lo).unwrap();
        m.promp().position(z + h, &weights, &mut hi).unwrap();
        let state = m.promp().state(z, &weights, Some(duration)).unwrap();
        for j in 0..2 {
            let fd = (hi[j] - lo[j]) / (2.0 * h) / duration;
            prop_assert!((state.velocity[j] - fd).abs() < 1e-5 * (1.0 + fd.abs()), "{} vs {fd}", state.velocity[j]);
        }
    }

    #[test]
    fn encode_decode_round_trip_is_exact(seed in any::<u64>()) {
        let r = random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, true);
        let bytes = to_bytes::<f64>(&r);
        let mut m = Box::new(Host::zeroed());
        m.decode_into(&bytes).unwrap();
        // Every value survives, and re-encoding the decoded model gives the same bytes.
        prop_assert_eq!(to_bytes::<f64>(&*m), bytes.clone());
        prop_assert_eq!(ModelSource::prior(&*m, 1), r.prior[1]);
        prop_assert_eq!(m.expert(2, 2, 7), r.expert[2][2][7]);
        prop_assert_eq!(m.promp().duration(), r.duration);
        // f32: decoded values are the f64 values rounded once.
        let mut f = Box::new(ProMpModel::<f32, 3, 2, 3, 2, 4, 8, 8>::zeroed());
        f.decode_into(&to_bytes::<f32>(&r)).unwrap();
        prop_assert_eq!(f.expert(1, 0, 3), r.expert[1][0][3] as f32 as f64);
        prop_assert_eq!(
            f.expert_covariance_cholesky(2, 5, 3),
            r.cov_chol[2][5][3] as f32 as f64
        );
    }

    #[test]
    fn highest_peak_matches_reference_from_covariances_and_stored_log_dets(
        seed in any::<u64>(), c0 in -4.0..4.0f64, c1 in -4.0..4.0f64
    ) {
        // With covariances the core derives 1/2 ln |S_o| from the factors.
        let (r, m) = host(seed);
        let (expected, margin) = r.highest_peak(&[c0, c1]).unwrap();
        let got = m.mixture().choose(&[c0, c1], Rule::HighestPeak).unwrap();
        if margin > 1e-9 {
            prop_assert_eq!(got, expected);
        }
        // The fallback order starts with the choice and carries the gating probabilities.
        let ranked = m.mixture().ranked_by(&[c0, c1], Rule::HighestPeak).unwrap();
        prop_assert_eq!(ranked[0].0, got);
        let g = r.gating(&[c0, c1]);
        let score = |o: usize| g[o].ln() - r.half_log_det(o).unwrap();
        for pair in ranked.windows(2) {
            prop_assert!(score(pair[0].0) >= score(pair[1].0) - 1e-9);
        }
        for &(o, p) in &ranked {
            prop_assert!(rel_close(p, g[o], 1e-9));
        }
        prop_assert_eq!(
            m.mixture().ranked_by(&[c0, c1], Rule::MostLikely).unwrap(),
            m.mixture().ranked(&[c0, c1]).unwrap()
        );
        // Without them the file stores the same numbers (version 2), and the choice is the same.
        let stored = RefModel {
            log_det: Some((0..3).map(|o| r.half_log_det(o).unwrap()).collect()),
            ..random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, false)
        };
        let bytes = to_bytes::<f64>(&stored);
        prop_assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 2);
        let mut f = Box::new(ProMpModel::<f64, 3, 2, 3, 2, 4, 8, 0>::zeroed());
        f.decode_into(&bytes).unwrap();
        prop_assert_eq!(ModelSource::dims(&*f).expert_log_det, true);
        prop_assert_eq!(to_bytes::<f64>(&*f), bytes);
        for o in 0..3 {
            prop_assert_eq!(f.mixture().expert_half_log_det(o).unwrap(), stored.half_log_det(o));
        }
        let (expected, margin) = stored.highest_peak(&[c0, c1]).unwrap();
        let mut w = [0.0; 8];
        let got = f.mixture().predict_by(&[c0, c1], Rule::HighestPeak, &mut w).unwrap();
        if margin > 1e-9 {
            prop_assert_eq!(got, expected);
            prop_assert_eq!(w.to_vec(), stored.expert_mean(expected, &[c0, c1]));
        }
        // The most likely rule is the plain prediction.
        let mut plain = [0.0; 8];
        prop_assert_eq!(
            f.mixture().choose(&[c0, c1], Rule::MostLikely).unwrap(),
            f.mixture().predict(&[c0, c1], &mut plain).unwrap()
        );
    }

    #[test]
    fn f32_model_agrees_with_f64(seed in any::<u64>(), c0 in -2.0..2.0f64, c1 in -2.0..2.0f64) {
        let r = random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, false);
        let mut f = Box::new(Firmware::zeroed());
        f.decode_into(&to_bytes::<f32>(&r)).unwrap();
        let mut g = [0.0f32; 3];
        f.mixture().gating(&[c0 as f32, c1 as f32], &mut g).unwrap();
        let expected = r.gating(&[c0, c1]);
        for o in 0..3 {
            prop_assert!((g[o] as f64 - expected[o]).abs() < 1e-4);
        }
    }
}

#[test]
fn invalid_inputs_are_errors_not_nan() {
    let (_, m) = host(7);
    let mut g = [0.0; 3];
    assert_eq!(
        m.mixture().gating(&[f64::NAN, 0.0], &mut g),
        Err(InputError::NonFiniteContext { index: 0 })
    );
    assert_eq!(
        m.mixture().gating(&[0.0, f64::INFINITY], &mut g),
        Err(InputError::NonFiniteContext { index: 1 })
    );
    // Finite but beyond what the squared distance can represent.
    assert_eq!(m.mixture().gating(&[1e300, 1e300], &mut g), Err(InputError::ContextOutOfRange));
    let w = [0.0; 8];
    assert_eq!(m.promp().state(f64::NAN, &w, Some(1.0)).err(), Some(InputError::NonFinitePhase));
    assert_eq!(m.promp().state(0.5, &w, Some(0.0)).err(), Some(InputError::InvalidDuration));
    assert_eq!(m.promp().state(0.5, &w, Some(-1.0)).err(), Some(InputError::InvalidDuration));
    let mut out = [0.0; 8];
    assert_eq!(
        m.mixture().sample(&[0.0, 0.0], f64::NAN, &[0.0; 8], &mut out),
        Err(InputError::NonFiniteUniform)
    );
    let mut z = [0.0; 8];
    z[3] = f64::NAN;
    assert_eq!(
        m.mixture().sample(&[0.0, 0.0], 0.5, &z, &mut out),
        Err(InputError::NonFiniteNoise { index: 3 })
    );
    assert_eq!(
        m.mixture().expert_mean(3, &[0.0, 0.0], &mut out),
        Err(InputError::ComponentOutOfRange { component: 3, count: 3 })
    );
    // Phases outside [0, 1] are clamped.
    let inside = m.promp().state(1.0, &[1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0], None).unwrap();
    let outside = m.promp().state(7.0, &[1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0], None).unwrap();
    assert_eq!(inside, outside);
}

#[test]
fn highest_peak_needs_log_dets_and_files_without_them_stay_version_1() {
    let r = random_model(3, ModelKind::ProMp, 3, 2, 2, 4, false);
    let bytes = to_bytes::<f32>(&r);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 1);
    let mut f = Box::new(Firmware::zeroed());
    f.decode_into(&bytes).unwrap();
    assert!(!f.mixture().has_log_det());
    assert_eq!(f.mixture().expert_half_log_det(0), Ok(None));
    assert_eq!(f.mixture().choose(&[0.0, 0.0], Rule::HighestPeak), Err(InputError::LogDetUnknown));
    let (mut pos, mut vel) = (vec![[0.0f32; 2]; 4], vec![[0.0f32; 2]; 4]);
    assert_eq!(
        f.trajectory_by(&[0.0, 0.0], Rule::HighestPeak, None, &mut pos, &mut vel),
        Err(InputError::LogDetUnknown)
    );
    // A sharp component wins over a more likely broad one, through the whole ProMP path.
    let sharp = RefModel { log_det: Some(vec![0.0, -50.0, 0.0]), ..r.clone() };
    let mut f = Box::new(Firmware::zeroed());
    f.decode_into(&to_bytes::<f32>(&sharp)).unwrap();
    let ctx = [sharp.mean[1][0] as f32 + 0.5, sharp.mean[1][1] as f32];
    assert_eq!(f.trajectory_by(&ctx, Rule::HighestPeak, None, &mut pos, &mut vel), Ok(1));
    let mut w = [0.0f32; 8];
    f.mixture().predict_by(&ctx, Rule::HighestPeak, &mut w).unwrap();
    let steps: Vec<_> = f.promp().steps(&w, None, 4).unwrap().map(|s| s.position).collect();
    assert_eq!(steps, pos);
}

#[test]
fn trajectory_matches_step_by_step_and_reference() {
    let (r, m) = host(11);
    let ctx = [0.5, -0.25];
    let mut weights = [0.0; 8];
    let o = m.weights(&ctx, &mut weights).unwrap();
    let (mut pos, mut vel) = (vec![[0.0; 2]; 50], vec![[0.0; 2]; 50]);
    assert_eq!(m.trajectory(&ctx, None, &mut pos, &mut vel).unwrap(), o);
    for (t, state) in m.promp().steps(&weights, None, 50).unwrap().enumerate() {
        assert_eq!(state.position, pos[t]);
        assert_eq!(state.velocity, vel[t]);
        let expected = r.positions(t as f64 / 49.0, &weights);
        for j in 0..2 {
            assert!((pos[t][j] - expected[j]).abs() < 1e-12);
        }
    }
    let mut short = vec![[0.0; 2]; 3];
    assert_eq!(
        m.trajectory(&ctx, None, &mut pos, &mut short),
        Err(InputError::LengthMismatch { expected: 50, found: 3 })
    );
}

#[test]
fn ranked_components_follow_the_gating() {
    let (r, m) = host(5);
    for ctx in [[0.0, 0.0], [1.0, -2.0], [-3.0, 3.0]] {
        let ranked = m.mixture().ranked(&ctx).unwrap();
        assert_eq!(ranked.len(), 3);
        let g = r.gating(&ctx);
        let mut expected: Vec<usize> = (0..3).collect();
        expected.sort_by(|&a, &b| g[b].total_cmp(&g[a]));
        assert_eq!(ranked.iter().map(|x| x.0).collect::<Vec<_>>(), expected);
        assert!(ranked.windows(2).all(|w| w[0].1 >= w[1].1));
    }
}
