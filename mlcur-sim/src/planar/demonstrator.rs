//! A demonstrator that reaches every target in one of three ways around the obstacles, with
//! unequal shares (70 / 20 / 10 %, as in the paper's data): over the upper box, between the
//! upper and the middle box, or between the middle and the lower box.
//!
//! A demonstration is built from via points: the chain is first laid along the polyline base ->
//! vias -> target (so configurations vary smoothly with the target within a mode), then damped
//! least squares pulls the chosen joints onto the jittered vias and the end effector onto the
//! target. Only collision-free configurations that reach the target are kept.

use faer::Mat;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use super::arm::{LINKS, TARGET_X, TARGET_Y, collides, joint_positions};
use crate::ik::dls_step;

/// A way of reaching the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Mode {
    /// Over the upper box.
    Above,
    /// Between the upper and the middle box.
    Between,
    /// Between the middle and the lower box.
    Below,
}

impl Mode {
    /// All modes, most frequent first.
    pub const ALL: [Mode; 3] = [Mode::Above, Mode::Between, Mode::Below];

    /// (joint index, via point) pairs the chain is led through.
    fn vias(self) -> &'static [(usize, [f64; 2])] {
        match self {
            Mode::Above => &[(6, [3.4, 4.3])],
            Mode::Between => &[(4, [3.15, 1.5]), (6, [4.4, 2.6])],
            Mode::Below => &[(4, [3.0, -1.5]), (6, [4.0, -0.3])],
        }
    }

    /// The target heights this way is demonstrated for: people go over the top for high
    /// targets and through the gaps for low ones (the lower gap only reaches low targets), so
    /// the modes overlap in the middle of the target region.
    pub fn target_y(self) -> [f64; 2] {
        match self {
            Mode::Above => [3.0, TARGET_Y[1]],
            Mode::Between => [TARGET_Y[0], 4.5],
            Mode::Below => [TARGET_Y[0], 3.5],
        }
    }
}

/// Demonstrator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstrator {
    /// Share of each mode in [`Mode::ALL`] order.
    pub shares: [f64; 3],
    /// Clearance every link keeps from the boxes.
    pub margin: f64,
    /// Standard deviation of the via points' jitter (variety within a mode).
    pub jitter: f64,
}

impl Default for Demonstrator {
    fn default() -> Self {
        Demonstrator { shares: [0.7, 0.2, 0.1], margin: 0.05, jitter: 0.1 }
    }
}

/// Demonstrations: targets, joint configurations and the mode of each.
#[derive(Debug, Clone, Default)]
pub struct Demonstrations {
    /// 2-D targets (the contexts).
    pub targets: Vec<[f64; 2]>,
    /// Joint angles reaching each target (the samples).
    pub configurations: Vec<[f64; LINKS]>,
    /// How each one goes around the obstacles.
    pub modes: Vec<Mode>,
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    a - two_pi * ((a + std::f64::consts::PI) / two_pi).floor()
}

/// Joint angles laying the chain along base -> points[0] -> ... with link `ends[i]` ending at
/// points[i] (link directions follow the polyline's segments).
fn along_polyline(ends: &[usize], points: &[[f64; 2]]) -> [f64; LINKS] {
    let mut q = [0.0; LINKS];
    let (mut from, mut start, mut previous) = ([0.0, 0.0], 0, 0.0);
    for (&end, p) in ends.iter().zip(points) {
        let heading = (p[1] - from[1]).atan2(p[0] - from[0]);
        for qi in &mut q[start..end] {
            *qi = wrap(heading - previous);
            previous = heading;
        }
        from = *p;
        start = end;
    }
    q
}

/// Damped least squares on the positions of joints `ends[i]` towards `points[i]` with weights
/// `weights[i]`. Returns the remaining weighted error.
fn pull(q: &mut [f64; LINKS], ends: &[usize], points: &[[f64; 2]], weights: &[f64]) -> f64 {
    let m = 2 * ends.len();
    let mut error = f64::INFINITY;
    for _ in 0..100 {
        let p = joint_positions(q);
        let e: Vec<f64> = (0..m)
            .map(|r| weights[r / 2] * (points[r / 2][r % 2] - p[ends[r / 2]][r % 2]))
            .collect();
        error = e.iter().map(|v| v * v).sum::<f64>().sqrt();
        if error < 1e-10 {
            break;
        }
        // d p_j / d q_l = rot90(p_j - p_(l-1)) for l < j... (links 0-based: joint l moves p_j for l < j).
        let jac = Mat::from_fn(m, LINKS, |r, l| {
            let (j, axis) = (ends[r / 2], r % 2);
            if l >= j {
                0.0
            } else if axis == 0 {
                -weights[r / 2] * (p[j][1] - p[l][1])
            } else {
                weights[r / 2] * (p[j][0] - p[l][0])
            }
        });
        let Some(dq) = dls_step(&jac, &e, 1e-3) else { break };
        let largest = dq.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let scale = if largest > 0.3 { 0.3 / largest } else { 1.0 };
        for (qi, d) in q.iter_mut().zip(&dq) {
            *qi = wrap(*qi + scale * d);
        }
    }
    error
}

impl Demonstrator {
    /// A configuration reaching `target` in `mode`, or `None` when this attempt fails (out of
    /// reach, or in collision).
    pub fn solve(
        &self,
        mode: Mode,
        target: [f64; 2],
        rng: &mut ChaCha8Rng,
    ) -> Option<[f64; LINKS]> {
        let normal = Normal::new(0.0, self.jitter.max(0.0)).ok()?;
        let vias: Vec<(usize, [f64; 2])> = mode
            .vias()
            .iter()
            .map(|&(j, v)| (j, [v[0] + normal.sample(rng), v[1] + normal.sample(rng)]))
            .collect();
        let mut ends: Vec<usize> = vias.iter().map(|v| v.0).collect();
        let mut points: Vec<[f64; 2]> = vias.iter().map(|v| v.1).collect();
        ends.push(LINKS);
        points.push(target);
        let mut q = along_polyline(&ends, &points);
        // First the vias (softly) and the target together, then the target alone: minimum-norm
        // steps keep the shape the vias gave.
        let mut weights = vec![0.5; ends.len()];
        weights[ends.len() - 1] = 1.0;
        pull(&mut q, &ends, &points, &weights);
        let error = pull(&mut q, &ends[ends.len() - 1..], &points[points.len() - 1..], &[1.0]);
        (error < 1e-6 && !collides(&q, self.margin)).then_some(q)
    }

    /// `n` demonstrations: the mode is drawn by its share first, then targets uniformly from
    /// the mode's part of the region ([`Mode::target_y`]) until one is reachable that way.
    /// Seeded.
    pub fn generate(&self, n: usize, seed: u64) -> Demonstrations {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let total: f64 = self.shares.iter().sum();
        let mut out = Demonstrations::default();
        while out.targets.len() < n {
            let mut u = rng.random::<f64>() * total;
            let mut mode = Mode::ALL[2];
            for (m, s) in Mode::ALL.iter().zip(&self.shares) {
                if u < *s {
                    mode = *m;
                    break;
                }
                u -= s;
            }
            for _ in 0..200 {
                let target = [
                    rng.random_range(TARGET_X[0]..TARGET_X[1]),
                    rng.random_range(mode.target_y()[0]..mode.target_y()[1]),
                ];
                if let Some(q) = self.solve(mode, target, &mut rng) {
                    out.targets.push(target);
                    out.configurations.push(q);
                    out.modes.push(mode);
                    break;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planar::arm::end_effector;

    #[test]
    fn demonstrations_reach_their_targets_without_collision_in_three_modes() {
        let demos = Demonstrator::default().generate(300, 3);
        assert_eq!(demos.targets.len(), 300);
        for (t, q) in demos.targets.iter().zip(&demos.configurations) {
            let e = end_effector(q);
            assert!((e[0] - t[0]).hypot(e[1] - t[1]) < 1e-6);
            assert!(!collides(q, 0.0));
        }
        let share = |m: Mode| demos.modes.iter().filter(|&&x| x == m).count() as f64 / 300.0;
        assert!((share(Mode::Above) - 0.7).abs() < 0.08, "{}", share(Mode::Above));
        assert!((share(Mode::Between) - 0.2).abs() < 0.06);
        assert!((share(Mode::Below) - 0.1).abs() < 0.05);
        // The modes really go different ways: where the chain crosses x = 3.15.
        let crossing = |q: &[f64; LINKS]| {
            let p = joint_positions(q);
            p.windows(2)
                .find(|s| s[0][0] <= 3.15 && s[1][0] > 3.15)
                .map(|s| s[0][1] + (s[1][1] - s[0][1]) * (3.15 - s[0][0]) / (s[1][0] - s[0][0]))
                .unwrap_or(f64::NAN)
        };
        for (q, m) in demos.configurations.iter().zip(&demos.modes) {
            let y = crossing(q);
            match m {
                Mode::Above => assert!(y > 3.5, "{y}"),
                Mode::Between => assert!(y > 0.5 && y < 2.5, "{y}"),
                Mode::Below => assert!(y > -2.5 && y < -0.5, "{y}"),
            }
        }
    }

    #[test]
    fn same_seed_same_demonstrations() {
        let a = Demonstrator::default().generate(20, 9);
        let b = Demonstrator::default().generate(20, 9);
        assert_eq!(a.configurations, b.configurations);
    }
}
