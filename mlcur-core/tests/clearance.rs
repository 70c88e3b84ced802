//! The collision check of a chain against upright cylinders, against an independent reference: the
//! exact distance in the plane from the cylinder's axis to the outline of the solid (the 2-D hull
//! of its projected vertices), for solids that lie within the cylinder's height.

use mlcur_core::{Chain, ChainPart, Contact, Cylinder, GeometryError, InputError, Pose, Solid};
use proptest::prelude::*;

/// Rotation by `angle` about the unit `axis` (Rodrigues), row-major.
fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = axis.map(|v| v / n);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

fn apply(r: &[[f64; 3]; 3], t: &[f64; 3], p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| t[i] + r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}

/// A one-joint chain: base at `base_t`, the joint frame at (`joint_r`, `joint_t`) in the base and
/// turned by q about its z axis; one solid, the hull of `points`, on the joint's frame.
fn one_joint(
    base_t: [f64; 3],
    joint_r: [[f64; 3]; 3],
    joint_t: [f64; 3],
    points: &[[f64; 3]; 8],
) -> Chain<'_, f64, 1, 1> {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let base = Pose { rotation: identity, translation: base_t };
    let joint = Pose { rotation: joint_r, translation: joint_t };
    let solid = Solid::around(1, points, &identity, [0, 8], 0.0);
    Chain::new(base, [joint], [solid], points, 1, [0.0; 3]).unwrap()
}

/// The points in the world at joint position q, computed without the core.
fn world(
    base_t: [f64; 3],
    joint_r: &[[f64; 3]; 3],
    joint_t: &[f64; 3],
    q: f64,
    p: &[f64; 3],
) -> [f64; 3] {
    let turned = apply(&rotation([0.0, 0.0, 1.0], q), &[0.0; 3], p);
    let in_base = apply(joint_r, joint_t, &turned);
    [in_base[0] + base_t[0], in_base[1] + base_t[1], in_base[2] + base_t[2]]
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Distance from `c` to the convex hull of `points` in the plane (0 inside): Andrew's monotone
/// chain, then the nearest edge.
fn planar_distance(points: &[[f64; 2]], c: [f64; 2]) -> f64 {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        for &q in &p {
            while hull.len() >= start + 2
                && cross2(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
        if pass == 0 {
            p.reverse();
        }
    }
    let n = hull.len();
    let inside = (0..n).all(|i| cross2(hull[i], hull[(i + 1) % n], c) >= 0.0);
    if inside {
        return 0.0;
    }
    (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let l = d[0] * d[0] + d[1] * d[1];
            let t = if l > 0.0 {
                (((c[0] - a[0]) * d[0] + (c[1] - a[1]) * d[1]) / l).clamp(0.0, 1.0)
            } else {
                0.0
            };
            ((a[0] + t * d[0] - c[0]).powi(2) + (a[1] + t * d[1] - c[1]).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

fn unit() -> impl Strategy<Value = f64> {
    -1.0..1.0f64
}

fn point() -> impl Strategy<Value = [f64; 3]> {
    (unit(), unit(), unit()).prop_map(|(x, y, z)| [0.3 * x, 0.3 * y, 0.3 * z])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    /// Solids within the cylinder's height: the check agrees with the exact planar distance
    /// (away from a micrometre band around touching).
    #[test]
    fn the_check_is_the_exact_test_within_the_cylinders_height(
        points in prop::array::uniform8(point()),
        axis in (unit(), unit(), unit()),
        angle in -3.0..3.0f64,
        q in -3.0..3.0f64,
        joint_t in (unit(), unit(), unit()),
        centre in (unit(), unit()),
        radius in 0.0..0.3f64,
    ) {
        prop_assume!(axis.0.abs() + axis.1.abs() + axis.2.abs() > 0.1);
        let joint_r = rotation([axis.0, axis.1, axis.2], angle);
        let joint_t = [joint_t.0, joint_t.1, joint_t.2];
        let base_t = [0.1, -0.2, 0.0];
        let chain = one_joint(base_t, joint_r, joint_t, &points);
        let placed: Vec<[f64; 3]> = points.iter().map(|p| world(base_t, &joint_r, &joint_t, q, p)).collect();
        // A cylinder taller than the solid: the test is planar.
        let c = Cylinder::new(centre.0, centre.1, radius, -10.0, 10.0).unwrap();
        let planar: Vec<[f64; 2]> = placed.iter().map(|p| [p[0], p[1]]).collect();
        let distance = planar_distance(&planar, [centre.0, centre.1]);
        let contact = chain.first_contact(&[q], &[c]).unwrap();
        if distance < radius - 1e-6 {
            prop_assert_eq!(contact, Some(Contact { solid: 0, obstacle: 0 }), "distance {}", distance);
        } else if distance > radius + 1e-6 {
            prop_assert_eq!(contact, None, "distance {}", distance);
        }
        // Above the top or below the bottom, by a margin: clear.
        let (lo, hi) = placed.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[2]), h.max(p[2])));
        let below = Cylinder::new(centre.0, centre.1, radius, lo - 1.0, lo - 1e-6).unwrap();
        let above = Cylinder::new(centre.0, centre.1, radius, hi + 1e-6, hi + 1.0).unwrap();
        prop_assert_eq!(chain.first_contact(&[q], &[below, above]).unwrap(), None);
    }

    /// A cylinder through a vertex of the solid, at any height within it, is a contact; one
    /// whose top is just under the solid's lowest vertex is not.
    #[test]
    fn a_cylinder_through_a_vertex_touches(
        points in prop::array::uniform8(point()),
        q in -3.0..3.0f64,
        which in 0..8usize,
        radius in 1e-4..0.1f64,
    ) {
        let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let chain = one_joint([0.0; 3], identity, [0.0; 3], &points);
        let v = world([0.0; 3], &identity, &[0.0; 3], q, &points[which]);
        let through = Cylinder::new(v[0], v[1], radius, v[2] - 0.01, v[2] + 0.01).unwrap();
        prop_assert!(chain.first_contact(&[q], &[through]).unwrap().is_some());
        let lowest = points.iter().map(|p| world([0.0; 3], &identity, &[0.0; 3], q, p)[2]).fold(f64::INFINITY, f64::min);
        let under = Cylinder::new(v[0], v[1], radius, lowest - 1.0, lowest - 1e-6).unwrap();
        prop_assert!(chain.first_contact(&[q], &[under]).unwrap().is_none());
    }
}

#[test]
fn frames_and_tool_follow_the_joints() {
    // Two joints: the second 1 m along x of the first, its axis turned to the first's y.
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let base = Pose { rotation: identity, translation: [0.0, 0.0, 0.5] };
    let first = Pose { rotation: identity, translation: [0.0; 3] };
    let second = Pose {
        rotation: rotation([1.0, 0.0, 0.0], -std::f64::consts::FRAC_PI_2),
        translation: [1.0, 0.0, 0.0],
    };
    let chain: Chain<f64, 2, 0> =
        Chain::new(base, [first, second], [], &[], 2, [0.5, 0.0, 0.0]).unwrap();
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12);
    // Straight: the tool 1.5 m along x.
    assert!(close(chain.tool(&[0.0, 0.0]), [1.5, 0.0, 0.5]), "{:?}", chain.tool(&[0.0, 0.0]));
    // The first joint a quarter turn: everything swings to y.
    assert!(close(chain.tool(&[std::f64::consts::FRAC_PI_2, 0.0]), [0.0, 1.5, 0.5]));
    // The second a quarter turn about the first's y axis (its own z): the tool points down or up.
    let t = chain.tool(&[0.0, std::f64::consts::FRAC_PI_2]);
    assert!(close([t[0], t[1], (t[2] - 0.5).abs()], [1.0, 0.0, 0.5]), "{t:?}");
    assert_eq!(chain.frame(&[0.0, 0.0], 3), None);
    assert!(close(chain.frame(&[0.0, 0.0], 2).unwrap().translation, [1.0, 0.0, 0.5]));
}

#[test]
fn the_first_touching_solid_is_reported() {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let pose = |x: f64| Pose { rotation: identity, translation: [x, 0.0, 0.0] };
    let cube = |x: f64| -> [[f64; 3]; 8] {
        std::array::from_fn(|i| {
            [x + (i & 1) as f64 * 0.1, (i >> 1 & 1) as f64 * 0.1, (i >> 2 & 1) as f64 * 0.1]
        })
    };
    let (a, b) = (cube(0.0), cube(1.0));
    let mut vertices = [[0.0; 3]; 16];
    vertices[..8].copy_from_slice(&a);
    vertices[8..].copy_from_slice(&b);
    let solids = [
        Solid::around(1, &b, &identity, [8, 16], 0.0),
        Solid::around(0, &a, &identity, [0, 8], 0.0),
    ];
    let chain: Chain<f64, 1, 2> =
        Chain::new(pose(0.0), [pose(0.0)], solids, &vertices, 1, [0.0; 3]).unwrap();
    let near_a = Cylinder::new(0.15, 0.05, 0.06, 0.0, 1.0).unwrap();
    let near_b = Cylinder::new(1.05, 0.05, 0.01, 0.0, 1.0).unwrap();
    let far = Cylinder::new(0.5, 0.5, 0.1, 0.0, 1.0).unwrap();
    // By frame first: solid 1 (frame 0) before solid 0 (frame 1).
    assert_eq!(
        chain.first_contact(&[0.0], &[far, near_b, near_a]),
        Ok(Some(Contact { solid: 1, obstacle: 2 }))
    );
    assert_eq!(
        chain.first_contact(&[0.0], &[far, near_b]),
        Ok(Some(Contact { solid: 0, obstacle: 1 }))
    );
    assert_eq!(chain.first_contact(&[0.0], &[far]), Ok(None));
    // Turning the joint swings solid 0 away from near_b.
    assert_eq!(chain.first_contact(&[1.0], &[far, near_b]), Ok(None));
    assert_eq!(
        chain.first_contact(&[f64::NAN], &[far]),
        Err(InputError::InvalidPosition { joint: 0 })
    );
    assert_eq!(
        chain.first_contact(&[f64::INFINITY], &[]),
        Err(InputError::InvalidPosition { joint: 0 })
    );
    // Beyond 10,000 rad is no joint position (the f32 sine and cosine stop there).
    assert_eq!(chain.first_contact(&[-2e4], &[far]), Err(InputError::InvalidPosition { joint: 0 }));
    assert_eq!(chain.first_contact(&[1e4], &[far]), Ok(None));
}

#[test]
fn invalid_descriptions_name_the_part() {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let pose = Pose { rotation: identity, translation: [0.0; 3] };
    let points = [[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]];
    let solid = Solid::around(1, &points, &identity, [0, 2], 0.0);
    let ok = |base, joint, solid, vertices: [[f64; 3]; 2], frame, tool| {
        Chain::<f64, 1, 1>::new(base, [joint], [solid], &vertices, frame, tool).map(|_| ())
    };
    let err = |part| Err(GeometryError::InvalidChain { part });
    assert!(ok(pose, pose, solid, points, 1, [0.0; 3]).is_ok());
    let scaled = Pose {
        rotation: [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };
    assert_eq!(ok(scaled, pose, solid, points, 1, [0.0; 3]), err(ChainPart::Base));
    let mirror = Pose {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]],
        translation: [0.0; 3],
    };
    assert_eq!(ok(pose, mirror, solid, points, 1, [0.0; 3]), err(ChainPart::Joint(0)));
    let nan = Pose { rotation: identity, translation: [f64::NAN, 0.0, 0.0] };
    assert_eq!(ok(pose, nan, solid, points, 1, [0.0; 3]), err(ChainPart::Joint(0)));
    assert_eq!(
        ok(pose, pose, Solid { frame: 2, ..solid }, points, 1, [0.0; 3]),
        err(ChainPart::Solid(0))
    );
    assert_eq!(
        ok(pose, pose, Solid { hull: [1, 3], ..solid }, points, 1, [0.0; 3]),
        err(ChainPart::Solid(0))
    );
    assert_eq!(
        ok(pose, pose, Solid { hull: [2, 1], ..solid }, points, 1, [0.0; 3]),
        err(ChainPart::Solid(0))
    );
    assert_eq!(
        ok(pose, pose, Solid { radius: -1.0, ..solid }, points, 1, [0.0; 3]),
        err(ChainPart::Solid(0))
    );
    let skew = Solid { half_edges: [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..solid };
    assert_eq!(ok(pose, pose, skew, points, 1, [0.0; 3]), err(ChainPart::Solid(0)));
    assert_eq!(
        ok(pose, pose, solid, [[0.0; 3], [f64::INFINITY; 3]], 1, [0.0; 3]),
        err(ChainPart::Solid(0))
    );
    assert_eq!(ok(pose, pose, solid, points, 2, [0.0; 3]), err(ChainPart::Tool));
    assert_eq!(ok(pose, pose, solid, points, 1, [0.0, f64::NAN, 0.0]), err(ChainPart::Tool));
    for bad in [
        Cylinder::new(f64::NAN, 0.0, 0.1, 0.0, 1.0),
        Cylinder::new(0.0, 0.0, -0.1, 0.0, 1.0),
        Cylinder::new(0.0, 0.0, 0.1, 1.0, 0.0),
        Cylinder::new(0.0, 0.0, 0.1, 0.0, f64::INFINITY),
    ] {
        assert_eq!(bad, Err(GeometryError::InvalidObstacle));
    }
    let message = GeometryError::InvalidChain { part: ChainPart::Solid(4) }.to_string();
    assert!(message.contains("solid 4"), "{message}");
}

#[test]
fn enclosures_hold_their_points() {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    // A long thin rod with a bump: the capsule's axis runs along x through the box's centre
    // (0.5, 0.1, 0.025), and its radius is the farthest point's distance from that line.
    let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.2, 0.0], [0.5, 0.0, 0.05]];
    let s: Solid<f64> = Solid::around(0, &points, &identity, [0, 4], 0.0);
    assert!((s.radius - 0.1f64.hypot(0.025)).abs() < 1e-12, "{}", s.radius);
    let half: Vec<f64> =
        s.half_edges.iter().map(|e| (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt()).collect();
    assert_eq!(half, [0.5, 0.1, 0.025]);
    // Every point within the capsule.
    for p in &points {
        let (a, b) = (s.ends[0], s.ends[1]);
        let d: Vec<f64> = (0..3).map(|i| b[i] - a[i]).collect();
        let l: f64 = d.iter().map(|v| v * v).sum();
        let t = ((0..3).map(|i| (p[i] - a[i]) * d[i]).sum::<f64>() / l).clamp(0.0, 1.0);
        let gap: f64 = (0..3).map(|i| (a[i] + t * d[i] - p[i]).powi(2)).sum::<f64>().sqrt();
        assert!(gap <= s.radius + 1e-12, "{p:?} is {gap} from the segment");
    }
    // A single point: a sphere of the pad's radius.
    let one = Solid::around(0, &[[1.0, 2.0, 3.0]], &identity, [0, 1], 0.01);
    assert_eq!((one.ends, one.radius), ([[1.0, 2.0, 3.0]; 2], 0.01));
}

/// A three-joint arm with turned axes and offset links, and a cube of `size` on each frame.
fn arm(
    axes: [[f64; 3]; 3],
    links: [[f64; 3]; 3],
    size: f64,
) -> (Pose<f64>, [Pose<f64>; 3], Vec<[f64; 3]>) {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let base = Pose { rotation: identity, translation: [0.0, 0.0, 0.3] };
    let joints =
        std::array::from_fn(|j| Pose { rotation: rotation(axes[j], 0.7), translation: links[j] });
    let vertices: Vec<[f64; 3]> = (0..4)
        .flat_map(|f| {
            (0..8).map(move |i| {
                let c = [0.05 * f as f64, 0.02, -0.03];
                [
                    c[0] + (i & 1) as f64 * size,
                    c[1] + (i >> 1 & 1) as f64 * size,
                    c[2] + (i >> 2 & 1) as f64 * size,
                ]
            })
        })
        .collect();
    (base, joints, vertices)
}

fn solids(vertices: &[[f64; 3]]) -> [Solid<f64>; 4] {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    std::array::from_fn(|f| {
        Solid::around(f, &vertices[8 * f..8 * f + 8], &identity, [8 * f, 8 * f + 8], 0.0)
    })
}

fn axis() -> impl Strategy<Value = [f64; 3]> {
    [0.1..1.0f64, -1.0..1.0f64, -1.0..1.0f64]
}

fn lerp(a: &[f64; 3], b: &[f64; 3], u: f64) -> [f64; 3] {
    std::array::from_fn(|j| a[j] + u * (b[j] - a[j]))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The sweep bound holds: along the straight joint-space step from q_a towards q_b, up to
    /// half way, no vertex or box corner of any solid moves further from where it was at q_a
    /// than `sweep_margins` of half the step says.
    #[test]
    fn no_point_moves_further_than_the_sweep_margin(
        axes in [axis(), axis(), axis()],
        links in [point(), point(), point()],
        qa in [-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64],
        dq in [-0.3..0.3f64, -0.3..0.3f64, -0.3..0.3f64],
        size in 0.01..0.3f64,
    ) {
        let (base, joints, vertices) = arm(axes, links, size);
        let chain: Chain<f64, 3, 4> =
            Chain::new(base, joints, solids(&vertices), &vertices, 3, [0.0; 3]).unwrap();
        let qb: [f64; 3] = std::array::from_fn(|j| qa[j] + dq[j]);
        let half = dq.map(|d| 0.5 * d.abs());
        let mut margins = [0.0; 4];
        chain.sweep_margins(&qa, &half, &mut margins);
        for (s, solid) in chain.solids().iter().enumerate() {
            let at = |q: &[f64; 3], p: &[f64; 3]| chain.frame(q, solid.frame).unwrap().point(p);
            let corners: Vec<[f64; 3]> = (0..8)
                .map(|i| {
                    std::array::from_fn(|k| {
                        let e = &solid.half_edges;
                        let sign = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
                        solid.centre[k] + sign(0) * e[0][k] + sign(1) * e[1][k] + sign(2) * e[2][k]
                    })
                })
                .collect();
            for p in vertices[8 * s..8 * s + 8].iter().chain(&corners) {
                let start = at(&qa, p);
                for k in 0..=20 {
                    let q = lerp(&qa, &qb, 0.5 * k as f64 / 20.0);
                    let now = at(&q, p);
                    let moved = (0..3).map(|i| (now[i] - start[i]).powi(2)).sum::<f64>().sqrt();
                    prop_assert!(moved <= margins[s] + 1e-12, "solid {s} moved {moved} > {}", margins[s]);
                }
            }
        }
    }
}

/// The guarantee the controller relies on: a movement `Clearance::admits_movement` passes touches
/// no obstacle at any configuration along its straight joint-space steps, while the check at
/// the states alone lets through movements that touch between them.
#[test]
fn a_passing_movement_is_clear_between_its_states_too() {
    use mlcur_core::{Clearance, JointLimits, State};
    let axes = [[0.0, 0.0, 1.0], [1.0, 0.2, 0.0], [0.3, 1.0, 0.1]];
    let links = [[0.0, 0.0, 0.1], [0.3, 0.0, 0.0], [0.25, 0.05, 0.0]];
    let (base, joints, vertices) = arm(axes, links, 0.06);
    let chain: Chain<f64, 3, 4> =
        Chain::new(base, joints, solids(&vertices), &vertices, 3, [0.0; 3]).unwrap();
    let limits = JointLimits::new([-10.0; 3], [10.0; 3], [1e9; 3]).unwrap();
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut passed, mut missed_between) = (0, 0);
    for _ in 0..400 {
        let obstacle =
            Cylinder::new(next() - 0.5, next() - 0.5, 0.03 + 0.05 * next(), 0.0, 1.0).unwrap();
        let obstacles = [obstacle];
        let clearance =
            Clearance { limits: &limits, chain: &chain, obstacles: &obstacles, goal: None };
        // A coarse movement: 8 states, large steps.
        let (a, b): ([f64; 3], [f64; 3]) = (
            std::array::from_fn(|_| 3.0 * next() - 1.5),
            std::array::from_fn(|_| 3.0 * next() - 1.5),
        );
        let states: Vec<State<f64, 3>> = (0..8)
            .map(|k| State { position: lerp(&a, &b, k as f64 / 7.0), velocity: [0.0; 3] })
            .collect();
        let dense_contact = states.windows(2).any(|w| {
            (0..=50).any(|k| {
                let q = lerp(&w[0].position, &w[1].position, k as f64 / 50.0);
                chain.first_contact(&q, &obstacles).unwrap().is_some()
            })
        });
        if clearance.admits_movement(states.iter().copied(), states.len()) {
            passed += 1;
            assert!(!dense_contact, "a passing movement touches between its states");
        }
        let at_states =
            states.iter().enumerate().all(|(k, s)| clearance.admits(k, states.len(), s));
        missed_between += usize::from(at_states && dense_contact);
    }
    assert!(passed > 100, "only {passed} of 400 movements passed: the test proves little");
    assert!(missed_between > 0, "no movement touched between states: the test proves little");
}

/// A hull whose top face lies just under a cylinder's flat bottom: GJK crept along the two flat
/// faces until its iteration limit and reported a contact up to a centimetre away (found by the
/// property test above); the hull's height range now settles it.
#[test]
fn a_hull_just_under_a_cylinder_is_clear() {
    let points = [
        [-0.1830536108198785, -0.1094026671741981, -0.09567979293454627],
        [0.09444827127101688, -0.26103489174588057, 0.28346860690216746],
        [0.0, 0.0, 0.0],
        [0.0, 0.060049491624775485, 0.22056647469106405],
        [0.0, 0.22856272859090046, 0.0],
        [-0.026744922066328437, 0.1626710452111166, 0.16845431236357666],
        [-0.2522600582172194, 0.002215304223771115, -0.1636079547582682],
        [-0.16180904673852334, -0.19932597798768012, 0.0],
    ];
    let axis = [0.4602677261549635, -0.4692092792468092, -0.8279200875360083];
    let angle = 1.8236220492042237;
    let q = -1.42902605530529;
    let joint_t = [0.3891940778402792, -0.27910390731095047, 0.0];
    let centre = (0.8524387741400974, -0.17666197429807312);
    let radius = 0.2954592895460473;
    let joint_r = rotation(axis, angle);
    let base_t = [0.1, -0.2, 0.0];
    let chain = one_joint(base_t, joint_r, joint_t, &points);
    let placed: Vec<[f64; 3]> =
        points.iter().map(|p| world(base_t, &joint_r, &joint_t, q, p)).collect();
    let (lo, hi) = placed
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[2]), h.max(p[2])));
    let below = Cylinder::new(centre.0, centre.1, radius, lo - 1.0, lo - 1e-6).unwrap();
    let above = Cylinder::new(centre.0, centre.1, radius, hi + 1e-6, hi + 1.0).unwrap();
    assert_eq!(chain.first_contact(&[q], &[below, above]), Ok(None));
}
