//! The exact test of a hull against a cylinder: GJK (Gilbert, Johnson and Keerthi's
//! separating-direction search on the Minkowski difference).

use crate::pose::{Pose, cross, dot, neg, sub, towards};
use crate::real::Real;
use crate::solid::Cylinder;

/// Iterations after which GJK gives up and reports a contact; it converges in far fewer (about
/// ten for these shapes).
const GJK_ITERATIONS: usize = 48;

/// Whether the hull of `vertices` (in the frame `pose` places) meets the cylinder: GJK on the
/// Minkowski difference hull - cylinder, which holds the origin exactly when they meet. An empty
/// hull meets everything (the enclosures decide).
pub(crate) fn hull_touches<T: Real>(
    vertices: &[[T; 3]],
    pose: &Pose<T>,
    centre: &[T; 3],
    c: &Cylinder<T>,
) -> bool {
    if vertices.is_empty() {
        return true;
    }
    let support = |d: &[T; 3]| -> [T; 3] {
        // The hull's farthest vertex along d, found in its own frame.
        let local = [
            pose.rotation[0][0] * d[0] + pose.rotation[1][0] * d[1] + pose.rotation[2][0] * d[2],
            pose.rotation[0][1] * d[0] + pose.rotation[1][1] * d[1] + pose.rotation[2][1] * d[2],
            pose.rotation[0][2] * d[0] + pose.rotation[1][2] * d[1] + pose.rotation[2][2] * d[2],
        ];
        let mut best = &vertices[0];
        let mut best_dot = dot(best, &local);
        for v in &vertices[1..] {
            let x = dot(v, &local);
            if x > best_dot {
                (best, best_dot) = (v, x);
            }
        }
        let p = pose.point(best);
        // The cylinder's farthest point along -d.
        let planar = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let (mut qx, mut qy) = (c.x, c.y);
        if planar > T::ZERO {
            qx -= c.radius * d[0] / planar;
            qy -= c.radius * d[1] / planar;
        }
        let qz = if d[2] > T::ZERO { c.bottom } else { c.top };
        [p[0] - qx, p[1] - qy, p[2] - qz]
    };
    // Start along the line between the two centres: the difference's far side that way, then
    // back towards the origin.
    let middle = T::HALF * (c.bottom + c.top);
    let mut start = [centre[0] - c.x, centre[1] - c.y, centre[2] - middle];
    if dot(&start, &start) <= T::ZERO {
        start = [T::ONE, T::ZERO, T::ZERO];
    }
    let first = support(&start);
    let mut simplex = [first; 4];
    let mut n = 1;
    let mut d = neg(&first);
    for _ in 0..GJK_ITERATIONS {
        let zero = T::EPSILON * T::EPSILON * T::EPSILON;
        let length = dot(&d, &d);
        if length <= zero || !length.is_finite() {
            // The origin is on the simplex (or the arithmetic broke down): touching.
            return true;
        }
        let a = support(&d);
        if dot(&a, &d) < T::ZERO {
            // Nothing of the difference reaches past the origin along d: a separating direction.
            return false;
        }
        simplex = [a, simplex[0], simplex[1], simplex[2]];
        n += 1;
        if next_simplex(&mut simplex, &mut n, &mut d) {
            return true;
        }
    }
    // Not converged: flat faces facing each other (a hull just under or over a cylinder's end)
    // make GJK creep. The hull's height range settles those; anything else stays a contact.
    let (mut low, mut high) = (T::MAX, -T::MAX);
    for v in vertices {
        let z =
            pose.rotation[2][0] * v[0] + pose.rotation[2][1] * v[1] + pose.rotation[2][2] * v[2];
        low = if z < low { z } else { low };
        high = if z > high { z } else { high };
    }
    let t = pose.translation[2];
    !(high + t < c.bottom || low + t > c.top)
}

/// The sub-simplex of `s[..n]` (newest first) nearest the origin, and the direction to search
/// next; `true` when the tetrahedron holds the origin.
fn next_simplex<T: Real>(s: &mut [[T; 3]; 4], n: &mut usize, d: &mut [T; 3]) -> bool {
    let a = s[0];
    let ao = neg(&a);
    let line = |s: &mut [[T; 3]; 4], n: &mut usize, d: &mut [T; 3], b: [T; 3]| {
        let ab = sub(&b, &a);
        if dot(&ab, &ao) > T::ZERO {
            *s = [a, b, b, b];
            *n = 2;
            *d = towards(&ab, &ao);
        } else {
            *n = 1;
            *d = ao;
        }
    };
    let triangle = |s: &mut [[T; 3]; 4], n: &mut usize, d: &mut [T; 3], b: [T; 3], c: [T; 3]| {
        let (ab, ac) = (sub(&b, &a), sub(&c, &a));
        let abc = cross(&ab, &ac);
        if dot(&cross(&abc, &ac), &ao) > T::ZERO {
            if dot(&ac, &ao) > T::ZERO {
                *s = [a, c, c, c];
                *n = 2;
                *d = towards(&ac, &ao);
            } else {
                line(s, n, d, b);
            }
        } else if dot(&cross(&ab, &abc), &ao) > T::ZERO {
            line(s, n, d, b);
        } else if dot(&abc, &ao) > T::ZERO {
            *s = [a, b, c, c];
            *n = 3;
            *d = abc;
        } else {
            // The origin is below: flip the winding so the normal faces it.
            *s = [a, c, b, b];
            *n = 3;
            *d = neg(&abc);
        }
    };
    match *n {
        2 => line(s, n, d, s[1]),
        3 => triangle(s, n, d, s[1], s[2]),
        _ => {
            let (b, c, e) = (s[1], s[2], s[3]);
            let (ab, ac, ae) = (sub(&b, &a), sub(&c, &a), sub(&e, &a));
            if dot(&cross(&ab, &ac), &ao) > T::ZERO {
                triangle(s, n, d, b, c);
            } else if dot(&cross(&ac, &ae), &ao) > T::ZERO {
                triangle(s, n, d, c, e);
            } else if dot(&cross(&ae, &ab), &ao) > T::ZERO {
                triangle(s, n, d, e, b);
            } else {
                return true;
            }
        }
    }
    false
}
