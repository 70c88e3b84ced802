//! Initial curricula: random (as the reference implementation), k-means++ clusters of the
//! standardised [c, w] (one seeding or the best of several), of w alone or of [c, w's residuals
//! from one linear fit], or local neighbourhoods of k-means++ seeds, turned into per-component
//! data weights.

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;

use crate::component::{Component, Prepared};
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::linalg;
use crate::params::{Init, KMEANS_SEEDINGS};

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

/// The starting components and data weights (`Init::Mixed` starts as its first restart does).
pub(crate) fn start(
    p: &Prepared<'_>,
    init: Init,
    k: usize,
    local_size: usize,
    reg_covar: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Start, TrainError> {
    let n = p.data.len();
    match init.for_restart(0) {
        Init::Random => {
            let comps = distinct_indices(n, k, rng)
                .iter()
                .map(|&i| Component::random(p, i, reg_covar, rng))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(Start { components: comps, weights: vec![vec![1.0 / n as f64; n]; k], labels: None })
        }
        Init::Local => {
            let f = Features::new(p.data, true);
            let centres = seed_centres(&f, k, rng);
            let m = local_size.clamp(1, n);
            let w: Vec<Vec<f64>> = centres
                .iter()
                .map(|c| {
                    let d: Vec<f64> = (0..n).map(|i| dist2_direct(&f.sample(i), c)).collect();
                    let mut order: Vec<usize> = (0..n).collect();
                    order.sort_by(|&a, &b| d[a].total_cmp(&d[b]).then(a.cmp(&b)));
                    let mut inside = vec![false; n];
                    for &i in &order[..m] {
                        inside[i] = true;
                    }
                    inside
                        .iter()
                        .map(|&x| match (x, n - m) {
                            (_, 0) => 1.0 / n as f64,
                            (true, _) => 0.95 / m as f64,
                            (false, out) => 0.05 / out as f64,
                        })
                        .collect()
                })
                .collect();
            let rows: Vec<&[f64]> = w.iter().map(Vec::as_slice).collect();
            let comps = p.fit(&rows, reg_covar)?;
            Ok(Start { components: comps, weights: w, labels: None })
        }
        Init::KMeansPlusPlus
        | Init::Mixed
        | Init::KMeansBest
        | Init::KMeansSamples
        | Init::KMeansResiduals => {
            let labels = match init {
                Init::KMeansBest => best_kmeans(p.data, k, KMEANS_SEEDINGS, rng),
                Init::KMeansResiduals => {
                    kmeans_plus_plus(&residual_set(p, reg_covar)?, k, true, rng)
                }
                Init::KMeansSamples => kmeans_plus_plus(p.data, k, false, rng),
                _ => kmeans_plus_plus(p.data, k, true, rng),
            };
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

/// Samples per lane group of the k-means distances.
const LANES: usize = 8;

/// Standardised features [c, w] (zero mean, unit variance per column; constant columns stay 0)
/// of n samples, m = C + W each, in groups of LANES samples, feature-major inside a group (0 past
/// n), so one distance runs for LANES samples at once, each lane summing over the features in
/// order (the same sum a sample-by-sample loop does).
struct Features {
    n: usize,
    m: usize,
    groups: Vec<[f64; LANES]>,
}

fn dist2_direct(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + (x - y) * (x - y))
}

impl Features {
    /// The features of `data`: [c, w], or w alone without `with_contexts`.
    fn new(data: &SampleSet, with_contexts: bool) -> Self {
        let (n, w) = (data.len(), data.sample_dim());
        let c = if with_contexts { data.context_dim() } else { 0 };
        let m = c + w;
        let mut groups = vec![[0.0; LANES]; n.div_ceil(LANES) * m];
        for j in 0..m {
            let col: Vec<f64> = (0..n)
                .map(|i| if j < c { data.contexts[(i, j)] } else { data.samples[(i, j - c)] })
                .collect();
            let mean = col.iter().sum::<f64>() / n as f64;
            let var = col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
            let scale = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
            for (i, x) in col.iter().enumerate() {
                groups[(i / LANES) * m + j][i % LANES] = (x - mean) * scale;
            }
        }
        Features { n, m, groups }
    }

    fn sample(&self, i: usize) -> Vec<f64> {
        (0..self.m).map(|j| self.groups[(i / LANES) * self.m + j][i % LANES]).collect()
    }

    /// Squared distances of group g's samples to four centres, each summed as [`Self::dist2`]
    /// sums.
    #[inline(always)]
    fn dist2_4(&self, g: usize, centres: [&[f64]; 4]) -> [[f64; LANES]; 4] {
        let mut acc = [[0.0; LANES]; 4];
        for (j, x) in self.groups[g * self.m..(g + 1) * self.m].iter().enumerate() {
            for (a, c) in acc.iter_mut().zip(&centres) {
                let c = c[j];
                for l in 0..LANES {
                    let d = x[l] - c;
                    a[l] += d * d;
                }
            }
        }
        acc
    }

    /// Squared distances of group g's samples to `centre`.
    #[inline(always)]
    fn dist2(&self, g: usize, centre: &[f64]) -> [f64; LANES] {
        let mut acc = [0.0; LANES];
        for (x, c) in self.groups[g * self.m..(g + 1) * self.m].iter().zip(centre) {
            for l in 0..LANES {
                let d = x[l] - c;
                acc[l] += d * d;
            }
        }
        acc
    }
}

/// Squared distances of group g's samples to `centre`, compiled for the best instruction set
/// pulp finds: one 8-lane distance is one AVX-512 operation instead of four of the baseline's
/// SSE2 (the same operations in the same order, so the same bits).
struct Dist2<'a> {
    f: &'a Features,
    g: usize,
    centre: &'a [f64],
}

impl pulp::WithSimd for Dist2<'_> {
    type Output = [f64; LANES];
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> [f64; LANES] {
        self.f.dist2(self.g, self.centre)
    }
}

/// The nearest centre of each of group g's samples (the first on ties), best instruction set.
struct Nearest<'a> {
    f: &'a Features,
    g: usize,
    centres: &'a [Vec<f64>],
}

impl pulp::WithSimd for Nearest<'_> {
    type Output = [(usize, f64); LANES];
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> [(usize, f64); LANES] {
        let mut best = [(0usize, f64::INFINITY); LANES];
        let mut update = |o: usize, d: &[f64; LANES]| {
            for l in 0..LANES {
                if d[l] < best[l].1 {
                    best[l] = (o, d[l]);
                }
            }
        };
        // Four centres at a time: four independent chains of additions (one alone waits on
        // the adder's latency), each in feature order, taken in centre order.
        let mut quads = self.centres.chunks_exact(4);
        for (q, cs) in quads.by_ref().enumerate() {
            let d = self.f.dist2_4(self.g, [&cs[0], &cs[1], &cs[2], &cs[3]]);
            for (i, d) in d.iter().enumerate() {
                update(4 * q + i, d);
            }
        }
        let done = self.centres.len() - quads.remainder().len();
        for (i, centre) in quads.remainder().iter().enumerate() {
            update(done + i, &self.f.dist2(self.g, centre));
        }
        best
    }
}

/// Groups of LANES samples per parallel task: enough work that a task outweighs its start.
fn min_groups(k: usize, m: usize) -> usize {
    (16_384 / (k * m).max(1)).max(1)
}

/// k-means++ seeding: K samples, each drawn with probability proportional to its squared
/// distance to the nearest one drawn before.
fn seed_centres(f: &Features, k: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let (n, m) = (f.n, f.m);
    let groups = n.div_ceil(LANES);
    let mut centres = vec![f.sample(rng.random_range(0..n))];
    let mut d2 = vec![0.0; groups * LANES];
    d2.par_chunks_mut(LANES).with_min_len(min_groups(1, m)).enumerate().for_each(|(g, d)| {
        d.copy_from_slice(&pulp::Arch::new().dispatch(Dist2 { f, g, centre: &centres[0] }))
    });
    d2.truncate(n);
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
        centres.push(f.sample(next));
        let c = &centres[centres.len() - 1];
        d2.par_chunks_mut(LANES).with_min_len(min_groups(1, m)).enumerate().for_each(|(g, d)| {
            for (d, e) in d.iter_mut().zip(pulp::Arch::new().dispatch(Dist2 { f, g, centre: c })) {
                *d = d.min(e);
            }
        });
    }
    centres
}

/// k-means++ seeding followed by Lloyd iterations, on [c, w] or (without `with_contexts`) w
/// alone; returns a cluster label per sample.
pub(crate) fn kmeans_plus_plus(
    data: &SampleSet,
    k: usize,
    with_contexts: bool,
    rng: &mut ChaCha8Rng,
) -> Vec<usize> {
    lloyd(&Features::new(data, with_contexts), k, rng)
}

/// The clustering of [c, w] with the lowest within-cluster sum of squares over `seedings`
/// k-means++ runs; ties keep the earlier run, so the choice depends on the seed alone.
fn best_kmeans(data: &SampleSet, k: usize, seedings: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let f = Features::new(data, true);
    let mut best: Option<(f64, Vec<usize>)> = None;
    for _ in 0..seedings.max(1) {
        let labels = lloyd(&f, k, rng);
        let sse = within_sum_of_squares(&f, &labels, k);
        if best.as_ref().is_none_or(|(b, _)| sse < *b) {
            best = Some((sse, labels));
        }
    }
    best.map(|(_, labels)| labels).unwrap_or_default()
}

/// Sum over the samples of the squared distance to their cluster's mean, in sample order.
fn within_sum_of_squares(f: &Features, labels: &[usize], k: usize) -> f64 {
    let mut means = vec![vec![0.0; f.m]; k];
    let mut counts = vec![0usize; k];
    for (i, &l) in labels.iter().enumerate() {
        counts[l] += 1;
        for (s, x) in means[l].iter_mut().zip(f.sample(i)) {
            *s += x;
        }
    }
    for (mean, &count) in means.iter_mut().zip(&counts) {
        mean.iter_mut().for_each(|x| *x /= count.max(1) as f64);
    }
    labels.iter().enumerate().map(|(i, &l)| dist2_direct(&f.sample(i), &means[l])).sum()
}

/// k-means++ seeding and Lloyd iterations on `f`; a cluster label per sample.
fn lloyd(f: &Features, k: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let (n, m) = (f.n, f.m);
    let groups = n.div_ceil(LANES);
    let mut centres = seed_centres(f, k, rng);
    let mut labels = vec![0usize; groups * LANES];
    // A few Lloyd rounds suffice: the clusters only seed the curricula, which ML-Cur then reshapes.
    for _ in 0..10 {
        let changed = labels
            .par_chunks_mut(LANES)
            .with_min_len(min_groups(k, m))
            .enumerate()
            .map(|(g, labels)| {
                let best = pulp::Arch::new().dispatch(Nearest { f, g, centres: &centres });
                let mut changed = false;
                for (l, (label, b)) in labels.iter_mut().zip(best).enumerate() {
                    // Padding lanes past n take labels too, but do not count.
                    changed |= *label != b.0 && g * LANES + l < n;
                    *label = b.0;
                }
                changed
            })
            .reduce(|| false, |a, b| a | b);
        // Centres: member sums in sample order.
        let mut sums = vec![0.0; k * m];
        let mut counts = vec![0usize; k];
        for (g, (x, group)) in f.groups.chunks_exact(m.max(1)).zip(labels.chunks(LANES)).enumerate()
        {
            for (lane, &l) in group.iter().enumerate().take(n - g * LANES) {
                counts[l] += 1;
                for (s, xj) in sums[l * m..(l + 1) * m].iter_mut().zip(x) {
                    *s += xj[lane];
                }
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
    labels.truncate(n);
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

/// The contexts with the samples' residuals w - A^T [c; 1] from one linear expert fitted to all
/// of them: what is left of w once its trend in the context is taken out, which is where a
/// task's ways differ, while the contexts keep the clusters local.
fn residual_set(p: &Prepared<'_>, reg_covar: f64) -> Result<SampleSet, TrainError> {
    let n = p.data.len();
    let uniform = vec![1.0 / n as f64; n];
    let all = p.fit(&[&uniform], reg_covar)?;
    let expert = &all[0].expert;
    let samples = linalg::residuals(p.design.as_ref(), p.data.samples.as_ref(), expert.as_ref());
    Ok(SampleSet { contexts: p.data.contexts.clone(), samples })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn nearest_centres_match_a_direct_search_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (n, c, w) = (37, 2, 5);
        let ctx = faer::Mat::from_fn(n, c, |_, _| rng.random_range(-1.0..1.0));
        let smp = faer::Mat::from_fn(n, w, |_, _| rng.random_range(-3.0..3.0));
        let set = SampleSet::new(ctx, smp, "t".as_ref()).unwrap();
        let f = Features::new(&set, true);
        // 7 centres: one block of four and a remainder of three; centre 5 repeats centre 1,
        // so ties must go to the first.
        let mut centres: Vec<Vec<f64>> = (0..7).map(|i| f.sample(5 * i)).collect();
        centres[5] = centres[1].clone();
        for i in 0..n {
            let x = f.sample(i);
            let direct: Vec<f64> = centres
                .iter()
                .map(|c| x.iter().zip(c).fold(0.0, |s, (a, b)| s + (a - b) * (a - b)))
                .collect();
            let mut want = (0, f64::INFINITY);
            for (o, &d) in direct.iter().enumerate() {
                if d < want.1 {
                    want = (o, d);
                }
            }
            let got =
                pulp::Arch::new().dispatch(Nearest { f: &f, g: i / LANES, centres: &centres });
            let got = got[i % LANES];
            assert_eq!((got.0, got.1.to_bits()), (want.0, want.1.to_bits()), "sample {i}");
            assert_ne!(got.0, 5, "a tie went to the later centre");
        }
    }

    /// Each seeding's clustering is a candidate, so the best of ten has the lowest sum of
    /// squares of them; on data where one seeding can stop short, some seed shows it.
    #[test]
    fn the_best_of_ten_seedings_is_the_lowest_sum_of_squares() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // Five blobs of unequal size in 2-D, K = 5: k-means++ can seed two centres in one blob.
        let centres = [(0.0, 0.0), (3.0, 0.0), (0.0, 3.0), (3.0, 3.0), (1.5, 1.5)];
        let n = 250;
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|i| {
                let (x, y) = centres[[0, 0, 0, 0, 1, 1, 1, 2, 2, 3, 4][i % 11]];
                (x + rng.random_range(-0.6..0.6), y + rng.random_range(-0.6..0.6))
            })
            .collect();
        let ctx = faer::Mat::from_fn(n, 1, |i, _| pts[i].0);
        let smp = faer::Mat::from_fn(n, 1, |i, _| pts[i].1);
        let set = SampleSet::new(ctx, smp, "t".as_ref()).unwrap();
        let f = Features::new(&set, true);
        let mut improved = 0;
        for seed in 0..20 {
            let best = best_kmeans(&set, 5, KMEANS_SEEDINGS, &mut ChaCha8Rng::seed_from_u64(seed));
            let again = best_kmeans(&set, 5, KMEANS_SEEDINGS, &mut ChaCha8Rng::seed_from_u64(seed));
            assert_eq!(best, again, "seed {seed}");
            let best = within_sum_of_squares(&f, &best, 5);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let each: Vec<f64> = (0..KMEANS_SEEDINGS)
                .map(|_| within_sum_of_squares(&f, &lloyd(&f, 5, &mut rng), 5))
                .collect();
            assert_eq!(best, each.iter().cloned().fold(f64::INFINITY, f64::min), "seed {seed}");
            improved += usize::from(best < each[0]);
        }
        assert!(improved > 0, "no seed's first seeding was beaten");
    }

    /// Two ways along one steep trend in the context: [c, w] clusters split the trend (low
    /// against high contexts), the residual start splits the ways.
    #[test]
    fn the_residual_start_splits_the_ways_where_the_contexts_dominate() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 200;
        let way: Vec<usize> = (0..n).map(|i| i % 2).collect();
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
        let smp = faer::Mat::from_fn(n, 3, |i, _| {
            8.0 * c[i] + if way[i] == 0 { 0.6 } else { -0.6 } + rng.random_range(-0.05..0.05)
        });
        let set = SampleSet::new(faer::Mat::from_fn(n, 1, |i, _| c[i]), smp, "t".as_ref()).unwrap();
        let p = Prepared::new(&set);
        // The share of samples a clustering puts with their way, up to the labels' order.
        let agreement = |labels: &[usize]| {
            let same = labels.iter().zip(&way).filter(|(l, w)| l == w).count();
            same.max(n - same) as f64 / n as f64
        };
        let start = |init| start(&p, init, 2, 20, 1e-6, &mut ChaCha8Rng::seed_from_u64(1));
        let residuals = start(Init::KMeansResiduals).unwrap().labels.unwrap();
        let plain = start(Init::KMeansPlusPlus).unwrap().labels.unwrap();
        assert_eq!(agreement(&residuals), 1.0);
        assert!(agreement(&plain) < 0.75, "{}", agreement(&plain));
    }
}
