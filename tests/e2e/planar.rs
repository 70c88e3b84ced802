//! The paper's planar result at reduced size, through the whole chain: demonstrations
//! (mlcur-sim), EM and ML-Cur fits (mlcur-train), model files evaluated by mlcur-core.

use mlcur_sim::planar::experiment::{PlanarConfig, run};

#[test]
fn ml_cur_avoids_the_obstacles_where_em_averages_into_them() {
    let cfg = PlanarConfig { n_train: 600, n_test: 100, seed: 4, ..PlanarConfig::default() };
    let result = run(&cfg).unwrap();
    let row = |name: &str| result.rows.iter().find(|r| r.method == name).unwrap().clone();
    let (em, cur, demos) = (row("EM K=2"), row("ML-Cur K=2"), row("demonstrations"));
    // The demonstrations themselves are perfect: the scoring is not what separates the methods.
    assert_eq!(demos.mode.collision_rate, 0.0);
    assert!(demos.mode.mean_distance < 1e-6);
    assert!(cur.mode.collision_rate < 0.05, "ML-Cur collides in {}", cur.mode.collision_rate);
    assert!(
        em.mode.collision_rate > cur.mode.collision_rate + 0.2,
        "EM {} vs ML-Cur {}",
        em.mode.collision_rate,
        cur.mode.collision_rate
    );
    assert!(
        em.mode.mean_distance > 2.0 * cur.mode.mean_distance,
        "EM {} vs ML-Cur {}",
        em.mode.mean_distance,
        cur.mode.mean_distance
    );
}
