//! The firmware check under QEMU agrees bit for bit with the host running the same f32 code.

use mlcur_tests::qemu;

type PandaModel = mlcur_core::panda::Model<f32, { mlcur_core::panda::COMPONENTS }>;

#[test]
fn firmware_output_is_bit_identical_to_the_host() {
    qemu::build().unwrap();
    let report = qemu::parse(&qemu::run("mlcur-firmware-check").unwrap()).unwrap();

    let bytes = std::fs::read(qemu::model_file()).unwrap();
    let mut model = Box::new(PandaModel::zeroed());
    model.decode_into(&bytes).unwrap();

    assert_eq!(report.contexts.len(), 4);
    let mut compared = 0usize;
    let mut peaks_differ = 0;
    let l = &report.limits;
    assert_eq!(l.len(), 21, "the guard's limits");
    let part = |k: usize| -> [f32; 7] { l[7 * k..7 * k + 7].try_into().unwrap() };
    let limits = mlcur_core::JointLimits::new(part(0), part(1), part(2)).unwrap();
    let (mut falls_back, mut refuses) = (0, 0);
    for (&i, ctx) in &report.contexts {
        let ctx: [f32; 4] = ctx.as_slice().try_into().unwrap();
        let mut gating = [0.0f32; 12];
        let best = model.mixture().gating(&ctx, &mut gating).unwrap();
        let (fw_best, fw_gating) = &report.gating[&i];
        assert_eq!(*fw_best, best, "context {i}");
        // Tolerance: 0 ulp. Both sides run the same code with IEEE single precision and libm's
        // exp/log, and Rust never contracts a*b+c into an FMA, so every bit must agree.
        assert_eq!(bits(fw_gating), bits(&gating), "gating of context {i}");
        let peak = model.mixture().choose(&ctx, mlcur_core::Rule::HighestPeak).unwrap();
        assert_eq!(report.peak[&i], peak, "highest-peak component of context {i}");
        if peak != best {
            peaks_differ += 1;
        }
        let mut w = [0.0f32; 140];
        let rule = mlcur_core::Rule::HighestPeak;
        let guarded = model.weights_within_limits(&ctx, rule, None, 200, &limits, &mut w).ok();
        assert_eq!(report.guarded[&i], guarded, "limits guard at context {i}");
        falls_back += usize::from(guarded.is_some_and(|o| o != peak));
        refuses += usize::from(guarded.is_none());
        model.weights(&ctx, &mut w).unwrap();
        assert_eq!(bits(&report.weights[&i]), bits(&w), "weights of context {i}");
        for (t, s) in model.promp().steps(&w, None, 25).unwrap().enumerate() {
            let (p, v) = &report.steps[&(i, t)];
            assert_eq!(bits(p), bits(&s.position), "position, context {i} step {t}");
            assert_eq!(bits(v), bits(&s.velocity), "velocity, context {i} step {t}");
            compared += 14;
        }
        compared += 12 + 140;
    }
    assert_eq!(compared, 4 * (12 + 140 + 25 * 14));
    // The counters ran (their targets are reported by `firmware-report`, see BENCHMARKS.md).
    assert!(report.instructions_per_step > 0 && report.instructions_per_context > 0);
    assert!(report.instructions_per_context_peak > 0);
    // The model's experts differ in sharpness, so the rules differ somewhere and the check above
    // compares a choice of its own.
    assert!(peaks_differ > 0, "the highest peak is the most likely component at every context");
    // The guard's limits make it fall back and refuse somewhere, so both paths are compared.
    assert!(falls_back > 0 && refuses > 0, "guard: {falls_back} fall back, {refuses} refuse");
    assert!(report.instructions_per_check > 0);
    assert!(report.stack_decode > 0 && report.stack_inference > 0);
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_firmware_collision_check_picks_as_the_host_and_mujoco_confirms() {
    use mlcur_core::panda::{COMPONENTS as K, SAFETY};
    use mlcur_sim::panda::fits::firmware_model;
    use mlcur_sim::panda::geometry::PandaGeometry;
    use mlcur_sim::panda::playback::{
        BETWEEN, core_trajectory, interpolated, mujoco_passes, nearest_approach, play, steps_at,
    };
    use mlcur_sim::panda::scene::Scene;
    use mlcur_sim::panda::selection::Selection;

    let scene = Scene::load().expect("MuJoCo and the Panda: run bash tests/scripts/setup.sh");
    let geometry = PandaGeometry::from_scene(&scene).unwrap();
    // The firmware's module is what the MuJoCo model gives today.
    let module = mlcur_tests::root().join("tests/firmware/src/panda.rs");
    assert!(
        std::fs::read_to_string(&module).unwrap() == geometry.firmware_source(),
        "{} is out of date: cargo run -p mlcur-sim -- panda-firmware --rust {}",
        module.display(),
        module.display()
    );
    qemu::build().unwrap();
    let report = qemu::parse_clearance(&qemu::run("clearance").unwrap()).unwrap();
    let bytes = std::fs::read(mlcur_tests::root().join("models/panda-obstacles.mlcur")).unwrap();
    let model = firmware_model::<K>(&bytes).unwrap();
    assert_eq!(report.steps, steps_at(&model, 50.0));
    let chain = geometry.chain().unwrap();
    let rule = mlcur_core::Rule::HighestPeak;
    let (mut fell_back, mut refused) = (0, 0);
    assert_eq!(report.contexts.len(), 9);
    assert!(report.instructions_step_far > 0 && report.instructions_step_near > 0);
    for (i, ctx) in &report.contexts {
        let c64 = ctx.map(f64::from);
        let host = Selection::FirmwareCheck {
            rule,
            limits: &geometry.limits,
            chain: &chain,
            safety: SAFETY,
        }
        .trajectory(&*model, &c64, 50.0);
        let (fw, instructions) = report.picks[i];
        assert_eq!(
            fw,
            host.as_ref().map(|h| h.0),
            "context {i}: firmware and host pick differently"
        );
        assert!(instructions > 0);
        match host {
            Some((o, traj)) => {
                let r = play(&scene, &c64, &traj, 50.0);
                assert!(
                    !r.obstacle_contact
                        && !r.out_of_range
                        && r.peak_speed <= 1.0
                        && r.distance < 0.02,
                    "context {i}: MuJoCo finds the firmware's pick unsafe: {r:?}"
                );
                // Clear between the states too, where the controller interpolates.
                let gap = nearest_approach(&scene, &c64, &interpolated(&traj, BETWEEN), 0.01);
                assert!(gap > 0.0, "context {i}: the pick touches between states ({gap} m)");
                fell_back += usize::from(o != model.mixture().choose(ctx, rule).unwrap());
            }
            None => {
                refused += 1;
                // Where the firmware refuses, MuJoCo finds every component unsafe too: a
                // contact, a limit (the check keeps 5 % of the speed back), the goal missed, or
                // an obstacle nearer than the check's safety distance and sweep allowance, at
                // the states or between them.
                for o in 0..K {
                    let mut w = [0.0f32; 140];
                    model.mixture().expert_mean(o, ctx, &mut w).unwrap();
                    let traj = core_trajectory(&model, &w, 50.0);
                    let passes = mujoco_passes(&scene, &c64, &traj, 50.0);
                    assert!(!passes, "context {i}: MuJoCo finds component {o} safe");
                }
            }
        }
    }
    // Both paths of the fallback run on the device.
    assert!(fell_back >= 1 && refused >= 1, "{fell_back} fall back, {refused} refuse");
    assert!(report.stack > 0);
}

#[test]
fn the_table_tennis_firmware_matches_the_host_bit_for_bit() {
    use mlcur_core::table_tennis::{CONTEXT, CONTROL_RATE, Model, WEIGHTS};
    use mlcur_sim::table_tennis::playback::reference_core;

    qemu::build().unwrap();
    let report = qemu::parse_table_tennis(&qemu::run("table_tennis").unwrap()).unwrap();
    let contexts: Vec<[f32; CONTEXT]> =
        report.contexts.values().map(|c| c.as_slice().try_into().unwrap()).collect();
    assert_eq!(contexts.len(), 4);
    let period = 1.0 / CONTROL_RATE;
    let mut compared = 0;
    fn check<const K: usize>(
        report: &qemu::TableTennisReport,
        contexts: &[[f32; CONTEXT]],
        period: f64,
        compared: &mut usize,
    ) {
        let path = mlcur_tests::root().join(format!("models/table-tennis-k{K}.mlcur"));
        let mut model = Box::new(Model::<f32, K>::zeroed());
        model.decode_into(&std::fs::read(&path).unwrap()).unwrap();
        for (i, ctx) in contexts.iter().enumerate() {
            let mut w = [0.0f32; WEIGHTS];
            let host = model.mixture().predict(ctx, &mut w).ok();
            let fw = report.weights.get(&(K, i)).expect("every context is reported");
            assert_eq!(fw.as_ref().map(|f| f.0), host, "K = {K}, context {i}: component");
            let Some((_, fw_w)) = fw else { continue };
            assert_eq!(bits(fw_w), bits(&w), "K = {K}, context {i}: weights");
            let reference = reference_core(&model, &w, period);
            assert_eq!(reference.len(), 150, "a reference sample every control step");
            for (t, (q, qd)) in reference.iter().enumerate() {
                let (p, v) = &report.steps[&(K, i, t)];
                let q32: Vec<f32> = q.iter().map(|&x| x as f32).collect();
                let qd32: Vec<f32> = qd.iter().map(|&x| x as f32).collect();
                assert_eq!(bits(p), bits(&q32), "K = {K}, context {i}, step {t}: positions");
                assert_eq!(bits(v), bits(&qd32), "K = {K}, context {i}, step {t}: velocities");
                *compared += 1;
            }
        }
    }
    check::<20>(&report, &contexts, period, &mut compared);
    check::<60>(&report, &contexts, period, &mut compared);
    // The far context is outside the training range: the core still answers (the component
    // nearest in context), so every context of both models was compared.
    assert_eq!(compared, 2 * 4 * 150);
    assert!(report.instructions_per_context[&20] > 0 && report.instructions_per_context[&60] > 0);
    assert!(report.instructions_per_step > 0);
}
