//! Robot table tennis end to end at a small size: demonstrations, fits, the core's f32
//! trajectories tracked in the physics. Averaging the two ways (forehand, backhand) fails, as
//! the paper says; ML-Cur with one component keeps one way, and with two it strikes clearly
//! more often than EM; the core's f32 path agrees with an f64 evaluation of the same file.

use mlcur_core::table_tennis::{Model, WEIGHTS};
use mlcur_core::{Rule, promp::steps_at_rate};
use mlcur_sim::table_tennis::demonstrator::control_period;
use mlcur_sim::table_tennis::episode::play;
use mlcur_sim::table_tennis::playback::{reference_core, reference_f64};
use mlcur_sim::table_tennis::run::{TableTennisConfig, run};
use mlcur_sim::table_tennis::scene::Scene;
use mlcur_train::MixtureModel;

#[test]
fn averaging_the_ways_fails_ml_cur_beats_em_at_two_components_and_f32_agrees_with_f64() {
    let scene = Scene::load().expect("run bash tests/scripts/setup.sh");
    // The default run's sizes (300 demonstrations, 100 test contexts, seed 0) with K = 1, 2.
    let cfg = TableTennisConfig { components: vec![1, 2], ..TableTennisConfig::default() };
    let r = run(&scene, &cfg).unwrap();
    let rate = |name: &str| r.rows.iter().find(|row| row.method == name).unwrap().valid_rate;
    eprintln!("{:?}", r.rows);
    assert_eq!(rate("demonstrator (projected)"), 1.0, "every projected demonstration strikes");
    // Means of neighbours or of one broad Gaussian mix forehand and backhand.
    assert!(rate("10-NN") <= 0.05 && rate("EM K=1") <= 0.05);
    assert!(rate("1-NN") >= 0.15);
    // One ML-Cur component's curriculum keeps one way (0.05 to 0.19 over 4 seeds with 200
    // demonstrations).
    assert!(rate("ML-Cur K=1") >= rate("EM K=1") + 0.03);
    // The paper's claim at small K. Over seeds 0 to 5 at these sizes ML-Cur K=2 struck at
    // 0.22 to 0.39 and EM K=2 at 0.04 to 0.16, ML-Cur ahead by 0.09 to 0.23 at every seed.
    assert!(
        rate("ML-Cur K=2") >= rate("EM K=2") + 0.08,
        "ML-Cur K=2 {} against EM K=2 {}",
        rate("ML-Cur K=2"),
        rate("EM K=2")
    );

    // The firmware's f32 path against an f64 evaluation of the same file.
    let bytes = &r.models[0].1;
    let mut core = Box::new(Model::<f32, 1>::zeroed());
    core.decode_into(bytes).unwrap();
    let wide = MixtureModel::from_bytes(bytes).unwrap();
    let settings = wide.promp.clone().unwrap();
    let period = control_period(&scene);
    assert_eq!(steps_at_rate(settings.duration.unwrap(), 1.0 / period), 150);
    let (mut same, mut gap) = (0, 0.0f64);
    for c in &r.test {
        let mut w = [0.0f32; WEIGHTS];
        core.mixture().predict_by(&c.map(|v| v as f32), Rule::MostLikely, &mut w).unwrap();
        let narrow = reference_core(&core, &w, period);
        let broad = reference_f64(&settings, &wide.predict(c).1, period);
        for ((a, _), (b, _)) in narrow.iter().zip(&broad) {
            for j in 0..7 {
                gap = gap.max((a[j] - b[j]).abs());
            }
        }
        if play(&scene, c, &narrow).valid == play(&scene, c, &broad).valid {
            same += 1;
        }
    }
    eprintln!("f32 against f64: largest joint gap {gap:.2e} rad, same outcome at {same} of 100");
    assert!(gap < 1e-4, "f32 and f64 references differ by {gap} rad");
    assert!(same >= 95, "the strike outcome differs at {} of 100 contexts", 100 - same);
}
