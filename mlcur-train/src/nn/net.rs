//! What the network learners share: standardisation, a seeded MLP on candle's CPU device, and
//! mini-batch training with Adam and early stopping on a held-out split.

use std::time::Instant;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use faer::Mat;
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use serde::Serialize;

use super::params::NetParams;
use crate::error::TrainError;

/// Every network runs on the CPU, in f64: the same bytes for a seed on any machine.
pub(crate) const DEVICE: Device = Device::Cpu;

/// A candle failure (a shape bug or an allocation) as the trainer's error.
pub(crate) fn nn_error(e: candle_core::Error) -> TrainError {
    TrainError::Infeasible(format!("network computation failed: {e}"))
}

/// Shorthand for candle results in this module tree.
pub(crate) type NnResult<T> = Result<T, TrainError>;

pub(crate) trait Nn<T> {
    fn nn(self) -> NnResult<T>;
}

impl<T> Nn<T> for candle_core::Result<T> {
    fn nn(self) -> NnResult<T> {
        self.map_err(nn_error)
    }
}

/// Per-column mean and scale: networks train on standardised values.
#[derive(Debug, Clone, PartialEq)]
pub struct Standardiser {
    /// Column means.
    pub mean: Vec<f64>,
    /// Column scales (the standard deviation, or 1 for a constant column).
    pub scale: Vec<f64>,
}

impl Standardiser {
    /// The mean and standard deviation of every column of `m`.
    pub(crate) fn fit(m: &Mat<f64>) -> Self {
        let (n, d) = m.shape();
        let inv = 1.0 / n.max(1) as f64;
        let mean: Vec<f64> = (0..d).map(|j| (0..n).map(|i| m[(i, j)]).sum::<f64>() * inv).collect();
        let scale = (0..d)
            .map(|j| {
                let var = (0..n).map(|i| (m[(i, j)] - mean[j]).powi(2)).sum::<f64>() * inv;
                let sd = var.sqrt();
                // A constant column stays as it is rather than blowing up.
                if sd > 1e-12 * (1.0 + mean[j].abs()) { sd } else { 1.0 }
            })
            .collect();
        Standardiser { mean, scale }
    }

    /// The standardised rows of `m`, row-major.
    pub(crate) fn apply(&self, m: &Mat<f64>) -> Vec<f64> {
        let (n, d) = m.shape();
        let mut out = Vec::with_capacity(n * d);
        for i in 0..n {
            out.extend((0..d).map(|j| (m[(i, j)] - self.mean[j]) / self.scale[j]));
        }
        out
    }

    /// Back to the data's units, in place.
    pub(crate) fn invert(&self, row: &mut [f64]) {
        for (j, v) in row.iter_mut().enumerate() {
            *v = *v * self.scale[j] + self.mean[j];
        }
    }

    /// ln of the Jacobian of standardisation: a density over standardised values minus this
    /// is the density in the data's units.
    pub(crate) fn log_scale(&self) -> f64 {
        self.scale.iter().map(|s| s.ln()).sum()
    }

    pub(crate) fn check(&self, d: usize) -> bool {
        self.mean.len() == d
            && self.scale.len() == d
            && self.mean.iter().all(|v| v.is_finite())
            && self.scale.iter().all(|v| v.is_finite() && *v > 0.0)
    }
}

/// A row-major matrix as a tensor.
pub(crate) fn tensor(values: Vec<f64>, rows: usize, cols: usize) -> NnResult<Tensor> {
    Tensor::from_vec(values, (rows, cols), &DEVICE).nn()
}

/// One affine layer, x W + b.
#[derive(Debug)]
pub(crate) struct Linear {
    pub w: Var,
    pub b: Var,
}

/// A multi-layer perceptron with tanh between its layers.
#[derive(Debug)]
pub(crate) struct Mlp {
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// Layer sizes `sizes` (input, hidden..., output), Glorot-normal weights from `rng`, zero
    /// biases; the last layer's weights are scaled by `last_scale` (0 starts the output at its
    /// bias: a flow starts as the identity).
    pub(crate) fn new(sizes: &[usize], last_scale: f64, rng: &mut ChaCha8Rng) -> NnResult<Mlp> {
        let mut layers = Vec::with_capacity(sizes.len().saturating_sub(1));
        for (l, pair) in sizes.windows(2).enumerate() {
            let (i, o) = (pair[0], pair[1]);
            let sd =
                (2.0 / (i + o) as f64).sqrt() * if l + 2 == sizes.len() { last_scale } else { 1.0 };
            let w: Vec<f64> =
                (0..i * o).map(|_| sd * rng.sample::<f64, _>(StandardNormal)).collect();
            layers.push(Linear {
                w: Var::from_tensor(&tensor(w, i, o)?).nn()?,
                b: Var::zeros((1, o), DType::F64, &DEVICE).nn()?,
            });
        }
        Ok(Mlp { layers })
    }

    /// The network from stored weights (each `(W, b)` as row-major values with their shapes
    /// checked by the caller).
    pub(crate) fn from_values(layers: &[(Vec<f64>, Vec<f64>)], sizes: &[usize]) -> NnResult<Mlp> {
        let layers = layers
            .iter()
            .zip(sizes.windows(2))
            .map(|((w, b), pair)| {
                Ok(Linear {
                    w: Var::from_tensor(&tensor(w.clone(), pair[0], pair[1])?).nn()?,
                    b: Var::from_tensor(&tensor(b.clone(), 1, pair[1])?).nn()?,
                })
            })
            .collect::<NnResult<Vec<_>>>()?;
        Ok(Mlp { layers })
    }

    pub(crate) fn forward(&self, x: &Tensor) -> NnResult<Tensor> {
        let mut h = x.clone();
        for (l, layer) in self.layers.iter().enumerate() {
            h = h.matmul(layer.w.as_tensor()).nn()?.broadcast_add(layer.b.as_tensor()).nn()?;
            if l + 1 < self.layers.len() {
                h = h.tanh().nn()?;
            }
        }
        Ok(h)
    }

    pub(crate) fn vars(&self) -> Vec<Var> {
        self.layers.iter().flat_map(|l| [l.w.clone(), l.b.clone()]).collect()
    }

    /// Every layer's (W, b) values, row-major.
    pub(crate) fn values(&self) -> NnResult<Vec<(Vec<f64>, Vec<f64>)>> {
        self.layers.iter().map(|l| Ok((flat(l.w.as_tensor())?, flat(l.b.as_tensor())?))).collect()
    }
}

/// A tensor's values in row-major order.
pub(crate) fn flat(t: &Tensor) -> NnResult<Vec<f64>> {
    t.flatten_all().nn()?.to_vec1::<f64>().nn()
}

/// The layer sizes of a network from `input` through `hidden` to `output`.
pub(crate) fn sizes(input: usize, hidden: &[usize], output: usize) -> Vec<usize> {
    let mut s = Vec::with_capacity(hidden.len() + 2);
    s.push(input);
    s.extend_from_slice(hidden);
    s.push(output);
    s
}

/// How a network's training went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainingReport {
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose parameters were kept (1-based; the last one without validation).
    pub best_epoch: usize,
    /// Whether the validation loss stopped improving before the epoch limit.
    pub stopped_early: bool,
    /// Mean training loss of every epoch (negative log-likelihood per sample, standardised).
    pub train_loss: Vec<f64>,
    /// Validation loss after every epoch (empty without a validation split).
    pub validation_loss: Vec<f64>,
    /// Samples trained on and held out.
    pub n_train: usize,
    /// Samples held out.
    pub n_validation: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// How far a fit is, told to an observer as it goes (for a progress bar).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// A network finished an epoch.
    Epoch {
        /// The epoch (1-based).
        epoch: usize,
        /// The epoch limit (training may stop early).
        epochs: usize,
        /// Its mean training loss.
        train_loss: f64,
        /// The held-out loss after it, with a validation split.
        validation_loss: Option<f64>,
    },
    /// EIM finished an iteration.
    Iteration {
        /// The iteration (1-based).
        iteration: usize,
        /// Iterations in all.
        iterations: usize,
        /// Mean discriminator logit over model samples (about -KL(q || p)).
        model_phi: f64,
    },
}

/// An observer of a fit's [`Progress`].
pub type Observer<'a> = &'a dyn Fn(Progress);

/// Training and validation rows, shuffled by `rng`.
pub(crate) fn split(n: usize, share: f64, rng: &mut ChaCha8Rng) -> (Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    let held = if share > 0.0 { ((n as f64 * share).round() as usize).clamp(1, n / 2) } else { 0 };
    let valid = order.split_off(n - held);
    (order, valid)
}

/// Indices as a tensor for `index_select`.
pub(crate) fn index(rows: &[usize]) -> NnResult<Tensor> {
    let v: Vec<u32> = rows.iter().map(|&i| i as u32).collect();
    Tensor::from_vec(v, rows.len(), &DEVICE).nn()
}

/// Mini-batch Adam on `loss(rows)` (a scalar tensor: the mean loss of those rows) over the
/// `train` rows, `net.epochs` epochs in a seeded order, keeping the parameters with the best
/// mean loss on the `valid` rows and stopping after `net.patience` epochs without one.
pub(crate) fn train(
    net: &NetParams,
    vars: &[Var],
    train: &[usize],
    valid: &[usize],
    rng: &mut ChaCha8Rng,
    loss: impl Fn(&[usize]) -> NnResult<Tensor>,
    observe: Observer<'_>,
) -> NnResult<TrainingReport> {
    let started = Instant::now();
    let params = ParamsAdamW {
        lr: net.learning_rate,
        weight_decay: net.weight_decay,
        ..ParamsAdamW::default()
    };
    let mut opt = AdamW::new(vars.to_vec(), params).nn()?;
    let mut order = train.to_vec();
    let mut report = TrainingReport {
        epochs: 0,
        best_epoch: 0,
        stopped_early: false,
        train_loss: Vec::new(),
        validation_loss: Vec::new(),
        n_train: train.len(),
        n_validation: valid.len(),
        seconds: 0.0,
    };
    let mut best: Option<(f64, Vec<Tensor>)> = None;
    let batch = net.batch_size.min(train.len()).max(1);
    for epoch in 1..=net.epochs {
        order.shuffle(rng);
        let mut total = 0.0;
        for rows in order.chunks(batch) {
            let l = loss(rows)?;
            let v = l.to_scalar::<f64>().nn()?;
            if !v.is_finite() {
                return Err(TrainError::Infeasible(format!(
                    "the network's training diverged in epoch {epoch} (loss {v}): lower the \
                     learning rate or standardise the data"
                )));
            }
            total += v * rows.len() as f64;
            opt.backward_step(&l).nn()?;
        }
        let train_loss = total / order.len().max(1) as f64;
        report.train_loss.push(train_loss);
        report.epochs = epoch;
        let tell = |validation_loss| {
            observe(Progress::Epoch { epoch, epochs: net.epochs, train_loss, validation_loss });
        };
        if valid.is_empty() {
            report.best_epoch = epoch;
            tell(None);
            continue;
        }
        let v = loss(valid)?.to_scalar::<f64>().nn()?;
        report.validation_loss.push(v);
        tell(Some(v));
        let improved = v.is_finite() && best.as_ref().is_none_or(|(b, _)| v < *b);
        if improved {
            let snapshot = vars.iter().map(|x| x.as_tensor().copy()).collect::<Result<_, _>>();
            best = Some((v, snapshot.nn()?));
            report.best_epoch = epoch;
        } else if epoch - report.best_epoch >= net.patience {
            report.stopped_early = true;
            break;
        }
    }
    if let Some((_, snapshot)) = best {
        for (var, t) in vars.iter().zip(&snapshot) {
            var.set(t).nn()?;
        }
    }
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// The seeded stream of a network learner.
pub(crate) fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
