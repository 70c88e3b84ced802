//! The trainer's predictions against the independent f64 reference of the core's tests (explicit
//! precisions, determinants by elimination, the textbook softmax): the gating, both rules, the
//! expert means and the samples, for context-Gaussian and softmax gating.

#[path = "../../mlcur-core/tests/reference/mod.rs"]
mod reference;

use mlcur_core::{Gating, ModelKind, encode, encoded_len};
use mlcur_train::MixtureModel;
use reference::{Lcg, RefModel, random_model};

fn trainer_model(r: &RefModel) -> MixtureModel {
    let mut bytes = vec![0u8; encoded_len::<f64>(r).unwrap()];
    encode::<f64>(r, &mut bytes).unwrap();
    MixtureModel::from_bytes(&bytes).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn predictions_match_the_reference() {
    for seed in 0..40u64 {
        let (k, c) = (1 + seed as usize % 5, seed as usize % 4);
        let mut r = random_model(seed, ModelKind::Vector, k, c, 3, 1, seed % 2 == 0);
        if seed % 3 == 0 {
            r.gating = Gating::Softmax;
        }
        let m = trainer_model(&r);
        let mut lcg = Lcg(seed ^ 0x5eed);
        for _ in 0..10 {
            let ctx: Vec<f64> = (0..c).map(|_| lcg.range(-2.5, 2.5)).collect();
            let reference_gating = r.gating(&ctx);
            for (g, p) in m.log_gating(&ctx).iter().zip(&reference_gating) {
                assert!(close(g.exp(), *p), "seed {seed}: p(o|c) {} against {p}", g.exp());
            }
            // The mode: the most likely component, unless two are within rounding.
            let (o, w) = m.predict(&ctx);
            let best = reference_gating.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert!(close(reference_gating[o], best), "seed {seed}: mode {o}");
            for (a, b) in w.iter().zip(r.expert_mean(o, &ctx)) {
                assert!(close(*a, b), "seed {seed}: expert mean {a} against {b}");
            }
            if let Some((peak, margin)) = r.highest_peak(&ctx) {
                let (o, _) = m.predict_peak(&ctx).unwrap();
                assert!(o == peak || margin < 1e-9, "seed {seed}: peak {o}, reference {peak}");
            }
        }
    }
}

#[test]
fn samples_are_the_reference_sample_of_the_drawn_component() {
    use rand::{RngExt, SeedableRng};
    for seed in 0..10u64 {
        let r = random_model(seed, ModelKind::Vector, 3, 2, 4, 1, true);
        let m = trainer_model(&r);
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
        let mut twin = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
        let ctx = [0.3, -0.4];
        for _ in 0..20 {
            let (o, w) = m.sample(&ctx, &mut rng);
            // The same draws as the trainer makes: u, then W standard normals.
            let _: f64 = twin.random();
            let z: Vec<f64> = (0..4).map(|_| twin.sample(rand_distr::StandardNormal)).collect();
            for (a, b) in w.iter().zip(r.sample(o, &ctx, &z)) {
                assert!(close(*a, b), "seed {seed}: sample {a} against {b}");
            }
        }
    }
}
