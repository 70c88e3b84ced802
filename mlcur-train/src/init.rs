//! Initial curricula: random (as the reference implementation) or k-means++ clusters of the
//! standardised [c, w], turned into per-component data weights.

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;

use crate::component::{Component, Prepared};
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::params::Init;

/// Every mixture learner needs at least max(K, 2) samples.
pub(crate) fn require_samples(n: usize, k: usize) -> Result<(), TrainError> {
    if n < k.max(2) {
        return Err(TrainError::Infeasible(format!(
            "{n} samples for {k} components: need at least max(K, 2) samples"
        )));
    }
    Ok(())
}

/// Where a fit starts.
pub(crate) struct Start {
    /// The components.
    pub components: Vec<Component>,
    /// Data weights, K rows over the samples, each summing to 1.
    pub weights: Vec<Vec<f64>>,
    /// The cluster of every sample, when k-means++ made them.
    pub labels: Option<Vec<usize>>,
}

/// The starting components and data weights.
pub(crate) fn start(
    p: &Prepared<'_>,
    init: Init,
    k: usize,
    reg_covar: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Start, TrainError> {
    let n = p.data.len();
    match init {
        Init::Random => {
            let comps = distinct_indices(n, k, rng)
                .iter()
                .map(|&i| Component::random(p, i, reg_covar, rng))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Start { components: comps, weights: vec![vec![1.0 / n as f64; n]; k], labels: None })
        }
        Init::KMeansPlusPlus => {
            let labels = kmeans_plus_plus(p.data, k, rng);
            let w = weights_from_labels(&labels, k);
            let rows: Vec<&[f64]> = w.iter().map(Vec::as_slice).collect();
            let comps = p.fit(&rows, reg_covar)?;
            Ok(Start { components: comps, weights: w, labels: Some(labels) })
        }
    }
}

/// Per-component weights over the samples (each row sums to 1) from hard cluster labels: 0.95
/// of a component's mass on its own cluster's samples, 0.05 spread over the rest (so no
/// sample starts with zero weight anywhere), as the reference's k-means initialisation does.
pub(crate) fn weights_from_labels(labels: &[usize], k: usize) -> Vec<Vec<f64>> {
    let n = labels.len();
    (0..k)
        .map(|o| {
            let inside = labels.iter().filter(|&&l| l == o).count();
            let outside = n - inside;
            labels
                .iter()
                .map(|&l| match (l == o, inside, outside) {
                    (_, 0, _) | (_, _, 0) => 1.0 / n as f64,
                    (true, i, _) => 0.95 / i as f64,
                    (false, _, out) => 0.05 / out as f64,
                })
                .collect()
        })
        .collect()
}

/// Standardised features [c, w] (zero mean, unit variance per column; constant columns stay
/// 0), row-major: sample i is `f[i * m..(i + 1) * m]` with m = C + W.
fn features(data: &SampleSet) -> (Vec<f64>, usize) {
    let (n, c, w) = (data.len(), data.context_dim(), data.sample_dim());
    let m = c + w;
    let mut f = vec![0.0; n * m];
    for j in 0..m {
        let col: Vec<f64> = (0..n)
            .map(|i| if j < c { data.contexts[(i, j)] } else { data.samples[(i, j - c)] })
            .collect();
        let mean = col.iter().sum::<f64>() / n as f64;
        let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let scale = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
        for (i, x) in col.iter().enumerate() {
            f[i * m + j] = (x - mean) * scale;
        }
    }
    (f, m)
}

fn dist2(x: &[f64], centre: &[f64]) -> f64 {
    x.iter().zip(centre).map(|(x, c)| (x - c).powi(2)).sum()
}

/// k-means++ seeding followed by Lloyd iterations; returns a cluster label per sample.
pub(crate) fn kmeans_plus_plus(data: &SampleSet, k: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let (f, m) = features(data);
    let n = data.len();
    let row = |i: usize| &f[i * m..(i + 1) * m];
    let mut centres = vec![row(rng.random_range(0..n)).to_vec()];
    let mut d2: Vec<f64> = f.chunks_exact(m.max(1)).map(|x| dist2(x, &centres[0])).collect();
    d2.resize(n, 0.0); // m = 0: every distance is 0
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let next = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, d) in d2.iter().enumerate() {
                if u < *d {
                    pick = i;
                    break;
                }
                u -= d;
            }
            pick
        } else {
            // Every sample coincides with a centre (duplicated data): any sample will do.
            rng.random_range(0..n)
        };
        centres.push(row(next).to_vec());
        let c = &centres[centres.len() - 1];
        d2.par_iter_mut()
            .with_min_len(1024)
            .enumerate()
            .for_each(|(i, d)| *d = d.min(dist2(row(i), c)));
    }
    let mut labels = vec![0usize; n];
    // A few Lloyd rounds suffice: the clusters only seed the curricula, which ML-Cur then reshapes.
    for _ in 0..10 {
        let changed = labels
            .par_iter_mut()
            .with_min_len(1024)
            .enumerate()
            .map(|(i, label)| {
                let best = (0..k)
                    .map(|o| (o, dist2(row(i), &centres[o])))
                    .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
                    .0;
                let changed = *label != best;
                *label = best;
                changed
            })
            .reduce(|| false, |a, b| a | b);
        // Centres: member sums in sample order, as one pass over the samples.
        let mut sums = vec![0.0; k * m];
        let mut counts = vec![0usize; k];
        for (i, &l) in labels.iter().enumerate() {
            counts[l] += 1;
            for (s, x) in sums[l * m..(l + 1) * m].iter_mut().zip(row(i)) {
                *s += x;
            }
        }
        for (o, centre) in centres.iter_mut().enumerate() {
            if counts[o] == 0 {
                continue; // keep the old centre; the 0.05 weights still give it data
            }
            for (c, s) in centre.iter_mut().zip(&sums[o * m..(o + 1) * m]) {
                *c = s / counts[o] as f64;
            }
        }
        if !changed {
            break;
        }
    }
    labels
}

/// `k` distinct sample indices, uniformly at random.
pub(crate) fn distinct_indices(n: usize, k: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k.min(n) {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(k.min(n));
    idx
}
