//! ML-Cur fit times on this machine: the paper's planar reacher size and a scaling grid, with
//! where the time goes. A bench binary (not criterion): the grid's cells take up to a second
//! each, so each figure is the median of a few runs. `cargo bench -p mlcur-train --bench fit`;
//! `-- --quick` for the planar case only; `-- --starts` for the default settings against one
//! k-means++ start and against ten, interleaved. The grid times one k-means++ start with the
//! paper's gating, a fit's own cost.

use std::time::{Duration, Instant};

use faer::Mat;
use mlcur_train::{
    Alpha, EffectiveSamples, GatingFit, Init, MlCurParams, Overcommit, SampleSet, StepTimer,
    StepTimes, mlcur,
};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

/// mimalloc (the `mimalloc` feature, on by default): see mlcur-train's Cargo.toml.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// N samples from 3 linear-Gaussian modes over C-dimensional contexts, W outputs.
fn data(n: usize, c: usize, w: usize, seed: u64) -> SampleSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let maps: Vec<Mat<f64>> =
        (0..3).map(|_| Mat::from_fn(c + 1, w, |_, _| rng.random_range(-2.0..2.0))).collect();
    let ctx = Mat::from_fn(n, c, |_, _| rng.random_range(-1.0..1.0));
    let samples = Mat::from_fn(n, w, |_, _| 0.0);
    let mut samples = samples;
    for i in 0..n {
        let m = &maps[[0, 0, 0, 0, 0, 0, 0, 1, 1, 2][i % 10]];
        for j in 0..w {
            let mut v = m[(c, j)] + 0.05 * rng.sample::<f64, _>(StandardNormal);
            for k in 0..c {
                v += m[(k, j)] * ctx[(i, k)];
            }
            samples[(i, j)] = v;
        }
    }
    SampleSet::new(ctx, samples, "bench".as_ref()).unwrap()
}

/// The bench's fit settings: `start` = (kind, restarts, gating), or None for the defaults.
fn params(k: usize, start: Option<(Init, usize, GatingFit)>) -> mlcur_train::MlCurValidParams {
    let p = MlCurParams::new(k)
        .alpha(Alpha::Auto(EffectiveSamples::Fraction(0.1)))
        .overcommit(Overcommit::Adjust)
        .max_iter(20)
        .tol(0.0)
        .seed(1);
    match start {
        Some((init, n, gating)) => p.init(init).n_init(n).gating(gating),
        None => p,
    }
    .check()
    .unwrap()
}

/// One k-means++ start with the paper's gating: the grid's fit.
const ONE: Option<(Init, usize, GatingFit)> = Some((Init::KMeansPlusPlus, 1, GatingFit::Curricula));

/// Median fit times of each of `settings`, the fits alternating run by run on the same data.
fn interleaved(
    set: &SampleSet,
    k: usize,
    rounds: usize,
    settings: &[Option<(Init, usize, GatingFit)>],
) -> Vec<Duration> {
    let params: Vec<_> = settings.iter().map(|&s| params(k, s)).collect();
    let mut times = vec![Vec::new(); params.len()];
    for _ in 0..rounds {
        for (p, t) in params.iter().zip(&mut times) {
            let start = Instant::now();
            mlcur::fit(set, p).unwrap();
            t.push(start.elapsed());
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort();
            t[rounds / 2]
        })
        .collect()
}

fn fit_time(set: &SampleSet, k: usize, runs: usize) -> (Duration, StepTimes, usize) {
    let params = params(k, ONE);
    let mut times = Vec::new();
    let mut iters = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let fit = mlcur::fit(set, &params).unwrap();
        times.push(t.elapsed());
        iters = fit.report.n_iter;
    }
    times.sort();
    // One more fit under a timer for where the time goes (the medians above run without it).
    let timer = StepTimer::default();
    mlcur::fit_observed(set, &params, &timer).unwrap();
    (times[times.len() / 2], timer.times(), iters)
}

/// The machine's speed now: vector f64 multiply-adds per second on this thread, from 16
/// independent chains (the most the core can issue). The host is shared, so this moves with
/// its load; printed beside the figures so that runs can be compared.
fn fma_probe() -> (f64, usize) {
    struct Probe;
    impl pulp::WithSimd for Probe {
        type Output = (f64, usize);
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, simd: S) -> (f64, usize) {
            let (b, c) = (simd.splat_f64s(1.000_000_1), simd.splat_f64s(1e-9));
            let mut acc = [simd.splat_f64s(1.0); 16];
            let rounds = 20_000_000;
            let t = Instant::now();
            for _ in 0..rounds {
                for a in &mut acc {
                    *a = simd.mul_add_f64s(*a, b, c);
                }
            }
            let secs = t.elapsed().as_secs_f64();
            std::hint::black_box(&acc);
            (rounds as f64 * 16.0 / secs, S::F64_LANES)
        }
    }
    pulp::Arch::new().dispatch(Probe)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    // --cell N,C,W,K times one grid cell.
    if let Some(cell) = std::env::args().skip_while(|a| a != "--cell").nth(1) {
        let v: Vec<usize> = cell.split(',').map(|x| x.parse().expect("--cell N,C,W,K")).collect();
        let (t, s, _) = fit_time(&data(v[0], v[1], v[2], 11), v[3], 3);
        println!(
            "{cell}: median {:.1} ms (init {:.1}, densities {:.1}, curriculum {:.1}, M-step {:.1})",
            ms(t),
            ms(s.init),
            ms(s.densities),
            ms(s.curriculum),
            ms(s.m_step)
        );
        return;
    }
    println!("threads: {} (rayon)", rayon::current_num_threads());
    if std::env::args().any(|a| a == "--starts") {
        println!(
            "the defaults (one start from the best of {} k-means++ seedings, gating {}) against \
             one k-means++ start and ten (the paper's gating), interleaved:",
            mlcur_train::KMEANS_SEEDINGS,
            mlcur_train::DEFAULT_GATING.name()
        );
        let ten = Some((Init::KMeansPlusPlus, 10, GatingFit::Curricula));
        for (name, set, k, rounds) in [
            ("planar size N=1780 C=2 W=10 K=2", data(1780, 2, 10, 7), 2, 31),
            ("largest cell N=16000 C=4 W=30 K=16", data(16000, 4, 30, 11), 16, 5),
        ] {
            let t = interleaved(&set, k, rounds, &[ONE, ten, None]);
            println!(
                "{name}: one k-means++ start {:.1} ms, ten {:.1} ms, defaults {:.1} ms; \
                 defaults / ten {:.2}, defaults / one {:.2} (medians of {rounds})",
                ms(t[0]),
                ms(t[1]),
                ms(t[2]),
                t[2].as_secs_f64() / t[1].as_secs_f64(),
                t[2].as_secs_f64() / t[0].as_secs_f64()
            );
        }
        return;
    }
    let (rate, lanes) = fma_probe();
    println!(
        "machine probe: {:.2} G vector multiply-adds/s on one core ({lanes} f64 lanes)",
        rate / 1e9
    );
    let set = data(1780, 2, 10, 7);
    let (t, s, it) = fit_time(&set, 2, 31);
    println!(
        "planar size N=1780 C=2 W=10 K=2, {it} iterations, n_eff 10%: median {:.2} ms \
         (a timed run: init {:.2}, densities {:.2}, curriculum {:.2}, M-step {:.2} ms)",
        ms(t),
        ms(s.init),
        ms(s.densities),
        ms(s.curriculum),
        ms(s.m_step)
    );
    if quick {
        return;
    }
    println!();
    println!("| N | C | W | K | median fit (ms) | init | densities | curriculum | M-step |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for &n in &[1000usize, 4000, 16000] {
        for &c in &[2usize, 4] {
            for &w in &[10usize, 30] {
                let set = data(n, c, w, 11);
                for &k in &[2usize, 8, 16] {
                    let runs = if n >= 16000 { 3 } else { 5 };
                    let (t, s, _) = fit_time(&set, k, runs);
                    println!(
                        "| {n} | {c} | {w} | {k} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
                        ms(t),
                        ms(s.init),
                        ms(s.densities),
                        ms(s.curriculum),
                        ms(s.m_step)
                    );
                }
            }
        }
    }
}
