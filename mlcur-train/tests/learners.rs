//! The learners on data generated here, with known answers.

use faer::Mat;
use mlcur_train::{
    Ablation, Alpha, EffectiveSamples, EmParams, Init, MlCurParams, Overcommit, SampleSet,
    TrainError, em, knn::Knn, mlcur,
};
#[path = "common/data.rs"]
mod data;
use data::{linear_data, major_mode, minor_offset, set, two_mode_data};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

#[test]
fn a_single_expert_recovers_a_linear_gaussian_map() {
    let (data, a) = linear_data(2000, 0.1, 1);
    let em = em::fit(&data, &EmParams::new(1).check().unwrap()).unwrap();
    let cur = mlcur::fit(
        &data,
        &MlCurParams::new(1).alpha(Alpha::Auto(EffectiveSamples::Fraction(0.9))).check().unwrap(),
    )
    .unwrap();
    for model in [&em.model, &cur.model] {
        for i in 0..3 {
            for j in 0..3 {
                let got = model.experts[0].matrix[(i, j)];
                assert!((got - a[i][j]).abs() < 0.03, "A[{i}][{j}] = {got}, expected {}", a[i][j]);
            }
        }
    }
    // EM's noise estimate: the covariance factor's diagonal is about the noise sd.
    let l = em.model.experts[0].covariance_cholesky.as_ref().unwrap();
    assert!((l[(0, 0)] - 0.1).abs() < 0.01, "{}", l[(0, 0)]);
}

#[test]
fn em_averages_two_modes_where_ml_cur_picks_the_larger() {
    let data = two_mode_data(300, 2);
    // Both from one k-means++ start: the comparison is of the optimum each method moves to
    // from the same clusters (with ten starts EM finds a split here that does not average).
    let one = |p: EmParams| p.init(Init::KMeansPlusPlus).n_init(1);
    let em = em::fit(&data, &one(EmParams::new(2).seed(3)).check().unwrap()).unwrap();
    // n_eff = 25% of N = 150 is more than a minor mode holds (90), so no component can settle
    // on one; each covers a region's larger mode (210).
    let cur = mlcur::fit(
        &data,
        // Of ten starts, the best objective is a split that takes the minor modes in
        // (BENCHMARKS.md, "Starts": the objective does not always rank first the split a task
        // wants).
        &MlCurParams::new(2)
            .seed(3)
            .init(Init::KMeansPlusPlus)
            .n_init(1)
            .alpha(Alpha::Auto(EffectiveSamples::Fraction(0.25)))
            .check()
            .unwrap(),
    )
    .unwrap();
    let mut em_err = 0.0f64;
    let mut em_between = 0;
    let mut cur_err = 0.0f64;
    let mut count = 0;
    for region in 0..2 {
        for t in 0..20 {
            let c = if region == 0 { 0.05 + 0.045 * t as f64 } else { 4.05 + 0.045 * t as f64 };
            let (major, minor) =
                (major_mode(c, region), major_mode(c, region) + minor_offset(region));
            let e = em.model.predict(&[c]).1[0];
            let m = cur.model.predict(&[c]).1[0];
            em_err = em_err.max((e - major).abs());
            cur_err = cur_err.max((m - major).abs());
            if e < major - 0.3 && e > minor + 0.3 {
                em_between += 1;
            }
            count += 1;
        }
    }
    assert!(cur_err < 0.1, "ML-Cur is {cur_err} off the larger mode");
    assert!(em_err > 0.8, "EM is only {em_err} off the larger mode");
    assert!(
        em_between >= count / 2,
        "EM predicts between the modes for {em_between} of {count} contexts"
    );
}

#[test]
fn alpha_meets_the_entropy_constraint_and_weights_stay_normalised() {
    let data = two_mode_data(200, 4);
    let n_eff = 50.0;
    let fit = mlcur::fit(
        &data,
        &MlCurParams::new(3)
            .seed(5)
            .alpha(Alpha::Auto(EffectiveSamples::Count(50)))
            .check()
            .unwrap(),
    )
    .unwrap();
    for t in &fit.report.trace {
        for (o, e) in t.effective_samples.iter().enumerate() {
            if t.alpha[o] < mlcur_train::ALPHA_MAX {
                assert!(
                    (e.ln() - f64::ln(n_eff)).abs() < 1e-6,
                    "iteration {}: exp(H) = {e}",
                    t.iteration
                );
            }
        }
    }
    for row in fit.weights.rows() {
        let sum: f64 = row.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!(row.iter().all(|w| *w > 0.0 && *w < 1.0));
    }
    assert_eq!(fit.report.n_eff, Some(50.0));
}

#[test]
fn ablations_change_what_they_should() {
    let data = two_mode_data(200, 6);
    let base = MlCurParams::new(2).seed(7).alpha(Alpha::Auto(EffectiveSamples::Fraction(0.15)));
    let fit =
        |ablation| mlcur::fit(&data, &base.clone().ablation(ablation).check().unwrap()).unwrap();
    let full = fit(Ablation::default());

    // No data weights: every component sees all data equally, so they are all the same fit.
    let flat = fit(Ablation { no_data_weights: true, ..Ablation::default() });
    assert!(
        flat.weights.rows().iter().all(|row| row.iter().all(|w| (w - 1.0 / 400.0).abs() < 1e-15))
    );
    let (e0, e1) = (&flat.model.experts[0].matrix, &flat.model.experts[1].matrix);
    assert!((e0[(0, 0)] - e1[(0, 0)]).abs() < 1e-9 && (e0[(1, 0)] - e1[(1, 0)]).abs() < 1e-9);

    // Without responsibilities nothing makes the components divide the data: on one linear
    // mode they pile onto the same samples.
    let single = set(
        (0..300).map(|i| vec![i as f64 / 75.0]).collect(),
        (0..300).map(|i| vec![0.5 * i as f64 / 75.0 + 0.01 * ((i * 7) % 5) as f64]).collect(),
    );
    let base1 = MlCurParams::new(2).seed(7).alpha(Alpha::Auto(EffectiveSamples::Fraction(0.3)));
    let fit1 =
        |ablation| mlcur::fit(&single, &base1.clone().ablation(ablation).check().unwrap()).unwrap();
    let overlap = |w: &[Vec<f64>]| w[0].iter().zip(&w[1]).map(|(a, b)| a.min(*b)).sum::<f64>();
    let shared = fit1(Ablation::default());
    let nores = fit1(Ablation { no_responsibilities: true, ..Ablation::default() });
    assert!(
        overlap(nores.weights.rows()) > 0.03
            && overlap(nores.weights.rows()) > 100.0 * overlap(shared.weights.rows()),
        "{} vs {}",
        overlap(nores.weights.rows()),
        overlap(shared.weights.rows())
    );

    // Without context components during training the context Gaussians, fitted afterwards on
    // curricula that ignored locality, are wider.
    let spread = |m: &mlcur_train::MixtureModel| -> f64 {
        match &m.gating {
            mlcur_train::GatingModel::Context { precision_cholesky, .. } => {
                precision_cholesky.iter().map(|l| 1.0 / l[(0, 0)]).sum::<f64>()
            }
            _ => unreachable!(),
        }
    };
    let nonlocal = fit(Ablation { no_context_components: true, ..Ablation::default() });
    assert!(
        spread(&nonlocal.model) > 1.5 * spread(&full.model),
        "{} vs {}",
        spread(&nonlocal.model),
        spread(&full.model)
    );
}

#[test]
fn too_many_effective_samples_is_an_error_or_a_reported_adjustment() {
    let data = two_mode_data(50, 8);
    let params = MlCurParams::new(4).alpha(Alpha::Auto(EffectiveSamples::Count(40)));
    match mlcur::fit(&data, &params.clone().check().unwrap()) {
        Err(TrainError::Infeasible(m)) => assert!(m.contains("exceeds N = 100"), "{m}"),
        other => panic!("{other:?}"),
    }
    let fit = mlcur::fit(&data, &params.overcommit(Overcommit::Adjust).check().unwrap()).unwrap();
    assert_eq!(fit.report.n_eff, Some(22.5));
    assert!(fit.report.warnings.iter().any(|w| w.contains("n_eff lowered from 40")));
}

#[test]
fn same_seed_same_model_bytes_and_restarts_keep_the_best() {
    let data = two_mode_data(100, 9);
    for init in Init::ALL {
        let p = MlCurParams::new(2).seed(11).init(init).n_init(3).check().unwrap();
        let a = mlcur::fit(&data, &p).unwrap();
        let b = mlcur::fit(&data, &p).unwrap();
        let bytes = |f: &mlcur::MlCurFit| f.model.to_bytes(mlcur_core::ScalarType::F64).unwrap();
        assert_eq!(bytes(&a), bytes(&b), "{init:?}");
        let best = a.report.init_objectives.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(a.report.init_objectives[a.report.best_init], best, "{init:?}");
        assert_eq!(a.report.objective(), best, "{init:?}");
        // The first restart of a mixed policy is k-means++, the second random.
        let kinds: Vec<Init> = (0..3).map(|r| init.for_restart(r)).collect();
        assert_eq!(a.report.init_kinds, kinds);
        // The kept restart is restart best_init run alone (seed + r, its own kind).
        let alone = MlCurParams::new(2)
            .seed(11 + a.report.best_init as u64)
            .init(kinds[a.report.best_init])
            .n_init(1)
            .check()
            .unwrap();
        assert_eq!(bytes(&a), bytes(&mlcur::fit(&data, &alone).unwrap()), "{init:?}");
        let e = EmParams::new(2).seed(11).init(init).n_init(3).check().unwrap();
        let em_fit = em::fit(&data, &e).unwrap();
        assert_eq!(em_fit.report.init_kinds, kinds);
        let best = em_fit.report.init_objectives.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(em_fit.report.objective(), best, "EM {init:?}");
    }
    assert_eq!(Init::Mixed.for_restart(0), Init::KMeansPlusPlus);
    assert_eq!(Init::Mixed.for_restart(1), Init::Random);
}

#[test]
fn unconditional_mixtures_have_zero_dimensional_contexts() {
    // Two clusters in 2-D, no context.
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let ws: Vec<Vec<f64>> = (0..300)
        .map(|i| {
            let m = if i % 3 == 0 { [-3.0, 1.0] } else { [2.0, -1.0] };
            vec![
                m[0] + 0.1 * rng.sample::<f64, _>(StandardNormal),
                m[1] + 0.1 * rng.sample::<f64, _>(StandardNormal),
            ]
        })
        .collect();
    let data =
        SampleSet::new(Mat::zeros(300, 0), Mat::from_fn(300, 2, |i, j| ws[i][j]), "gmm".as_ref())
            .unwrap();
    let em = em::fit(&data, &EmParams::new(2).check().unwrap()).unwrap();
    let cur = mlcur::fit(&data, &MlCurParams::new(2).check().unwrap()).unwrap();
    for model in [&em.model, &cur.model] {
        let mut means: Vec<f64> = model.experts.iter().map(|e| e.matrix[(0, 0)]).collect();
        means.sort_by(f64::total_cmp);
        assert!((means[0] + 3.0).abs() < 0.05 && (means[1] - 2.0).abs() < 0.05, "{means:?}");
    }
    // EM's gating is the prior: 1/3 and 2/3.
    let g = em.model.log_gating(&[]);
    let mut p: Vec<f64> = g.iter().map(|l| l.exp()).collect();
    p.sort_by(f64::total_cmp);
    assert!((p[0] - 1.0 / 3.0).abs() < 0.01, "{p:?}");
}

#[test]
fn nearest_neighbours() {
    let data = set(
        (0..20).map(|i| vec![i as f64, 0.0]).collect(),
        (0..20).map(|i| vec![10.0 * i as f64]).collect(),
    );
    let one = Knn::fit(&data, 1).unwrap();
    assert_eq!(one.predict(&[6.2, 0.0]), vec![60.0]);
    let ten = Knn::fit(&data, 10).unwrap();
    // Neighbours of 9.6: 10, 9, 11, 8, 12, 7, 13, 6, 14, 5 -> mean 9.5 -> 95.
    assert_eq!(ten.predict(&[9.6, 0.0]), vec![95.0]);
    assert!(Knn::fit(&data, 21).is_err() && Knn::fit(&data, 0).is_err());
}

#[test]
fn the_thread_count_does_not_change_the_model() {
    // 1,200 samples: 10 chunks in 3 blocks, so the partial sums really are split across threads.
    let data = two_mode_data(1200, 13);
    // The default (one start from the best of ten seedings, the widened gating), and four
    // restarts of it, which run in parallel.
    let default = MlCurParams::new(3).seed(2);
    assert_eq!(default.common.n_init, mlcur_train::DEFAULT_N_INIT);
    for p in [default.clone(), default.n_init(4)] {
        let p = p.check().unwrap();
        let bytes = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                mlcur::fit(&data, &p).unwrap().model.to_bytes(mlcur_core::ScalarType::F64).unwrap()
            })
        };
        let one = bytes(1);
        assert_eq!(one, bytes(2));
        assert_eq!(one, bytes(3));
    }
    for e in [EmParams::new(2), EmParams::new(2).n_init(3)] {
        let e = e.check().unwrap();
        let em_bytes = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                em::fit(&data, &e).unwrap().model.to_bytes(mlcur_core::ScalarType::F64).unwrap()
            })
        };
        assert_eq!(em_bytes(1), em_bytes(2));
    }
}

/// Extreme magnitudes made argmin's line search (which has no iteration limit) run forever in
/// EM's gating fit; the gating fit now has an evaluation budget (found by fuzzing).
#[test]
fn em_ends_on_data_of_extreme_magnitude() {
    let c = [1.6e-322, 6.014493550158687e-154, 1.87585068940037e-309, 8.245486516244437e136];
    let w = [0.0, 6.013470016999068e-154, 2.2556491408560256e137, 8.245486516244437e136];
    let set = SampleSet::new(
        Mat::from_fn(4, 1, |i, _| c[i]),
        Mat::from_fn(4, 1, |i, _| w[i]),
        "extreme".as_ref(),
    )
    .unwrap();
    let params = EmParams::new(2).max_iter(1).n_init(1).check().unwrap();
    // Either outcome is fine; ending is the point.
    let _ = em::fit(&set, &params);
}

#[test]
fn every_learner_fits_through_its_checked_parameters_and_a_timer_sees_every_step() {
    use mlcur_train::knn::KnnParams;
    use mlcur_train::{Fit, Observer, Step, StepTimer};
    let data = two_mode_data(60, 4);
    let cur = MlCurParams::new(2).seed(3).n_init(2).check().unwrap();
    let via_trait = cur.fit(&data).unwrap();
    let direct = mlcur::fit(&data, &cur).unwrap();
    let bytes = |m: &mlcur_train::MixtureModel| m.to_bytes(mlcur_core::ScalarType::F64).unwrap();
    assert_eq!(bytes(&via_trait.model), bytes(&direct.model));
    let em_params = EmParams::new(2).seed(3).check().unwrap();
    assert_eq!(
        em_params.fit(&data).unwrap().report.trace,
        em::fit(&data, &em_params).unwrap().report.trace
    );
    let knn = KnnParams::new(3).check().unwrap().fit(&data).unwrap();
    assert_eq!(knn.predict(&[0.2]), Knn::fit(&data, 3).unwrap().predict(&[0.2]));
    assert!(KnnParams::new(0).check().is_err());

    // A timer sees the start, and each iteration's three steps; the fit is the same under it.
    #[derive(Default)]
    struct Count(std::sync::Mutex<Vec<Step>>, StepTimer);
    impl Observer for Count {
        fn step(&self, restart: usize, step: Step, run: &mut dyn FnMut()) {
            self.0.lock().unwrap().push(step);
            self.1.step(restart, step, run);
        }
    }
    let count = Count::default();
    let observed = mlcur::fit_observed(&data, &cur, &count).unwrap();
    assert_eq!(observed.report.trace, direct.report.trace);
    let steps = count.0.lock().unwrap().clone();
    // Every iteration of both restarts: at least the kept restart's.
    let iterations = steps.iter().filter(|s| **s == Step::MStep).count();
    assert_eq!(steps.iter().filter(|s| **s == Step::Start).count(), 2, "one start per restart");
    assert_eq!(steps.iter().filter(|s| **s == Step::Densities).count(), iterations);
    assert_eq!(steps.iter().filter(|s| **s == Step::Curriculum).count(), iterations);
    assert!(iterations >= observed.report.n_iter);
    let times = count.1.times();
    assert!(
        times.m_step > std::time::Duration::ZERO && times.curriculum > std::time::Duration::ZERO
    );
}

/// ln N(w | A^T [c; 1], L L^T) up to the constant every expert shares.
fn expert_log_density(e: &mlcur_train::Expert, c: &[f64], w: &[f64]) -> f64 {
    let a = &e.matrix;
    let l = e.covariance_cholesky.as_ref().unwrap();
    let d = w.len();
    let mut y = vec![0.0; d];
    for i in 0..d {
        let mean = (0..c.len()).map(|j| a[(j, i)] * c[j]).sum::<f64>() + a[(c.len(), i)];
        let r = w[i] - mean - (0..i).map(|j| l[(i, j)] * y[j]).sum::<f64>();
        y[i] = r / l[(i, i)];
    }
    -0.5 * y.iter().map(|v| v * v).sum::<f64>() - (0..d).map(|i| l[(i, i)].ln()).sum::<f64>()
}

#[test]
fn the_gating_refit_keeps_the_experts_and_fits_each_context_gaussian_to_what_its_expert_explains() {
    use mlcur_train::{GatingFit, GatingModel};
    let data = two_mode_data(300, 2);
    let params = |g: GatingFit| MlCurParams::new(2).seed(1).gating(g).check().unwrap();
    let paper = mlcur::fit(&data, &params(GatingFit::Curricula)).unwrap();
    let refit = mlcur::fit(&data, &params(GatingFit::Responsibilities)).unwrap();
    assert_eq!(paper.model.experts, refit.model.experts);
    assert_eq!(paper.report.objective(), refit.report.objective());
    assert_eq!(refit.report.gating, Some(GatingFit::Responsibilities));
    let (n, cdim) = (data.len(), data.context_dim());
    let row = |m: &Mat<f64>, i: usize| (0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<f64>>();
    // p(o | w_i, c_i) from the experts alone, and the weighted mean and covariance of c.
    let mut resp = vec![[0.0; 2]; n];
    for (i, r) in resp.iter_mut().enumerate() {
        let (c, w) = (row(&data.contexts, i), row(&data.samples, i));
        let l: Vec<f64> =
            refit.model.experts.iter().map(|e| expert_log_density(e, &c, &w)).collect();
        let top = l[0].max(l[1]);
        let z: f64 = l.iter().map(|v| (v - top).exp()).sum();
        for o in 0..2 {
            r[o] = (l[o] - top).exp() / z;
        }
    }
    let GatingModel::Context { means, precision_cholesky, prior } = &refit.model.gating else {
        panic!("ML-Cur has a context gating");
    };
    assert_eq!(prior, &vec![0.5, 0.5]);
    let GatingModel::Context { means: paper_means, .. } = &paper.model.gating else {
        panic!("ML-Cur has a context gating");
    };
    for o in 0..2 {
        let mass: f64 = resp.iter().map(|r| r[o]).sum();
        assert!(mass > 30.0, "component {o} explains {mass} samples");
        let mean: Vec<f64> = (0..cdim)
            .map(|j| (0..n).map(|i| resp[i][o] * data.contexts[(i, j)]).sum::<f64>() / mass)
            .collect();
        for j in 0..cdim {
            assert!((means[o][j] - mean[j]).abs() < 1e-9, "{} against {}", means[o][j], mean[j]);
        }
        assert_ne!(means[o], paper_means[o], "the refit moved nothing");
        // The precision L L^T inverts the weighted covariance (plus the covariance floor).
        let cov = Mat::from_fn(cdim, cdim, |a, b| {
            let s: f64 = (0..n)
                .map(|i| {
                    resp[i][o]
                        * (data.contexts[(i, a)] - mean[a])
                        * (data.contexts[(i, b)] - mean[b])
                })
                .sum();
            s / mass + if a == b { 1e-6 } else { 0.0 }
        });
        let l = &precision_cholesky[o];
        let product = &cov * (l * l.transpose());
        for a in 0..cdim {
            for b in 0..cdim {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((product[(a, b)] - want).abs() < 1e-8, "{:?}", product);
            }
        }
    }
}
