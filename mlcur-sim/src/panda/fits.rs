//! The Panda task's fits: demonstrations projected on the ProMP basis, ML-Cur and EM through
//! `mlcur-train`, model files decoded into the firmware's type.

use std::time::Instant;

use crate::demonstration::demonstration;
use mlcur_train::promp_fit::{BasisSpec, Projection, ProjectionParams, project};
use mlcur_train::{
    Alpha, Demonstration, EffectiveSamples, EmParams, GatingFit, Init, MixtureModel, MlCurParams,
    Overcommit, em, mlcur,
};

use super::demonstrator::PandaDemo;
use super::playback::Execution;

pub use mlcur_core::panda::{BASIS, COMPONENTS as K, Model as PandaModel, WEIGHTS};

/// Components of the model behind the firmware's collision check. The check discards every
/// component whose trajectory does not fit the context, so more, narrower components pay off
/// (BENCHMARKS.md, the Panda table: safe ones at more of the training contexts than with 12).
pub const K_CHECKED: usize = 24;
/// Minimum effective samples per component of that model (0.9 N / K = 8.6 is the most the
/// entropy constraint allows with 228 demonstrations).
pub const N_EFF_CHECKED: usize = 8;
/// The model type firmware embeds: f32, the paper's 12 components.
pub type FirmwareModel = PandaModel<f32, K>;
/// The same model in f64, for the host comparison.
pub type HostModel = PandaModel<f64, K>;

/// Sizes and seeds of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaConfig {
    /// Training demonstrations (the paper: 228).
    pub n_train: usize,
    /// Components of the mixtures (the paper: 12).
    pub components: usize,
    /// Test contexts (the paper: 50).
    pub n_test: usize,
    /// Seed of the demonstrations and the fits.
    pub seed: u64,
    /// ML-Cur's minimum effective samples per component.
    pub n_eff: usize,
    /// Iteration limit of both fits.
    pub max_iter: usize,
    /// Playback rate (Hz).
    pub rate: f64,
    /// How the trajectories are executed.
    pub execution: Execution,
    /// How both mixtures start (kind, restarts), or `None` for the learners' default. The
    /// shipped models were trained from one k-means++ start, which the default keeps so that
    /// they, and the firmware checks built on them, stay as shipped.
    pub start: Option<(Init, usize)>,
    /// What ML-Cur's context Gaussians are fitted to ([`SHIPPED_GATING`] by default, as the
    /// start).
    pub gating: GatingFit,
    /// Also fit and play the paper's other baselines: EIM, the MDN and the flow.
    pub baselines: bool,
}

/// The start the shipped Panda models were trained from.
pub const SHIPPED_START: (Init, usize) = (Init::KMeansPlusPlus, 1);

/// The gating the shipped Panda models were trained with: the paper's.
pub const SHIPPED_GATING: GatingFit = GatingFit::Curricula;

impl Default for PandaConfig {
    fn default() -> Self {
        PandaConfig {
            n_train: 228,
            components: K,
            n_test: 50,
            seed: 0,
            n_eff: 15,
            max_iter: 50,
            rate: 50.0,
            execution: Execution::Kinematic,
            start: Some(SHIPPED_START),
            gating: SHIPPED_GATING,
            baselines: false,
        }
    }
}

/// Demonstrations in `mlcur-train`'s form.
pub fn to_demonstrations(demos: &[PandaDemo]) -> Vec<Demonstration> {
    demos.iter().map(|d| demonstration(&d.trajectory, &d.context)).collect()
}

/// ProMP projection of the demonstrations (20 basis functions per joint).
pub fn projection(demos: &[PandaDemo], rate: f64) -> anyhow::Result<Projection> {
    let params = ProjectionParams {
        basis: BasisSpec { count: BASIS, ..BasisSpec::default() },
        sample_period: Some(1.0 / rate),
        ..ProjectionParams::default()
    };
    Ok(project(&to_demonstrations(demos), &params)?)
}

/// A trained model and its fit time.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The model, with the ProMP settings.
    pub model: MixtureModel,
    /// Wall-clock fit time.
    pub fit_seconds: f64,
    /// ML-Cur's curricula: per component, the weight of every training sample (empty for EM).
    pub curricula: Vec<Vec<f64>>,
}

impl Trained {
    /// A fitted model over `p`'s ProMP weights, as firmware stores it: no covariances, only their
    /// log-determinants (for the highest-peak rule).
    fn new(
        model: MixtureModel,
        p: &Projection,
        fit_seconds: f64,
        curricula: Vec<Vec<f64>>,
    ) -> Self {
        let mut model = model.without_covariance();
        model.promp = Some(p.settings.clone());
        Trained { model, fit_seconds, curricula }
    }
}

/// ML-Cur with `cfg.components` components, autotuned alpha from `n_eff`.
pub fn fit_ml_cur(p: &Projection, cfg: &PandaConfig) -> anyhow::Result<Trained> {
    let mut params = MlCurParams::new(cfg.components)
        .alpha(Alpha::Auto(EffectiveSamples::Count(cfg.n_eff)))
        .overcommit(Overcommit::Adjust)
        .max_iter(cfg.max_iter)
        .gating(cfg.gating)
        .seed(cfg.seed);
    if let Some((init, n_init)) = cfg.start {
        params = params.init(init).n_init(n_init);
    }
    let params = params.check()?;
    let t = Instant::now();
    let fit = mlcur::fit(&p.samples, &params)?;
    let fit_seconds = t.elapsed().as_secs_f64();
    Ok(Trained::new(fit.model, p, fit_seconds, fit.weights.into_rows()))
}

/// EM for the softmax-gated mixture with `cfg.components` components.
pub fn fit_em(p: &Projection, cfg: &PandaConfig) -> anyhow::Result<Trained> {
    let mut params = EmParams::new(cfg.components).max_iter(cfg.max_iter).seed(cfg.seed);
    if let Some((init, n_init)) = cfg.start {
        params = params.init(init).n_init(n_init);
    }
    let params = params.check()?;
    let t = Instant::now();
    let model = em::fit(&p.samples, &params)?.model;
    Ok(Trained::new(model, p, t.elapsed().as_secs_f64(), Vec::new()))
}

/// Decodes a model file into the firmware's type (f32, `K` components).
pub fn firmware_model<const K: usize>(bytes: &[u8]) -> anyhow::Result<Box<PandaModel<f32, K>>> {
    let mut m = Box::new(PandaModel::<f32, K>::zeroed());
    m.decode_into(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(m)
}
