//! Rigid transforms and the few 3-vector operations the geometry needs.

use crate::real::Real;

/// A rigid transform: `rotation` (row-major, orthonormal) then `translation`.
///
/// ```
/// use mlcur_core::Pose;
///
/// // A frame 0.3 m up, turned a quarter turn about z.
/// let turn = Pose { rotation: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], translation: [0.0, 0.0, 0.3] };
/// let p = Pose::identity().then(&turn).point(&[1.0, 0.0, 0.0]);
/// assert_eq!(p, [0.0, 1.0, 0.3]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pose<T> {
    /// Rotation matrix, `rotation[row][column]`.
    pub rotation: [[T; 3]; 3],
    /// Translation.
    pub translation: [T; 3],
}

pub(crate) fn dot<T: Real>(a: &[T; 3], b: &[T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn sub<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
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
    pub(crate) fn turned(&self, angle: T) -> Pose<T> {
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
    pub(crate) fn is_valid(&self) -> bool {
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

pub(crate) fn cross<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn neg<T: Real>(a: &[T; 3]) -> [T; 3] {
    [-a[0], -a[1], -a[2]]
}

/// (a x b) x a: the part of b perpendicular to a, scaled, pointing towards b.
pub(crate) fn towards<T: Real>(a: &[T; 3], b: &[T; 3]) -> [T; 3] {
    cross(&cross(a, b), a)
}
