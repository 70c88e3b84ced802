//! A robot's collision geometry and a task's obstacles, for the check a controller runs before it
//! starts a movement.
//!
//! In a task like the Panda's, the context *is* where the obstacles stand, so the controller knows
//! them when it asks the model for a trajectory. [`Chain`] places the robot's solids by forward
//! kinematics at a joint configuration and tests them against upright [`Cylinder`]s;
//! [`Clearance`] adds the joint limits and the goal, and with
//! [`crate::ProMpModel::weights_clear`] the controller falls back through the components until
//! one's whole trajectory passes.
//!
//! A solid is the convex hull of its vertices (MuJoCo collides meshes by their hulls), tested
//! against a cylinder exactly by GJK (Gilbert, Johnson and Keerthi's separating-direction search
//! on the Minkowski difference). Two cheap enclosures fitted around the hull, a box and a capsule,
//! rule most pairs out first. Whenever the test cannot prove the two apart it reports a contact,
//! so every contact is found; near misses closer than rounding (about a micrometre in f32) may be
//! reported too.

use crate::error::InputError;
use crate::limits::JointLimits;
use crate::promp::State;
use crate::real::{MAX_ANGLE, Real};

/// A rigid transform: `rotation` (row-major, orthonormal) then `translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose<T> {
    /// Rotation matrix, `rotation[row][column]`.
    pub rotation: [[T; 3]; 3],
    /// Translation.
    pub translation: [T; 3],
}

fn dot<T: Real>(a: &[T; 3], b: &[T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl<T: Real> Pose<T> {
    /// No rotation, no translation.
    pub fn identity() -> Self {
        let (o, l) = (T::ZERO, T::ONE);
        Pose { rotation: [[l, o, o], [o, l, o], [o, o, l]], translation: [o; 3] }
    }

    /// `child`, given in this pose's frame, expressed in the frame this pose is given in.
    pub fn then(&self, child: &Pose<T>) -> Pose<T> {
        let mut rotation = [[T::ZERO; 3]; 3];
        for (r, row) in rotation.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = self.rotation[r][0] * child.rotation[0][c]
                    + self.rotation[r][1] * child.rotation[1][c]
                    + self.rotation[r][2] * child.rotation[2][c];
            }
        }
        Pose { rotation, translation: self.point(&child.translation) }
    }

    /// A point of this pose's frame in the outer frame.
    pub fn point(&self, p: &[T; 3]) -> [T; 3] {
        let v = self.vector(p);
        [v[0] + self.translation[0], v[1] + self.translation[1], v[2] + self.translation[2]]
    }

    /// A direction of this pose's frame in the outer frame.
    pub fn vector(&self, v: &[T; 3]) -> [T; 3] {
        let r = &self.rotation;
        [dot(&r[0], v), dot(&r[1], v), dot(&r[2], v)]
    }

    /// This pose turned by `angle` (rad) about its own z axis: a revolute joint.
    fn turned(&self, angle: T) -> Pose<T> {
        let (s, c) = angle.sin_cos();
        let mut out = *self;
        for row in out.rotation.iter_mut() {
            let (x, y) = (row[0], row[1]);
            row[0] = c * x + s * y;
            row[1] = c * y - s * x;
        }
        out
    }

    /// Finite, and the rotation orthonormal to within 1e-3 and not a mirror (f32 rounding of a
    /// real rotation is far inside that; a typo, a scaled matrix or a flipped axis is not).
    fn is_valid(&self) -> bool {
        let finite = self.rotation.iter().flatten().chain(&self.translation).all(|v| v.is_finite());
        let tolerance = T::from_f64(1e-3);
        let orthonormal = (0..3).all(|a| {
            (0..3).all(|b| {
                let column =
                    |c: usize| [self.rotation[0][c], self.rotation[1][c], self.rotation[2][c]];
                let target = if a == b { T::ONE } else { T::ZERO };
                (dot(&column(a), &column(b)) - target).abs() <= tolerance
            })
        });
        let r = &self.rotation;
        let column = |c: usize| [r[0][c], r[1][c], r[2][c]];
        let right_handed = dot(&cross(&column(0), &column(1)), &column(2)) > T::ZERO;
        finite && orthonormal && right_handed
    }
}

/// One rigid part of the robot, fixed in a frame of the [`Chain`]: the convex hull of its
/// vertices, and a box and a capsule that must both contain it (the quick tests in front of the
/// exact one; [`Solid::around`] fits them).
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// An upright cylinder: axis parallel to z through (x, y), from `bottom` to `top`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder<T> {
    x: T,
    y: T,
    radius: T,
    bottom: T,
    top: T,
}

impl<T: Real> Cylinder<T> {
    /// An obstacle. Add the controller's safety distance to `radius` (and to the ends) to keep
    /// that far from it. Every value must be finite, `radius >= 0` and `bottom <= top`; otherwise
    /// [`InputError::InvalidObstacle`].
    pub fn new(x: T, y: T, radius: T, bottom: T, top: T) -> Result<Self, InputError> {
        let finite = [x, y, radius, bottom, top].iter().all(|v| v.is_finite());
        if !(finite && radius >= T::ZERO && bottom <= top) {
            return Err(InputError::InvalidObstacle);
        }
        Ok(Cylinder { x, y, radius, bottom, top })
    }

    /// The cylinder grown by `margin` on every side: it holds every point within `margin` of
    /// this one.
    #[inline]
    fn grown(&self, margin: T) -> Self {
        Cylinder {
            radius: self.radius + margin,
            bottom: self.bottom - margin,
            top: self.top + margin,
            ..*self
        }
    }
}

/// Which part of a [`Chain`] description is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainPart {
    /// The base pose.
    Base,
    /// The fixed pose of joint `j` (0-based).
    Joint(usize),
    /// Solid `s`: a value not finite, a frame past the last joint, a negative radius, or box
    /// edges that are not mutually orthogonal.
    Solid(usize),
    /// The tool point.
    Tool,
}

/// A solid that touches an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    /// A chain from its description; [`InputError::InvalidChain`] names the first part that is
    /// not valid (a pose not finite or not a rotation, a frame past joint `J`, a negative radius,
    /// a hull range outside `vertices`, a vertex not finite).
    pub fn new(
        base: Pose<T>,
        joints: [Pose<T>; J],
        solids: [Solid<T>; S],
        vertices: &'v [[T; 3]],
        tool_frame: usize,
        tool: [T; 3],
    ) -> Result<Self, InputError> {
        let invalid = |part| Err(InputError::InvalidChain { part });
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
    pub fn first_contact_swept(
        &self,
        q: &[T; J],
        obstacles: &[Cylinder<T>],
        half: &[T; J],
    ) -> Result<Option<Contact>, InputError> {
        self.first_contact_within(q, obstacles, Some(half))
    }

    fn first_contact_within(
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
                // lazily inside one loop (measured: 9,741 against 8,407 instructions a state).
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

/// Whether the sphere at `centre` with squared radius `reach2` may meet the cylinder: not apart
/// in height, and not apart in the plane (compared squared, so no root).
fn sphere_may_touch<T: Real>(centre: &[T; 3], reach2: T, c: &Cylinder<T>) -> bool {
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

/// A joint's axis: the origin and the unit z axis of the frame it turns.
#[inline]
fn axis_of<T: Real>(pose: &Pose<T>) -> ([T; 3], [T; 3]) {
    let r = &pose.rotation;
    (pose.translation, [r[0][2], r[1][2], r[2][2]])
}

/// How often [`Clearance::admits_movement`] halves a piece of a step whose sweep may touch: at
/// most into 2^5 = 32 pieces, each then checked with 1/32 of the step's sweep margins.
pub const SWEEP_DEPTH: u32 = 5;

/// Where the last state of a movement must bring the tool: within `tolerance` of `point`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal<T> {
    /// The target (world frame).
    pub point: [T; 3],
    /// Largest distance allowed.
    pub tolerance: T,
}

/// Everything a controller checks a trajectory against before it moves: the joint limits at
/// every state, the chain clear of the obstacles at every state, and optionally the goal at the
/// last one. [`crate::ProMpModel::weights_clear`] falls back through the components with it.
#[derive(Debug, Clone, Copy)]
pub struct Clearance<'a, T, const D: usize, const S: usize> {
    /// Position ranges and speed bounds.
    pub limits: &'a JointLimits<T, D>,
    /// The robot.
    pub chain: &'a Chain<'a, T, D, S>,
    /// The obstacles, grown by the controller's safety distance.
    pub obstacles: &'a [Cylinder<T>],
    /// The goal, if the movement must reach one.
    pub goal: Option<Goal<T>>,
}

impl<T: Real, const D: usize, const S: usize> Clearance<'_, T, D, S> {
    /// Whether `state`, step `step` of a movement of `steps` states, passes every check, at
    /// that state only ([`Clearance::admits_movement`] covers the motion between states).
    pub fn admits(&self, step: usize, steps: usize, state: &State<T, D>) -> bool {
        self.limits.first_broken(state).is_none()
            && matches!(self.chain.first_contact(&state.position, self.obstacles), Ok(None))
            && self.reaches_goal(step, steps, state)
    }

    /// Whether a whole movement passes: every state keeps the joint limits and the goal check,
    /// and the robot stays clear of the obstacles at every configuration it is commanded
    /// through, between the states as well as at them.
    ///
    /// A controller moves from one state to the next along the straight line in joint space
    /// (the reference interpolated linearly between control samples). Each such step is
    /// checked at its middle against the obstacles grown, solid by solid, by
    /// [`Chain::sweep_margins`] of half the step, which covers the whole step. Where that
    /// may touch, the piece is halved and each half checked the same way, down to
    /// 2^[`SWEEP_DEPTH`] pieces; a piece that still may touch refuses the movement. Far from
    /// the obstacles a step costs one check, as a state did; near them only the pieces that
    /// need it are refined. Positions between two states lie between theirs, so the joint
    /// ranges hold between states too.
    pub fn admits_movement(
        &self,
        mut states: impl Iterator<Item = State<T, D>>,
        steps: usize,
    ) -> bool {
        let Some(mut current) = states.next() else { return true };
        let mut step = 0;
        loop {
            if self.limits.first_broken(&current).is_some() {
                return false;
            }
            let Some(next) = states.next() else {
                // The last step covered this state; a movement of one state has none.
                return if step > 0 {
                    self.reaches_goal(step, steps, &current)
                } else {
                    self.admits(step, steps, &current)
                };
            };
            if !self.step_clear(&current.position, &next.position) {
                return false;
            }
            current = next;
            step += 1;
        }
    }

    /// Whether the straight joint-space step from `a` to `b` is clear: depth-first halving of
    /// the pieces whose sweep may touch ([`Clearance::admits_movement`]). Pieces are in units
    /// of 1 / 2^[`SWEEP_DEPTH`] of the step.
    fn step_clear(&self, a: &[T; D], b: &[T; D]) -> bool {
        let whole = 1u32 << SWEEP_DEPTH;
        let unit = T::ONE / T::from_usize(whole as usize);
        // Depth-first, each popped piece pushes at most two: never more than depth + 1 waiting.
        let mut pieces = [(0u32, 0u32); SWEEP_DEPTH as usize + 2];
        pieces[0] = (0, whole);
        let mut waiting = 1;
        while waiting > 0 {
            waiting -= 1;
            let (lo, hi) = pieces[waiting];
            let u = T::from_usize((lo + hi) as usize) * T::HALF * unit;
            let width = T::from_usize((hi - lo) as usize) * T::HALF * unit;
            let mut q = *a;
            let mut half = [T::ZERO; D];
            for j in 0..D {
                let d = b[j] - a[j];
                q[j] = a[j] + u * d;
                half[j] = width * d.abs();
            }
            match self.chain.first_contact_within(&q, self.obstacles, Some(&half)) {
                Ok(None) => {}
                Ok(Some(_)) if hi - lo > 1 => {
                    let mid = (lo + hi) / 2;
                    pieces[waiting] = (mid, hi);
                    pieces[waiting + 1] = (lo, mid);
                    waiting += 2;
                }
                _ => return false,
            }
        }
        true
    }

    /// The goal check: only the last state of a movement must reach it.
    fn reaches_goal(&self, step: usize, steps: usize, state: &State<T, D>) -> bool {
        match self.goal {
            Some(goal) if step + 1 >= steps => {
                let tool = self.chain.tool(&state.position);
                let gap = sub(&tool, &goal.point);
                dot(&gap, &gap) <= goal.tolerance * goal.tolerance
            }
            _ => true,
        }
    }
}

fn solid_is_valid<T: Real>(s: &Solid<T>, joints: usize, vertices: &[[T; 3]]) -> bool {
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
struct Placed<T> {
    centre: [T; 3],
    half_edges: [[T; 3]; 3],
    ends: [[T; 3]; 2],
    radius: T,
}

impl<T: Real> Placed<T> {
    fn new(s: &Solid<T>, pose: &Pose<T>) -> Self {
        Placed {
            centre: pose.point(&s.centre),
            half_edges: s.half_edges.map(|e| pose.vector(&e)),
            ends: s.ends.map(|p| pose.point(&p)),
            radius: s.radius,
        }
    }

    /// Both enclosures overlap the cylinder.
    fn encloses_contact(&self, c: &Cylinder<T>) -> bool {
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

/// Iterations after which GJK gives up and reports a contact; it converges in far fewer (about
/// ten for these shapes).
const GJK_ITERATIONS: usize = 48;

fn cross<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn neg<T: Real>(a: &[T; 3]) -> [T; 3] {
    [-a[0], -a[1], -a[2]]
}

/// (a x b) x a: the part of b perpendicular to a, scaled, pointing towards b.
fn towards<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    cross(&cross(a, b), a)
}

/// Whether the hull of `vertices` (in the frame `pose` places) meets the cylinder: GJK on the
/// Minkowski difference hull - cylinder, which holds the origin exactly when they meet. An empty
/// hull meets everything (the enclosures decide).
fn hull_touches<T: Real>(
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

/// Squared distance of the origin from the plane segment from `p` to `q`.
fn point_segment_distance_squared<T: Real>(p: &[T; 2], q: &[T; 2]) -> T {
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
