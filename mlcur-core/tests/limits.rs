//! Joint limits: the check of a trajectory and the fallback through the ranked components, against
//! the independent reference in `reference/`.

mod reference;

use mlcur_core::{
    Chain, Clearance, Cylinder, Goal, InputError, JointLimits, Limit, LimitsError, ModelKind, Pose,
    ProMpModel, Rule, Solid, Violation, encode, encoded_len,
};
use proptest::prelude::*;
use reference::{RefModel, random_model};

type Host = ProMpModel<f64, 3, 2, 3, 2, 4, 8, 8>;

fn host(seed: u64) -> (RefModel, Box<Host>) {
    let r = random_model(seed, ModelKind::ProMp, 3, 2, 2, 4, true);
    let mut buf = vec![0u8; encoded_len::<f64>(&r).unwrap()];
    encode::<f64>(&r, &mut buf).unwrap();
    let mut m = Box::new(Host::zeroed());
    m.decode_into(&buf).unwrap();
    (r, m)
}

/// The reference's preference order for `rule` (stable: ties keep index order).
fn reference_order(r: &RefModel, ctx: &[f64], rule: Rule) -> Vec<usize> {
    let g = r.gating(ctx);
    let key = |o: usize| match rule {
        Rule::MostLikely => g[o],
        _ => g[o].ln() - r.half_log_det(o).unwrap(),
    };
    let mut order: Vec<usize> = (0..r.k).collect();
    order.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
    order
}

/// Whether component `o`'s trajectory stays within the bounds: positions from the reference,
/// speeds from the core's velocities (checked against finite differences in `properties.rs`).
fn within(
    r: &RefModel,
    m: &Host,
    o: usize,
    ctx: &[f64; 2],
    steps: usize,
    bounds: (f64, f64, f64),
) -> bool {
    let w: [f64; 8] = r.expert_mean(o, ctx).try_into().unwrap();
    let states: Vec<_> = m.promp().steps(&w, None, steps).unwrap().collect();
    (0..steps).all(|t| {
        let p = r.positions(t as f64 / (steps - 1) as f64, &w);
        (0..2).all(|j| {
            p[j] >= bounds.0 && p[j] <= bounds.1 && states[t].velocity[j].abs() <= bounds.2
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn the_first_ranked_component_within_the_limits_is_taken(
        seed in any::<u64>(),
        c0 in -3.0..3.0f64,
        c1 in -3.0..3.0f64,
        lower in -20.0..0.0f64,
        width in 1.0..40.0f64,
        speed in 1.0..100.0f64,
        peak in any::<bool>(),
    ) {
        let (r, m) = host(seed);
        let ctx = [c0, c1];
        let rule = if peak { Rule::HighestPeak } else { Rule::MostLikely };
        let bounds = (lower, lower + width, speed);
        let limits = JointLimits::new([bounds.0; 2], [bounds.1; 2], [bounds.2; 2]).unwrap();
        let expected = reference_order(&r, &ctx, rule)
            .into_iter()
            .find(|&o| within(&r, &m, o, &ctx, 30, bounds));
        let mut w = [0.0; 8];
        let got = m.weights_within_limits(&ctx, rule, None, 30, &limits, &mut w);
        match (got, expected) {
            (Ok(o), Some(e)) => {
                prop_assert_eq!(o, e);
                prop_assert_eq!(m.promp().first_violation(&w, None, 30, &limits).unwrap(), None);
                let mean = r.expert_mean(o, &ctx);
                for j in 0..8 {
                    prop_assert!((w[j] - mean[j]).abs() <= 1e-9 * (1.0 + mean[j].abs()));
                }
            }
            (Err(InputError::NoComponentPasses), None) => {}
            other => prop_assert!(false, "{other:?}"),
        }
    }
}

/// A two-link planar arm (both joints about z, unit links along x) whose only solid is its tip.
fn planar_arm(tip: &[[f64; 3]; 1]) -> Chain<'_, f64, 2, 1> {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let at = |x: f64| Pose { rotation: identity, translation: [x, 0.0, 0.0] };
    let solid = Solid::around(2, tip, &identity, [0, 1], 0.0);
    Chain::new(at(0.0), [at(0.0), at(1.0)], [solid], tip, 2, tip[0]).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// `weights_clear` takes the first component, in the rule's order, whose tip stays out of the
    /// cylinder at every state and along the straight joint-space steps between them (tip
    /// positions by hand from the reference's trajectory), and ends within the goal's tolerance.
    #[test]
    fn the_first_ranked_component_clear_of_the_obstacle_is_taken(
        seed in any::<u64>(),
        c0 in -3.0..3.0f64,
        c1 in -3.0..3.0f64,
        centre in (-2.0..2.0f64, -2.0..2.0f64),
        radius in 0.05..1.5f64,
        peak in any::<bool>(),
        tolerance in prop::option::of(0.5..4.0f64),
    ) {
        let (r, m) = host(seed);
        let ctx = [c0, c1];
        let rule = if peak { Rule::HighestPeak } else { Rule::MostLikely };
        let tip = [[1.0, 0.0, 0.0]];
        let chain = planar_arm(&tip);
        let limits = JointLimits::new([-1e3; 2], [1e3; 2], [1e6; 2]).unwrap();
        let obstacles = [Cylinder::new(centre.0, centre.1, radius, -1.0, 1.0).unwrap()];
        let goal = tolerance.map(|t| Goal { point: [1.5, 0.5, 0.0], tolerance: t });
        let clearance = Clearance { limits: &limits, chain: &chain, obstacles: &obstacles, goal };
        let steps = 25;
        let tip_at = |q: &[f64]| [q[0].cos() + (q[0] + q[1]).cos(), q[0].sin() + (q[0] + q[1]).sin()];
        // The tip along the straight joint-space steps between the states, 256 points a step:
        // its nearest approach to the cylinder minus the radius, and the finest piece's sweep
        // (the core halves a step into at most 32 pieces; the tip is within 2 of joint 0's
        // axis and 1 of joint 1's).
        let approach = |o: usize| {
            let w = r.expert_mean(o, &ctx);
            let q: Vec<Vec<f64>> =
                (0..steps).map(|t| r.positions(t as f64 / (steps - 1) as f64, &w)).collect();
            let (mut gap, mut finest) = (f64::INFINITY, 0.0f64);
            for k in 0..steps - 1 {
                let d = [q[k + 1][0] - q[k][0], q[k + 1][1] - q[k][1]];
                finest = finest.max((2.0 * d[0].abs() + d[1].abs()) / 64.0);
                for i in 0..=256 {
                    let u = i as f64 / 256.0;
                    let p = tip_at(&[q[k][0] + u * d[0], q[k][1] + u * d[1]]);
                    gap = gap.min((p[0] - centre.0).hypot(p[1] - centre.1) - radius);
                }
            }
            let last = tip_at(&q[steps - 1]);
            let on_goal = tolerance.is_none_or(|tol| (last[0] - 1.5).hypot(last[1] - 0.5) <= tol);
            (gap, finest, on_goal)
        };
        let mut w = [0.0; 8];
        let picked = m.weights_clear(&ctx, rule, None, steps, &clearance, &mut w);
        prop_assert!(matches!(picked, Ok(_) | Err(InputError::NoComponentPasses)), "{picked:?}");
        // In the rule's order: the pick touches nowhere along its movement and ends on the
        // goal, and every component skipped before it is not clear by more than the finest
        // piece's sweep (or misses the goal).
        for o in reference_order(&r, &ctx, rule) {
            let (gap, finest, on_goal) = approach(o);
            if picked == Ok(o) {
                prop_assert!(gap > 0.0 && on_goal, "component {o} picked at gap {gap}");
                break;
            }
            prop_assert!(!on_goal || gap <= 2.0 * finest + 1e-9, "component {o} skipped at gap {gap}");
        }
    }
}

#[test]
fn wide_limits_keep_the_rules_choice_and_impossible_ones_refuse() {
    let (_, m) = host(3);
    let wide = JointLimits::new([-1e9; 2], [1e9; 2], [1e9; 2]).unwrap();
    let none = JointLimits::new([1e8; 2], [1e9; 2], [1e9; 2]).unwrap();
    for ctx in [[0.0, 0.0], [1.5, -2.0], [-3.0, 0.5]] {
        for rule in [Rule::MostLikely, Rule::HighestPeak] {
            let (mut a, mut b) = ([0.0; 8], [0.0; 8]);
            let o = m.mixture().predict_by(&ctx, rule, &mut a).unwrap();
            assert_eq!(m.weights_within_limits(&ctx, rule, None, 40, &wide, &mut b), Ok(o));
            assert_eq!(a, b);
            assert_eq!(
                m.weights_within_limits(&ctx, rule, None, 40, &none, &mut b),
                Err(InputError::NoComponentPasses)
            );
        }
    }
}

#[test]
fn a_violation_names_its_step_joint_and_bound() {
    let (_, m) = host(8);
    let w = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 4.0]; // joint 1 rises to about 4 at the end
    let states: Vec<_> = m.promp().steps(&w, None, 20).unwrap().collect();
    let top = states.iter().map(|s| s.position[1]).fold(f64::MIN, f64::max);
    let fast = states.iter().map(|s| s.velocity[1].abs()).fold(0.0, f64::max);
    assert!(top > 1.0 && fast > 0.1, "the test trajectory moves joint 1: {top}, {fast}");
    // Upper bound just under the top: the first step above it is reported.
    let limits = JointLimits::new([-10.0; 2], [10.0, top - 1e-6], [1e3; 2]).unwrap();
    let step = states.iter().position(|s| s.position[1] > top - 1e-6).unwrap();
    assert_eq!(
        m.promp().first_violation(&w, None, 20, &limits).unwrap(),
        Some(Violation { step, joint: 1, limit: Limit::Upper })
    );
    // A lower bound above joint 0's constant 0 breaks at the first step.
    let limits = JointLimits::new([0.5, -10.0], [10.0; 2], [1e3; 2]).unwrap();
    assert_eq!(
        m.promp().first_violation(&w, None, 20, &limits).unwrap(),
        Some(Violation { step: 0, joint: 0, limit: Limit::Lower })
    );
    // A speed bound under the fastest step.
    let limits = JointLimits::new([-10.0; 2], [10.0; 2], [1e3, 0.9 * fast]).unwrap();
    let step = states.iter().position(|s| s.velocity[1].abs() > 0.9 * fast).unwrap();
    assert_eq!(
        m.promp().first_violation(&w, None, 20, &limits).unwrap(),
        Some(Violation { step, joint: 1, limit: Limit::Speed })
    );
    // Non-finite weights, and weights whose velocities would overflow, are refused rather
    // than checked.
    let nan = [f64::NAN; 8];
    let wide = JointLimits::new([-1e9; 2], [1e9; 2], [1e9; 2]).unwrap();
    assert_eq!(m.promp().first_violation(&nan, None, 5, &wide), Err(InputError::Overflow));
    let huge = [f64::MAX / 4.0; 8];
    assert_eq!(m.promp().first_violation(&huge, None, 5, &wide), Err(InputError::Overflow));
    // Zero steps: nothing to break. Bad durations are errors, as for `steps`.
    assert_eq!(m.promp().first_violation(&w, None, 0, &wide), Ok(None));
    assert_eq!(
        m.promp().first_violation(&w, Some(-1.0), 5, &wide),
        Err(InputError::InvalidDuration)
    );
}

#[test]
fn invalid_limits_name_the_joint() {
    let ok = [1.0f32, 1.0];
    assert_eq!(
        JointLimits::new([0.0, f32::NAN], ok, ok),
        Err(LimitsError::InvalidLimits { joint: 1 })
    );
    assert_eq!(JointLimits::new([2.0, 0.0], ok, ok), Err(LimitsError::InvalidLimits { joint: 0 }));
    assert_eq!(
        JointLimits::new([0.0; 2], ok, [1.0, 0.0]),
        Err(LimitsError::InvalidLimits { joint: 1 })
    );
    assert_eq!(
        JointLimits::new([0.0; 2], [1.0, f32::INFINITY], ok),
        Err(LimitsError::InvalidLimits { joint: 1 })
    );
    let l = JointLimits::new([0.0; 2], ok, ok).unwrap();
    assert_eq!((l.lower(), l.upper(), l.speed()), (&[0.0; 2], &ok, &ok));
    let text = LimitsError::InvalidLimits { joint: 1 }.to_string();
    assert!(text.contains("joint 1"), "{text}");
}

#[test]
fn bad_contexts_are_errors_before_any_trajectory() {
    let (_, m) = host(1);
    let wide = JointLimits::new([-1e9; 2], [1e9; 2], [1e9; 2]).unwrap();
    let mut w = [7.0; 8];
    assert_eq!(
        m.weights_within_limits(&[f64::NAN, 0.0], Rule::MostLikely, None, 10, &wide, &mut w),
        Err(InputError::NonFiniteContext { index: 0 })
    );
    assert_eq!(w, [7.0; 8]);
}

#[test]
fn a_callers_check_sees_every_step_and_rejects_into_the_next_component() {
    let (_, m) = host(21);
    let ctx = [0.4, -1.1];
    for rule in [Rule::MostLikely, Rule::HighestPeak] {
        let ranked = m.mixture().ranked_by(&ctx, rule).unwrap();
        let (first, second) = (ranked[0].0, ranked[1].0);
        let mut w = [0.0; 8];
        m.mixture().expert_mean(first, &ctx, &mut w).unwrap();
        let first_start = m.promp().steps(&w, None, 1).unwrap().next().unwrap().position;
        // A check that refuses the first choice's start (a "known obstacle" there) and records
        // the steps it is shown.
        let mut seen = Vec::new();
        let got = m.weights_passing(&ctx, rule, None, 12, &mut w, |step, state| {
            seen.push(step);
            state.position != first_start
        });
        assert_eq!(got, Ok(second), "{rule:?}");
        // The first component stops at its first step; the second is shown all 12.
        assert_eq!(seen, [0].into_iter().chain(0..12).collect::<Vec<_>>());
        let mut mean = [0.0; 8];
        m.mixture().expert_mean(second, &ctx, &mut mean).unwrap();
        assert_eq!(w, mean);
        // A check nothing passes.
        let mut calls = 0;
        let none = m.weights_passing(&ctx, rule, None, 12, &mut w, |_, _| {
            calls += 1;
            false
        });
        assert_eq!(none, Err(InputError::NoComponentPasses));
        assert_eq!(calls, 3, "one step of each of the 3 components");
    }
}
