//! Robot table tennis (the paper's headline experiment) in MuJoCo: the scene of `fancy-gym`
//! 0.3.0, the task's constants in [`mlcur_core::table_tennis`].

pub mod demonstrator;
pub mod episode;
pub mod playback;
pub mod plot;
pub mod racket;
pub mod run;
pub mod scene;
pub mod smoother;

#[cfg(test)]
mod tests {
    use mlcur_core::table_tennis::{CONTEXT, JOINTS, START, TABLE_HEIGHT};

    use super::demonstrator::{Stroke, TableTennisDemonstrator, control_period};
    use super::episode::{Strike, play, play_watched};
    use super::playback::{projection, reference_f64};
    use super::scene::Scene;

    /// The arm held at its start for the whole episode.
    fn still(steps: usize) -> Vec<([f64; JOINTS], [f64; JOINTS])> {
        vec![(START, [0.0; JOINTS]); steps]
    }

    #[test]
    fn the_ball_flies_as_launched_and_bounces_on_the_robots_side() {
        let scene = Scene::load().expect("run bash tests/scripts/setup.sh");
        let context: [f64; CONTEXT] = [-0.6, 0.3, -0.6, 0.0];
        let (mut bounce, mut t) = (None, 0.0);
        let dt = scene.model.opt().timestep;
        assert_eq!(dt, mlcur_core::table_tennis::TIMESTEP, "the scene's time step");
        let mut previous_z = f64::INFINITY;
        play_watched(&scene, &context, &still(100), &mut |data| {
            t += dt;
            let p = scene.ball_position(data);
            if bounce.is_none() && p[2] > previous_z && p[2] < TABLE_HEIGHT + 0.1 {
                bounce = Some((t, p));
            }
            previous_z = p[2];
        });
        let (t, p) = bounce.expect("the ball bounces");
        // The environment's launch lands on the robot's half after about half a second.
        assert!((0.45..0.6).contains(&t), "bounce at {t} s");
        assert!((0.6..0.8).contains(&p[0]) && (p[1] - 0.3).abs() < 1e-6, "bounce at {p:?}");
    }

    #[test]
    fn an_arm_that_does_not_move_misses_and_an_invalid_reference_is_refused_or_stopped() {
        let scene = Scene::load().expect("run bash tests/scripts/setup.sh");
        let context = [-0.6, 0.3, -0.6, 0.0];
        let s = play(&scene, &context, &still(10));
        assert!(s.within_bounds && !s.hit && !s.valid && s.landing.is_none(), "{s:?}");
        let mut bad = still(10);
        bad[5].0[3] = 3.2;
        assert!(!play(&scene, &context, &bad).within_bounds);
        assert!(matches!(play(&scene, &context, &[]), Strike { within_bounds: false, .. }));
        assert!(!s.physics_failed);
        let mut broken = still(10);
        broken[5].1[0] = f64::NAN;
        let s = play(&scene, &context, &broken);
        assert!(s.physics_failed && !s.valid && s.steps == 6, "{s:?}");
    }

    #[test]
    fn demonstrations_are_valid_strikes_both_ways_and_their_projections_strike_too() {
        let scene = Scene::load().expect("run bash tests/scripts/setup.sh");
        let demonstrator = TableTennisDemonstrator::default();
        let (demos, tried) = demonstrator.generate(&scene, 16, 5).unwrap();
        assert_eq!(demos.len(), 16, "16 valid strikes from {tried} candidate contexts");
        assert!(
            demos
                .iter()
                .all(|d| d.strike.valid && d.trajectory.len() == super::demonstrator::STEPS)
        );
        let forehand = demos.iter().filter(|d| d.stroke == Stroke::Forehand).count();
        assert!(
            (1..16).contains(&forehand),
            "{forehand} of 16 forehand: both ways are demonstrated"
        );
        // The stored positions, projected on the task's basis and played back with the ProMP's
        // own velocities, strike as the demonstrations did (the demonstrator keeps its
        // references inside that basis).
        let period = control_period(&scene);
        let p = projection(&demos, period, mlcur_core::table_tennis::BASIS).unwrap();
        let valid = (0..demos.len())
            .filter(|&i| {
                let w: Vec<f64> =
                    (0..p.samples.sample_dim()).map(|j| p.samples.samples[(i, j)]).collect();
                play(&scene, &demos[i].context, &reference_f64(&p.settings, &w, period)).valid
            })
            .count();
        assert!(valid >= 15, "{valid} of 16 projected demonstrations are valid strikes");
        // Seeded and independent of the thread count.
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let (again, _) = one.install(|| demonstrator.generate(&scene, 4, 5)).unwrap();
        assert_eq!(again[..], demos[..4]);
    }
}
