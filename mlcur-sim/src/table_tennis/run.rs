//! The table tennis experiment: demonstrations, ProMP projection, fits of every method the
//! configuration asks for (the paper's Fig. 3 over component counts, its Fig. 4 over n_eff, its
//! Table I ablations), model files decoded by `mlcur-core` in f32 and played step by step as
//! the controller's reference in the physics, with the projected demonstrations, 1-NN and 10-NN
//! as reference rows. One seed at a time ([`run_seed`]); [`summarise`] averages seeds.

use mlcur_core::table_tennis::{CONTEXT, FRAME_SKIP, Model, WEIGHTS};
use mlcur_core::{Real, Rule, ScalarType};
use mlcur_train::knn::Knn;
use mlcur_train::nn::{AnyModel, HostModel};
use mlcur_train::predict::Choice;
use mlcur_train::promp_fit::Projection;
use mlcur_train::{
    Ablation, Alpha, EffectiveSamples, EmParams, GatingFit, Init, MixtureModel, MlCurParams,
    Overcommit, em, mlcur,
};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::baselines;
use crate::kept::{self, Kept};

use super::demonstrator::{
    TableTennisDemo, TableTennisDemonstrator, control_period, random_context,
};
use super::episode::{Strike, play, play_watched};
use super::playback::{projection, reference_core, reference_f64};
use super::scene::Scene;
use crate::evaluate::{Spread, spread};

/// Components of the n_eff sweep (the paper's Fig. 4).
pub const N_EFF_SWEEP_COMPONENTS: usize = 15;

/// Components of the ablations (the paper's Table I).
pub const ABLATION_COMPONENTS: usize = 20;

/// Component counts the run can evaluate (the firmware's type is fixed per count).
pub const SUPPORTED_COMPONENTS: [usize; 8] = [1, 2, 6, 10, 15, 20, 30, 60];

/// Sizes, methods and seeds of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TableTennisConfig {
    /// Training demonstrations (the paper: 5,000).
    pub n_train: usize,
    /// Test contexts (the paper: 500).
    pub n_test: usize,
    /// Component counts of both mixtures (Fig. 3).
    pub components: Vec<usize>,
    /// ML-Cur's minimum effective samples per component, as a share of N (lowered to
    /// 0.9 N / K where K of them exceed N).
    pub n_eff: f64,
    /// Minimum effective samples (counts) of ML-Cur with [`N_EFF_SWEEP_COMPONENTS`] (Fig. 4).
    pub n_eff_sweep: Vec<usize>,
    /// The n_eff sweep runs on this many of the seeds (the first ones).
    pub n_eff_seeds: usize,
    /// ML-Cur with [`ABLATION_COMPONENTS`] and each of its three ablations (Table I).
    pub ablations: bool,
    /// Iteration limit of both fits.
    pub max_iter: usize,
    /// The first seed: of the demonstrations, the test contexts and the fits.
    pub seed: u64,
    /// Seeds `seed`, `seed + 1`, ...
    pub seeds: usize,
    /// Also the paper's other baselines: EIM and the MDN at every K, and the flow.
    pub baselines: bool,
}

impl Default for TableTennisConfig {
    fn default() -> Self {
        TableTennisConfig {
            n_train: 300,
            n_test: 100,
            components: vec![1, 2, 6],
            n_eff: 0.1,
            n_eff_sweep: Vec::new(),
            n_eff_seeds: 0,
            ablations: false,
            max_iter: 50,
            seed: 0,
            seeds: 1,
            baselines: false,
        }
    }
}

impl TableTennisConfig {
    /// The paper's sizes and experiments: 5,000 demonstrations, 500 test contexts, Fig. 3's
    /// component counts, Fig. 4's n_eff sweep on 10 seeds, Table I, 20 seeds.
    pub fn full() -> Self {
        TableTennisConfig {
            n_train: 5000,
            n_test: 500,
            components: vec![1, 2, 6, 10, 20, 30, 60],
            n_eff_sweep: vec![1, 2, 5, 10, 25, 50, 100, 200, 400],
            n_eff_seeds: 10,
            ablations: true,
            seeds: 20,
            ..TableTennisConfig::default()
        }
    }

    /// The mixtures fitted at seed number `index` (0-based).
    pub fn methods(&self, index: usize) -> Vec<Method> {
        let share = EffectiveSamples::Fraction(self.n_eff);
        let ml_cur = |components, n_eff, ablation| Method::MlCur { components, n_eff, ablation };
        let mut out = Vec::new();
        for &k in &self.components {
            out.push(ml_cur(k, share, Ablation::default()));
            out.push(Method::Em { components: k });
            if self.baselines {
                out.push(Method::Eim { components: k });
                out.push(Method::Mdn { components: k });
            }
        }
        if self.baselines {
            out.push(Method::Flow);
        }
        if index < self.n_eff_seeds {
            for &n in &self.n_eff_sweep {
                out.push(ml_cur(
                    N_EFF_SWEEP_COMPONENTS,
                    EffectiveSamples::Count(n),
                    Ablation::default(),
                ));
            }
        }
        if self.ablations {
            let k = ABLATION_COMPONENTS;
            if !self.components.contains(&k) {
                out.push(ml_cur(k, share, Ablation::default()));
            }
            let one = [
                Ablation { no_data_weights: true, ..Ablation::default() },
                Ablation { no_context_components: true, ..Ablation::default() },
                Ablation { no_responsibilities: true, ..Ablation::default() },
            ];
            out.extend(one.map(|a| ml_cur(k, share, a)));
        }
        out
    }

    /// Units of work of the whole run (a demonstration or a method at one seed), for
    /// progress bars.
    pub fn work(&self) -> u64 {
        (0..self.seeds)
            .map(|i| (self.n_train + REFERENCE_ROWS + self.methods(i).len()) as u64)
            .sum()
    }

    /// Refuses sizes and counts the run cannot evaluate, naming the problem.
    pub fn check(&self) -> anyhow::Result<()> {
        let ks = self
            .components
            .iter()
            .chain([N_EFF_SWEEP_COMPONENTS].iter().filter(|_| !self.n_eff_sweep.is_empty()));
        if let Some(k) = ks.clone().find(|k| !SUPPORTED_COMPONENTS.contains(k)) {
            anyhow::bail!(
                "{k} components: the table tennis run evaluates {SUPPORTED_COMPONENTS:?}"
            );
        }
        if !(self.n_eff > 0.0 && self.n_eff <= 1.0) {
            anyhow::bail!("n_eff {}: a share of N in (0, 1]", self.n_eff);
        }
        if self.n_eff_sweep.contains(&0) {
            anyhow::bail!("an n_eff of 0 samples: a component keeps at least 1");
        }
        if self.n_train < 2 || self.n_test == 0 || self.seeds == 0 {
            anyhow::bail!(
                "{} training demonstrations, {} test contexts, {} seeds: at least 2, 1 and 1",
                self.n_train,
                self.n_test,
                self.seeds
            );
        }
        Ok(())
    }
}

/// The rows that are not mixtures: the projected demonstrations, 1-NN and 10-NN.
const REFERENCE_ROWS: usize = 3;

/// A mixture the run fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// ML-Cur.
    MlCur {
        /// Components.
        components: usize,
        /// Minimum effective samples per component.
        n_eff: EffectiveSamples,
        /// Ablations (all off: ML-Cur).
        ablation: Ablation,
    },
    /// EM for the standard mixture of experts.
    Em {
        /// Components.
        components: usize,
    },
    /// EIM: a mixture of linear experts by the I-projection (runs in the core).
    Eim {
        /// Components.
        components: usize,
    },
    /// The mixture density network (a host model).
    Mdn {
        /// Components.
        components: usize,
    },
    /// The conditional normalising flow (a host model; no components).
    Flow,
}

impl Method {
    /// Components.
    pub fn components(&self) -> usize {
        match *self {
            Method::MlCur { components, .. }
            | Method::Em { components }
            | Method::Eim { components }
            | Method::Mdn { components } => components,
            Method::Flow => 0,
        }
    }

    /// The ablation's name, if any.
    pub fn ablation(&self) -> Option<&'static str> {
        match self {
            Method::MlCur { ablation: a, .. } if a.no_data_weights => Some("no data weights"),
            Method::MlCur { ablation: a, .. } if a.no_context_components => {
                Some("locality violation")
            }
            Method::MlCur { ablation: a, .. } if a.no_responsibilities => {
                Some("without responsibilities")
            }
            _ => None,
        }
    }

    /// "ML-Cur" (with its ablation, if any) or "EM".
    pub fn family(&self) -> &'static str {
        match (self, self.ablation()) {
            (Method::Em { .. }, _) => "EM",
            (Method::Eim { .. }, _) => "EIM",
            (Method::Mdn { .. }, _) => "MDN",
            (Method::Flow, _) => "NFlow",
            (_, Some("no data weights")) => "ML-Cur, no data weights",
            (_, Some("locality violation")) => "ML-Cur, locality violation",
            (_, Some(_)) => "ML-Cur, without responsibilities",
            (_, None) => "ML-Cur",
        }
    }

    /// Whether this is one of the paper's other baselines (EIM, the MDN, the flow).
    pub fn is_baseline(&self) -> bool {
        matches!(self, Method::Eim { .. } | Method::Mdn { .. } | Method::Flow)
    }

    /// Whether this is a point of the K sweep (Fig. 3): EM, or ML-Cur with n_eff as a share
    /// of N and no ablation.
    pub fn in_component_sweep(&self) -> bool {
        match self {
            Method::Em { .. } | Method::Eim { .. } | Method::Mdn { .. } => true,
            Method::Flow => false,
            Method::MlCur { n_eff, .. } => {
                matches!(n_eff, EffectiveSamples::Fraction(_)) && self.ablation().is_none()
            }
        }
    }

    /// The row's name: the method, K, and n_eff where it is a count, or the ablation.
    pub fn label(&self) -> String {
        let k = self.components();
        match (self, self.ablation()) {
            (Method::Em { .. }, _) => format!("EM K={k}"),
            (Method::Eim { .. }, _) => format!("EIM K={k}"),
            (Method::Mdn { .. }, _) => format!("MDN K={k}"),
            (Method::Flow, _) => "NFlow".into(),
            (_, Some(a)) => format!("ML-Cur K={k}, {a}"),
            (Method::MlCur { n_eff: EffectiveSamples::Count(n), .. }, None) => {
                format!("ML-Cur K={k} n_eff={n}")
            }
            _ => format!("ML-Cur K={k}"),
        }
    }

    /// Fits the method and encodes it as the firmware reads it (f32, no covariances), with
    /// the n_eff the fit used (ML-Cur).
    fn fit(
        &self,
        p: &Projection,
        max_iter: usize,
        seed: u64,
    ) -> anyhow::Result<(Vec<u8>, Option<f64>)> {
        let firmware = |m: MixtureModel| -> anyhow::Result<Vec<u8>> {
            let mut m = m.without_covariance();
            m.promp = Some(p.settings.clone());
            Ok(m.to_bytes(ScalarType::F32)?)
        };
        match *self {
            Method::MlCur { components, n_eff, ablation } => {
                let params = MlCurParams::new(components)
                    .alpha(Alpha::Auto(n_eff))
                    .overcommit(Overcommit::Adjust)
                    .ablation(ablation)
                    .init(MEASURED_START.0)
                    .n_init(MEASURED_START.1)
                    .gating(MEASURED_GATING)
                    .max_iter(max_iter)
                    .seed(seed)
                    .check()?;
                let fit = mlcur::fit(&p.samples, &params)?;
                Ok((firmware(fit.model)?, fit.report.n_eff))
            }
            Method::Em { components } => {
                let params = EmParams::new(components)
                    .init(MEASURED_START.0)
                    .n_init(MEASURED_START.1)
                    .max_iter(max_iter)
                    .seed(seed)
                    .check()?;
                Ok((firmware(em::fit(&p.samples, &params)?.model)?, None))
            }
            Method::Eim { components } => {
                Ok((firmware(baselines::fit_eim(&p.samples, components, seed)?.model)?, None))
            }
            Method::Mdn { .. } | Method::Flow => {
                anyhow::bail!("{} is a host model: it has no model file for the core", self.label())
            }
        }
    }

    /// The host model of a network method (MDN, flow), `None` for the mixtures.
    fn fit_host(&self, p: &Projection, seed: u64) -> anyhow::Result<Option<HostModel>> {
        Ok(match *self {
            Method::Mdn { components } => {
                Some(baselines::fit_mdn(&p.samples, components, seed)?.model)
            }
            Method::Flow => Some(baselines::fit_flow(&p.samples, seed)?.model),
            _ => None,
        })
    }
}

/// One method's strikes at one seed's test contexts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrikeRow {
    /// Method, as [`Method::label`] names it (or "demonstrator (projected)", "1-NN", "10-NN").
    pub method: String,
    /// The method without its K and n_eff ("ML-Cur", "EM", an ablation, a reference row).
    pub family: String,
    /// Components (0 for the reference rows).
    pub components: usize,
    /// ML-Cur's minimum effective samples as fitted (after any lowering to 0.9 N / K).
    pub n_eff: Option<f64>,
    /// Share of valid strikes.
    pub valid_rate: f64,
    /// Mean landing error of the valid strikes (m); NaN without any.
    pub distance: f64,
    /// Wall-clock fit time (s), for the mixtures.
    pub fit_seconds: Option<f64>,
}

impl StrikeRow {
    fn new(method: String, family: &str, strikes: &[Strike]) -> Self {
        let valid: Vec<f64> = strikes.iter().filter(|s| s.valid).map(|s| s.distance).collect();
        StrikeRow {
            method,
            family: family.into(),
            components: 0,
            n_eff: None,
            valid_rate: valid.len() as f64 / strikes.len().max(1) as f64,
            distance: if valid.is_empty() {
                f64::NAN
            } else {
                valid.iter().sum::<f64>() / valid.len() as f64
            },
            fit_seconds: None,
        }
    }
}

/// What a run reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tick {
    /// This many more demonstrations were kept.
    Demonstrations(usize),
    /// A reference row or a method was evaluated.
    Row,
    /// A method's row was found kept by an earlier run.
    Reused,
}

/// Everything one seed produced.
#[derive(Debug)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// Training demonstrations.
    pub train: Vec<TableTennisDemo>,
    /// Candidate contexts the demonstrator tried for them.
    pub tried: usize,
    /// Seconds the demonstrations took.
    pub demo_seconds: f64,
    /// The test contexts.
    pub test: Vec<[f64; CONTEXT]>,
    /// One row per reference and method.
    pub rows: Vec<StrikeRow>,
    /// Every method's model file (f32, no covariances), in the order of `rows`' mixtures.
    pub models: Vec<(Method, Vec<u8>)>,
}

impl SeedRun {
    /// The model file of `method`, if it was fitted.
    pub fn model(&self, method: &Method) -> Option<&[u8]> {
        self.models.iter().find(|(m, _)| m == method).map(|(_, b)| b.as_slice())
    }
}

/// Calls `$f::<K>($args)` for the component count `$k` known at run time.
macro_rules! for_components {
    ($k:expr, $f:ident($($arg:expr),*)) => {
        match $k {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            6 => $f::<6>($($arg),*),
            10 => $f::<10>($($arg),*),
            15 => $f::<15>($($arg),*),
            20 => $f::<20>($($arg),*),
            30 => $f::<30>($($arg),*),
            60 => $f::<60>($($arg),*),
            k => anyhow::bail!("{k} components: the table tennis run evaluates {SUPPORTED_COMPONENTS:?}"),
        }
    };
}

/// The ball's path (x, y, z every control step) of the strikes at the first contexts.
pub type BallPath = Vec<[f64; 3]>;

fn decode<T: Real, const K: usize>(bytes: &[u8]) -> anyhow::Result<Box<Model<T, K>>> {
    let mut model = Box::new(Model::<T, K>::zeroed());
    model.decode_into(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(model)
}

/// Plays the core's f32 trajectory of `bytes`'s mode prediction at every context, recording
/// the ball's path at the first `paths` of them.
fn strikes_of_model<const K: usize>(
    scene: &Scene,
    bytes: &[u8],
    contexts: &[[f64; CONTEXT]],
    paths: usize,
) -> anyhow::Result<Vec<(Strike, BallPath)>> {
    let model = decode::<f32, K>(bytes)?;
    let period = control_period(scene);
    Ok(contexts
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let mut w = [0.0f32; WEIGHTS];
            let c32 = c.map(|v| v as f32);
            let reference = match model.mixture().predict_by(&c32, Rule::MostLikely, &mut w) {
                Ok(_) => reference_core(&model, &w, period),
                Err(_) => Vec::new(),
            };
            let (mut path, mut step) = (Vec::new(), 0usize);
            let strike = play_watched(scene, c, &reference, &mut |data| {
                if i < paths && step % FRAME_SKIP == 0 {
                    path.push(scene.ball_position(data));
                }
                step += 1;
            });
            (strike, path)
        })
        .collect())
}

/// The strikes of model file `bytes` with `k` components at every context (the core's f32
/// mode prediction, played step by step), with the ball's path at the first `paths` contexts.
pub fn strikes_with_paths(
    scene: &Scene,
    k: usize,
    bytes: &[u8],
    contexts: &[[f64; CONTEXT]],
    paths: usize,
) -> anyhow::Result<Vec<(Strike, BallPath)>> {
    for_components!(k, strikes_of_model(scene, bytes, contexts, paths))
}

/// [`strikes_with_paths`] without paths.
pub fn strikes(
    scene: &Scene,
    k: usize,
    bytes: &[u8],
    contexts: &[[f64; CONTEXT]],
) -> anyhow::Result<Vec<Strike>> {
    Ok(strikes_with_paths(scene, k, bytes, contexts, 0)?.into_iter().map(|(s, _)| s).collect())
}

/// A component's context Gaussian: its prior, mean and covariance.
pub type ContextGaussian = (f64, [f64; CONTEXT], [[f64; CONTEXT]; CONTEXT]);

fn gaussians_of_model<T: Real, const K: usize>(
    bytes: &[u8],
) -> anyhow::Result<Vec<ContextGaussian>> {
    let model = decode::<T, K>(bytes)?;
    let m = model.mixture();
    Ok((0..K)
        .filter_map(|o| {
            let mean = m.context_mean(o).ok()?.map(T::to_f64);
            let l = m.context_precision_cholesky(o).ok()?.map(T::to_f64);
            let cov = (l * l.transpose()).try_inverse()?;
            Some((
                m.prior(o)?.to_f64(),
                mean,
                std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)])),
            ))
        })
        .collect())
}

/// The context Gaussians of an ML-Cur model file with `k` components (none for EM's softmax
/// gating).
pub fn context_gaussians(k: usize, bytes: &[u8]) -> anyhow::Result<Vec<ContextGaussian>> {
    for_components!(k, gaussians_of_f32(bytes))
}

/// The test contexts of `seed`.
pub fn test_contexts(seed: u64, n: usize) -> Vec<[f64; CONTEXT]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(0x7E57));
    (0..n).map(|_| random_context(&mut rng)).collect()
}

/// [`run_seed`] at the configuration's first seed, without progress.
pub fn run(scene: &Scene, cfg: &TableTennisConfig) -> anyhow::Result<SeedRun> {
    run_seed(scene, cfg, 0, None, &|_| {})
}

/// Seed number `index` of the run: generates its data, fits every method, plays every
/// prediction back in the physics. The baselines' rows found in `kept` are reused (their
/// model files are then not in [`SeedRun::models`]), and the new ones are kept there.
pub fn run_seed(
    scene: &Scene,
    cfg: &TableTennisConfig,
    index: usize,
    kept: Option<&Kept>,
    progress: &(dyn Fn(Tick) + Sync),
) -> anyhow::Result<SeedRun> {
    cfg.check()?;
    let seed = cfg.seed.wrapping_add(index as u64);
    let started = std::time::Instant::now();
    let (train, tried) =
        TableTennisDemonstrator::default()
            .generate_watched(scene, cfg.n_train, seed, &|n| progress(Tick::Demonstrations(n)))?;
    let demo_seconds = started.elapsed().as_secs_f64();
    if train.len() < 2 {
        anyhow::bail!("the demonstrator gave {} valid strikes of {tried} contexts", train.len());
    }
    let test = test_contexts(seed, cfg.n_test);
    let period = control_period(scene);
    let p = projection(&train, period, mlcur_core::table_tennis::BASIS)?;
    let sample = |i: usize| -> Vec<f64> {
        (0..p.samples.sample_dim()).map(|j| p.samples.samples[(i, j)]).collect()
    };
    let replayed: Vec<Strike> = (0..train.len())
        .into_par_iter()
        .map(|i| play(scene, &train[i].context, &reference_f64(&p.settings, &sample(i), period)))
        .collect();
    let name = "demonstrator (projected)";
    let mut rows = vec![StrikeRow::new(name.into(), name, &replayed)];
    progress(Tick::Row);
    for k in [1, 10] {
        let knn = Knn::fit(&p.samples, k)?;
        let s: Vec<Strike> = test
            .par_iter()
            .map(|c| play(scene, c, &reference_f64(&p.settings, &knn.predict(c), period)))
            .collect();
        rows.push(StrikeRow::new(format!("{k}-NN"), &format!("{k}-NN"), &s));
        progress(Tick::Row);
    }
    let mut models = Vec::new();
    for method in cfg.methods(index) {
        // The baselines' rows are kept between runs: their fits take minutes.
        let part = kept.filter(|_| method.is_baseline()).map(|k| {
            let name = format!("seed-{seed}-{}", kept::file_name(&method.label()));
            let key = format!("train {} test {} seed {seed} {method:?}", cfg.n_train, cfg.n_test);
            (k, name, key)
        });
        if let Some(row) = part.as_ref().and_then(|(k, name, key)| k.load::<KeptRow>(name, key)) {
            rows.push(row.row(&method));
            progress(Tick::Reused);
            continue;
        }
        let (row, bytes) = method_row(scene, &p, &test, cfg.max_iter, seed, &method)?;
        if let Some((k, name, key)) = &part {
            k.save(name, key, &KeptRow::of(&row))?;
        }
        rows.push(row);
        if let Some(bytes) = bytes {
            models.push((method, bytes));
        }
        progress(Tick::Row);
    }
    Ok(SeedRun { seed, train, tried, demo_seconds, test, rows, models })
}

/// Fits `method` on the projection, plays its predictions at the test contexts, and returns
/// its row with its model file (the mixtures; the host models have none).
fn method_row(
    scene: &Scene,
    p: &Projection,
    test: &[[f64; CONTEXT]],
    max_iter: usize,
    seed: u64,
    method: &Method,
) -> anyhow::Result<(StrikeRow, Option<Vec<u8>>)> {
    let period = control_period(scene);
    let t = std::time::Instant::now();
    if let Some(host) = method.fit_host(p, seed)? {
        let fit_seconds = t.elapsed().as_secs_f64();
        let model = AnyModel::Host(host);
        let s: Vec<Strike> = test
            .par_iter()
            .map(|c| {
                let w = baselines::predict_one(&model, c, Choice::Mode);
                play(scene, c, &reference_f64(&p.settings, &w, period))
            })
            .collect();
        let mut row = StrikeRow::new(method.label(), method.family(), &s);
        row.components = method.components();
        row.fit_seconds = Some(fit_seconds);
        return Ok((row, None));
    }
    let (bytes, n_eff) = method.fit(p, max_iter, seed)?;
    let fit_seconds = t.elapsed().as_secs_f64();
    let k = method.components();
    let mut row =
        StrikeRow::new(method.label(), method.family(), &strikes(scene, k, &bytes, test)?);
    row.components = k;
    row.n_eff = n_eff;
    row.fit_seconds = Some(fit_seconds);
    Ok((row, Some(bytes)))
}

/// What is kept of a baseline's row between runs (the rest follows from its method).
#[derive(Debug, Serialize, Deserialize)]
struct KeptRow {
    valid_rate: f64,
    /// `None` where no strike was valid (JSON has no NaN).
    distance: Option<f64>,
    fit_seconds: Option<f64>,
}

impl KeptRow {
    fn of(row: &StrikeRow) -> KeptRow {
        KeptRow {
            valid_rate: row.valid_rate,
            distance: row.distance.is_finite().then_some(row.distance),
            fit_seconds: row.fit_seconds,
        }
    }

    fn row(&self, method: &Method) -> StrikeRow {
        StrikeRow {
            method: method.label(),
            family: method.family().into(),
            components: method.components(),
            n_eff: None,
            valid_rate: self.valid_rate,
            distance: self.distance.unwrap_or(f64::NAN),
            fit_seconds: self.fit_seconds,
        }
    }
}

/// One row over the seeds that ran it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Method, as in [`StrikeRow::method`].
    pub method: String,
    /// As in [`StrikeRow::family`].
    pub family: String,
    /// Components (0 for the reference rows).
    pub components: usize,
    /// Seeds averaged.
    pub seeds: usize,
    /// Share of valid strikes.
    pub valid_rate: Spread,
    /// Mean landing error of the valid strikes (m), over the seeds with any.
    pub distance: Spread,
    /// n_eff as fitted (ML-Cur).
    pub n_eff: Option<Spread>,
    /// Fit time (s), for the mixtures.
    pub fit_seconds: Option<Spread>,
}

/// Mean and standard deviation of every row over the seeds, in the first seed's order.
pub fn summarise(seeds: &[Vec<StrikeRow>]) -> Vec<Summary> {
    let mut names: Vec<&StrikeRow> = Vec::new();
    for r in seeds.iter().flatten() {
        if !names.iter().any(|n| n.method == r.method) {
            names.push(r);
        }
    }
    names
        .into_iter()
        .map(|first| {
            let rows: Vec<&StrikeRow> =
                seeds.iter().flatten().filter(|r| r.method == first.method).collect();
            let of = |f: &dyn Fn(&StrikeRow) -> Option<f64>| -> Option<Spread> {
                let v: Vec<f64> =
                    rows.iter().filter_map(|r| f(r)).filter(|v| !v.is_nan()).collect();
                (!v.is_empty()).then(|| spread(&v))
            };
            let nan = Spread { mean: f64::NAN, std: f64::NAN };
            Summary {
                method: first.method.clone(),
                family: first.family.clone(),
                components: first.components,
                seeds: rows.len(),
                valid_rate: of(&|r| Some(r.valid_rate)).unwrap_or(nan),
                distance: of(&|r| Some(r.distance)).unwrap_or(nan),
                n_eff: of(&|r| r.n_eff),
                fit_seconds: of(&|r| r.fit_seconds),
            }
        })
        .collect()
}

/// ML-Cur's context Gaussians after each of `iterations` (the paper's Fig. 7: the curricula
/// widen): one start, fitted from the seed's demonstrations with an iteration limit per entry
/// and no early stop, so every entry continues the same path. Returns (iterations run, the
/// Gaussians).
pub fn curricula(
    scene: &Scene,
    cfg: &TableTennisConfig,
    run: &SeedRun,
    components: usize,
    iterations: &[usize],
) -> anyhow::Result<Vec<(usize, Vec<ContextGaussian>)>> {
    let p = projection(&run.train, control_period(scene), mlcur_core::table_tennis::BASIS)?;
    iterations
        .iter()
        .map(|&t| {
            let params = MlCurParams::new(components)
                .alpha(Alpha::Auto(EffectiveSamples::Fraction(cfg.n_eff)))
                .overcommit(Overcommit::Adjust)
                .init(MEASURED_START.0)
                .n_init(1)
                .gating(GatingFit::Curricula)
                .tol(0.0)
                .max_iter(t)
                .seed(run.seed)
                .check()?;
            let fit = mlcur::fit(&p.samples, &params)?;
            let mut model = fit.model.without_covariance();
            model.promp = Some(p.settings.clone());
            let bytes = model.to_bytes(ScalarType::F64)?;
            Ok((fit.report.n_iter, for_components!(components, gaussians_of_f64(&bytes))?))
        })
        .collect()
}

fn gaussians_of_f64<const K: usize>(bytes: &[u8]) -> anyhow::Result<Vec<ContextGaussian>> {
    gaussians_of_model::<f64, K>(bytes)
}

fn gaussians_of_f32<const K: usize>(bytes: &[u8]) -> anyhow::Result<Vec<ContextGaussian>> {
    gaussians_of_model::<f32, K>(bytes)
}

/// How the mixtures start here (kind, restarts): ten k-means++ starts, with which this task's
/// tables in BENCHMARKS.md were measured and the shipped models fitted; the learners' default
/// start was chosen on the planar reacher and not run on this task.
pub const MEASURED_START: (Init, usize) = (Init::KMeansPlusPlus, 10);

/// ML-Cur's gating here: the paper's, as [`MEASURED_START`].
pub const MEASURED_GATING: GatingFit = GatingFit::Curricula;

/// Component counts of the shipped model files (the paper's Table I and its largest K).
pub const SHIPPED_COMPONENTS: [usize; 2] = [20, 60];

/// The shipped model files, `models/table-tennis-k{K}.mlcur`: ML-Cur with
/// [`SHIPPED_COMPONENTS`] fitted to the default run's demonstrations (seed 0), f32 without
/// covariances, as the firmware holds them.
pub fn shipped_models(scene: &Scene) -> anyhow::Result<Vec<(usize, Vec<u8>)>> {
    let cfg = TableTennisConfig::default();
    let (train, _) = TableTennisDemonstrator::default().generate(scene, cfg.n_train, cfg.seed)?;
    let p = projection(&train, control_period(scene), mlcur_core::table_tennis::BASIS)?;
    SHIPPED_COMPONENTS
        .iter()
        .map(|&k| {
            let method = Method::MlCur {
                components: k,
                n_eff: EffectiveSamples::Fraction(cfg.n_eff),
                ablation: Ablation::default(),
            };
            Ok((k, method.fit(&p, cfg.max_iter, cfg.seed)?.0))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, valid_rate: f64, distance: f64) -> StrikeRow {
        StrikeRow {
            method: method.into(),
            family: "ML-Cur".into(),
            components: 2,
            n_eff: None,
            valid_rate,
            distance,
            fit_seconds: None,
        }
    }

    #[test]
    fn seeds_are_averaged_per_method_and_seeds_without_a_valid_strike_leave_the_distance() {
        let seeds = vec![
            vec![row("a", 0.2, 0.3), row("b", 0.0, f64::NAN)],
            vec![row("a", 0.4, 0.5), row("b", 0.1, 0.2)],
            vec![row("a", 0.6, f64::NAN)],
        ];
        let s = summarise(&seeds);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].method.as_str(), s[0].seeds), ("a", 3));
        assert!((s[0].valid_rate.mean - 0.4).abs() < 1e-12);
        assert!((s[0].valid_rate.std - (0.08f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s[0].distance.mean - 0.4).abs() < 1e-12, "the seed without a landing is left out");
        assert_eq!((s[1].seeds, s[1].distance.mean), (2, 0.2));
    }

    #[test]
    fn the_full_run_has_the_papers_methods_and_bad_settings_are_named() {
        let full = TableTennisConfig::full();
        full.check().unwrap();
        let labels: Vec<String> = full.methods(0).iter().map(Method::label).collect();
        // Fig. 3: both mixtures at 7 counts; Fig. 4: 9 values of n_eff; Table I: 3 ablations
        // (ML-Cur K=20 itself is in Fig. 3).
        assert_eq!(labels.len(), 7 * 2 + 9 + 3, "{labels:?}");
        assert!(labels.contains(&"ML-Cur K=15 n_eff=400".to_string()));
        assert!(labels.contains(&"ML-Cur K=20, locality violation".to_string()));
        assert_eq!(full.methods(10).len(), 7 * 2 + 3, "the n_eff sweep runs on 10 seeds");
        assert_eq!(full.work(), 20 * (5000 + 3 + 17) + 10 * 9);
        let bad = |f: fn(&mut TableTennisConfig)| {
            let mut c = TableTennisConfig::default();
            f(&mut c);
            c.check().unwrap_err().to_string()
        };
        assert!(bad(|c| c.components = vec![3]).contains("3 components"));
        assert!(bad(|c| c.n_eff = 1.5).contains("n_eff 1.5"));
        assert!(bad(|c| c.n_eff_sweep = vec![0]).contains("n_eff of 0"));
        assert!(bad(|c| c.seeds = 0).contains("0 seeds"));
    }
}
