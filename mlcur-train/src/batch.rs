//! The samples in the layout the hot loops want, and those loops: every component's
//! log-densities on all samples, and every component's weighted second moments.
//!
//! Samples sit in chunks of [`CHUNK`], feature-major inside a chunk (one contiguous run per
//! feature of [c - c_mean; 1; w - w_mean]), so each loop runs across samples and vectorises
//! without reordering any sum: every lane does one sample's arithmetic in a fixed order. Partial
//! sums are combined in block order, so the bits depend neither on the thread count nor on the
//! instruction set pulp picks at run time (fused multiply-adds are exactly rounded everywhere).

use faer::MatRef;
use rayon::prelude::*;

/// Samples per chunk.
const CHUNK: usize = 128;
/// Chunks per parallel task.
const BLOCK: usize = 4;
/// Samples whose partial sums the density kernel keeps in registers at once.
const GROUP: usize = 16;
/// Independent accumulators per moment in the moment kernel.
const LANES: usize = 8;

/// The samples, centred and chunked.
#[derive(Debug)]
pub(crate) struct Batch {
    n: usize,
    c: usize,
    w: usize,
    chunks: usize,
    /// Chunk after chunk; in a chunk feature after feature, CHUNK samples each (0 past N).
    values: Vec<[f64; CHUNK]>,
    /// Mean of the contexts (the origin of the context features).
    pub context_centre: Vec<f64>,
    /// Mean of the samples (the origin of the sample features).
    pub sample_centre: Vec<f64>,
}

/// A component's two log-densities as one linear map of the feature vector followed by squared
/// norms: rows 0..C give L_c^-1 (c - mu), the W rows after them L_e^-1 (w - A^T [c; 1]).
#[derive(Debug)]
pub(crate) struct Whitening {
    /// Row-major, one row of F coefficients per output.
    pub rows: Vec<f64>,
    /// Row r only uses coefficients 0..ends[r] (the rest are 0: L^-1 is triangular).
    pub ends: Vec<usize>,
    /// ln of the context Gaussian's normaliser.
    pub context_norm: f64,
    /// ln of the expert Gaussian's normaliser.
    pub expert_norm: f64,
}

/// Sums of an 8-lane accumulator in a fixed order.
#[inline(always)]
fn lane_sum(a: &[f64; LANES]) -> f64 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// Squared norms of the whitened context (`qc`) and expert (`qe`) residuals of one chunk.
#[inline(always)]
fn quad_forms(z: &[[f64; CHUNK]], c: usize, wh: &Whitening, qc: &mut [f64], qe: &mut [f64]) {
    let f = z.len();
    for g in (0..CHUNK).step_by(GROUP) {
        let mut acc_c = [0.0f64; GROUP];
        let mut acc_e = [0.0f64; GROUP];
        for (r, &end) in wh.ends.iter().enumerate() {
            let mut s = [0.0f64; GROUP];
            for (zj, &m) in z.iter().zip(&wh.rows[r * f..r * f + end]) {
                let zj: &[f64; GROUP] = zj[g..g + GROUP].try_into().unwrap_or(&[0.0; GROUP]);
                for l in 0..GROUP {
                    s[l] = m.mul_add(zj[l], s[l]);
                }
            }
            let acc = if r < c { &mut acc_c } else { &mut acc_e };
            for l in 0..GROUP {
                acc[l] = s[l].mul_add(s[l], acc[l]);
            }
        }
        qc[g..g + GROUP].copy_from_slice(&acc_c);
        qe[g..g + GROUP].copy_from_slice(&acc_e);
    }
}

/// sum_i v_i z_i over a chunk, in LANES fixed partial sums.
#[inline(always)]
fn dot(v: &[f64; CHUNK], z: &[f64; CHUNK]) -> f64 {
    let mut acc = [[0.0f64; LANES]; 2];
    for i in (0..CHUNK).step_by(2 * LANES) {
        for h in 0..2 {
            for l in 0..LANES {
                acc[h][l] = v[i + h * LANES + l].mul_add(z[i + h * LANES + l], acc[h][l]);
            }
        }
    }
    lane_sum(&acc[0]) + lane_sum(&acc[1])
}

/// Adds sum_i w_i z_ai z_bi over one chunk to the packed lower triangle `out` (b <= a).
#[inline(always)]
fn moments(z: &[[f64; CHUNK]], w: &[f64; CHUNK], out: &mut [f64]) {
    let mut v = [0.0f64; CHUNK];
    let mut at = 0;
    for (a, za) in z.iter().enumerate() {
        for i in 0..CHUNK {
            v[i] = w[i] * za[i];
        }
        let mut b = 0;
        // Four moments at a time share the loads of v.
        while b + 4 <= a + 1 {
            let (z0, z1, z2, z3) = (&z[b], &z[b + 1], &z[b + 2], &z[b + 3]);
            let mut acc = [[0.0f64; LANES]; 4];
            for i in (0..CHUNK).step_by(LANES) {
                for l in 0..LANES {
                    let vi = v[i + l];
                    acc[0][l] = vi.mul_add(z0[i + l], acc[0][l]);
                    acc[1][l] = vi.mul_add(z1[i + l], acc[1][l]);
                    acc[2][l] = vi.mul_add(z2[i + l], acc[2][l]);
                    acc[3][l] = vi.mul_add(z3[i + l], acc[3][l]);
                }
            }
            for (t, acc_t) in acc.iter().enumerate() {
                out[at + b + t] += lane_sum(acc_t);
            }
            b += 4;
        }
        while b <= a {
            out[at + b] += dot(&v, &z[b]);
            b += 1;
        }
        at += a + 1;
    }
}

/// Index of (a, b), b <= a, in a packed lower triangle.
pub(crate) fn packed(a: usize, b: usize) -> usize {
    let (a, b) = if b > a { (b, a) } else { (a, b) };
    a * (a + 1) / 2 + b
}

/// One block of [`Batch::log_densities`], compiled for the best instruction set pulp finds
/// (the kernels are `inline(always)`, so they inherit its target features).
struct DensityTask<'a> {
    batch: &'a Batch,
    comps: &'a [Whitening],
    blk: usize,
    out: &'a mut [f64],
}

impl pulp::WithSimd for DensityTask<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let DensityTask { batch, comps, blk, out } = self;
        let (c, span) = (batch.c, BLOCK * CHUNK);
        for ch in blk * BLOCK..((blk + 1) * BLOCK).min(batch.chunks) {
            let z = batch.chunk(ch);
            let at = (ch - blk * BLOCK) * CHUNK;
            for (o, wh) in comps.iter().enumerate() {
                let (qc, qe) = out[o * 2 * span..(o + 1) * 2 * span].split_at_mut(span);
                quad_forms(z, c, wh, &mut qc[at..at + CHUNK], &mut qe[at..at + CHUNK]);
            }
        }
    }
}

/// One block of [`Batch::moments`], compiled like [`DensityTask`].
struct MomentTask<'a> {
    batch: &'a Batch,
    weights: &'a [&'a [f64]],
    blk: usize,
    out: &'a mut [f64],
}

impl pulp::WithSimd for MomentTask<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let MomentTask { batch, weights, blk, out } = self;
        let f = batch.features();
        let size = f * (f + 1) / 2;
        let mut w = [0.0f64; CHUNK];
        for ch in blk * BLOCK..((blk + 1) * BLOCK).min(batch.chunks) {
            let z = batch.chunk(ch);
            let (lo, hi) = (ch * CHUNK, ((ch + 1) * CHUNK).min(batch.n));
            for (o, wo) in weights.iter().enumerate() {
                w[..hi - lo].copy_from_slice(&wo[lo..hi]);
                w[hi - lo..].fill(0.0);
                moments(z, &w, &mut out[o * size..(o + 1) * size]);
            }
        }
    }
}

impl Batch {
    /// Centres and chunks N contexts (N x C) and samples (N x W).
    pub fn new(contexts: MatRef<'_, f64>, samples: MatRef<'_, f64>) -> Self {
        let (n, c, w) = (contexts.nrows(), contexts.ncols(), samples.ncols());
        let mean = |m: MatRef<'_, f64>| -> Vec<f64> {
            (0..m.ncols()).map(|j| m.col(j).iter().sum::<f64>() / n.max(1) as f64).collect()
        };
        let (context_centre, sample_centre) = (mean(contexts), mean(samples));
        let f = c + 1 + w;
        let chunks = n.div_ceil(CHUNK);
        let mut values = vec![[0.0; CHUNK]; chunks * f];
        for i in 0..n {
            let (row, at) = ((i / CHUNK) * f, i % CHUNK);
            for j in 0..c {
                values[row + j][at] = contexts[(i, j)] - context_centre[j];
            }
            values[row + c][at] = 1.0;
            for j in 0..w {
                values[row + c + 1 + j][at] = samples[(i, j)] - sample_centre[j];
            }
        }
        Batch { n, c, w, chunks, values, context_centre, sample_centre }
    }

    /// Features per sample: C + 1 + W.
    #[inline(always)]
    pub fn features(&self) -> usize {
        self.c + 1 + self.w
    }

    #[inline(always)]
    fn chunk(&self, k: usize) -> &[[f64; CHUNK]] {
        let f = self.features();
        &self.values[k * f..(k + 1) * f]
    }

    fn blocks(&self) -> usize {
        self.chunks.div_ceil(BLOCK)
    }

    /// (expert, context) log-densities of every sample under every component.
    pub fn log_densities(&self, comps: &[Whitening]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let k = comps.len();
        let span = BLOCK * CHUNK;
        // Per block: component after component, the squared norms (context, then expert).
        let mut buf = vec![0.0; self.blocks() * k * 2 * span];
        if k > 0 {
            buf.par_chunks_mut(k * 2 * span).enumerate().for_each(|(blk, out)| {
                pulp::Arch::new().dispatch(DensityTask { batch: self, comps, blk, out });
            });
        }
        comps
            .iter()
            .enumerate()
            .map(|(o, wh)| {
                let (mut e, mut cx) = (Vec::with_capacity(self.n), Vec::with_capacity(self.n));
                for i in 0..self.n {
                    let base = (i / span) * k * 2 * span + o * 2 * span + i % span;
                    cx.push(wh.context_norm - 0.5 * buf[base]);
                    e.push(wh.expert_norm - 0.5 * buf[base + span]);
                }
                (e, cx)
            })
            .collect()
    }

    /// For every weight vector (N weights), sum_i w_i z_i z_i^T over the feature vectors z_i,
    /// as a packed lower triangle of F x F.
    pub fn moments(&self, weights: &[&[f64]]) -> Vec<Vec<f64>> {
        let (k, f) = (weights.len(), self.features());
        let size = f * (f + 1) / 2;
        let partials: Vec<Vec<f64>> = (0..self.blocks())
            .into_par_iter()
            .map(|blk| {
                let mut out = vec![0.0; k * size];
                pulp::Arch::new().dispatch(MomentTask { batch: self, weights, blk, out: &mut out });
                out
            })
            .collect();
        let mut total = vec![0.0; k * size];
        for part in &partials {
            for (t, v) in total.iter_mut().zip(part) {
                *t += v;
            }
        }
        total.chunks_exact(size.max(1)).map(|s| s.to_vec()).take(k).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    fn data(n: usize, c: usize, w: usize) -> (Mat<f64>, Mat<f64>) {
        let ctx = Mat::from_fn(n, c, |i, j| ((i * 7 + j * 3) % 11) as f64 * 0.3 - 1.0);
        let smp = Mat::from_fn(n, w, |i, j| ((i * 5 + j * 13) % 17) as f64 * 0.2 + j as f64);
        (ctx, smp)
    }

    fn features(b: &Batch, ctx: &Mat<f64>, smp: &Mat<f64>, i: usize) -> Vec<f64> {
        let mut z: Vec<f64> = (0..b.c).map(|j| ctx[(i, j)] - b.context_centre[j]).collect();
        z.push(1.0);
        z.extend((0..b.w).map(|j| smp[(i, j)] - b.sample_centre[j]));
        z
    }

    #[test]
    fn moments_match_a_direct_sum() {
        // 300 samples: two full chunks and a partial one, spread over blocks.
        for (n, c, w) in [(300, 2, 5), (1000, 0, 3), (5, 3, 1)] {
            let (ctx, smp) = data(n, c, w);
            let b = Batch::new(ctx.as_ref(), smp.as_ref());
            let wts: Vec<f64> = (0..n).map(|i| 1.0 + (i % 3) as f64).collect();
            let m = b.moments(&[&wts]);
            let f = b.features();
            for a in 0..f {
                for bb in 0..=a {
                    let direct: f64 = (0..n)
                        .map(|i| {
                            let z = features(&b, &ctx, &smp, i);
                            wts[i] * z[a] * z[bb]
                        })
                        .sum();
                    let got = m[0][packed(a, bb)];
                    assert!((got - direct).abs() <= 1e-9 * (1.0 + direct.abs()), "{a},{bb}");
                }
            }
        }
    }

    #[test]
    fn quadratic_forms_match_a_direct_product() {
        let (n, c, w) = (260, 2, 4);
        let (ctx, smp) = data(n, c, w);
        let b = Batch::new(ctx.as_ref(), smp.as_ref());
        let f = b.features();
        let rows: Vec<f64> = (0..(c + w) * f).map(|k| ((k * 7) % 5) as f64 * 0.1 - 0.2).collect();
        let ends: Vec<usize> = (0..c + w).map(|r| if r < c { c + 1 } else { f }).collect();
        let wh = Whitening {
            rows: rows.clone(),
            ends: ends.clone(),
            context_norm: 1.0,
            expert_norm: 2.0,
        };
        let out = b.log_densities(&[wh]);
        for i in [0, 127, 128, 259] {
            let z = features(&b, &ctx, &smp, i);
            let q = |r: usize| -> f64 { (0..ends[r]).map(|j| rows[r * f + j] * z[j]).sum() };
            let qc: f64 = (0..c).map(|r| q(r).powi(2)).sum();
            let qe: f64 = (c..c + w).map(|r| q(r).powi(2)).sum();
            assert!((out[0].1[i] - (1.0 - 0.5 * qc)).abs() < 1e-12);
            assert!((out[0].0[i] - (2.0 - 0.5 * qe)).abs() < 1e-12);
        }
    }
}
