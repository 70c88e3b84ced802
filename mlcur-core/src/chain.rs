//! A robot arm as a serial chain of revolute joints carrying solids: forward kinematics, the
//! contact test of every solid against the obstacles, and the bounds on how far a solid moves
//! when the joints do.

use crate::error::{ChainPart, GeometryError, InputError};
use crate::gjk::hull_touches;
use crate::pose::{Pose, dot, sub};
use crate::real::{MAX_ANGLE, Real};
use crate::solid::{Cylinder, Placed, Solid, solid_is_valid, sphere_may_touch};

/// A solid that touches an obstacle.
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
/// let contact = chain.first_contact(&[0.0], &post)?;
/// assert_eq!(contact, Some(mlcur_core::Contact { solid: 0, obstacle: 0 }));
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Contact {
    /// Index of the solid in the chain.
    pub solid: usize,
    /// Index of the obstacle in the slice given.
    pub obstacle: usize,
}

/// A serial chain of `J` revolute joints carrying `S` solids and a tool point. The solids' hull
/// vertices are borrowed, so firmware keeps them in flash.
///
/// Frame 0 is the base, at `base` in the world. The frame of joint `j` sits at `joints[j]` in the
/// frame before it and turns about its own z axis by the joint's position; solids and the tool
/// move with the frame they name. This is how MuJoCo and URDF describe an arm whose joint axes are
/// the bodies' z axes (the Panda's are).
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
/// assert!(chain.first_contact(&[0.0], &post)?.is_some()); // the bar lies across the post
/// assert!(chain.first_contact(&[1.5], &post)?.is_none()); // turned away from it
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Chain<'v, T, const J: usize, const S: usize> {
    base: Pose<T>,
    joints: [Pose<T>; J],
    solids: [Solid<T>; S],
    vertices: &'v [[T; 3]],
    tool_frame: usize,
    tool: [T; 3],
    /// Every solid's box half diagonal: its points are within it of the box's centre.
    reach: [T; S],
    /// |translation| of every joint's frame in the frame before it, and every solid's reach
    /// from its frame's origin: the lever arms of a cheap sweep bound that needs no kinematics.
    link: [T; J],
    outer: [T; S],
}

impl<'v, T: Real, const J: usize, const S: usize> Chain<'v, T, J, S> {
    /// A chain from its description; [`GeometryError::InvalidChain`] names the first part that is
    /// not valid (a pose not finite or not a rotation, a frame past joint `J`, a negative radius,
    /// a hull range outside `vertices`, a vertex not finite).
    ///
    /// # Errors
    ///
    /// [`GeometryError::InvalidChain`] naming the first part that is wrong: the base or a joint
    /// pose that is not finite, a solid (frame beyond the joints, hull range outside `vertices`,
    /// a value or vertex not finite), or the tool (frame beyond the joints, not finite).
    pub fn new(
        base: Pose<T>,
        joints: [Pose<T>; J],
        solids: [Solid<T>; S],
        vertices: &'v [[T; 3]],
        tool_frame: usize,
        tool: [T; 3],
    ) -> Result<Self, GeometryError> {
        let invalid = |part| Err(GeometryError::InvalidChain { part });
        if !base.is_valid() {
            return invalid(ChainPart::Base);
        }
        if let Some(j) = joints.iter().position(|p| !p.is_valid()) {
            return invalid(ChainPart::Joint(j));
        }
        if let Some(s) = solids.iter().position(|s| !solid_is_valid(s, J, vertices)) {
            return invalid(ChainPart::Solid(s));
        }
        if tool_frame > J || !tool.iter().all(|v| v.is_finite()) {
            return invalid(ChainPart::Tool);
        }
        let reach = solids.map(|s| {
            let e = &s.half_edges;
            (dot(&e[0], &e[0]) + dot(&e[1], &e[1]) + dot(&e[2], &e[2])).sqrt()
        });
        let link = joints.map(|p| dot(&p.translation, &p.translation).sqrt());
        let mut outer = reach;
        for (o, s) in outer.iter_mut().zip(&solids) {
            *o += dot(&s.centre, &s.centre).sqrt();
        }
        Ok(Chain { base, joints, solids, vertices, tool_frame, tool, reach, link, outer })
    }

    /// How far any point of each solid can move from where it is at `q`, along the straight
    /// joint-space path from `q` to any configuration within `half[j]` (radians, >= 0) of it,
    /// joint by joint.
    ///
    /// Joint j turns everything after it about its axis, so a point at distance r_j from that
    /// axis moves at most r_j |dq_j|. Seen from the frame joint j turns, the point's distance
    /// to the axis changes only through the joints after j, so with r_j taken at `q` (the
    /// solid's box centre's distance plus its half diagonal), M_j = r_j + sum_{i > j} half_i M_i
    /// bounds it along the path, and the solid moves at most sum_j half_j M_j. Computed from the
    /// last joint before the solid's frame down to the first, the running sum is both; it is
    /// grown by a few ulp for rounding. A position that is not finite gives NaN margins.
    pub fn sweep_margins(&self, q: &[T; J], half: &[T; J], margins: &mut [T; S]) {
        let mut axes = [([T::ZERO; 3], [T::ZERO; 3]); J];
        let mut pose = self.base;
        for f in 0..=J {
            if f > 0 {
                pose = pose.then(&self.joints[f - 1]).turned(q[f - 1]);
                axes[f - 1] = axis_of(&pose);
            }
            for ((m, s), &reach) in margins.iter_mut().zip(&self.solids).zip(&self.reach) {
                if s.frame == f {
                    *m = self.margin(&pose.point(&s.centre), reach, &axes[..f], half);
                }
            }
        }
    }

    /// A sweep margin for solid `s` that holds whatever the configuration (so it needs no
    /// kinematics, and is larger than [`Chain::sweep_margins`]): the lever arm of joint j is the
    /// solid's box centre's distance from its frame's origin plus its reach, plus the links
    /// between joint j and that frame.
    #[inline]
    fn loose_margin(&self, s: usize, half: &[T; J]) -> T {
        let solid = &self.solids[s];
        let mut lever = self.outer[s];
        let mut m = T::ZERO;
        for j in (0..solid.frame.min(J)).rev() {
            m += half[j].abs() * lever;
            lever += self.link[j];
        }
        m * (T::ONE + T::from_usize(64) * T::EPSILON)
    }

    /// The sweep margin of a solid whose box centre is at `centre` (world) and whose points
    /// are within `reach` of it, on a frame after the joints of `axes` (origin, unit z axis).
    #[inline]
    fn margin(&self, centre: &[T; 3], reach: T, axes: &[([T; 3], [T; 3])], half: &[T; J]) -> T {
        let slack = T::ONE + T::from_usize(64) * T::EPSILON;
        let mut m = T::ZERO;
        for (j, (origin, axis)) in axes.iter().enumerate().rev() {
            let d = sub(centre, origin);
            let along = dot(&d, axis);
            let across = dot(&d, &d) - along * along;
            let r = (if across > T::ZERO { across } else { T::ZERO }).sqrt() + reach;
            m += half[j].abs() * (r + m);
        }
        m * slack
    }

    /// The solids.
    pub fn solids(&self) -> &[Solid<T>; S] {
        &self.solids
    }

    /// The pose of `frame` (0 = base, up to `J`) in the world at joint positions `q`; `None` for
    /// a frame past `J`. Positions beyond 10,000 rad (or not finite) give NaN.
    pub fn frame(&self, q: &[T; J], frame: usize) -> Option<Pose<T>> {
        if frame > J {
            return None;
        }
        let mut pose = self.base;
        for j in 0..frame {
            pose = pose.then(&self.joints[j]).turned(q[j]);
        }
        Some(pose)
    }

    /// The tool point in the world at `q` (NaN for positions beyond 10,000 rad or not finite).
    pub fn tool(&self, q: &[T; J]) -> [T; 3] {
        // tool_frame <= J was checked by `new`.
        self.frame(q, self.tool_frame).map_or([T::ZERO; 3], |p| p.point(&self.tool))
    }

    /// The first solid (by frame, then by index) that touches one of `obstacles` at `q`, or
    /// `None` when all are clear. A position that is not finite, or beyond 10,000 rad, gives
    /// [`InputError::InvalidPosition`].
    ///
    /// # Errors
    ///
    /// [`InputError::InvalidPosition`] when a joint position is NaN, infinite or beyond the chain's
    /// bound; nothing is checked then.
    pub fn first_contact(
        &self,
        q: &[T; J],
        obstacles: &[Cylinder<T>],
    ) -> Result<Option<Contact>, InputError> {
        self.first_contact_within(q, obstacles, None)
    }

    /// [`Chain::first_contact`] with the obstacles grown, solid by solid, by
    /// [`Chain::sweep_margins`]`(q, half)`: `None` proves every solid clear of the obstacles
    /// at every configuration on the straight joint-space path from `q` to any configuration
    /// within `half` of it.
    ///
    /// # Errors
    ///
    /// [`InputError::InvalidPosition`] when a joint position of either configuration is NaN,
    /// infinite or beyond the chain's bound.
    pub fn first_contact_swept(
        &self,
        q: &[T; J],
        obstacles: &[Cylinder<T>],
        half: &[T; J],
    ) -> Result<Option<Contact>, InputError> {
        self.first_contact_within(q, obstacles, Some(half))
    }

    pub(crate) fn first_contact_within(
        &self,
        q: &[T; J],
        obstacles: &[Cylinder<T>],
        half: Option<&[T; J]>,
    ) -> Result<Option<Contact>, InputError> {
        let limit = T::from_f64(MAX_ANGLE);
        if let Some(joint) = q.iter().position(|v| !(v.is_finite() && v.abs() <= limit)) {
            return Err(InputError::InvalidPosition { joint });
        }
        let mut pose = self.base;
        let mut axes = [([T::ZERO; 3], [T::ZERO; 3]); J];
        for f in 0..=J {
            if f > 0 {
                pose = pose.then(&self.joints[f - 1]).turned(q[f - 1]);
                if half.is_some() {
                    axes[f - 1] = axis_of(&pose);
                }
            }
            for (solid, s) in self.solids.iter().enumerate() {
                if s.frame != f {
                    continue;
                }
                // The sphere around the box first: most solids are far from every obstacle.
                let centre = pose.point(&s.centre);
                let e = &s.half_edges;
                let reach2 = dot(&e[0], &e[0]) + dot(&e[1], &e[1]) + dot(&e[2], &e[2]);
                // Swept: the cheap bound first, then the tight margin for solids it cannot
                // rule out (most are far from every obstacle).
                let mut margin = T::ZERO;
                if let Some(h) = half {
                    let loose = self.loose_margin(solid, h);
                    let may = |c: &Cylinder<T>| sphere_may_touch(&centre, reach2, &c.grown(loose));
                    if !obstacles.iter().any(may) {
                        continue;
                    }
                    margin = self.margin(&centre, self.reach[solid], &axes[..f], h);
                }
                let grown = |c: &Cylinder<T>| c.grown(margin);
                if !obstacles.iter().any(|c| sphere_may_touch(&centre, reach2, &grown(c))) {
                    continue;
                }
                let placed = Placed::new(s, &pose);
                let hull = &self.vertices[s.hull[0]..s.hull[1]];
                // The sphere test again per obstacle: cheaper on the M4F than placing the solid
                // lazily inside one loop (fewer instructions a state, BENCHMARKS.md).
                let touches = |c: &Cylinder<T>| {
                    let c = &grown(c);
                    sphere_may_touch(&centre, reach2, c)
                        && placed.encloses_contact(c)
                        && hull_touches(hull, &pose, &centre, c)
                };
                if let Some(obstacle) = obstacles.iter().position(touches) {
                    return Ok(Some(Contact { solid, obstacle }));
                }
            }
        }
        Ok(None)
    }
}

/// A joint's axis: the origin and the unit z axis of the frame it turns.
#[inline]
fn axis_of<T: Real>(pose: &Pose<T>) -> ([T; 3], [T; 3]) {
    let r = &pose.rotation;
    (pose.translation, [r[0][2], r[1][2], r[2][2]])
}
