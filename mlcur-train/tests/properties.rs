//! Training on random well-posed data: every parameter is finite, and the ML-Cur trace keeps its
//! promises — the curricula stay normalised, and every component keeps at least n_eff effective
//! samples unless its alpha sits at the upper bound (which the fit then reports); EM's
//! responsibilities sum to N.

use faer::Mat;
use mlcur_train::{
    Alpha, EffectiveSamples, EmParams, GatingModel, MixtureModel, MlCurParams, SampleSet, em, mlcur,
};
use proptest::prelude::*;

fn finite(m: &Mat<f64>) -> bool {
    (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| m[(i, j)].is_finite()))
}

fn all_finite(model: &MixtureModel) -> bool {
    let experts = model
        .experts
        .iter()
        .all(|e| finite(&e.matrix) && e.covariance_cholesky.as_ref().is_none_or(finite));
    let gating = match &model.gating {
        GatingModel::Context { prior, means, precision_cholesky } => {
            prior.iter().all(|p| p.is_finite())
                && means.iter().flatten().all(|m| m.is_finite())
                && precision_cholesky.iter().all(finite)
        }
        GatingModel::Softmax { weights } => finite(weights),
    };
    experts && gating
}

/// N samples from `modes` linear-Gaussian maps over uniform contexts (sizes and values from the
/// proptest seed).
fn data(n: usize, c: usize, w: usize, modes: usize, noise: f64, seed: u64) -> SampleSet {
    let mut state = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    let mut next = move || {
        state =
            state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let maps: Vec<Vec<f64>> =
        (0..modes).map(|_| (0..(c + 1) * w).map(|_| 2.0 * next()).collect()).collect();
    let ctx = Mat::from_fn(n, c, |_, _| next());
    let mut samples = Mat::zeros(n, w);
    for i in 0..n {
        let m = &maps[i % modes];
        for j in 0..w {
            let mut v = m[c * w + j] + noise * next();
            for k in 0..c {
                v += m[k * w + j] * ctx[(i, k)];
            }
            samples[(i, j)] = v;
        }
    }
    SampleSet::new(ctx, samples, "random".as_ref()).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn ml_cur_keeps_its_promises(
        n in 20usize..150, c in 0usize..4, w in 1usize..5, k in 1usize..5, modes in 1usize..4,
        noise in 1e-3f64..0.5, share in 0.05f64..0.9, seed in any::<u64>(),
    ) {
        let set = data(n, c, w, modes, noise, seed);
        // A feasible n_eff: at most N / K.
        let n_eff = (share * n as f64 / k as f64).max(1.0);
        let params = MlCurParams::new(k)
            .alpha(Alpha::Auto(EffectiveSamples::Count(n_eff.floor() as usize)))
            .max_iter(25)
            .seed(seed)
            .check()
            .unwrap();
        let fit = mlcur::fit(&set, &params).unwrap();
        prop_assert!(all_finite(&fit.model));
        for row in fit.weights.rows() {
            let total: f64 = row.iter().sum();
            prop_assert!((total - 1.0).abs() < 1e-9, "a curriculum sums to {}", total);
            prop_assert!(row.iter().all(|v| *v >= 0.0 && v.is_finite()));
        }
        let target = n_eff.floor();
        for it in &fit.report.trace {
            prop_assert!(it.objective.is_finite() && it.avg_log_likelihood.is_finite());
            for (e, a) in it.effective_samples.iter().zip(&it.alpha) {
                prop_assert!(
                    *e >= target * (1.0 - 1e-6) || *a >= mlcur_train::ALPHA_MAX * 0.999,
                    "iteration {}: {} effective samples for n_eff {} (alpha {})", it.iteration, e, target, a
                );
            }
        }
    }

    #[test]
    fn em_is_finite_and_its_responsibilities_cover_the_data(
        n in 20usize..150, c in 0usize..4, w in 1usize..5, k in 1usize..5, modes in 1usize..4,
        noise in 1e-3f64..0.5, seed in any::<u64>(),
    ) {
        let set = data(n, c, w, modes, noise, seed);
        let fit = em::fit(&set, &EmParams::new(k).max_iter(25).seed(seed).check().unwrap()).unwrap();
        prop_assert!(all_finite(&fit.model));
        for it in &fit.report.trace {
            prop_assert!(it.objective.is_finite());
            let total: f64 = it.effective_samples.iter().sum();
            prop_assert!((total - n as f64).abs() < 1e-6 * n as f64, "responsibilities sum to {}", total);
        }
    }
}
