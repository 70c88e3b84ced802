//! The core's trajectories checked against the MuJoCo Panda: a model trained on generated
//! demonstrations is decoded by `mlcur-core` in f32 (the firmware's type), evaluated step by step
//! as firmware would, and played back in MuJoCo; the same model in f64 on the host agrees.

use mlcur_core::panda::{GOAL_TOLERANCE, SAFETY, WEIGHTS};
use mlcur_core::{Clearance, Cylinder, Goal, Rule, ScalarType};
use mlcur_sim::panda::demonstrator::{PandaDemo, PandaDemonstrator};
use mlcur_sim::panda::fits::{
    FirmwareModel, HostModel, K_CHECKED, N_EFF_CHECKED, PandaConfig, PandaModel, firmware_model,
    fit_ml_cur, projection,
};
use mlcur_sim::panda::geometry::PandaGeometry;
use mlcur_sim::panda::playback::{
    BETWEEN, core_trajectory, interpolated, mujoco_passes, nearest_approach, play, steps_at, track,
};
use mlcur_sim::panda::scene::{
    GOAL_X, HEIGHT, JOINTS, OBSTACLE_RADIUS, OBSTACLE_TOP, OBSTACLE_X, Scene,
};
use mlcur_sim::panda::selection::Selection;

#[test]
fn core_trajectories_are_safe_reach_the_goal_and_match_f64() {
    let scene = Scene::load().expect("MuJoCo and the Panda: run bash tests/scripts/setup.sh");
    let cfg = PandaConfig::default();
    let demos = PandaDemonstrator::default().generate(&scene, cfg.n_train, 7);
    let p = projection(&demos, cfg.rate).unwrap();
    let trained = fit_ml_cur(&p, &cfg).unwrap();
    let model = trained.model;
    let fw: Box<FirmwareModel> = firmware_model(&model.to_bytes(ScalarType::F32).unwrap()).unwrap();
    let mut host = Box::new(HostModel::zeroed());
    host.decode_into(&model.to_bytes(ScalarType::F64).unwrap()).unwrap();

    // Contexts where the demonstrations are: the training contexts. Both of the core's rules,
    // each on the firmware's path (f32 gating, f32 ProMP step by step).
    let (mut free, mut checked, mut worst_gap, mut distance_sum) = (0, 0, 0.0f64, 0.0);
    let mut peak_free = 0;
    // The highest-peak trajectories that are safe in kinematic playback, to track in the physics.
    let mut to_track = Vec::new();
    for d in demos.iter().take(60) {
        for rule in [Rule::MostLikely, Rule::HighestPeak] {
            let c32 = d.context.map(|v| v as f32);
            let mut w32 = [0.0f32; WEIGHTS];
            let o = fw.mixture().predict_by(&c32, rule, &mut w32).unwrap();
            let (picked, traj) =
                Selection::Rule(rule).trajectory(&fw, &d.context, cfg.rate).unwrap();
            assert_eq!(picked, o);
            assert_eq!(traj, core_trajectory(&fw, &w32, cfg.rate));
            let result = play(&scene, &d.context, &traj, cfg.rate);
            if rule == Rule::MostLikely {
                // Limits hold on every trajectory of the most likely component, safe or not.
                assert!(!result.out_of_range, "joint limits violated at {:?}", d.context);
                assert!(result.peak_speed <= 1.0, "velocity limit exceeded: {}", result.peak_speed);
            }
            // A joint-limit violation counts as a collision, as in the task's scores.
            let limits = result.out_of_range || result.peak_speed > 1.0;
            if !result.obstacle_contact && !limits {
                if rule == Rule::MostLikely {
                    free += 1;
                    distance_sum += result.distance;
                } else {
                    peak_free += 1;
                    to_track.push((d.context, traj.clone()));
                }
                // Within 2 cm each (the paper's methods reach about 2 cm on average on human
                // data).
                assert!(
                    result.distance < 0.02,
                    "goal missed by {} m at {:?} ({rule:?})",
                    result.distance,
                    d.context
                );
            }
            // f64 on the host: the same trajectory within f32 precision (where the choice of
            // component agrees).
            let mut w64 = [0.0f64; WEIGHTS];
            if host.mixture().predict_by(&d.context, rule, &mut w64).unwrap() == o {
                let steps = traj.len();
                for (t, s) in host.promp().steps(&w64, None, steps).unwrap().enumerate() {
                    for j in 0..JOINTS {
                        worst_gap = worst_gap.max((s.position[j] - traj[t][j]).abs());
                    }
                }
                checked += 1;
            }
        }
    }
    eprintln!(
        "collision-free of 60: most likely component {free} (mean goal distance {:.4} m), \
         highest peak {peak_free}; f32 = f64 choice on {checked} of 120, largest f32-f64 gap \
         {worst_gap:.2e} rad",
        distance_sum / free.max(1) as f64
    );
    assert!(checked >= 110, "the f32 and f64 choices disagree on {} of 120", 120 - checked);
    assert!(worst_gap < 1e-4, "f32 and f64 trajectories differ by {worst_gap} rad");
    assert!(
        distance_sum / free as f64 <= 0.005,
        "mean goal distance {} m",
        distance_sum / free as f64
    );
    // Most training contexts are collision-free; the rest are where the demonstrations took a
    // rarer way than the component that wins there (the model keeps the main ways, by design).
    assert!(free >= 36, "only {free} of 60 trajectories at training contexts are collision-free");
    // The highest-peak rule avoids the broad experts of the components that mix ways: the rule
    // to use on firmware.
    assert!(peak_free >= free + 6, "highest peak {peak_free} of 60, most likely component {free}");
    assert!(peak_free >= 45, "only {peak_free} of 60 collision-free with the highest-peak rule");
    // With the limits guard, the way to run the rule on firmware: the core checks the
    // trajectory against the Panda's joint ranges and speed limits before the movement and falls
    // back to the next component in the rule's order. Every trajectory it lets through respects
    // the limits in playback, and it loses no safe context.
    let limits = mlcur_core::panda::limits::<f32>().unwrap();
    let (mut guarded_free, mut fell_back, mut refused) = (0, 0, 0);
    for d in demos.iter().take(60) {
        let c32 = d.context.map(|v| v as f32);
        let chosen = fw.mixture().choose(&c32, Rule::HighestPeak).unwrap();
        let Some((o, traj)) = Selection::LimitsGuard { rule: Rule::HighestPeak, limits: &limits }
            .trajectory(&fw, &d.context, cfg.rate)
        else {
            refused += 1;
            continue;
        };
        fell_back += usize::from(o != chosen);
        let r = play(&scene, &d.context, &traj, cfg.rate);
        assert!(
            !r.out_of_range && r.peak_speed <= 1.0,
            "the guard let a trajectory past the limits at {:?}: {r:?}",
            d.context
        );
        if !r.obstacle_contact && r.distance < 0.02 {
            guarded_free += 1;
        }
    }
    eprintln!(
        "limits guard: {guarded_free} of 60 collision-free and on the goal, {fell_back} fell back \
         to a later component, {refused} refused"
    );
    assert!(
        guarded_free >= peak_free,
        "the guard lost safe contexts: {guarded_free} < {peak_free}"
    );
    assert!(refused <= 1, "the guard refused to move at {refused} training contexts");
    // With a check of the controller's own on top (the scene stands in for the robot's collision
    // test), the core falls back until a trajectory passes: every one it returns is collision-free
    // in playback, and it finds one at most contexts (the rest have no safe component).
    let (mut checked_free, mut checked_moved) = (0, 0);
    for d in demos.iter().take(60) {
        let rule = Rule::HighestPeak;
        let Some((_, traj)) = Selection::SceneCheck { rule, limits: &limits, scene: &scene }
            .trajectory(&fw, &d.context, cfg.rate)
        else {
            continue;
        };
        checked_moved += 1;
        let r = play(&scene, &d.context, &traj, cfg.rate);
        assert!(!r.out_of_range && r.peak_speed <= 1.0, "limits at {:?}: {r:?}", d.context);
        if !r.obstacle_contact && r.distance < 0.02 {
            checked_free += 1;
        }
    }
    eprintln!(
        "with the controller's collision check: moves at {checked_moved} of 60, \
         {checked_free} of them collision-free and on the goal"
    );
    assert_eq!(checked_free, checked_moved, "a checked trajectory collides in playback");
    assert!(checked_moved >= 54, "only {checked_moved} of 60 pass the check (measured 56)");
    // The Panda's position actuators execute them too: tracked in the physics, they follow
    // within a few mrad and stay safe (a trajectory that passes an obstacle within the lag may
    // touch it).
    let (mut tracked_free, mut worst_lag) = (0, 0.0f64);
    for (context, traj) in &to_track {
        let r = track(&scene, context, traj, cfg.rate);
        if !r.obstacle_contact {
            assert!(!r.out_of_range && r.peak_speed <= 1.0, "limits at {context:?}: {r:?}");
            tracked_free += 1;
            worst_lag = worst_lag.max(r.lag);
        }
    }
    eprintln!(
        "tracked in the physics: {tracked_free} of {} stay collision-free, largest lag {worst_lag:.4} rad",
        to_track.len()
    );
    assert!(worst_lag < 0.01, "the arm lags the core's trajectory by {worst_lag} rad");
    assert!(tracked_free + 3 >= to_track.len(), "{tracked_free} of {} tracked", to_track.len());
    // Where each component's demonstrations are, at the mean of its context Gaussian, its
    // expert's trajectory is safe.
    let mut safe_at_means = 0;
    for o in 0..12 {
        let mean = *fw.mixture().context_mean(o).unwrap();
        let c64 = mean.map(f64::from);
        let mut w = [0.0f32; WEIGHTS];
        fw.weights(&mean, &mut w).unwrap();
        let r = play(&scene, &c64, &core_trajectory(&fw, &w, cfg.rate), cfg.rate);
        assert!(!r.out_of_range && r.peak_speed <= 1.0);
        if !r.obstacle_contact && r.distance < 0.02 {
            safe_at_means += 1;
        }
    }
    eprintln!("{safe_at_means} of 12 component means safe and on the goal");
    // Where the demonstrations are, for the component that answers: every training context whose
    // demonstration is in the curriculum of the component the gating picks there (weight of at
    // least half an effective sample) should get a collision-free trajectory.
    let (mut covered, mut covered_free) = (0, 0);
    for (i, d) in demos.iter().enumerate() {
        let mut w = [0.0f32; WEIGHTS];
        let o = fw.weights(&d.context.map(|v| v as f32), &mut w).unwrap();
        if trained.curricula[o][i] * cfg.n_eff as f64 >= 0.5 {
            covered += 1;
            let r = play(&scene, &d.context, &core_trajectory(&fw, &w, cfg.rate), cfg.rate);
            if !r.obstacle_contact && !r.out_of_range {
                covered_free += 1;
            }
        }
    }
    eprintln!(
        "{covered_free} of {covered} demonstrations in the answering curriculum are reproduced collision-free"
    );
    assert!(covered >= 100 && covered_free * 10 >= covered * 7, "{covered_free} of {covered}");
    assert!(safe_at_means >= 6, "only {safe_at_means} of 12 component means are safe");

    // The core's ProMP trajectory path on the demonstrations' own weights: f32 through the
    // firmware's code, played back in MuJoCo, reproduces the (collision-free) demonstrations
    // where they are (a few graze an obstacle through the projection's error with 20 basis
    // functions).
    let mut reproduced = 0;
    for (i, d) in demos.iter().enumerate().take(60) {
        let w32: [f32; WEIGHTS] = core::array::from_fn(|j| p.samples.samples[(i, j)] as f32);
        let r = play(&scene, &d.context, &core_trajectory(&fw, &w32, cfg.rate), cfg.rate);
        assert!(!r.out_of_range && r.peak_speed <= 1.0, "limits at {:?}", d.context);
        if !r.obstacle_contact && r.distance < 0.02 {
            reproduced += 1;
        }
    }
    eprintln!("{reproduced} of 60 demonstrations reproduced by the core from their own weights");
    assert!(
        reproduced >= 56,
        "only {reproduced} of 60 demonstrations reproduced from their weights"
    );

    // Where the collisions come from: a component whose curriculum holds one way around the
    // obstacles (at least 90 % of its weight) answers safely; the components that mix ways
    // (forced where a way has fewer demonstrations than n_eff) average them into the obstacles.
    let purity: Vec<f64> = trained
        .curricula
        .iter()
        .map(|nu| {
            let mut mass = std::collections::BTreeMap::<[i8; 3], f64>::new();
            for (d, w) in demos.iter().zip(nu) {
                *mass.entry(d.sides).or_default() += w;
            }
            mass.values().copied().fold(0.0, f64::max)
        })
        .collect();
    let (mut single, mut single_free) = (0, 0);
    for d in demos.iter().take(60) {
        let mut w = [0.0f32; WEIGHTS];
        let o = fw.weights(&d.context.map(|v| v as f32), &mut w).unwrap();
        if purity[o] >= 0.9 {
            single += 1;
            let r = play(&scene, &d.context, &core_trajectory(&fw, &w, cfg.rate), cfg.rate);
            single_free += usize::from(!r.obstacle_contact);
        }
    }
    eprintln!("single-way components answer {single} of 60 contexts, {single_free} collision-free");
    assert!(single >= 25 && single_free * 10 >= single * 9, "{single_free} of {single}");
}

/// Runs the firmware's own check (limits, the Panda's chain clear of the obstacles, the goal) at
/// every context of `demos` and plays what it returns in MuJoCo; every trajectory it moves on must
/// be collision-free, within the limits and on the goal, and where it refuses MuJoCo must find
/// no component passing ([`mujoco_passes`]). Returns the trajectories it moved on, with their
/// contexts.
fn firmware_checked<const K: usize>(
    scene: &Scene,
    geometry: &PandaGeometry,
    model: &PandaModel<f32, K>,
    demos: &[PandaDemo],
    rate: f64,
) -> Vec<([f64; 4], Vec<[f64; JOINTS]>)> {
    let chain = geometry.chain().unwrap();
    let limits = &geometry.limits;
    let mut moved = Vec::new();
    for d in demos {
        let rule = Rule::HighestPeak;
        let Some((_, traj)) =
            Selection::FirmwareCheck { rule, limits, chain: &chain, safety: SAFETY }
                .trajectory(model, &d.context, rate)
        else {
            // A refusal: MuJoCo finds no component passing either.
            for o in 0..K {
                let mut w = [0.0f32; WEIGHTS];
                model.mixture().expert_mean(o, &d.context.map(|v| v as f32), &mut w).unwrap();
                let traj = core_trajectory(model, &w, rate);
                let passes = mujoco_passes(scene, &d.context, &traj, rate);
                assert!(!passes, "refused at {:?}, but MuJoCo passes component {o}", d.context);
            }
            continue;
        };
        let r = play(scene, &d.context, &traj, rate);
        assert!(
            !r.obstacle_contact && !r.out_of_range && r.peak_speed <= 1.0 && r.distance < 0.02,
            "the firmware check let an unsafe trajectory through at {:?} (K = {K}): {r:?}",
            d.context
        );
        let between = interpolated(&traj, BETWEEN);
        let gap = nearest_approach(scene, &d.context, &between, 0.01);
        assert!(gap > 0.0, "the check's pick touches between states at {:?} ({gap} m)", d.context);
        moved.push((d.context, traj));
    }
    moved
}

#[test]
fn the_firmware_check_moves_only_on_safe_trajectories() {
    // The controller checks every state itself before it moves, with the core in f32 and no
    // MuJoCo: the joint limits, the Panda's collision hulls against the context's cylinders, the
    // last state on the goal. MuJoCo then plays what it accepted.
    let scene = Scene::load().expect("MuJoCo and the Panda: run bash tests/scripts/setup.sh");
    let cfg = PandaConfig::default();
    let demonstrator = PandaDemonstrator::default();
    let demos = demonstrator.generate(&scene, cfg.n_train, 7);
    let test = demonstrator.generate(&scene, cfg.n_test, 7 + 0x5EED_0000);
    let p = projection(&demos, cfg.rate).unwrap();
    // The paper's model.
    let paper = fit_ml_cur(&p, &cfg).unwrap().model.to_bytes(ScalarType::F32).unwrap();
    let paper: Box<FirmwareModel> = firmware_model(&paper).unwrap();
    // The model made for the check: more components on fewer demonstrations each, since the check
    // throws out the ones that do not fit a context.
    let wide = PandaConfig { components: K_CHECKED, n_eff: N_EFF_CHECKED, ..cfg.clone() };
    let wide_fit = fit_ml_cur(&p, &wide).unwrap().model;
    let wide: Box<PandaModel<f32, K_CHECKED>> =
        firmware_model(&wide_fit.to_bytes(ScalarType::F32).unwrap()).unwrap();

    let geometry = PandaGeometry::from_scene(&scene).unwrap();
    let paper_train = firmware_checked(&scene, &geometry, &paper, &demos, cfg.rate).len();
    let moved = firmware_checked(&scene, &geometry, &wide, &demos, cfg.rate);
    let wide_train = moved.len();
    let wide_test = firmware_checked(&scene, &geometry, &wide, &test, cfg.rate).len();
    eprintln!(
        "the firmware check moves, always collision-free and on the goal: K = 12 at \
         {paper_train} of 228 training contexts, K = {K_CHECKED} at {wide_train} of 228 and at \
         {wide_test} of 50 test contexts"
    );
    // Measured 215, 225 and 49 (without the check, the highest peak of K = 12 is safe at 184).
    assert!(paper_train >= 205, "K = 12: moves at only {paper_train} of 228");
    assert!(wide_train >= 222, "K = {K_CHECKED}: moves at only {wide_train} of 228");
    assert!(wide_test >= 47, "K = {K_CHECKED}: moves at only {wide_test} of 50 test contexts");
    // The same check in f64 on the host (the model, the chain, the obstacles and the goal all
    // in f64): the same component where the trajectories do not pass within rounding of a bound,
    // and the same trajectory within f32 precision.
    let mut host = Box::new(PandaModel::<f64, K_CHECKED>::zeroed());
    host.decode_into(&wide_fit.to_bytes(ScalarType::F64).unwrap()).unwrap();
    let (chain, wide64) = (geometry.chain().unwrap(), geometry.widened().unwrap());
    let chain64 = wide64.chain().unwrap();
    let steps = steps_at(&wide, cfg.rate);
    let (mut agree, mut gap) = (0, 0.0f64);
    for d in &demos {
        let rule = Rule::HighestPeak;
        let check = Selection::FirmwareCheck {
            rule,
            limits: &geometry.limits,
            chain: &chain,
            safety: SAFETY,
        };
        let f32_pick = check.trajectory(&*wide, &d.context, cfg.rate);
        let radius = f64::from((OBSTACLE_RADIUS + SAFETY) as f32);
        let obstacles: Vec<Cylinder<f64>> = (0..3)
            .map(|k| Cylinder::new(OBSTACLE_X[k], d.context[k], radius, 0.0, OBSTACLE_TOP).unwrap())
            .collect();
        let goal = Some(Goal { point: [GOAL_X, d.context[3], HEIGHT], tolerance: GOAL_TOLERANCE });
        let limits = &wide64.limits;
        let clearance = Clearance { limits, chain: &chain64, obstacles: &obstacles, goal };
        let mut w = [0.0f64; WEIGHTS];
        let f64_pick = host.weights_clear(&d.context, rule, None, steps, &clearance, &mut w).ok();
        if f64_pick == f32_pick.as_ref().map(|p| p.0) {
            agree += 1;
            if let Some((_, traj)) = &f32_pick {
                for (t, s) in host.promp().steps(&w, None, steps).unwrap().enumerate() {
                    for j in 0..JOINTS {
                        gap = gap.max((s.position[j] - traj[t][j]).abs());
                    }
                }
            }
        }
    }
    eprintln!("f64 check: the same pick at {agree} of 228, largest f32-f64 gap {gap:.2e} rad");
    assert!(agree >= 220, "the f32 and f64 checks pick differently at {} of 228", 228 - agree);
    assert!(gap < 1e-4, "f32 and f64 checked trajectories differ by {gap} rad");
    // The actuators execute them too (the first 60): within 10 mrad, so a trajectory that
    // passes an obstacle within the lag may touch it.
    let (mut tracked_free, mut worst_lag) = (0, 0.0f64);
    for (context, traj) in moved.iter().take(60) {
        let r = track(&scene, context, traj, cfg.rate);
        assert!(!r.out_of_range && r.peak_speed <= 1.0, "limits at {context:?}: {r:?}");
        tracked_free += usize::from(!r.obstacle_contact && r.distance < 0.02);
        worst_lag = worst_lag.max(r.lag);
    }
    eprintln!(
        "tracked in the physics: {tracked_free} of 60 collision-free, lag {worst_lag:.4} rad"
    );
    assert!(
        worst_lag < 0.015 && tracked_free >= 57,
        "{tracked_free} of 60 tracked, lag {worst_lag}"
    );
}

#[test]
fn the_physics_tracks_demonstrations_closely() {
    // The position actuators follow the demonstrations within a few mrad (without the velocity
    // lead of `track` the lag was two orders larger, and tracked demonstrations collided).
    // Most tracked demonstrations stay collision-free; the rest pass an obstacle so closely
    // that the mrad of lag, or a state between the 50 Hz samples the demonstrator checks,
    // touches it.
    let scene = Scene::load().expect("MuJoCo and the Panda: run bash tests/scripts/setup.sh");
    let demos = PandaDemonstrator::default().generate(&scene, 30, 11);
    let (mut free, mut worst) = (0, 0.0f64);
    for d in &demos {
        let r = track(&scene, &d.context, &d.trajectory, 50.0);
        if r.obstacle_contact {
            continue; // a contact pushes the arm: its speed and lag say nothing of the tracking
        }
        free += 1;
        assert!(!r.out_of_range && r.peak_speed <= 1.0, "limits at {:?}: {r:?}", d.context);
        assert!(r.distance < 0.01, "tracked end {} m from the goal at {:?}", r.distance, d.context);
        worst = worst.max(r.lag);
    }
    eprintln!("tracked: {free} of 30 collision-free, largest lag of those {worst:.4} rad");
    assert!(worst < 0.01, "the arm lags the reference by {worst} rad");
    assert!(free >= 25, "only {free} of 30 tracked demonstrations are collision-free");
}
