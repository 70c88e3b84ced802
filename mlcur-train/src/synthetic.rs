//! Random valid models of a given shape, seeded: stand-ins for trained models where only the
//! shape matters (firmware cost, file format tests).

use faer::Mat;
use mlcur_core::basis::{uniform_centres, width_from_spacing};
use mlcur_core::panda;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

use crate::model::{Expert, GatingModel, MixtureModel, ProMpSettings};

/// Shape of a synthetic model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Components K.
    pub components: usize,
    /// Context dimension C.
    pub context: usize,
    /// Joints D.
    pub joints: usize,
    /// Basis functions per joint B (0: a vector model with D outputs).
    pub basis: usize,
    /// Store expert covariance factors.
    pub covariance: bool,
}

impl Shape {
    /// The Franka Panda obstacle task's shape ([`mlcur_core::panda`]).
    pub const PANDA: Shape = Shape {
        components: panda::COMPONENTS,
        context: panda::CONTEXT,
        joints: panda::JOINTS,
        basis: panda::BASIS,
        covariance: false,
    };
}

/// A random model of `shape`: context Gaussians spread over [0, 1]^C, smooth joint trajectories
/// around a home posture. The same seed gives the same model.
pub fn random_model(shape: Shape, seed: u64) -> MixtureModel {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Shape { components: k, context: c, joints: d, basis: b, covariance } = shape;
    let w = if b == 0 { d } else { d * b };
    let raw: Vec<f64> = (0..k).map(|_| rng.random_range(0.5..1.0)).collect();
    let total: f64 = raw.iter().sum();
    let mut means = Vec::new();
    let mut precision_cholesky = Vec::new();
    let mut experts = Vec::new();
    for _ in 0..k {
        means.push((0..c).map(|_| rng.random_range(0.0..1.0)).collect());
        precision_cholesky.push(Mat::from_fn(c, c, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => 1.0 / rng.random_range(0.1..0.4),
            std::cmp::Ordering::Greater => rng.random_range(-1.0..1.0),
            std::cmp::Ordering::Less => 0.0,
        }));
        // Each joint: a home offset, a slow drift and a bump over the movement, shifted by the
        // context.
        let home: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
        let drift: Vec<f64> = (0..d).map(|_| rng.random_range(-0.5..0.5)).collect();
        let bump: Vec<f64> = (0..d).map(|_| rng.random_range(-0.4..0.4)).collect();
        let matrix = Mat::from_fn(c + 1, w, |i, j| {
            let (joint, basis) = match (j.checked_div(b), j.checked_rem(b)) {
                (Some(joint), Some(basis)) => (joint, basis),
                _ => (j, 0),
            };
            let phase = if b > 1 { basis as f64 / (b - 1) as f64 } else { 0.0 };
            if i == c {
                home[joint]
                    + drift[joint] * phase
                    + bump[joint] * (std::f64::consts::PI * phase).sin()
            } else {
                0.3 * phase * ((i + joint) as f64).cos()
            }
        });
        // Experts of different sharpness, so the two rules for choosing one differ. Without a
        // stored covariance the file keeps its log-determinant, as a trained firmware model does.
        let sd = 0.05 * rng.random_range(0.5..2.0);
        let cholesky = Mat::from_fn(w, w, |i, j| {
            if i == j {
                sd
            } else if i > j {
                0.01
            } else {
                0.0
            }
        });
        let expert = Expert::new(matrix, Some(cholesky));
        experts.push(Expert {
            covariance_cholesky: expert.covariance_cholesky.filter(|_| covariance),
            ..expert
        });
    }
    let prior = raw.iter().map(|p| p / total).collect();
    let promp = (b > 0).then(|| {
        let margin = 0.1;
        let mut centres = vec![0.0; b];
        uniform_centres(margin, &mut centres);
        ProMpSettings {
            joints: d,
            centres,
            width: width_from_spacing(b, margin, 2.0),
            duration: Some(3.0),
        }
    });
    MixtureModel {
        context_dim: c,
        output_dim: w,
        context_bounds: vec![(0.0, 1.0); c],
        gating: GatingModel::Context { prior, means, precision_cholesky },
        experts,
        promp,
    }
}
