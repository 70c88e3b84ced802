//! The paper's other baselines in every task: EIM (a mixture of linear experts, so it runs
//! through the core like EM), the MDN and the conditional flow (host models, predicted by
//! `mlcur-train`). Each task fits them with the trainer's defaults and its own seed.

use std::time::Instant;

use faer::Mat;
use mlcur_train::nn::{AnyModel, EimParams, FlowParams, HostModel, MdnParams, eim, flow, mdn};
use mlcur_train::predict::Choice;
use mlcur_train::{MixtureModel, SampleSet};
use rand::RngExt;
use rand::rngs::ChaCha8Rng;

use crate::evaluate::Predictor;

/// A trained baseline and its fit time.
#[derive(Debug)]
pub struct Baseline<M> {
    /// The model.
    pub model: M,
    /// Wall-clock fit time (s).
    pub fit_seconds: f64,
}

/// EIM with K components.
///
/// # Errors
///
/// The trainer's, when the data cannot support the fit.
pub fn fit_eim(set: &SampleSet, k: usize, seed: u64) -> anyhow::Result<Baseline<MixtureModel>> {
    let t = Instant::now();
    let fit = eim::fit(set, &EimParams::new(k).seed(seed).check()?)?;
    Ok(Baseline { model: fit.model, fit_seconds: t.elapsed().as_secs_f64() })
}

/// The MDN with K components.
///
/// # Errors
///
/// The trainer's, when the data cannot support the fit.
pub fn fit_mdn(set: &SampleSet, k: usize, seed: u64) -> anyhow::Result<Baseline<HostModel>> {
    let t = Instant::now();
    let fit = mdn::fit(set, &MdnParams::new(k).seed(seed).check()?)?;
    Ok(Baseline { model: HostModel::Mdn(fit.model), fit_seconds: t.elapsed().as_secs_f64() })
}

/// The conditional flow.
///
/// # Errors
///
/// The trainer's, when the data cannot support the fit.
pub fn fit_flow(set: &SampleSet, seed: u64) -> anyhow::Result<Baseline<HostModel>> {
    let t = Instant::now();
    let fit = flow::fit(set, &FlowParams::new().seed(seed).check()?)?;
    Ok(Baseline { model: HostModel::Flow(fit.model), fit_seconds: t.elapsed().as_secs_f64() })
}

/// One context's prediction by a model file of either kind: the weights, or NaN where the
/// model refuses (a failure in the scores).
pub fn predict_one(model: &AnyModel, context: &[f64], choice: Choice) -> Vec<f64> {
    let c = Mat::from_fn(1, context.len(), |_, j| context[j]);
    match model.predict_all(&c, choice) {
        Ok(p) => (0..p.weights.ncols()).map(|j| p.weights[(0, j)]).collect(),
        Err(_) => vec![f64::NAN; model.shape().1],
    }
}

/// A model of either kind as a task predictor: modes, and a sample per context (seeded from
/// the task's stream) where the model can sample.
#[derive(Debug)]
pub struct ModelPredictor {
    model: AnyModel,
    samples: bool,
}

impl ModelPredictor {
    /// The predictor of `model`.
    pub fn new(model: AnyModel) -> Self {
        let samples = match &model {
            AnyModel::Mixture(m) => m.supports(Choice::Sample { seed: 0 }).is_ok(),
            AnyModel::Host(_) => true,
        };
        ModelPredictor { model, samples }
    }

    /// The model.
    pub fn model(&self) -> &AnyModel {
        &self.model
    }
}

impl Predictor for ModelPredictor {
    fn mode(&mut self, _: usize, context: &[f64]) -> Vec<f64> {
        predict_one(&self.model, context, Choice::Mode)
    }

    fn sample(&mut self, _: usize, context: &[f64], rng: &mut ChaCha8Rng) -> Option<Vec<f64>> {
        let seed = rng.random::<u64>();
        self.samples.then(|| predict_one(&self.model, context, Choice::Sample { seed }))
    }
}
