//! The table tennis experiment: demonstrations, ProMP projection, ML-Cur and EM fits over a
//! list of component counts, model files decoded by `mlcur-core` in f32 and played step by step
//! as the controller's reference in the physics, with the projected demonstrations, 1-NN and
//! 10-NN as reference rows.

use mlcur_core::table_tennis::{CONTEXT, Model, WEIGHTS};
use mlcur_core::{Rule, ScalarType};
use mlcur_train::knn::Knn;
use mlcur_train::{
    Alpha, EffectiveSamples, EmParams, MixtureModel, MlCurParams, Overcommit, em, mlcur,
};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::demonstrator::{
    TableTennisDemo, TableTennisDemonstrator, control_period, random_context,
};
use super::episode::{Strike, play};
use super::playback::{projection, reference_core, reference_f64};
use super::scene::Scene;

/// Sizes and seeds of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct TableTennisConfig {
    /// Training demonstrations (the paper: 5,000).
    pub n_train: usize,
    /// Test contexts (the paper: 500).
    pub n_test: usize,
    /// Component counts of both mixtures.
    pub components: Vec<usize>,
    /// ML-Cur's minimum effective samples per component, as a share of N (lowered to
    /// 0.9 N / K where K of them exceed N).
    pub n_eff: f64,
    /// Iteration limit of both fits.
    pub max_iter: usize,
    /// Seed of the demonstrations, the test contexts and the fits.
    pub seed: u64,
}

impl Default for TableTennisConfig {
    fn default() -> Self {
        TableTennisConfig {
            n_train: 300,
            n_test: 100,
            components: vec![1, 2, 6],
            n_eff: 0.1,
            max_iter: 50,
            seed: 0,
        }
    }
}

/// One method's strikes at the test contexts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrikeRow {
    /// Method.
    pub method: String,
    /// Components (0 for the reference rows).
    pub components: usize,
    /// Share of valid strikes.
    pub valid_rate: f64,
    /// Mean landing error of the valid strikes (m); NaN without any.
    pub distance: f64,
    /// Wall-clock fit time (s), for the mixtures.
    pub fit_seconds: Option<f64>,
}

impl StrikeRow {
    fn new(
        method: String,
        components: usize,
        strikes: &[Strike],
        fit_seconds: Option<f64>,
    ) -> Self {
        let valid: Vec<f64> = strikes.iter().filter(|s| s.valid).map(|s| s.distance).collect();
        StrikeRow {
            method,
            components,
            valid_rate: valid.len() as f64 / strikes.len().max(1) as f64,
            distance: if valid.is_empty() {
                f64::NAN
            } else {
                valid.iter().sum::<f64>() / valid.len() as f64
            },
            fit_seconds,
        }
    }
}

/// Everything one run produced.
#[derive(Debug)]
pub struct TableTennisRun {
    /// Training demonstrations.
    pub train: Vec<TableTennisDemo>,
    /// Candidate contexts the demonstrator tried for them.
    pub tried: usize,
    /// Seconds the demonstrations took.
    pub demo_seconds: f64,
    /// The test contexts.
    pub test: Vec<[f64; CONTEXT]>,
    /// One row per method.
    pub rows: Vec<StrikeRow>,
    /// ML-Cur's model files (f32, no covariances), by component count.
    pub models: Vec<(usize, Vec<u8>)>,
}

/// Plays the core's f32 trajectory of `bytes`'s mode prediction at every context.
fn strikes_of_model<const K: usize>(
    scene: &Scene,
    bytes: &[u8],
    contexts: &[[f64; CONTEXT]],
) -> anyhow::Result<Vec<Strike>> {
    let mut model = Box::new(Model::<f32, K>::zeroed());
    model.decode_into(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let period = control_period(scene);
    Ok(contexts
        .par_iter()
        .map(|c| {
            let mut w = [0.0f32; WEIGHTS];
            let c32 = c.map(|v| v as f32);
            match model.mixture().predict_by(&c32, Rule::MostLikely, &mut w) {
                Ok(_) => play(scene, c, &reference_core(&model, &w, period)),
                Err(_) => play(scene, c, &[]),
            }
        })
        .collect())
}

/// [`strikes_of_model`] for a component count known at run time.
fn strikes(
    scene: &Scene,
    k: usize,
    bytes: &[u8],
    contexts: &[[f64; CONTEXT]],
) -> anyhow::Result<Vec<Strike>> {
    macro_rules! dispatch {
        ($($n:literal),*) => {
            match k {
                $($n => strikes_of_model::<$n>(scene, bytes, contexts),)*
                _ => anyhow::bail!("{k} components: the table tennis run supports 1, 2, 6, 10, 15, 20, 30 and 60"),
            }
        };
    }
    dispatch!(1, 2, 6, 10, 15, 20, 30, 60)
}

/// Component counts the run can evaluate (the firmware's type is fixed per count).
pub const SUPPORTED_COMPONENTS: [usize; 8] = [1, 2, 6, 10, 15, 20, 30, 60];

/// Generates the data, fits every method, plays every prediction back in the physics.
pub fn run(scene: &Scene, cfg: &TableTennisConfig) -> anyhow::Result<TableTennisRun> {
    let started = std::time::Instant::now();
    let (train, tried) =
        TableTennisDemonstrator::default().generate(scene, cfg.n_train, cfg.seed)?;
    let demo_seconds = started.elapsed().as_secs_f64();
    if train.len() < 2 {
        anyhow::bail!("the demonstrator gave {} valid strikes of {tried} contexts", train.len());
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_add(0x7E57));
    let test: Vec<[f64; CONTEXT]> = (0..cfg.n_test).map(|_| random_context(&mut rng)).collect();
    let period = control_period(scene);
    let p = projection(&train, period, mlcur_core::table_tennis::BASIS)?;
    let sample = |i: usize| -> Vec<f64> {
        (0..p.samples.sample_dim()).map(|j| p.samples.samples[(i, j)]).collect()
    };
    let replayed: Vec<Strike> = (0..train.len())
        .into_par_iter()
        .map(|i| play(scene, &train[i].context, &reference_f64(&p.settings, &sample(i), period)))
        .collect();
    let mut rows = vec![StrikeRow::new("demonstrator (projected)".into(), 0, &replayed, None)];
    for k in [1, 10] {
        let knn = Knn::fit(&p.samples, k)?;
        let s: Vec<Strike> = test
            .par_iter()
            .map(|c| play(scene, c, &reference_f64(&p.settings, &knn.predict(c), period)))
            .collect();
        rows.push(StrikeRow::new(format!("{k}-NN"), 0, &s, None));
    }
    let mut models = Vec::new();
    for &k in &cfg.components {
        let firmware = |m: MixtureModel| -> anyhow::Result<Vec<u8>> {
            let mut m = m.without_covariance();
            m.promp = Some(p.settings.clone());
            Ok(m.to_bytes(ScalarType::F32)?)
        };
        let params = MlCurParams::new(k)
            .alpha(Alpha::Auto(EffectiveSamples::Fraction(cfg.n_eff)))
            .overcommit(Overcommit::Adjust)
            .max_iter(cfg.max_iter)
            .seed(cfg.seed)
            .check()?;
        let t = std::time::Instant::now();
        let cur = firmware(mlcur::fit(&p.samples, &params)?.model)?;
        let cur_seconds = t.elapsed().as_secs_f64();
        let params = EmParams::new(k).max_iter(cfg.max_iter).seed(cfg.seed).check()?;
        let t = std::time::Instant::now();
        let em_bytes = firmware(em::fit(&p.samples, &params)?.model)?;
        let em_seconds = t.elapsed().as_secs_f64();
        rows.push(StrikeRow::new(
            format!("ML-Cur K={k}"),
            k,
            &strikes(scene, k, &cur, &test)?,
            Some(cur_seconds),
        ));
        rows.push(StrikeRow::new(
            format!("EM K={k}"),
            k,
            &strikes(scene, k, &em_bytes, &test)?,
            Some(em_seconds),
        ));
        models.push((k, cur));
    }
    Ok(TableTennisRun { train, tried, demo_seconds, test, rows, models })
}
