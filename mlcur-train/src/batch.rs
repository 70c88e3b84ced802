//! The samples in the layout the hot loops want, and those loops: every component's
//! log-densities on all samples, and every component's weighted second moments.
//!
//! Samples sit in chunks of [`CHUNK`], feature-major inside a chunk (one contiguous run per
//! feature of [c - c_mean; 1; w - w_mean]), so each loop runs across samples and vectorises
//! without reordering any sum: every lane runs its own samples' sums in a fixed order, lanes are
//! added in a fixed tree and blocks' partial sums in block order, so the bits depend neither on
//! the thread count nor on the instruction set pulp picks at run time (fused multiply-adds are
//! exactly rounded everywhere).

use faer::MatRef;
use rayon::prelude::*;

use crate::wide::{self, LANES, Lanes, Wide, lane_sum, lane_sums};

/// Samples per chunk.
const CHUNK: usize = 128;
/// Values in a [`Row`]: CHUNK and one cache line of padding. Rows of exactly 1 KB would put
/// every fourth feature of a chunk in the same L1 sets (they repeat every 4 KB); 17 lines apart,
/// a chunk's rows spread over all sets.
const ROW: usize = CHUNK + 8;
/// Chunks per parallel task.
const BLOCK: usize = 4;
/// Vectors of samples per density tile.
const VECTORS: usize = 4;
/// Rows (outputs of the linear map) or features per tile: the register tiles are TILE x VECTORS
/// (densities) and TILE x TILE (moments) accumulators.
const TILE: usize = 4;

/// One feature of a chunk's samples, aligned to a cache line so that no vector load or store
/// splits across two lines.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub(crate) struct Row([f64; ROW]);

/// A vector of partial sums in memory, aligned like [`Row`].
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Acc(Lanes);

/// The samples, centred and chunked.
#[derive(Debug)]
pub(crate) struct Batch {
    n: usize,
    c: usize,
    w: usize,
    /// Features per sample rounded up to a multiple of TILE (the padding features are 0).
    stride: usize,
    chunks: usize,
    /// Chunk after chunk; in a chunk feature after feature, CHUNK samples each (0 past N).
    values: Vec<Row>,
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
    /// Row r only uses coefficients 0..ends[r] (the rest are 0: L^-1 is triangular); ends do
    /// not decrease from row to row.
    pub ends: Vec<usize>,
    /// ln of the context Gaussian's normaliser.
    pub context_norm: f64,
    /// ln of the expert Gaussian's normaliser.
    pub expert_norm: f64,
}

#[inline(always)]
fn lanes(row: &Row, at: usize) -> &Lanes {
    wide::lanes(&row.0, at)
}

#[inline(always)]
fn lanes_mut(row: &mut [f64], at: usize) -> &mut Lanes {
    (&mut row[at..at + LANES]).try_into().expect("LANES values")
}

/// A [`Whitening`] cut into tiles of TILE rows for [`quad_forms`]: per tile the coefficients
/// feature after feature, TILE at a time (rows past the map's end 0).
struct Tiles {
    /// (first index in `coef`, features the tile runs over, rows in the tile).
    tiles: Vec<(usize, usize, usize)>,
    coef: Vec<[f64; TILE]>,
    /// The normalisers (context, expert), see [`Whitening`].
    norms: (f64, f64),
}

impl Tiles {
    fn new(wh: &Whitening) -> Self {
        let rows = wh.ends.len();
        let f = wh.rows.len() / rows.max(1);
        let (mut tiles, mut coef) = (Vec::new(), Vec::new());
        // A partial tile first, where the rows are shortest (the padding rows cost least
        // there), then full ones.
        let first = rows % TILE;
        let starts = (first > 0).then_some(0).into_iter().chain((first..rows).step_by(TILE));
        for r0 in starts {
            let height = if r0 == 0 && first > 0 { first } else { TILE };
            // Ends do not decrease, so the last row's end covers the tile.
            let end = wh.ends[r0 + height - 1];
            tiles.push((coef.len(), end, height));
            coef.extend((0..end).map(|j| {
                core::array::from_fn(|t| if t < height { wh.rows[(r0 + t) * f + j] } else { 0.0 })
            }));
        }
        Tiles { tiles, coef, norms: (wh.context_norm, wh.expert_norm) }
    }
}

/// Context (`qc`) and expert (`qe`) log-densities of one chunk: the normalisers minus half the
/// squared norms of the whitened residuals.
///
/// Register tile: TILE rows of the map times VECTORS x LANES samples. Every (row, sample) sum
/// runs over the features in order from 0, and a row's coefficients past its end are 0, so a
/// tile that runs to its last row's end adds exact zeros to the shorter rows.
#[inline(always)]
fn quad_forms<S: pulp::Simd>(simd: S, z: &[Row], c: usize, wh: &Tiles, qc: &mut Row, qe: &mut Row) {
    let zero = Wide::splat(simd, 0.0);
    let half = Wide::splat(simd, -0.5);
    let (norm_c, norm_e) = (Wide::splat(simd, wh.norms.0), Wide::splat(simd, wh.norms.1));
    const GROUP: usize = VECTORS * LANES;
    for g in (0..CHUNK).step_by(GROUP) {
        let mut acc_c = [zero; VECTORS];
        let mut acc_e = [zero; VECTORS];
        let mut r0 = 0;
        for &(at, end, height) in &wh.tiles {
            let mut s = [[zero; VECTORS]; TILE];
            for (zj, m) in z[..end].iter().zip(&wh.coef[at..at + end]) {
                let zv: [Wide<S>; VECTORS] =
                    core::array::from_fn(|v| Wide::load(simd, lanes(zj, g + v * LANES)));
                for (st, &mt) in s.iter_mut().zip(m) {
                    let mt = Wide::splat(simd, mt);
                    for v in 0..VECTORS {
                        st[v] = mt.mul_add(simd, zv[v], st[v]);
                    }
                }
            }
            for (t, st) in s.iter().enumerate().take(height) {
                let acc = if r0 + t < c { &mut acc_c } else { &mut acc_e };
                for v in 0..VECTORS {
                    acc[v] = st[v].mul_add(simd, st[v], acc[v]);
                }
            }
            r0 += height;
        }
        for v in 0..VECTORS {
            let at = g + v * LANES;
            // norm - 0.5 q in one rounding, as 0.5 q is exact.
            half.mul_add(simd, acc_c[v], norm_c).store(lanes_mut(&mut qc.0, at));
            half.mul_add(simd, acc_e[v], norm_e).store(lanes_mut(&mut qe.0, at));
        }
    }
}

/// First features of the moment tiles' rows: tile (a0, b0) for every b0 <= a0 in the same
/// steps covers the lower triangle.
fn tile_rows(f: usize) -> impl Iterator<Item = usize> {
    (0..f).step_by(TILE)
}

/// Adds one chunk's w_oi z_ai z_bi, for every component o (weights `w`, one row each), to the
/// partial sums `acc` of every moment tile: TILE x TILE vectors of LANES partial sums per
/// (tile, component), lane l summing samples l, l + LANES, ... in order. `first` starts them
/// from 0. The partial sums are kept in the loops' order: tile row a0, component, tile b0.
///
/// Per tile row and component the weighted features w_oi z_ai are formed once (TILE rows, in
/// L1) and then serve every tile of the row; the partial sums stream through in order. Only
/// the sums that are kept are computed: the last tile row has only the rows left before F, and
/// a diagonal tile only its lower triangle.
#[inline(always)]
fn moments<S: pulp::Simd>(simd: S, z: &[Row], w: &[Row], f: usize, first: bool, acc: &mut [Acc]) {
    let mut mems = acc.chunks_exact_mut(TILE * TILE);
    let mut wz = [Row([0.0; ROW]); TILE];
    for a0 in tile_rows(f) {
        let height = TILE.min(f - a0);
        for wo in w {
            for (x, wzx) in wz.iter_mut().enumerate().take(height) {
                for i in (0..CHUNK).step_by(LANES) {
                    let wi = Wide::load(simd, lanes(wo, i));
                    wi.mul(simd, Wide::load(simd, lanes(&z[a0 + x], i)))
                        .store(lanes_mut(&mut wzx.0, i));
                }
            }
            for (b0, mem) in (0..=a0).step_by(TILE).zip(&mut mems) {
                let zb = &z[b0..b0 + TILE];
                match (height, b0 == a0) {
                    (4, false) => moment_tile::<S, 4, false>(simd, &wz, zb, first, mem),
                    (4, true) => moment_tile::<S, 4, true>(simd, &wz, zb, first, mem),
                    (3, false) => moment_tile::<S, 3, false>(simd, &wz, zb, first, mem),
                    (3, true) => moment_tile::<S, 3, true>(simd, &wz, zb, first, mem),
                    (2, false) => moment_tile::<S, 2, false>(simd, &wz, zb, first, mem),
                    (2, true) => moment_tile::<S, 2, true>(simd, &wz, zb, first, mem),
                    (_, false) => moment_tile::<S, 1, false>(simd, &wz, zb, first, mem),
                    (_, true) => moment_tile::<S, 1, true>(simd, &wz, zb, first, mem),
                }
            }
        }
    }
}

const _: () = assert!(TILE == 4, "moments dispatches tile heights 1 to 4");

/// One moment tile of [`moments`]: the first `H` rows of the weighted features `wz` times the
/// TILE feature rows `zb`, and of those only x >= y on a diagonal tile (`DIAG`).
#[inline(always)]
fn moment_tile<S: pulp::Simd, const H: usize, const DIAG: bool>(
    simd: S,
    wz: &[Row; TILE],
    zb: &[Row],
    first: bool,
    mem: &mut [Acc],
) {
    let zero = Wide::splat(simd, 0.0);
    let kept = |x: usize, y: usize| !DIAG || y <= x;
    let mut s = [[zero; TILE]; H];
    if !first {
        for (x, sx) in s.iter_mut().enumerate() {
            for (y, sxy) in sx.iter_mut().enumerate() {
                if kept(x, y) {
                    *sxy = Wide::load(simd, &mem[x * TILE + y].0);
                }
            }
        }
    }
    for i in (0..CHUNK).step_by(LANES) {
        let va: [Wide<S>; H] = core::array::from_fn(|x| Wide::load(simd, lanes(&wz[x], i)));
        let vb: [Wide<S>; TILE] = core::array::from_fn(|y| Wide::load(simd, lanes(&zb[y], i)));
        for x in 0..H {
            for y in 0..TILE {
                if kept(x, y) {
                    s[x][y] = va[x].mul_add(simd, vb[y], s[x][y]);
                }
            }
        }
    }
    for (x, sx) in s.iter().enumerate() {
        for (y, sxy) in sx.iter().enumerate() {
            if kept(x, y) {
                sxy.store(&mut mem[x * TILE + y].0);
            }
        }
    }
}

/// Writes the lanes' sums of every tile's partial sums (see [`moments`], same order) to the
/// packed lower triangles `out`, one of `size` per component (b <= a < f; each is written once,
/// as 0 + the sum, the value adding it to a zeroed buffer gave).
#[inline(always)]
fn add_tiles(acc: &[Acc], f: usize, size: usize, out: &mut [f64]) {
    let mut mems = acc.chunks_exact(TILE * TILE);
    for a0 in tile_rows(f) {
        let full_height = a0 + TILE <= f;
        for out in out.chunks_exact_mut(size) {
            for (b0, mem) in (0..=a0).step_by(TILE).zip(&mut mems) {
                if full_height && b0 < a0 {
                    // Every moment of the tile is kept, and each of its rows is a contiguous
                    // run of the packed triangle: no index arithmetic or tests per moment; the
                    // lanes of two rows' sums at a time.
                    for (x, sums) in (0..TILE).step_by(2).zip(mem.chunks_exact(2 * TILE)) {
                        let s = lane_sums(core::array::from_fn(|t| &sums[t].0));
                        for (dx, s) in s.chunks_exact(TILE).enumerate() {
                            let a = a0 + x + dx;
                            let run = &mut out[a * (a + 1) / 2 + b0..][..TILE];
                            for (o, s) in run.iter_mut().zip(s) {
                                *o = 0.0 + s;
                            }
                        }
                    }
                    continue;
                }
                for x in 0..TILE {
                    for y in 0..TILE {
                        let (a, b) = (a0 + x, b0 + y);
                        if b <= a && a < f {
                            out[packed(a, b)] = 0.0 + lane_sum(&mem[x * TILE + y].0);
                        }
                    }
                }
            }
        }
    }
}

/// Which instruction set the kernels run on: the best one pulp finds, or (to test that all
/// give the same bits) plain scalar code.
#[derive(Debug, Clone, Copy)]
enum Isa {
    Best,
    #[cfg_attr(not(test), allow(dead_code))]
    Scalar,
}

impl Isa {
    fn run<T: pulp::WithSimd>(self, task: T) -> T::Output {
        match self {
            Isa::Best => pulp::Arch::new().dispatch(task),
            Isa::Scalar => pulp::Simd::vectorize(pulp::Scalar::new(), task),
        }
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
    comps: &'a [Tiles],
    blk: usize,
    /// Per component, this block's (expert, context) log-densities.
    out: Vec<(&'a mut [f64], &'a mut [f64])>,
}

impl pulp::WithSimd for DensityTask<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let DensityTask { batch, comps, blk, mut out } = self;
        let c = batch.c;
        let (mut qc, mut qe) = (Row([0.0; ROW]), Row([0.0; ROW]));
        for ch in blk * BLOCK..((blk + 1) * BLOCK).min(batch.chunks) {
            let z = batch.chunk(ch);
            let at = (ch - blk * BLOCK) * CHUNK;
            for (wh, (e, cx)) in comps.iter().zip(out.iter_mut()) {
                quad_forms(simd, z, c, wh, &mut qc, &mut qe);
                let len = CHUNK.min(e.len() - at);
                e[at..at + len].copy_from_slice(&qe.0[..len]);
                cx[at..at + len].copy_from_slice(&qc.0[..len]);
            }
        }
    }
}

/// One block of [`Batch::moments`], compiled like [`DensityTask`].
struct MomentTask<'a> {
    batch: &'a Batch,
    weights: &'a [&'a [f64]],
    blk: usize,
    /// The block's moment tiles (see [`moments`]) and a chunk's weights; any contents.
    scratch: &'a mut Scratch,
    out: &'a mut [f64],
}

/// A thread's buffers for [`MomentTask`], reused from block to block (they are large).
#[derive(Default)]
struct Scratch {
    acc: Vec<Acc>,
    weights: Vec<Row>,
}

impl pulp::WithSimd for MomentTask<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let MomentTask { batch, weights, blk, scratch, out } = self;
        let Scratch { acc, weights: w } = scratch;
        let f = batch.features();
        let (size, tiles) =
            (f * (f + 1) / 2, tile_rows(f).map(|a0| a0 / TILE + 1).sum::<usize>() * TILE * TILE);
        let chunks = blk * BLOCK..((blk + 1) * BLOCK).min(batch.chunks);
        acc.resize(weights.len() * tiles, Acc([0.0; LANES]));
        w.resize(weights.len(), Row([0.0; ROW]));
        for ch in chunks.clone() {
            let (lo, hi) = (ch * CHUNK, ((ch + 1) * CHUNK).min(batch.n));
            for (w, wo) in w.iter_mut().zip(weights) {
                w.0[..hi - lo].copy_from_slice(&wo[lo..hi]);
                w.0[hi - lo..].fill(0.0);
            }
            moments(simd, batch.chunk(ch), w, f, ch == chunks.start, acc);
        }
        add_tiles(acc, f, size, out);
    }
}

thread_local! {
    /// Per thread, the buffers of one block of moments.
    static SCRATCH: core::cell::RefCell<Scratch> = core::cell::RefCell::new(Scratch::default());
}

impl Batch {
    /// Centres and chunks N contexts (N x C) and samples (N x W).
    pub fn new(contexts: MatRef<'_, f64>, samples: MatRef<'_, f64>) -> Self {
        let (n, c, w) = (contexts.nrows(), contexts.ncols(), samples.ncols());
        let mean = |m: MatRef<'_, f64>| -> Vec<f64> {
            (0..m.ncols()).map(|j| m.col(j).iter().sum::<f64>() / n.max(1) as f64).collect()
        };
        let (context_centre, sample_centre) = (mean(contexts), mean(samples));
        let stride = (c + 1 + w).next_multiple_of(TILE);
        let chunks = n.div_ceil(CHUNK);
        let mut values = vec![Row([0.0; ROW]); chunks * stride];
        for i in 0..n {
            let (row, at) = ((i / CHUNK) * stride, i % CHUNK);
            for j in 0..c {
                values[row + j].0[at] = contexts[(i, j)] - context_centre[j];
            }
            values[row + c].0[at] = 1.0;
            for j in 0..w {
                values[row + c + 1 + j].0[at] = samples[(i, j)] - sample_centre[j];
            }
        }
        Batch { n, c, w, stride, chunks, values, context_centre, sample_centre }
    }

    /// Features per sample: C + 1 + W.
    #[inline(always)]
    pub fn features(&self) -> usize {
        self.c + 1 + self.w
    }

    #[inline(always)]
    fn chunk(&self, k: usize) -> &[Row] {
        &self.values[k * self.stride..(k + 1) * self.stride]
    }

    fn blocks(&self) -> usize {
        self.chunks.div_ceil(BLOCK)
    }

    /// (expert, context) log-densities of every sample under every component.
    pub fn log_densities(&self, comps: &[Whitening]) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.log_densities_on(Isa::Best, comps)
    }

    fn log_densities_on(&self, isa: Isa, comps: &[Whitening]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let mut out = Vec::new();
        self.log_densities_into_on(isa, comps, &mut out);
        out
    }

    /// [`Self::log_densities`] into `out`, reusing its vectors (every value is overwritten, so
    /// an iteration neither allocates nor clears them again).
    pub fn log_densities_into(&self, comps: &[Whitening], out: &mut Vec<(Vec<f64>, Vec<f64>)>) {
        self.log_densities_into_on(Isa::Best, comps, out);
    }

    fn log_densities_into_on(
        &self,
        isa: Isa,
        comps: &[Whitening],
        out: &mut Vec<(Vec<f64>, Vec<f64>)>,
    ) {
        let span = BLOCK * CHUNK;
        let tiles: Vec<Tiles> = comps.iter().map(Tiles::new).collect();
        out.resize_with(comps.len(), Default::default);
        for (e, cx) in out.iter_mut() {
            e.resize(self.n, 0.0);
            cx.resize(self.n, 0.0);
        }
        // Every block writes its range of every component's densities.
        let mut blocks: Vec<Vec<(&mut [f64], &mut [f64])>> =
            (0..self.blocks()).map(|_| Vec::with_capacity(comps.len())).collect();
        for (e, cx) in out.iter_mut() {
            for (blk, part) in blocks.iter_mut().zip(e.chunks_mut(span).zip(cx.chunks_mut(span))) {
                blk.push(part);
            }
        }
        blocks.into_par_iter().enumerate().for_each(|(blk, out)| {
            isa.run(DensityTask { batch: self, comps: &tiles, blk, out });
        });
    }

    /// For every weight vector (N weights), sum_i w_i z_i z_i^T over the feature vectors z_i,
    /// as a packed lower triangle of F x F (see [`Moments::component`]).
    #[cfg(test)]
    pub fn moments(&self, weights: &[&[f64]]) -> Moments {
        self.moments_on(Isa::Best, weights)
    }

    #[cfg(test)]
    fn moments_on(&self, isa: Isa, weights: &[&[f64]]) -> Moments {
        let mut out = Moments::default();
        self.moments_into_on(isa, weights, &mut out);
        out
    }

    /// [`Self::moments`] into `out`, reusing its buffers (every value is overwritten).
    pub fn moments_into(&self, weights: &[&[f64]], out: &mut Moments) {
        self.moments_into_on(Isa::Best, weights, out);
    }

    fn moments_into_on(&self, isa: Isa, weights: &[&[f64]], out: &mut Moments) {
        let (k, f) = (weights.len(), self.features());
        let size = f * (f + 1) / 2;
        (out.size, out.k) = (size, k);
        out.parts.resize_with(self.blocks(), Vec::new);
        out.parts.par_iter_mut().enumerate().for_each(|(blk, part)| {
            part.resize(k * size, 0.0);
            SCRATCH.with_borrow_mut(|scratch| {
                isa.run(MomentTask { batch: self, weights, blk, scratch, out: part });
            });
        });
    }
}

/// The blocks' partial moments of every component; each component's total is added up where it
/// is used (in its own parallel task, instead of all of them in one thread).
#[derive(Debug, Default)]
pub(crate) struct Moments {
    /// Per block, the components' packed triangles one after another.
    parts: Vec<Vec<f64>>,
    size: usize,
    k: usize,
}

impl Moments {
    /// Components.
    pub fn len(&self) -> usize {
        self.k
    }

    /// Component o's moments: the blocks' partial sums added in block order.
    pub fn component(&self, o: usize) -> Vec<f64> {
        struct Add<'a>(&'a Moments, usize);
        impl pulp::WithSimd for Add<'_> {
            type Output = Vec<f64>;
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) -> Vec<f64> {
                let Add(m, o) = self;
                let mut total = vec![0.0; m.size];
                for part in &m.parts {
                    for (t, v) in total.iter_mut().zip(&part[o * m.size..(o + 1) * m.size]) {
                        *t += v;
                    }
                }
                total
            }
        }
        pulp::Arch::new().dispatch(Add(self, o))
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

    /// A whitening map shaped as the real ones (context rows end at c + 1, expert rows grow by
    /// one, coefficients past a row's end 0) with coefficients `coef(k)` at flat index k.
    fn map(c: usize, w: usize, f: usize, coef: impl Fn(usize) -> f64) -> (Vec<usize>, Vec<f64>) {
        let ends: Vec<usize> = (0..c + w).map(|r| if r < c { c + 1 } else { r + 2 }).collect();
        let rows = (0..(c + w) * f).map(|k| if k % f < ends[k / f] { coef(k) } else { 0.0 });
        let rows = rows.collect();
        (ends, rows)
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
            let m = [b.moments(&[&wts]).component(0)];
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
    fn moments_match_the_documented_order_bit_for_bit() {
        // Per block of BLOCK x CHUNK samples, lane l sums samples l, l + LANES, ... (each term
        // (w z_a) z_b fused), the lanes are added in lane_sum's tree and the blocks in order.
        // Feature counts with last tile rows of height 1, 3 and 4.
        for (n, c, w) in [(700, 3, 9), (1100, 4, 30), (300, 2, 5)] {
            let (ctx, smp) = data(n, c, w);
            let b = Batch::new(ctx.as_ref(), smp.as_ref());
            let f = b.features();
            let wts: Vec<f64> = (0..n).map(|i| 0.1 + ((i * 13) % 7) as f64 / 3.0).collect();
            let m = [b.moments(&[&wts]).component(0)];
            let z: Vec<Vec<f64>> = (0..n).map(|i| features(&b, &ctx, &smp, i)).collect();
            for a in 0..f {
                for bb in 0..=a {
                    let mut total = 0.0;
                    for lo in (0..n).step_by(BLOCK * CHUNK) {
                        let mut acc = [0.0; LANES];
                        for i in lo..(lo + BLOCK * CHUNK).min(n) {
                            let l = (i - lo) % LANES;
                            acc[l] = (wts[i] * z[i][a]).mul_add(z[i][bb], acc[l]);
                        }
                        total += 0.0 + lane_sum(&acc);
                    }
                    assert_eq!(m[0][packed(a, bb)].to_bits(), total.to_bits(), "{f}: {a},{bb}");
                }
            }
        }
    }

    #[test]
    fn scalar_code_gives_the_same_bits() {
        let (n, c, w) = (700, 3, 9);
        let (ctx, smp) = data(n, c, w);
        let b = Batch::new(ctx.as_ref(), smp.as_ref());
        let f = b.features();
        let wts: Vec<f64> = (0..n).map(|i| 0.1 + ((i * 13) % 7) as f64 / 3.0).collect();
        let bits = |m: &[Vec<f64>]| -> Vec<Vec<u64>> {
            m.iter().map(|v| v.iter().map(|x| x.to_bits()).collect()).collect()
        };
        assert_eq!(
            bits(&[b.moments_on(Isa::Best, &[&wts]).component(0)]),
            bits(&[b.moments_on(Isa::Scalar, &[&wts]).component(0)])
        );
        let (ends, rows) = map(c, w, f, |k| ((k * 5) % 9) as f64 * 0.07 - 0.3);
        let wh = || Whitening {
            rows: rows.clone(),
            ends: ends.clone(),
            context_norm: 0.5,
            expert_norm: -1.0,
        };
        let (best, scalar) =
            (b.log_densities_on(Isa::Best, &[wh()]), b.log_densities_on(Isa::Scalar, &[wh()]));
        let (be, bc) = (&best[0].0, &best[0].1);
        let (se, sc) = (&scalar[0].0, &scalar[0].1);
        assert_eq!(bits(&[be.clone(), bc.clone()]), bits(&[se.clone(), sc.clone()]));
    }

    #[test]
    fn quadratic_forms_match_a_direct_product_bit_for_bit() {
        // Row counts with and without a partial tile; every sum in the kernel's order: over the
        // features from 0 (fused), then the rows' squares in row order (fused).
        for (n, c, w) in [(260, 2, 4), (130, 4, 30), (40, 3, 9), (20, 0, 3)] {
            let (ctx, smp) = data(n, c, w);
            let b = Batch::new(ctx.as_ref(), smp.as_ref());
            let f = b.features();
            let (ends, rows) = map(c, w, f, |k| ((k * 7) % 5) as f64 * 0.1 - 0.2);
            let wh = Whitening {
                rows: rows.clone(),
                ends: ends.clone(),
                context_norm: 1.0,
                expert_norm: 2.0,
            };
            let out = b.log_densities(&[wh]);
            for i in [0, 19, n / 2, n - 1] {
                let z = features(&b, &ctx, &smp, i);
                let q = |r: usize| (0..ends[r]).fold(0.0, |q, j| rows[r * f + j].mul_add(z[j], q));
                let qc = (0..c).fold(0.0, |a, r| q(r).mul_add(q(r), a));
                let qe = (c..c + w).fold(0.0, |a, r| q(r).mul_add(q(r), a));
                assert_eq!(
                    out[0].1[i].to_bits(),
                    (-0.5f64).mul_add(qc, 1.0).to_bits(),
                    "{c} {w} {i}"
                );
                assert_eq!(
                    out[0].0[i].to_bits(),
                    (-0.5f64).mul_add(qe, 2.0).to_bits(),
                    "{c} {w} {i}"
                );
            }
        }
    }
}
