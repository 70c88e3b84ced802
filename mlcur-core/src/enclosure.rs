//! Fitting a solid's enclosures around its hull: host-side work the firmware generator and the
//! tests do once, so firmware only stores the result.

use crate::pose::{dot, sub};
use crate::real::Real;
use crate::solid::Solid;

impl<T: Real> Solid<T> {
    /// The solid whose hull is `points` (given in `frame`'s coordinates, stored at `hull` in the
    /// chain's vertex array): the box of the points along the orthonormal `axes`, and the
    /// capsule along the box's longest axis through its centre with the smallest radius and the
    /// shortest segment that hold every point, both grown by `pad`. With no points, a point
    /// solid at the origin.
    pub fn around(
        frame: usize,
        points: &[[T; 3]],
        axes: &[[T; 3]; 3],
        hull: [usize; 2],
        pad: T,
    ) -> Solid<T> {
        let mut lo = [T::MAX; 3];
        let mut hi = [-T::MAX; 3];
        for p in points {
            for a in 0..3 {
                let x = dot(p, &axes[a]);
                lo[a] = if x < lo[a] { x } else { lo[a] };
                hi[a] = if x > hi[a] { x } else { hi[a] };
            }
        }
        if points.is_empty() {
            (lo, hi) = ([T::ZERO; 3], [T::ZERO; 3]);
        }
        let mid: [T; 3] = core::array::from_fn(|a| T::HALF * (lo[a] + hi[a]));
        let centre: [T; 3] = core::array::from_fn(|r| {
            mid[0] * axes[0][r] + mid[1] * axes[1][r] + mid[2] * axes[2][r]
        });
        let half_edges =
            core::array::from_fn(|a| axes[a].map(|v| v * (T::HALF * (hi[a] - lo[a]) + pad)));
        let mut long = 0;
        for a in 1..3 {
            if hi[a] - lo[a] > hi[long] - lo[long] {
                long = a;
            }
        }
        let axis = axes[long];
        // Each point's position along the axis and distance from it.
        let along = |p: &[T; 3]| {
            let d = sub(p, &centre);
            let t = dot(&d, &axis);
            let r2 = dot(&d, &d) - t * t;
            (t, if r2 > T::ZERO { r2 } else { T::ZERO })
        };
        let mut r2max = T::ZERO;
        for p in points {
            let (_, r2) = along(p);
            r2max = if r2 > r2max { r2 } else { r2max };
        }
        // The ends pull in as far as the round caps still hold every point.
        let cap = |r2: T| {
            let h = r2max - r2;
            if h > T::ZERO { h.sqrt() } else { T::ZERO }
        };
        let (mut bottom, mut top) = (T::MAX, -T::MAX);
        for p in points {
            let (t, r2) = along(p);
            let (b, e) = (t + cap(r2), t - cap(r2));
            bottom = if b < bottom { b } else { bottom };
            top = if e > top { e } else { top };
        }
        let mut radius = r2max.sqrt();
        if points.is_empty() || bottom > top {
            // A short part (or none): a sphere at the middle, large enough for every point.
            let m = if points.is_empty() { T::ZERO } else { T::HALF * (bottom + top) };
            (bottom, top) = (m, m);
            let mut d2max = T::ZERO;
            for p in points {
                let (t, r2) = along(p);
                let d2 = (t - m) * (t - m) + r2;
                d2max = if d2 > d2max { d2 } else { d2max };
            }
            radius = d2max.sqrt();
        }
        let end = |t: T| core::array::from_fn(|r| centre[r] + t * axis[r]);
        Solid {
            frame,
            centre,
            half_edges,
            ends: [end(bottom), end(top)],
            radius: radius + pad,
            hull,
        }
    }
}
