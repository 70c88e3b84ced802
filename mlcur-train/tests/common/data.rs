//! Data with known answers, shared by the learners' tests.

use faer::Mat;
use mlcur_train::SampleSet;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

/// A sample set from rows of contexts and samples.
pub fn set(c: Vec<Vec<f64>>, w: Vec<Vec<f64>>) -> SampleSet {
    let (n, cd, wd) = (c.len(), c[0].len(), w[0].len());
    SampleSet::new(
        Mat::from_fn(n, cd, |i, j| c[i][j]),
        Mat::from_fn(n, wd, |i, j| w[i][j]),
        "test".as_ref(),
    )
    .unwrap()
}

/// w = A^T [c; 1] + noise, c in [-1, 1]^2, W = 3.
pub fn linear_data(n: usize, noise: f64, seed: u64) -> (SampleSet, [[f64; 3]; 3]) {
    let a = [[1.5, -0.5, 2.0], [0.25, 1.0, -1.0], [0.5, -2.0, 3.0]]; // rows: c0, c1, bias
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cs = Vec::new();
    let mut ws = Vec::new();
    for _ in 0..n {
        let c = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        let w: Vec<f64> = (0..3)
            .map(|j| {
                a[0][j] * c[0]
                    + a[1][j] * c[1]
                    + a[2][j]
                    + noise * rng.sample::<f64, _>(StandardNormal)
            })
            .collect();
        cs.push(c.to_vec());
        ws.push(w);
    }
    (set(cs, ws), a)
}

/// Two context regions, each with two modes of w for the same context (70% / 30%), the modes'
/// maps differing between regions: 4 linear pieces for 2 components.
pub fn two_mode_data(n_per_region: usize, seed: u64) -> SampleSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cs = Vec::new();
    let mut ws = Vec::new();
    for region in 0..2 {
        for i in 0..n_per_region {
            let c: f64 =
                if region == 0 { rng.random_range(0.0..1.0) } else { rng.random_range(4.0..5.0) };
            let major = i % 10 < 7;
            let w = major_mode(c, region) + if major { 0.0 } else { minor_offset(region) };
            cs.push(vec![c]);
            ws.push(vec![w + 0.02 * rng.sample::<f64, _>(StandardNormal)]);
        }
    }
    set(cs, ws)
}

pub fn major_mode(c: f64, region: usize) -> f64 {
    if region == 0 { 2.0 + c } else { 3.0 - (c - 4.0) }
}

pub fn minor_offset(region: usize) -> f64 {
    if region == 0 { -4.0 } else { 6.0 }
}
