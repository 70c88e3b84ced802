//! The paper's planar experiment end to end: demonstrations, ML-Cur and EM fits through
//! `mlcur-train`, model files evaluated through `mlcur-core`, and 1-NN and the demonstrations
//! as reference rows.

use std::time::Instant;

use faer::Mat;
use mlcur_core::ScalarType;
use mlcur_train::knn::Knn;
use mlcur_train::nn::AnyModel;
use mlcur_train::{
    Ablation, Alpha, EffectiveSamples, EmParams, MlCurParams, Overcommit, SampleSet, em, mlcur,
};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::arm::{LINKS, collides, end_effector};
use super::demonstrator::{Demonstrations, Demonstrator};
use crate::baselines::{self, ModelPredictor};
use crate::core_model::{VectorModel, load_planar};
use crate::evaluate::{Outcome, Predictor, Row, Spread, evaluate, spread};

/// Sizes and seeds of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarConfig {
    /// Training demonstrations (the paper: 1780).
    pub n_train: usize,
    /// Test targets.
    pub n_test: usize,
    /// Components of both mixtures.
    pub components: usize,
    /// Seed of the data and of the fits.
    pub seed: u64,
    /// Iteration limit of both fits.
    pub max_iter: usize,
    /// ML-Cur's minimum effective samples per component, as a fraction of N.
    pub n_eff: f64,
    /// ML-Cur's ablations (the paper's Fig. 6; all off: ML-Cur).
    pub ablation: Ablation,
    /// Also fit and score the paper's other baselines: EIM, the MDN and the flow (minutes,
    /// not seconds).
    pub baselines: bool,
}

impl Default for PlanarConfig {
    fn default() -> Self {
        PlanarConfig {
            n_train: 1780,
            n_test: 200,
            components: 2,
            seed: 0,
            max_iter: 50,
            n_eff: 0.1,
            ablation: Ablation::default(),
            baselines: false,
        }
    }
}

/// A trained model: its file and how long the fit took.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The model file (f64, with expert covariances).
    pub bytes: Vec<u8>,
    /// Wall-clock fit time.
    pub fit_seconds: f64,
}

/// The demonstrations as a sample set (targets -> joint angles).
pub fn sample_set(d: &Demonstrations) -> SampleSet {
    let n = d.targets.len();
    let c = Mat::from_fn(n, 2, |i, j| d.targets[i][j]);
    let w = Mat::from_fn(n, LINKS, |i, j| d.configurations[i][j]);
    // Finite by construction, so this cannot fail; an empty set is the only error.
    SampleSet::new(c, w, "planar demonstrations".as_ref())
        .unwrap_or(SampleSet { contexts: Mat::zeros(0, 2), samples: Mat::zeros(0, LINKS) })
}

/// Fits ML-Cur (autotuned alpha, n_eff a fraction of N, adjusted if K n_eff > N).
pub fn fit_ml_cur(set: &SampleSet, cfg: &PlanarConfig) -> anyhow::Result<Fitted> {
    let params = MlCurParams::new(cfg.components)
        .alpha(Alpha::Auto(EffectiveSamples::Fraction(cfg.n_eff)))
        .overcommit(Overcommit::Adjust)
        .ablation(cfg.ablation)
        .max_iter(cfg.max_iter)
        .seed(cfg.seed)
        .check()?;
    let t = Instant::now();
    let fit = mlcur::fit(set, &params)?;
    let fit_seconds = t.elapsed().as_secs_f64();
    Ok(Fitted { bytes: fit.model.to_bytes(ScalarType::F64)?, fit_seconds })
}

/// Fits the softmax-gated mixture of experts by EM.
pub fn fit_em(set: &SampleSet, cfg: &PlanarConfig) -> anyhow::Result<Fitted> {
    let params = EmParams::new(cfg.components).max_iter(cfg.max_iter).seed(cfg.seed).check()?;
    let t = Instant::now();
    let fit = em::fit(set, &params)?;
    let fit_seconds = t.elapsed().as_secs_f64();
    Ok(Fitted { bytes: fit.model.to_bytes(ScalarType::F64)?, fit_seconds })
}

/// Scores joint angles for a target: end-effector distance, and any link in a box. A vector
/// of the wrong length or with non-finite values collides.
pub fn score(target: &[f64], q: &[f64]) -> Outcome {
    let Ok(q) = <[f64; LINKS]>::try_from(q) else {
        return Outcome { distance: f64::INFINITY, collided: true, refused: false };
    };
    let e = end_effector(&q);
    Outcome {
        distance: (e[0] - target[0]).hypot(e[1] - target[1]),
        collided: collides(&q, 0.0),
        refused: false,
    }
}

/// A model file answering through `mlcur-core`; an input the core rejects gives NaN (a
/// collision in the scores).
pub struct CorePredictor(pub Box<dyn VectorModel>);

impl std::fmt::Debug for CorePredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CorePredictor(K = {})", self.0.components())
    }
}

impl Predictor for CorePredictor {
    fn mode(&mut self, _: usize, context: &[f64]) -> Vec<f64> {
        self.0.predict(context).unwrap_or_else(|_| vec![f64::NAN; LINKS])
    }

    fn sample(&mut self, _: usize, context: &[f64], rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        let u = rng.random::<f64>();
        let z: Vec<f64> = (0..LINKS).map(|_| rng.sample(StandardNormal)).collect();
        Some(self.0.sample(context, u, &z).unwrap_or_else(|_| vec![f64::NAN; LINKS]))
    }
}

/// k nearest neighbours on the targets (mean of the neighbours; a random neighbour as sample).
#[derive(Debug)]
pub struct KnnPredictor(pub Knn);

impl Predictor for KnnPredictor {
    fn mode(&mut self, _: usize, context: &[f64]) -> Vec<f64> {
        self.0.predict(context)
    }

    fn sample(&mut self, _: usize, context: &[f64], rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        Some(self.0.sample(context, rng))
    }
}

/// The test demonstrations themselves (the reference row: what the demonstrator did).
#[derive(Debug)]
pub struct DemoPredictor<'a>(pub &'a Demonstrations);

impl Predictor for DemoPredictor<'_> {
    fn mode(&mut self, index: usize, _: &[f64]) -> Vec<f64> {
        self.0.configurations[index].to_vec()
    }

    fn sample(&mut self, _: usize, _: &[f64], _: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        None
    }
}

/// Everything one run produced.
#[derive(Debug)]
pub struct PlanarRun {
    /// Training demonstrations.
    pub train: Demonstrations,
    /// Test demonstrations (their targets are the test contexts).
    pub test: Demonstrations,
    /// One row per method.
    pub rows: Vec<Row>,
    /// The ML-Cur model.
    pub ml_cur: Fitted,
    /// The EM model.
    pub em: Fitted,
}

/// Test contexts of a demonstration set.
pub fn contexts(d: &Demonstrations) -> Vec<Vec<f64>> {
    d.targets.iter().map(|t| t.to_vec()).collect()
}

/// Generates data, fits both methods with `cfg.components`, and scores them with 1-NN and the
/// demonstrations beside them.
pub fn run(cfg: &PlanarConfig) -> anyhow::Result<PlanarRun> {
    let demonstrator = Demonstrator::default();
    let train = demonstrator.generate(cfg.n_train, cfg.seed);
    let test = demonstrator.generate(cfg.n_test, cfg.seed.wrapping_add(0x5EED_0000));
    let set = sample_set(&train);
    let ml_cur = fit_ml_cur(&set, cfg)?;
    let em_fit = fit_em(&set, cfg)?;
    let ctx = contexts(&test);
    let k = cfg.components;
    let eval_seed = cfg.seed.wrapping_add(1);
    let mut rows =
        vec![evaluate("demonstrations", &mut DemoPredictor(&test), &ctx, &score, eval_seed)];
    let mut one = KnnPredictor(Knn::fit(&set, 1)?);
    rows.push(evaluate("1-NN", &mut one, &ctx, &score, eval_seed));
    for (name, fitted) in [(format!("EM K={k}"), &em_fit), (format!("ML-Cur K={k}"), &ml_cur)] {
        let mut p = CorePredictor(load_planar(&fitted.bytes)?);
        let mut row = evaluate(&name, &mut p, &ctx, &score, eval_seed);
        row.fit_seconds = Some(fitted.fit_seconds);
        rows.push(row);
    }
    if cfg.baselines {
        rows.extend(baseline_rows(&set, &ctx, k, cfg.seed, eval_seed)?);
    }
    Ok(PlanarRun { train, test, rows, ml_cur, em: em_fit })
}

/// EIM (through the core, like EM), the MDN and the flow (through the trainer) on `set`,
/// scored on the test contexts `ctx`.
fn baseline_rows(
    set: &SampleSet,
    ctx: &[Vec<f64>],
    k: usize,
    seed: u64,
    eval_seed: u64,
) -> anyhow::Result<Vec<Row>> {
    let mut rows = Vec::new();
    let e = baselines::fit_eim(set, k, seed)?;
    let mut p = CorePredictor(load_planar(&e.model.to_bytes(ScalarType::F64)?)?);
    let mut row = evaluate(&format!("EIM K={k}"), &mut p, ctx, &score, eval_seed);
    row.fit_seconds = Some(e.fit_seconds);
    rows.push(row);
    for (name, fit) in [
        (format!("MDN K={k}"), baselines::fit_mdn(set, k, seed)?),
        ("NFlow".to_string(), baselines::fit_flow(set, seed)?),
    ] {
        let mut p = ModelPredictor::new(AnyModel::Host(fit.model));
        let mut row = evaluate(&name, &mut p, ctx, &score, eval_seed);
        row.fit_seconds = Some(fit.fit_seconds);
        rows.push(row);
    }
    Ok(rows)
}

/// One method and component count over many seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepRow {
    /// "EM" or "ML-Cur".
    pub method: String,
    /// Components.
    pub components: usize,
    /// Seeds run.
    pub seeds: usize,
    /// Collision rate of the mode predictions.
    pub collision_rate: Spread,
    /// Mean end-effector distance of the mode predictions.
    pub mean_distance: Spread,
    /// Collision rate of one sample per context.
    pub sample_collision_rate: Spread,
    /// Fit time (s).
    pub fit_seconds: Spread,
}

/// Both methods for every K in `components` over `seeds` seeds (data and fits seeded alike).
/// `done` is called after every fit.
pub fn sweep(
    base: &PlanarConfig,
    components: &[usize],
    seeds: usize,
    done: &dyn Fn(),
) -> anyhow::Result<Vec<SweepRow>> {
    let demonstrator = Demonstrator::default();
    let mut acc: Vec<(String, usize, Vec<[f64; 4]>)> = Vec::new();
    for &k in components {
        acc.push(("EM".into(), k, Vec::new()));
        acc.push(("ML-Cur".into(), k, Vec::new()));
    }
    for s in 0..seeds as u64 {
        let seed = base.seed.wrapping_add(s);
        let train = demonstrator.generate(base.n_train, seed);
        let test = demonstrator.generate(base.n_test, seed.wrapping_add(0x5EED_0000));
        let (set, ctx) = (sample_set(&train), contexts(&test));
        for entry in &mut acc {
            let cfg = PlanarConfig { components: entry.1, seed, ..base.clone() };
            let fitted =
                if entry.0 == "EM" { fit_em(&set, &cfg)? } else { fit_ml_cur(&set, &cfg)? };
            let mut p = CorePredictor(load_planar(&fitted.bytes)?);
            let row = evaluate(&entry.0, &mut p, &ctx, &score, seed.wrapping_add(1));
            let sample = row.sample.map_or(f64::NAN, |m| m.collision_rate);
            entry.2.push([
                row.mode.collision_rate,
                row.mode.mean_distance,
                sample,
                fitted.fit_seconds,
            ]);
            done();
        }
    }
    Ok(acc
        .into_iter()
        .map(|(method, components, v)| {
            let col = |j: usize| spread(&v.iter().map(|r| r[j]).collect::<Vec<_>>());
            SweepRow {
                method,
                components,
                seeds,
                collision_rate: col(0),
                mean_distance: col(1),
                sample_collision_rate: col(2),
                fit_seconds: col(3),
            }
        })
        .collect())
}

/// A user's model file of either kind, answered through the trainer (any component count):
/// modes, and one sample per context when the model can sample.
#[derive(Debug)]
pub struct FilePredictor(ModelPredictor);

impl FilePredictor {
    /// The model, if it is one for this task: a vector model from the 2-D target to the
    /// [`LINKS`] joint angles.
    pub fn new(model: AnyModel) -> anyhow::Result<Self> {
        let (c, w, promp) = model.shape();
        if promp.is_some() || c != 2 || w != LINKS {
            anyhow::bail!(
                "the planar reacher needs a model from 2 context values (the target) to {LINKS} \
                 joint angles, without a ProMP; this one maps {c} values to {w}{}",
                if promp.is_some() { " ProMP weights" } else { "" }
            );
        }
        Ok(FilePredictor(ModelPredictor::new(model)))
    }
}

impl Predictor for FilePredictor {
    fn mode(&mut self, index: usize, context: &[f64]) -> Vec<f64> {
        self.0.mode(index, context)
    }

    fn sample(&mut self, index: usize, context: &[f64], rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        self.0.sample(index, context, rng)
    }
}

/// Scores a user's model `name` on the test targets of `cfg`'s seed, beside the
/// demonstrations and 1-NN on the training data of the same seed.
pub fn evaluate_file(cfg: &PlanarConfig, name: &str, model: AnyModel) -> anyhow::Result<Vec<Row>> {
    let mut predictor = FilePredictor::new(model)?;
    let demonstrator = Demonstrator::default();
    let train = demonstrator.generate(cfg.n_train, cfg.seed);
    let test = demonstrator.generate(cfg.n_test, cfg.seed.wrapping_add(0x5EED_0000));
    let ctx = contexts(&test);
    let eval_seed = cfg.seed.wrapping_add(1);
    let mut one = KnnPredictor(Knn::fit(&sample_set(&train), 1)?);
    Ok(vec![
        evaluate("demonstrations", &mut DemoPredictor(&test), &ctx, &score, eval_seed),
        evaluate("1-NN", &mut one, &ctx, &score, eval_seed),
        evaluate(name, &mut predictor, &ctx, &score, eval_seed),
    ])
}

/// One method's fit time at one data size and component count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitTimeRow {
    /// "EM" or "ML-Cur".
    pub method: String,
    /// Training demonstrations N.
    pub n: usize,
    /// Components K.
    pub components: usize,
    /// Fit time (s) over the seeds.
    pub seconds: Spread,
}

/// Fit times of both methods with their default settings on planar data of every size in `ns`
/// at every K in `ks`, over `seeds` seeds; `done` is called after every fit.
pub fn fit_times(
    ns: &[usize],
    ks: &[usize],
    seeds: usize,
    done: &dyn Fn(),
) -> anyhow::Result<Vec<FitTimeRow>> {
    let demonstrator = Demonstrator::default();
    let mut rows = Vec::new();
    for &n in ns {
        for &k in ks {
            for method in ["EM", "ML-Cur"] {
                let mut seconds = Vec::with_capacity(seeds);
                for s in 0..seeds as u64 {
                    let set = sample_set(&demonstrator.generate(n, s));
                    let cfg =
                        PlanarConfig { n_train: n, components: k, seed: s, ..Default::default() };
                    let fitted =
                        if method == "EM" { fit_em(&set, &cfg)? } else { fit_ml_cur(&set, &cfg)? };
                    seconds.push(fitted.fit_seconds);
                    done();
                }
                rows.push(FitTimeRow {
                    method: method.into(),
                    n,
                    components: k,
                    seconds: spread(&seconds),
                });
            }
        }
    }
    Ok(rows)
}
