//! The mixture density network (Bishop 1994): an MLP from the context to a mixture of K
//! Gaussians over the samples,
//!
//!   p(w|c) = sum_o pi_o(c) N(w; mu_o(c), diag(sd_o(c)^2)),
//!
//! trained by maximum likelihood. The covariances are diagonal (in the standardised samples):
//! a full or low-rank factor would add K W (W + 1) / 2 or K W r outputs per context, which the
//! paper's data sizes (a few hundred demonstrations of 140 weights) cannot pin down.

use candle_core::{D, Tensor};
use faer::Mat;
use mlcur_core::inference;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use super::domain::Domain;
use super::net::{
    Mlp, Nn, NnResult, Observer, TrainingReport, flat, index, rng, sizes, split, train,
};
use super::params::MdnValidParams;
use crate::data::SampleSet;
use crate::predict::{Choice, Predictions};

/// Bounds of ln sd in standardised units: sd in [e^-6, e^6] keeps the likelihood finite when
/// a component sits on a single sample.
const LOG_SD_MIN: f64 = -6.0;
const LOG_SD_MAX: f64 = 6.0;

/// A trained mixture density network.
#[derive(Debug)]
pub struct Mdn {
    /// What it maps from and to.
    pub domain: Domain,
    /// Components K.
    pub n_components: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    pub(crate) net: Mlp,
}

/// A fitted MDN with its training report.
#[derive(Debug)]
pub struct MdnFit {
    /// The model.
    pub model: Mdn,
    /// How training went.
    pub report: TrainingReport,
}

/// The mixture's parameters for a batch of B contexts, in standardised units.
struct Heads {
    /// ln pi, B x K.
    log_pi: Tensor,
    /// Means, B x K x W.
    mean: Tensor,
    /// ln sd, B x K x W.
    log_sd: Tensor,
}

impl Mdn {
    fn heads(&self, x: &Tensor) -> NnResult<Heads> {
        let (k, w) = (self.n_components, self.domain.output_dim);
        let out = self.net.forward(x)?;
        let b = out.dim(0).nn()?;
        let log_pi = candle_nn::ops::log_softmax(&out.narrow(1, 0, k).nn()?, D::Minus1).nn()?;
        let mean = out.narrow(1, k, k * w).nn()?.reshape((b, k, w)).nn()?;
        let raw = out.narrow(1, k + k * w, k * w).nn()?.reshape((b, k, w)).nn()?;
        let log_sd =
            candle_nn::ops::sigmoid(&raw).nn()?.affine(LOG_SD_MAX - LOG_SD_MIN, LOG_SD_MIN).nn()?;
        Ok(Heads { log_pi, mean, log_sd })
    }

    /// Mean negative log-likelihood of standardised samples `y` (B x W) given `x`.
    fn loss(&self, x: &Tensor, y: &Tensor) -> NnResult<Tensor> {
        self.log_density(x, y)?.mean_all().nn()?.neg().nn()
    }

    /// ln p(y|x) of every row, standardised units (B).
    fn log_density(&self, x: &Tensor, y: &Tensor) -> NnResult<Tensor> {
        let h = self.heads(x)?;
        let w = self.domain.output_dim as f64;
        let z = y.unsqueeze(1).nn()?.broadcast_sub(&h.mean).nn()?;
        let z = (z * h.log_sd.neg().nn()?.exp().nn()?).nn()?;
        let quad = z.sqr().nn()?.sum(D::Minus1).nn()?;
        let log_n = ((quad * -0.5).nn()? - h.log_sd.sum(D::Minus1).nn()?)
            .nn()?
            .affine(1.0, -0.5 * w * (2.0 * std::f64::consts::PI).ln())
            .nn()?;
        (h.log_pi + log_n).nn()?.log_sum_exp(D::Minus1).nn()
    }

    /// ln p(w_i|c_i) of every sample of `data`, in its own units.
    ///
    /// # Errors
    ///
    /// [`crate::TrainError::Shape`] for data of the wrong shape.
    pub fn log_likelihoods(&self, data: &SampleSet) -> NnResult<Vec<f64>> {
        let x = self.domain.contexts_tensor(&data.contexts)?;
        let (_, y) = self.domain.check_samples(data)?;
        let shift = self.domain.samples.log_scale();
        Ok(flat(&self.log_density(&x, &y)?)?.into_iter().map(|v| v - shift).collect())
    }

    /// One prediction per row of `contexts`: the mean of the most likely component (mode),
    /// of the component with the highest peak, ln pi_o - sum ln sd_o (peak), or a draw.
    ///
    /// # Errors
    ///
    /// [`crate::TrainError::Shape`] for contexts of the wrong width or with a non-finite value.
    pub fn predict_all(&self, contexts: &Mat<f64>, choice: Choice) -> NnResult<Predictions> {
        let (k, w) = (self.n_components, self.domain.output_dim);
        let n = contexts.nrows();
        let h = self.heads(&self.domain.contexts_tensor(contexts)?)?;
        let (log_pi, mean, log_sd) = (flat(&h.log_pi)?, flat(&h.mean)?, flat(&h.log_sd)?);
        let mut out = Predictions {
            component: vec![0; n],
            gating: Mat::from_fn(n, k, |i, o| log_pi[i * k + o].exp()),
            weights: Mat::zeros(n, w),
        };
        let seed = if let Choice::Sample { seed } = choice { seed } else { 0 };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut row = vec![0.0; w];
        for i in 0..n {
            let lp = &log_pi[i * k..(i + 1) * k];
            let sd_sum =
                |o: usize| log_sd[(i * k + o) * w..(i * k + o + 1) * w].iter().sum::<f64>();
            let o = match choice {
                Choice::Mode => mlcur_core::argmax(lp),
                Choice::Peak => {
                    let peaks: Vec<f64> = (0..k).map(|o| lp[o] - sd_sum(o)).collect();
                    mlcur_core::argmax(&peaks)
                }
                Choice::Sample { .. } => {
                    let pi: Vec<f64> = lp.iter().map(|l| l.exp()).collect();
                    inference::pick(&pi, rng.random::<f64>(), mlcur_core::argmax(lp))
                }
            };
            let at = (i * k + o) * w;
            row.copy_from_slice(&mean[at..at + w]);
            if matches!(choice, Choice::Sample { .. }) {
                for (j, v) in row.iter_mut().enumerate() {
                    let z: f64 = rng.sample(rand_distr::StandardNormal);
                    *v += log_sd[at + j].exp() * z;
                }
            }
            self.domain.samples.invert(&mut row);
            out.component[i] = o;
            for (j, v) in row.iter().enumerate() {
                out.weights[(i, j)] = *v;
            }
        }
        Ok(out)
    }
}

impl Mdn {
    /// Starts the components' means on K samples far apart (a random one, then each the
    /// farthest from those chosen) and their deviations at half the data's: from a common
    /// start, gradient descent tends to leave one component broad over every minor mode.
    fn spread_start(&self, y: &[f64], rng: &mut ChaCha8Rng) -> NnResult<()> {
        let (k, w) = (self.n_components, self.domain.output_dim);
        let n = y.len() / w.max(1);
        let row = |i: usize| &y[i * w..(i + 1) * w];
        let dist =
            |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
        let mut chosen = vec![rng.random_range(0..n)];
        let mut nearest: Vec<f64> = (0..n).map(|i| dist(row(i), row(chosen[0]))).collect();
        while chosen.len() < k {
            let next = mlcur_core::argmax(&nearest);
            chosen.push(next);
            for (i, d) in nearest.iter_mut().enumerate() {
                *d = d.min(dist(row(i), row(next)));
            }
        }
        // ln sd = LOG_SD_MIN + (LOG_SD_MAX - LOG_SD_MIN) sigmoid(raw) = ln 0.5.
        let share = (0.5f64.ln() - LOG_SD_MIN) / (LOG_SD_MAX - LOG_SD_MIN);
        let raw_sd = (share / (1.0 - share)).ln();
        let mut bias = vec![0.0; k];
        for &i in &chosen {
            bias.extend_from_slice(row(i));
        }
        bias.extend(std::iter::repeat_n(raw_sd, k * w));
        let last = self.net.layers.last().ok_or_else(|| {
            crate::error::TrainError::Infeasible("the MDN has no output layer".into())
        })?;
        last.b.set(&super::net::tensor(bias, 1, k * (1 + 2 * w))?).nn()
    }
}

/// Fits an MDN to `data`.
///
/// # Errors
///
/// [`crate::TrainError::Infeasible`] when the data has too few samples to hold some out, or
/// training diverges.
pub fn fit(data: &SampleSet, params: &MdnValidParams) -> NnResult<MdnFit> {
    fit_observed(data, params, &|_| {})
}

/// [`fit`], telling `observe` after every epoch.
///
/// # Errors
///
/// As [`fit`].
pub fn fit_observed(
    data: &SampleSet,
    params: &MdnValidParams,
    observe: Observer<'_>,
) -> NnResult<MdnFit> {
    let p = params.get();
    super::require_samples(data, p.net.validation)?;
    let domain = Domain::of(data);
    let mut rng = rng(p.net.seed);
    let (c, w, k) = (domain.context_dim, domain.output_dim, p.n_components);
    let net = Mlp::new(&sizes(c, &p.net.hidden, k * (1 + 2 * w)), 1.0, &mut rng)?;
    let model = Mdn { domain, n_components: k, hidden: p.net.hidden.clone(), net };
    let (x, y) = model.domain.tensors(data)?;
    model.spread_start(&model.domain.samples.apply(&data.samples), &mut rng)?;
    let (train_rows, valid) = split(data.len(), p.net.validation, &mut rng);
    let report = train(
        &p.net,
        &model.net.vars(),
        &train_rows,
        &valid,
        &mut rng,
        |rows| {
            let idx = index(rows)?;
            model.loss(&x.index_select(&idx, 0).nn()?, &y.index_select(&idx, 0).nn()?)
        },
        observe,
    )?;
    Ok(MdnFit { model, report })
}
