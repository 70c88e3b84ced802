//! The planar arm of the paper's first experiment: 10 unit links, joint angles accumulating
//! along the chain, base at the origin, and three axis-aligned box obstacles.

/// Number of links (and joints).
pub const LINKS: usize = 10;

/// An axis-aligned box, `x[0] <= x <= x[1]`, `y[0] <= y <= y[1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// x range.
    pub x: [f64; 2],
    /// y range.
    pub y: [f64; 2],
}

/// The three obstacles: the middle, lower and upper box.
pub const OBSTACLES: [Obstacle; 3] = [
    Obstacle { x: [2.5, 3.3], y: [-0.5, 0.5] },
    Obstacle { x: [2.7, 3.5], y: [-3.5, -2.5] },
    Obstacle { x: [3.0, 3.8], y: [2.5, 3.5] },
];

/// Targets are drawn uniformly from x in this range...
pub const TARGET_X: [f64; 2] = [4.5, 6.0];
/// ... and y in this one.
pub const TARGET_Y: [f64; 2] = [2.0, 6.0];

/// Positions of the base and of the end of every link (the last is the end effector).
pub fn joint_positions(q: &[f64; LINKS]) -> [[f64; 2]; LINKS + 1] {
    let mut p = [[0.0; 2]; LINKS + 1];
    let mut heading = 0.0;
    for (l, &ql) in q.iter().enumerate() {
        heading += ql;
        p[l + 1] = [p[l][0] + heading.cos(), p[l][1] + heading.sin()];
    }
    p
}

/// The end effector.
pub fn end_effector(q: &[f64; LINKS]) -> [f64; 2] {
    joint_positions(q)[LINKS]
}

/// Whether the segment a-b meets the box grown by `margin` on every side (Liang-Barsky clipping).
pub fn segment_hits(a: [f64; 2], b: [f64; 2], o: &Obstacle, margin: f64) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for axis in 0..2 {
        let (lo, hi) = if axis == 0 { (o.x[0], o.x[1]) } else { (o.y[0], o.y[1]) };
        let (lo, hi) = (lo - margin, hi + margin);
        let d = b[axis] - a[axis];
        if d == 0.0 {
            if a[axis] < lo || a[axis] > hi {
                return false;
            }
            continue;
        }
        let (mut ta, mut tb) = ((lo - a[axis]) / d, (hi - a[axis]) / d);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Whether any link meets any obstacle grown by `margin`; a non-finite configuration counts as
/// a collision (it cannot be executed).
pub fn collides(q: &[f64; LINKS], margin: f64) -> bool {
    if q.iter().any(|v| !v.is_finite()) {
        return true;
    }
    let p = joint_positions(q);
    p.windows(2).any(|s| OBSTACLES.iter().any(|o| segment_hits(s[0], s[1], o, margin)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_arm_reaches_ten_and_hits_the_middle_box() {
        let q = [0.0; LINKS];
        let e = end_effector(&q);
        assert!((e[0] - 10.0).abs() < 1e-12 && e[1].abs() < 1e-12);
        assert!(collides(&q, 0.0));
        // Pointing straight up misses every box.
        let mut up = [0.0; LINKS];
        up[0] = std::f64::consts::FRAC_PI_2;
        assert!(!collides(&up, 0.0));
        let e = end_effector(&up);
        assert!(e[0].abs() < 1e-9 && (e[1] - 10.0).abs() < 1e-9);
    }

    #[test]
    fn clipping_finds_crossings_and_misses() {
        let o = &OBSTACLES[0];
        assert!(segment_hits([2.0, 0.0], [4.0, 0.0], o, 0.0)); // straight through
        assert!(!segment_hits([2.0, 0.6], [4.0, 0.6], o, 0.0)); // just above
        assert!(segment_hits([2.0, 0.6], [4.0, 0.6], o, 0.2)); // above, within the margin
        assert!(segment_hits([2.6, 0.0], [2.7, 0.1], o, 0.0)); // inside
        assert!(!segment_hits([0.0, 0.0], [1.0, 1.0], o, 0.0)); // far away
        assert!(collides(&[f64::NAN; LINKS], 0.0));
    }
}
