//! The heap model's inference laid out once: the matrices column-major as the core's
//! [`mlcur_core::inference`] reads them, the log priors and normalisers computed, so each
//! context costs the equations and nothing else (no allocation per context). The model's
//! per-context methods and the batch predictions both go through it.

use mlcur_core::inference;
use rand::RngExt;

use crate::model::{GatingModel, MixtureModel};

/// The gating's parameters in the core's layout.
#[derive(Debug)]
enum Gating {
    Context {
        means: Vec<Vec<f64>>,
        /// Lower Cholesky factors of the precisions, column-major.
        precision_cholesky: Vec<Vec<f64>>,
        log_prior: Vec<f64>,
        log_norm: Vec<f64>,
    },
    /// One row [slopes, bias] per component.
    Softmax(Vec<Vec<f64>>),
}

/// A model ready for many contexts.
#[derive(Debug)]
pub(crate) struct Prepared {
    gating: Gating,
    /// A_o, column-major.
    experts: Vec<Vec<f64>>,
    /// Lower Cholesky factors of S_o, column-major, where stored.
    covariance: Vec<Option<Vec<f64>>>,
    half_log_det: Option<Vec<f64>>,
    context_dim: usize,
    output_dim: usize,
}

/// Buffers one context's inference works in.
#[derive(Debug)]
pub(crate) struct Scratch {
    diff: Vec<f64>,
    scores: Vec<Option<f64>>,
    normal: Vec<f64>,
}

/// The values of `m` column by column, as the core's inference reads a matrix.
pub(crate) fn column_major(m: &faer::Mat<f64>) -> Vec<f64> {
    (0..m.ncols()).flat_map(|j| (0..m.nrows()).map(move |i| m[(i, j)])).collect()
}

impl Prepared {
    pub(crate) fn new(model: &MixtureModel) -> Self {
        let c = model.context_dim;
        let gating = match &model.gating {
            GatingModel::Context { prior, means, precision_cholesky } => {
                let precision_cholesky: Vec<Vec<f64>> =
                    precision_cholesky.iter().map(column_major).collect();
                Gating::Context {
                    means: means.clone(),
                    log_norm: precision_cholesky
                        .iter()
                        .map(|l| inference::context_log_norm(l, c))
                        .collect(),
                    precision_cholesky,
                    log_prior: prior.iter().map(|p| p.ln()).collect(),
                }
            }
            GatingModel::Softmax { weights } => Gating::Softmax(
                (0..weights.nrows())
                    .map(|o| (0..weights.ncols()).map(|j| weights[(o, j)]).collect())
                    .collect(),
            ),
        };
        Prepared {
            gating,
            experts: model.experts.iter().map(|e| column_major(&e.matrix)).collect(),
            covariance: model
                .experts
                .iter()
                .map(|e| e.covariance_cholesky.as_ref().map(column_major))
                .collect(),
            half_log_det: model.experts.iter().map(|e| e.half_log_det).collect(),
            context_dim: c,
            output_dim: model.output_dim,
        }
    }

    pub(crate) fn components(&self) -> usize {
        self.experts.len()
    }

    pub(crate) fn scratch(&self) -> Scratch {
        Scratch {
            diff: vec![0.0; self.context_dim],
            scores: vec![None; self.components()],
            normal: vec![0.0; self.output_dim],
        }
    }

    /// ln p(o|c) for every component into `out` (K values). Where no component is in reach
    /// (the likelihoods overflow), every component is equally likely.
    pub(crate) fn log_gating(&self, context: &[f64], s: &mut Scratch, out: &mut [f64]) {
        match &self.gating {
            Gating::Context { means, precision_cholesky, log_prior, log_norm } => {
                for (o, g) in out.iter_mut().enumerate() {
                    *g = inference::context_log_joint(
                        context,
                        &means[o],
                        &precision_cholesky[o],
                        log_prior[o],
                        log_norm[o],
                        &mut s.diff,
                    );
                }
            }
            Gating::Softmax(rows) => {
                for (g, row) in out.iter_mut().zip(rows) {
                    *g = inference::softmax_logit(row, context);
                }
            }
        }
        match inference::finite_max(out) {
            Some(max) => inference::log_normalise(out, max),
            None => out.fill(-(self.components() as f64).ln()),
        }
    }

    /// Expert o's mean A_o^T [c; 1] into `out` (W values).
    pub(crate) fn expert_mean(&self, o: usize, context: &[f64], out: &mut [f64]) {
        inference::expert_mean(&self.experts[o], context, out);
    }

    /// The most likely component, given the log gating.
    pub(crate) fn mode(&self, log_gating: &[f64]) -> usize {
        inference::argmax(log_gating)
    }

    /// The component with the highest peak, given the log gating; `None` without the
    /// experts' log-determinants.
    pub(crate) fn peak(&self, log_gating: &[f64], s: &mut Scratch) -> Option<usize> {
        let half_log_det = self.half_log_det.as_ref()?;
        inference::peak_scores(log_gating, half_log_det, &mut s.scores);
        Some(inference::best_scored(&s.scores).unwrap_or(0))
    }

    /// A draw given the log gating: o ~ p(o|c) (turned into p in place), then
    /// w ~ N(A_o^T [c; 1], S_o) into `out` (the mean where no covariance is stored).
    pub(crate) fn sample(
        &self,
        context: &[f64],
        gating: &mut [f64],
        rng: &mut impl rand::Rng,
        s: &mut Scratch,
        out: &mut [f64],
    ) -> usize {
        let u: f64 = rng.random();
        let fallback = inference::argmax(gating);
        for g in gating.iter_mut() {
            *g = g.exp();
        }
        let o = inference::pick(gating, u, fallback);
        self.expert_mean(o, context, out);
        if let Some(l) = &self.covariance[o] {
            for z in s.normal.iter_mut() {
                *z = rng.sample(rand_distr::StandardNormal);
            }
            inference::add_noise(l, &s.normal, out);
        }
        o
    }
}
