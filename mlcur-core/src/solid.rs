//! The shapes the collision check compares: a robot's [`Solid`] (a hull with a box and a capsule
//! around it) and an obstacle's upright [`Cylinder`], with the quick enclosure tests in front of
//! the exact one.

use crate::error::GeometryError;
use crate::pose::{Pose, dot};
use crate::real::Real;

/// One rigid part of the robot, fixed in a frame of the [`crate::Chain`]: the convex hull of its
/// vertices, and a box and a capsule that must both contain it (the quick tests in front of the
/// exact one; `Solid::around`, with the `host` feature, fits them).
///
/// ```
/// use mlcur_core::{Chain, Cylinder, Pose, Solid};
///
/// // A one-joint arm: a 0.4 m bar along x, turning about the base's z axis.
/// let bar = [[0.0, -0.01, -0.01], [0.4, -0.01, -0.01], [0.0, 0.01, -0.01], [0.4, 0.01, -0.01],
///            [0.0, -0.01, 0.01], [0.4, -0.01, 0.01], [0.0, 0.01, 0.01], [0.4, 0.01, 0.01]];
/// let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let solid = Solid::around(1, &bar, &axes, [0, 8], 0.0); // on joint 1's frame, hull = bar[0..8]
/// let chain = Chain::new(Pose::identity(), [Pose::identity()], [solid], &bar, 1, [0.4, 0.0, 0.0])?;
/// let post = [Cylinder::new(0.3, 0.0, 0.02, -1.0, 1.0)?];
/// assert_eq!(chain.solids()[0].frame, 1);
/// # let _ = post;
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Solid<T> {
    /// The frame it moves with: 0 is the base, `j` the frame after joint `j` (1-based).
    pub frame: usize,
    /// Centre of the box, in the frame.
    pub centre: [T; 3],
    /// The box's three half edges, as vectors in the frame (mutually orthogonal).
    pub half_edges: [[T; 3]; 3],
    /// End points of the capsule's segment, in the frame.
    pub ends: [[T; 3]; 2],
    /// Radius of the capsule.
    pub radius: T,
    /// The solid's hull vertices: `[start, end)` in the chain's vertex array. An empty range
    /// leaves the box and the capsule as the solid.
    pub hull: [usize; 2],
}

/// An upright cylinder: axis parallel to z through (x, y), from `bottom` to `top`.
///
/// ```
/// use mlcur_core::Cylinder;
///
/// // An upright post at (0.5, 0), radius 2 cm, from the floor to 0.38 m.
/// let post = Cylinder::new(0.5, 0.0, 0.02, 0.0, 0.38)?;
/// assert!(Cylinder::new(0.5, 0.0, -0.02, 0.0, 0.38).is_err()); // negative radius
/// # let _ = post;
/// # Ok::<(), mlcur_core::GeometryError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Cylinder<T> {
    pub(crate) x: T,
    pub(crate) y: T,
    pub(crate) radius: T,
    pub(crate) bottom: T,
    pub(crate) top: T,
}

impl<T: Real> Cylinder<T> {
    /// An obstacle. Add the controller's safety distance to `radius` (and to the ends) to keep
    /// that far from it. Every value must be finite, `radius >= 0` and `bottom <= top`; otherwise
    /// [`GeometryError::InvalidObstacle`].
    ///
    /// # Errors
    ///
    /// [`GeometryError::InvalidObstacle`] when a value is not finite, the radius is negative, or
    /// the bottom is above the top.
    pub fn new(x: T, y: T, radius: T, bottom: T, top: T) -> Result<Self, GeometryError> {
        let finite = [x, y, radius, bottom, top].iter().all(|v| v.is_finite());
        if !(finite && radius >= T::ZERO && bottom <= top) {
            return Err(GeometryError::InvalidObstacle);
        }
        Ok(Cylinder { x, y, radius, bottom, top })
    }

    /// The cylinder grown by `margin` on every side: it holds every point within `margin` of
    /// this one.
    #[inline]
    pub(crate) fn grown(&self, margin: T) -> Self {
        Cylinder {
            radius: self.radius + margin,
            bottom: self.bottom - margin,
            top: self.top + margin,
            ..*self
        }
    }
}

pub(crate) fn solid_is_valid<T: Real>(s: &Solid<T>, joints: usize, vertices: &[[T; 3]]) -> bool {
    let [start, end] = s.hull;
    let hull_ok = start <= end
        && end <= vertices.len()
        && vertices[start..end].iter().flatten().all(|v| v.is_finite());
    let values =
        s.centre.iter().chain(s.half_edges.iter().flatten()).chain(s.ends.iter().flatten());
    let finite = values.chain(core::iter::once(&s.radius)).all(|v| v.is_finite());
    // Orthogonal edges, to a tolerance relative to their lengths (f32 rounding).
    let e = &s.half_edges;
    let orthogonal = [(0, 1), (0, 2), (1, 2)].iter().all(|&(a, b)| {
        let scale = dot(&e[a], &e[a]).sqrt() * dot(&e[b], &e[b]).sqrt();
        dot(&e[a], &e[b]).abs() <= T::from_f64(1e-3) * scale
    });
    hull_ok && finite && orthogonal && s.frame <= joints && s.radius >= T::ZERO
}

/// A solid placed in the world.
pub(crate) struct Placed<T> {
    centre: [T; 3],
    half_edges: [[T; 3]; 3],
    ends: [[T; 3]; 2],
    radius: T,
}

impl<T: Real> Placed<T> {
    pub(crate) fn new(s: &Solid<T>, pose: &Pose<T>) -> Self {
        Placed {
            centre: pose.point(&s.centre),
            half_edges: s.half_edges.map(|e| pose.vector(&e)),
            ends: s.ends.map(|p| pose.point(&p)),
            radius: s.radius,
        }
    }

    /// Both enclosures overlap the cylinder.
    pub(crate) fn encloses_contact(&self, c: &Cylinder<T>) -> bool {
        self.box_touches(c) && self.capsule_touches(c)
    }

    /// The box against the cylinder: apart in height, or separated in the plane along an edge
    /// normal of the box's outline or along the line from the nearest corner to the axis
    /// (separating-axis test of the outline, a hexagon, against the circle).
    fn box_touches(&self, c: &Cylinder<T>) -> bool {
        let g = &self.half_edges;
        let reach = g[0][2].abs() + g[1][2].abs() + g[2][2].abs();
        if self.centre[2] - reach > c.top || self.centre[2] + reach < c.bottom {
            return false;
        }
        let d = [c.x - self.centre[0], c.y - self.centre[1]];
        let separates = |n: [T; 2]| {
            let length = (n[0] * n[0] + n[1] * n[1]).sqrt();
            let support: T =
                g.iter().fold(T::ZERO, |acc, e| acc + (n[0] * e[0] + n[1] * e[1]).abs());
            // An axis of (almost) zero length separates nothing.
            length > T::EPSILON && (n[0] * d[0] + n[1] * d[1]).abs() > support + c.radius * length
        };
        if g.iter().any(|e| separates([-e[1], e[0]])) {
            return false;
        }
        let mut corner = [T::ZERO; 2];
        for e in g {
            let side = if e[0] * d[0] + e[1] * d[1] < T::ZERO { -T::ONE } else { T::ONE };
            corner[0] += side * e[0];
            corner[1] += side * e[1];
        }
        !separates([d[0] - corner[0], d[1] - corner[1]])
    }

    /// The capsule against the cylinder: the part of its segment that can reach the cylinder's
    /// height range (within a radius of it) is clipped out, and its outline in the plane must come
    /// within both radii of the axis.
    fn capsule_touches(&self, c: &Cylinder<T>) -> bool {
        let [a, b] = self.ends;
        let (lo, hi) = (c.bottom - self.radius, c.top + self.radius);
        // Segment parameters with lo <= z <= hi.
        let (mut t0, mut t1) = (T::ZERO, T::ONE);
        let dz = b[2] - a[2];
        if dz.abs() > T::EPSILON {
            let (u, v) = ((lo - a[2]) / dz, (hi - a[2]) / dz);
            let (u, v) = if u < v { (u, v) } else { (v, u) };
            t0 = if u > t0 { u } else { t0 };
            t1 = if v < t1 { v } else { t1 };
        } else if a[2] < lo || a[2] > hi {
            return false;
        }
        if t0 > t1 {
            return false;
        }
        let at = |t: T| [a[0] + (b[0] - a[0]) * t - c.x, a[1] + (b[1] - a[1]) * t - c.y];
        let reach = self.radius + c.radius;
        point_segment_distance_squared(&at(t0), &at(t1)) < reach * reach
    }
}

/// Whether the sphere at `centre` with squared radius `reach2` may meet the cylinder: not apart
/// in height, and not apart in the plane (compared squared, so no root).
pub(crate) fn sphere_may_touch<T: Real>(centre: &[T; 3], reach2: T, c: &Cylinder<T>) -> bool {
    let below = c.bottom - centre[2];
    let above = centre[2] - c.top;
    let apart_in_height =
        (below > T::ZERO && below * below > reach2) || (above > T::ZERO && above * above > reach2);
    let (dx, dy) = (c.x - centre[0], c.y - centre[1]);
    let plane = dx * dx + dy * dy;
    // Apart in the plane if sqrt(plane) > r + R, i.e. plane - r^2 - R^2 > 2 r R, squared when
    // the left side is positive.
    let r2 = c.radius * c.radius;
    let left = plane - r2 - reach2;
    let apart_in_plane = left > T::ZERO && left * left > (r2 + r2 + r2 + r2) * reach2;
    !(apart_in_height || apart_in_plane)
}

/// Squared distance of the origin from the plane segment from `p` to `q`.
pub(crate) fn point_segment_distance_squared<T: Real>(p: &[T; 2], q: &[T; 2]) -> T {
    let d = [q[0] - p[0], q[1] - p[1]];
    let length = d[0] * d[0] + d[1] * d[1];
    let mut t = if length > T::ZERO { -(p[0] * d[0] + p[1] * d[1]) / length } else { T::ZERO };
    t = if t < T::ZERO {
        T::ZERO
    } else if t > T::ONE {
        T::ONE
    } else {
        t
    };
    let (x, y) = (p[0] + d[0] * t, p[1] + d[1] * t);
    x * x + y * y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_segment_distances() {
        assert_eq!(point_segment_distance_squared(&[-1.0, 2.0], &[1.0, 2.0]), 4.0);
        assert_eq!(point_segment_distance_squared(&[1.0, 1.0], &[3.0, 1.0]), 2.0);
        assert_eq!(point_segment_distance_squared(&[3.0, 4.0], &[3.0, 4.0]), 25.0);
    }
}
