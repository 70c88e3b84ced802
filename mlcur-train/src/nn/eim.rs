//! Expected Information Maximisation (Becker, Arenz and Neumann, ICLR 2020) for a mixture of
//! linear experts with softmax gating, q(w|c) = sum_o q(o|c) N(w; A_o^T [c; 1], L_o L_o^T).
//! EIM minimises the I-projection KL(q || p) using samples of p only: a discriminator's logit
//! phi(c, w) estimates ln p(w|c) - ln q_old(w|c), and the bound of the paper splits the
//! objective over the components and the gating.
//!
//! The variant built here, per iteration (in standardised units):
//!
//! 1. draw `samples_per_context` model samples at every training context and train one
//!    discriminator (an MLP on [c, w], logistic loss, data against model samples with equal
//!    class weights) for `discriminator_epochs` epochs, warm-started from the last iteration;
//! 2. update every expert by `expert_steps` reparameterised Adam steps on
//!
//!    ```text
//!    J_o = sum_i q_old(o|c_i) E_{w ~ q(w|c_i,o)}[phi(c_i, w) + ln q_old(w|c_i,o)]
//!          / sum_i q_old(o|c_i) + H(q(w|o)),
//!    ```
//!
//!    the paper's per-component objective (its ln q_old + H part is -KL(q || q_old)), then
//!    shorten the step until the mean KL(q_new || q_old) over the contexts is within
//!    `expert_kl_bound` (the paper's trust region);
//! 3. set each context's component targets q(o|c_i) proportional to
//!    q_old(o|c_i) exp(E_{q(w|c_i,o)}[phi + ln q_old(w|c_i,o) - ln q(w|c_i,o)]) (the paper's
//!    closed-form gating update), tempered until their mean KL to the old gating is within
//!    `gating_kl_bound`, and fit the softmax gating to them by the weighted softmax
//!    regression of EM.
//!
//! It starts from EM's maximum-likelihood mixture after a few iterations (the M-projection's
//! neighbourhood), so EIM and EM share their start.

use candle_core::{D, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use faer::Mat;
use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::net::{
    Mlp, Nn, NnResult, Observer, Progress, Standardiser, flat, index, rng, sizes, tensor,
};
use super::params::EimValidParams;
use crate::data::SampleSet;
use crate::em;
use crate::error::TrainError;
use crate::linalg::design;
use crate::model::{Expert, GatingModel, MixtureModel};
use crate::params::EmParams;

/// EM iterations of the start.
pub const START_ITERATIONS: usize = 10;

/// One EIM iteration's diagnostics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EimIteration {
    /// The discriminator's mean logistic loss after its epochs.
    pub discriminator_loss: f64,
    /// Mean phi over model samples: an estimate of -KL(q || p), the I-projection objective.
    pub model_phi: f64,
    /// Mean phi over the data: an estimate of KL(p || q).
    pub data_phi: f64,
}

/// A fitted EIM model with its trace.
#[derive(Debug, Clone)]
pub struct EimFit {
    /// The mixture (softmax gating), ready to save in a model file.
    pub model: MixtureModel,
    /// One entry per iteration.
    pub trace: Vec<EimIteration>,
    /// Wall-clock seconds, start included.
    pub seconds: f64,
}

/// The mixture in standardised units: A_o ((C + 1) x W), L_o (W x W, lower), G (K x (C + 1)).
struct Mixture {
    matrices: Vec<Mat<f64>>,
    cholesky: Vec<Mat<f64>>,
    gating: Mat<f64>,
}

fn standardise(m: &MixtureModel, cs: &Standardiser, ws: &Standardiser) -> Mixture {
    let (c, w) = (m.context_dim, m.output_dim);
    let matrices = m
        .experts
        .iter()
        .map(|e| {
            Mat::from_fn(c + 1, w, |k, j| {
                if k < c {
                    e.matrix[(k, j)] * cs.scale[k] / ws.scale[j]
                } else {
                    let shift: f64 = (0..c).map(|q| e.matrix[(q, j)] * cs.mean[q]).sum();
                    (e.matrix[(c, j)] + shift - ws.mean[j]) / ws.scale[j]
                }
            })
        })
        .collect();
    let cholesky = m
        .experts
        .iter()
        .map(|e| match &e.covariance_cholesky {
            Some(l) => Mat::from_fn(w, w, |i, j| l[(i, j)] / ws.scale[i]),
            None => Mat::identity(w, w),
        })
        .collect();
    let gating = match &m.gating {
        GatingModel::Softmax { weights } => Mat::from_fn(weights.nrows(), c + 1, |o, k| {
            if k < c {
                weights[(o, k)] * cs.scale[k]
            } else {
                weights[(o, c)] + (0..c).map(|q| weights[(o, q)] * cs.mean[q]).sum::<f64>()
            }
        }),
        GatingModel::Context { .. } => Mat::zeros(m.experts.len(), c + 1),
    };
    Mixture { matrices, cholesky, gating }
}

fn to_data_units(
    mix: &Mixture,
    cs: &Standardiser,
    ws: &Standardiser,
    template: &MixtureModel,
    store_covariance: bool,
) -> MixtureModel {
    let (c, w) = (template.context_dim, template.output_dim);
    let experts = mix
        .matrices
        .iter()
        .zip(&mix.cholesky)
        .map(|(a, l)| {
            let matrix = Mat::from_fn(c + 1, w, |k, j| {
                if k < c {
                    ws.scale[j] * a[(k, j)] / cs.scale[k]
                } else {
                    let shift: f64 = (0..c).map(|q| a[(q, j)] * cs.mean[q] / cs.scale[q]).sum();
                    ws.mean[j] + ws.scale[j] * (a[(c, j)] - shift)
                }
            });
            let chol = Mat::from_fn(w, w, |i, j| ws.scale[i] * l[(i, j)]);
            let e = Expert::new(matrix, Some(chol));
            if store_covariance { e } else { Expert { covariance_cholesky: None, ..e } }
        })
        .collect();
    let g = &mix.gating;
    let weights = Mat::from_fn(g.nrows(), c + 1, |o, k| {
        if k < c {
            g[(o, k)] / cs.scale[k]
        } else {
            g[(o, c)] - (0..c).map(|q| g[(o, q)] * cs.mean[q] / cs.scale[q]).sum::<f64>()
        }
    });
    MixtureModel { gating: GatingModel::Softmax { weights }, experts, ..template.clone() }
}

/// Row-major values of a matrix.
fn values(m: &Mat<f64>) -> Vec<f64> {
    crate::predict::row_major(m)
}

/// Inverse of a lower-triangular matrix (forward substitution, column by column).
fn lower_inverse(l: &Mat<f64>) -> Mat<f64> {
    let n = l.nrows();
    let mut inv = Mat::<f64>::zeros(n, n);
    for col in 0..n {
        for i in col..n {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in col..i {
                s -= l[(i, k)] * inv[(k, col)];
            }
            inv[(i, col)] = s / l[(i, i)];
        }
    }
    inv
}

/// ln softmax of every row of G X^T: N x K, row-major.
fn log_gating(g: &Mat<f64>, x: &Mat<f64>) -> Vec<f64> {
    let (n, p, k) = (x.nrows(), x.ncols(), g.nrows());
    let mut out = vec![0.0; n * k];
    for i in 0..n {
        let row = &mut out[i * k..(i + 1) * k];
        for (o, v) in row.iter_mut().enumerate() {
            *v = (0..p).map(|j| g[(o, j)] * x[(i, j)]).sum();
        }
        let z = crate::log_sum_exp(row);
        for v in row.iter_mut() {
            *v -= z;
        }
    }
    out
}

/// Mean over the contexts (weighted by `weights`) of KL(N(A^T x, L L^T) || N(A0^T x, L0 L0^T)).
fn mean_kl(
    a: &Mat<f64>,
    l: &Mat<f64>,
    a0: &Mat<f64>,
    l0_inv: &Mat<f64>,
    l0: &Mat<f64>,
    x: &Mat<f64>,
    weights: &[f64],
) -> f64 {
    let w = l.nrows();
    let m = l0_inv * l;
    let trace = m.squared_norm_l2();
    let log_det: f64 = (0..w).map(|j| (l0[(j, j)] / l[(j, j)]).ln()).sum::<f64>() * 2.0;
    let d = a - a0;
    let (mut quad, mut total) = (0.0, 0.0);
    let mut delta = vec![0.0; w];
    for (i, &g) in weights.iter().enumerate() {
        if g < 1e-12 {
            continue;
        }
        for (j, v) in delta.iter_mut().enumerate() {
            *v = (0..x.ncols()).map(|q| d[(q, j)] * x[(i, q)]).sum();
        }
        let mut norm = 0.0;
        for r in 0..w {
            let y: f64 = (0..=r).map(|q| l0_inv[(r, q)] * delta[q]).sum();
            norm += y * y;
        }
        quad += g * norm;
        total += g;
    }
    0.5 * (trace + quad / total.max(1e-300) - w as f64 + log_det)
}

/// Logistic loss of logits `d` against label 1 (`positive`) or 0: softplus(-d) or softplus(d).
fn softplus_mean(d: &Tensor, positive: bool) -> NnResult<Tensor> {
    let x = if positive { d.neg().nn()? } else { d.clone() };
    // softplus(x) = max(x, 0) + ln(1 + e^-|x|), stable for any x.
    let tail = x.abs().nn()?.neg().nn()?.exp().nn()?.affine(1.0, 1.0).nn()?.log().nn()?;
    (x.relu().nn()? + tail).nn()?.mean_all().nn()
}

/// Fits EIM to `data`.
///
/// # Errors
///
/// [`TrainError::Infeasible`] when the data cannot support the start's K components, or a
/// step diverges.
pub fn fit(data: &SampleSet, params: &EimValidParams) -> Result<EimFit, TrainError> {
    fit_observed(data, params, &|_| {})
}

/// [`fit`], telling `observe` after every iteration.
///
/// # Errors
///
/// As [`fit`].
pub fn fit_observed(
    data: &SampleSet,
    params: &EimValidParams,
    observe: Observer<'_>,
) -> Result<EimFit, TrainError> {
    let started = std::time::Instant::now();
    let p = params.get();
    super::require_samples(data, 0.0)?;
    let (n, c, w, k) = (data.len(), data.context_dim(), data.sample_dim(), p.n_components);
    let start = EmParams::new(k)
        .seed(p.net.seed)
        .init(crate::Init::KMeansPlusPlus)
        .n_init(1)
        .max_iter(START_ITERATIONS)
        .reg_covar(p.reg_covar)
        .gating_l2(p.gating_l2)
        .check()?;
    let template = em::fit(data, &start)?.model;
    let cs = Standardiser::fit(&data.contexts);
    let ws = Standardiser::fit(&data.samples);
    let mut mix = standardise(&template, &cs, &ws);
    let mut rng = rng(p.net.seed.wrapping_add(1));
    let cstd = cs.apply(&data.contexts);
    let wstd = ws.apply(&data.samples);
    let x = design(Mat::from_fn(n, c, |i, j| cstd[i * c + j]).as_ref());
    let s = p.samples_per_context;
    let ns = n * s;
    // The contexts repeated once per model sample, and their design rows.
    let rep: Vec<usize> = (0..ns).map(|r| r % n).collect();
    let x_rep = tensor(
        rep.iter().flat_map(|&i| (0..=c).map(move |j| (i, j))).map(|(i, j)| x[(i, j)]).collect(),
        ns,
        c + 1,
    )?;
    let c_rep = x_rep.narrow(1, 0, c).nn()?.contiguous().nn()?;
    let data_in = tensor(
        (0..n)
            .flat_map(|i| {
                (0..c)
                    .map(|j| cstd[i * c + j])
                    .chain((0..w).map(|j| wstd[i * w + j]))
                    .collect::<Vec<_>>()
            })
            .collect(),
        n,
        c + w,
    )?;
    let disc = Mlp::new(&sizes(c + w, &p.net.hidden, 1), 1.0, &mut rng)?;
    let mut disc_opt = AdamW::new(
        disc.vars(),
        ParamsAdamW {
            lr: p.net.learning_rate,
            weight_decay: p.net.weight_decay,
            ..ParamsAdamW::default()
        },
    )
    .nn()?;
    let mut trace = Vec::with_capacity(p.iterations);
    let strict_lower =
        tensor((0..w * w).map(|q| if q / w > q % w { 1.0 } else { 0.0 }).collect(), w, w)?;
    let eye = tensor((0..w * w).map(|q| if q / w == q % w { 1.0 } else { 0.0 }).collect(), w, w)?;
    let normal = |rng: &mut ChaCha8Rng, len: usize| -> Vec<f64> {
        (0..len).map(|_| rng.sample::<f64, _>(StandardNormal)).collect()
    };
    for iteration in 1..=p.iterations {
        let log_g = log_gating(&mix.gating, &x);
        // 1. Model samples at the training contexts, then the discriminator.
        let mut model_in = Vec::with_capacity(ns * (c + w));
        for r in 0..ns {
            let i = rep[r];
            let row = &log_g[i * k..(i + 1) * k];
            let gating: Vec<f64> = row.iter().map(|l| l.exp()).collect();
            let o =
                mlcur_core::inference::pick(&gating, rng.random::<f64>(), mlcur_core::argmax(row));
            let eps = normal(&mut rng, w);
            model_in.extend((0..c).map(|j| cstd[i * c + j]));
            for j in 0..w {
                let mean: f64 = (0..=c).map(|q| x[(i, q)] * mix.matrices[o][(q, j)]).sum();
                let noise: f64 = (0..=j).map(|q| mix.cholesky[o][(j, q)] * eps[q]).sum();
                model_in.push(mean + noise);
            }
        }
        let model_in = tensor(model_in, ns, c + w)?;
        let batch = p.net.batch_size.max(1);
        let mut disc_loss = 0.0;
        for _ in 0..p.discriminator_epochs {
            let mut real: Vec<usize> = (0..n).collect();
            let mut fake: Vec<usize> = (0..ns).collect();
            rand::seq::SliceRandom::shuffle(real.as_mut_slice(), &mut rng);
            rand::seq::SliceRandom::shuffle(fake.as_mut_slice(), &mut rng);
            let steps = n.div_ceil(batch);
            let fake_batch = ns.div_ceil(steps);
            for b in 0..steps {
                let r = &real[b * batch..((b + 1) * batch).min(n)];
                let f = &fake[(b * fake_batch).min(ns)..((b + 1) * fake_batch).min(ns)];
                if f.is_empty() {
                    continue;
                }
                let dr = disc.forward(&data_in.index_select(&index(r)?, 0).nn()?)?;
                let df = disc.forward(&model_in.index_select(&index(f)?, 0).nn()?)?;
                let loss = (softplus_mean(&dr, true)? + softplus_mean(&df, false)?).nn()?;
                disc_loss = loss.to_scalar::<f64>().nn()?;
                disc_opt.backward_step(&loss).nn()?;
            }
        }
        let data_phi = flat(&disc.forward(&data_in)?)?.iter().sum::<f64>() / n as f64;
        // 2. The experts: reparameterised samples through the discriminator.
        let a_old: Vec<f64> = mix.matrices.iter().flat_map(values).collect();
        let l_old_inv_t: Vec<f64> = mix
            .cholesky
            .iter()
            .flat_map(|l| values(&lower_inverse(l).transpose().to_owned()))
            .collect();
        let half_log_det_old: Vec<f64> =
            mix.cholesky.iter().map(|l| (0..w).map(|j| l[(j, j)].ln()).sum()).collect();
        let a_old_t = Tensor::from_vec(a_old.clone(), (k, c + 1, w), &super::net::DEVICE).nn()?;
        let linv_t = Tensor::from_vec(l_old_inv_t, (k, w, w), &super::net::DEVICE).nn()?;
        let hld_old = Tensor::from_vec(half_log_det_old, (k, 1), &super::net::DEVICE).nn()?;
        let a = Var::from_tensor(&a_old_t).nn()?;
        let lower: Vec<f64> = mix.cholesky.iter().flat_map(values).collect();
        let m = Var::from_tensor(&Tensor::from_vec(lower, (k, w, w), &super::net::DEVICE).nn()?)
            .nn()?;
        let d0: Vec<f64> = mix
            .cholesky
            .iter()
            .flat_map(|l| (0..w).map(move |j| l[(j, j)].max(1e-12).ln()))
            .collect();
        let d =
            Var::from_tensor(&Tensor::from_vec(d0, (k, w, 1), &super::net::DEVICE).nn()?).nn()?;
        let mut opt = AdamW::new(
            vec![a.clone(), m.clone(), d.clone()],
            ParamsAdamW { lr: p.expert_learning_rate, weight_decay: 0.0, ..ParamsAdamW::default() },
        )
        .nn()?;
        // q_old(o|c_i) per sample row, K x NS: each expert weighs the contexts it serves.
        let g_rows: Vec<f64> = (0..k)
            .flat_map(|o| rep.iter().map(move |&i| (i, o)))
            .map(|(i, o)| log_g[i * k + o].exp())
            .collect();
        let g_sum: Vec<f64> =
            (0..k).map(|o| g_rows[o * ns..(o + 1) * ns].iter().sum::<f64>().max(1e-300)).collect();
        let weights = Tensor::from_vec(
            (0..k * ns).map(|q| g_rows[q] / g_sum[q / ns]).collect::<Vec<_>>(),
            (k, ns),
            &super::net::DEVICE,
        )
        .nn()?;
        let xb = x_rep.unsqueeze(0).nn()?.broadcast_as((k, ns, c + 1)).nn()?.contiguous().nn()?;
        let cb = c_rep.unsqueeze(0).nn()?.broadcast_as((k, ns, c)).nn()?.contiguous().nn()?;
        let mean_old = xb.matmul(&a_old_t).nn()?;
        // ln q_old(w|c,o) + its terms for samples `wt` (K x NS x W), K x NS.
        let log_old = |wt: &Tensor| -> NnResult<Tensor> {
            let z = (wt - &mean_old).nn()?.matmul(&linv_t).nn()?;
            let quad = z.sqr().nn()?.sum(D::Minus1).nn()?;
            (quad * -0.5).nn()?.broadcast_sub(&hld_old).nn()
        };
        let phi_of = |wt: &Tensor| -> NnResult<Tensor> {
            let inp = Tensor::cat(&[&cb, wt], 2).nn()?.reshape((k * ns, c + w)).nn()?;
            disc.forward(&inp)?.reshape((k, ns)).nn()
        };
        let cholesky_of = || -> NnResult<Tensor> {
            let diag = d.as_tensor().exp().nn()?.broadcast_mul(&eye).nn()?;
            (m.as_tensor().broadcast_mul(&strict_lower).nn()? + diag).nn()
        };
        for _ in 0..p.expert_steps {
            let eps =
                Tensor::from_vec(normal(&mut rng, k * ns * w), (k, ns, w), &super::net::DEVICE)
                    .nn()?;
            let l = cholesky_of()?;
            let wt = (xb.matmul(a.as_tensor()).nn()?
                + eps.matmul(&l.transpose(1, 2).nn()?.contiguous().nn()?).nn()?)
            .nn()?;
            let inner = (phi_of(&wt)? + log_old(&wt)?).nn()?;
            let expected = (inner * &weights).nn()?.sum_all().nn()?;
            let entropy = d.as_tensor().sum_all().nn()?;
            let loss = (expected + entropy).nn()?.neg().nn()?;
            let v = loss.to_scalar::<f64>().nn()?;
            if !v.is_finite() {
                return Err(TrainError::Infeasible(
                    "EIM's expert update diverged: lower the expert step size".into(),
                ));
            }
            opt.backward_step(&loss).nn()?;
        }
        // The new experts, the step shortened until it keeps inside the trust region.
        let a_new = flat(a.as_tensor())?;
        let l_new = flat(&cholesky_of()?)?;
        let g_weights: Vec<Vec<f64>> =
            (0..k).map(|o| (0..n).map(|i| log_g[i * k + o].exp()).collect()).collect();
        for o in 0..k {
            let a_step = Mat::from_fn(c + 1, w, |q, j| a_new[(o * (c + 1) + q) * w + j]);
            let l_step = Mat::from_fn(w, w, |i, j| {
                let v = l_new[(o * w + i) * w + j];
                if i == j { (v * v + p.reg_covar).sqrt() } else { v }
            });
            let (a0, l0) = (mix.matrices[o].clone(), mix.cholesky[o].clone());
            let l0_inv = lower_inverse(&l0);
            let mut t = 1.0;
            loop {
                let a_t =
                    Mat::from_fn(c + 1, w, |q, j| a0[(q, j)] + t * (a_step[(q, j)] - a0[(q, j)]));
                // Off-diagonals linearly, the diagonal geometrically: positive all the way.
                let l_t = Mat::from_fn(w, w, |i, j| {
                    if i == j {
                        l0[(i, i)] * (l_step[(i, i)] / l0[(i, i)]).powf(t)
                    } else {
                        l0[(i, j)] + t * (l_step[(i, j)] - l0[(i, j)])
                    }
                });
                let kl = mean_kl(&a_t, &l_t, &a0, &l0_inv, &l0, &x, &g_weights[o]);
                if kl <= p.expert_kl_bound || t < 1e-3 {
                    if kl <= p.expert_kl_bound {
                        mix.matrices[o] = a_t;
                        mix.cholesky[o] = l_t;
                    }
                    break;
                }
                t *= 0.5;
            }
        }
        // The gating's samples come from the experts as accepted.
        let dev = &super::net::DEVICE;
        let accepted: Vec<f64> = mix.matrices.iter().flat_map(values).collect();
        a.set(&Tensor::from_vec(accepted, (k, c + 1, w), dev).nn()?).nn()?;
        let lower: Vec<f64> = mix.cholesky.iter().flat_map(values).collect();
        m.set(&Tensor::from_vec(lower, (k, w, w), dev).nn()?).nn()?;
        let diag: Vec<f64> =
            mix.cholesky.iter().flat_map(|l| (0..w).map(move |j| l[(j, j)].ln())).collect();
        d.set(&Tensor::from_vec(diag, (k, w, 1), dev).nn()?).nn()?;
        // 3. The gating: closed-form targets, projected on the softmax.
        let eps =
            Tensor::from_vec(normal(&mut rng, k * ns * w), (k, ns, w), &super::net::DEVICE).nn()?;
        let l = cholesky_of()?;
        let wt = (xb.matmul(a.as_tensor()).nn()?
            + eps.matmul(&l.transpose(1, 2).nn()?.contiguous().nn()?).nn()?)
        .nn()?;
        let half_log_det_new: Vec<f64> =
            mix.cholesky.iter().map(|l| (0..w).map(|j| l[(j, j)].ln()).sum()).collect();
        let log_new = {
            let quad_new = eps.sqr().nn()?.sum(D::Minus1).nn()?;
            let hld = Tensor::from_vec(half_log_det_new, (k, 1), &super::net::DEVICE).nn()?;
            (quad_new * -0.5).nn()?.broadcast_sub(&hld).nn()?
        };
        let phi = phi_of(&wt)?;
        let gain = flat(&((&phi + log_old(&wt)?).nn()? - log_new).nn()?)?;
        let phi_v = flat(&phi)?;
        let mut model_phi = 0.0;
        let mut targets = vec![vec![0.0; n]; k];
        let mut per = vec![0.0; k * n];
        for o in 0..k {
            for r in 0..ns {
                per[o * n + rep[r]] += gain[o * ns + r] / s as f64;
                model_phi += log_g[rep[r] * k + o].exp() * phi_v[o * ns + r] / ns as f64;
            }
        }
        // The closed-form update, tempered by eta in [0, 1] until the mean KL to the old gating
        // is within its bound.
        let tempered = |eta: f64, targets: &mut [Vec<f64>]| -> f64 {
            let mut kl = 0.0;
            for i in 0..n {
                let logits: Vec<f64> = (0..k)
                    .map(|o| log_g[i * k + o] + eta * per[o * n + i].clamp(-50.0, 50.0))
                    .collect();
                let z = crate::log_sum_exp(&logits);
                for o in 0..k {
                    let lq = logits[o] - z;
                    targets[o][i] = lq.exp();
                    kl += targets[o][i] * (lq - log_g[i * k + o]);
                }
            }
            kl / n as f64
        };
        if tempered(1.0, &mut targets) > p.gating_kl_bound {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if tempered(mid, &mut targets) > p.gating_kl_bound { hi = mid } else { lo = mid }
            }
            tempered(lo, &mut targets);
        }
        let start_g: Vec<f64> = values(&mix.gating);
        let g = em::fit_gating(&x, &targets, p.gating_l2, start_g);
        mix.gating = Mat::from_fn(k, c + 1, |o, j| g[o * (c + 1) + j]);
        trace.push(EimIteration { discriminator_loss: disc_loss, model_phi, data_phi });
        observe(Progress::Iteration { iteration, iterations: p.iterations, model_phi });
    }
    let model = to_data_units(&mix, &cs, &ws, &template, true);
    Ok(EimFit { model, trace, seconds: started.elapsed().as_secs_f64() })
}
