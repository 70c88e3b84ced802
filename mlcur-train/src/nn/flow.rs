//! A conditional normalising flow over the standardised samples: z = f(x; c) with
//! z ~ N(0, I), L coupling layers in the manner of RealNVP (Dinh et al. 2017). Coupling l
//! keeps the values m_l (every other index, alternating with l) and maps each other value by
//! a strictly increasing function whose parameters an MLP computes from the kept values and
//! the context:
//!
//!   z_b = e + a x_b + sum_m b_m tanh(c_m (x_b - d_m)),   a, b_m, c_m > 0.
//!
//! Without the tanh terms this is RealNVP's affine coupling; with them one coupling can fold
//! density into several modes, which a single output value needs (affine couplings of one
//! value compose to a Gaussian). The density is exact,
//!
//!   ln p(x|c) = ln N(f(x; c); 0, I) + sum_l sum_b ln f_l'(x_b),
//!
//! so it trains by maximum likelihood; sampling inverts the couplings (each is monotone, so
//! bisection finds x_b to the last bit) on a normal draw, and the mode is the image of the
//! base mean, f^-1(0; c).

use candle_core::{D, Tensor};
use faer::Mat;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use super::domain::Domain;
use super::net::{
    Mlp, Nn, NnResult, Observer, TrainingReport, flat, index, rng, sizes, split, tensor, train,
};
use super::params::FlowValidParams;
use crate::data::SampleSet;
use crate::error::TrainError;
use crate::predict::{Choice, Predictions};

/// Bound of the log of every positive parameter (a, b_m, c_m): exp(S_MAX tanh(raw / S_MAX))
/// keeps each coupling invertible and finite early in training.
const S_MAX: f64 = 3.0;
/// tanh terms per mapped value.
pub const TERMS: usize = 4;
/// Conditioner outputs per value: a, e, then b, c and d of every term.
const PER_VALUE: usize = 2 + 3 * TERMS;
/// Bisection steps of the inverse: enough to halve any f64 bracket down to adjacent values.
const BISECTIONS: usize = 200;

/// A trained conditional flow.
#[derive(Debug)]
pub struct Flow {
    /// What it maps from and to.
    pub domain: Domain,
    /// Hidden layer widths of every conditioner.
    pub hidden: Vec<usize>,
    /// One conditioner per coupling, in the density direction (x to z).
    pub(crate) couplings: Vec<Mlp>,
}

/// A fitted flow with its training report.
#[derive(Debug)]
pub struct FlowFit {
    /// The model.
    pub model: Flow,
    /// How training went.
    pub report: TrainingReport,
}

/// A coupling's parameters for B rows: a, e (B x W), b, c, d (B x TERMS x W).
struct Coupling {
    a: Tensor,
    e: Tensor,
    b: Tensor,
    c: Tensor,
    d: Tensor,
}

/// exp(S_MAX tanh((raw + shift) / S_MAX)).
fn positive(raw: &Tensor, shift: f64) -> NnResult<Tensor> {
    (raw.affine(1.0 / S_MAX, shift / S_MAX).nn()?.tanh().nn()? * S_MAX).nn()?.exp().nn()
}

/// The conditioner's outputs per value (a, e, b, c, d) of one layer.
pub(crate) fn conditioner_outputs(w: usize) -> usize {
    w * PER_VALUE
}

impl Flow {
    /// Coupling layers.
    pub fn couplings(&self) -> usize {
        self.couplings.len()
    }
}

/// Whether coupling `l` keeps value `j` of `w`: every other value, alternating with `l`; a
/// single value is mapped by every coupling (conditioned on the context alone).
fn keeps(w: usize, l: usize, j: usize) -> bool {
    w > 1 && (j + l).is_multiple_of(2)
}

impl Flow {
    /// 1 on the values coupling `l` keeps, 0 on those it maps; 1 x W.
    fn mask(&self, l: usize) -> NnResult<Tensor> {
        let w = self.domain.output_dim;
        tensor((0..w).map(|j| if keeps(w, l, j) { 1.0 } else { 0.0 }).collect(), 1, w)
    }

    /// Coupling `l`'s parameters from the kept values `kept` (B x W, zero where mapped) and
    /// the contexts `c`.
    fn coupling(&self, l: usize, kept: &Tensor, c: &Tensor) -> NnResult<Coupling> {
        let w = self.domain.output_dim;
        let out = self.couplings[l].forward(&Tensor::cat(&[kept, c], 1).nn()?)?;
        let rows = out.dim(0).nn()?;
        let part = |at: usize, len: usize| out.narrow(1, at * w, len * w);
        let terms = |at: usize| -> NnResult<Tensor> {
            part(at, TERMS).nn()?.reshape((rows, TERMS, w)).nn()
        };
        // The terms' centres start spread over [-2, 2] (standardised units), where most data
        // lies: a term far from every value gets almost no gradient.
        let spread: Vec<f64> = (0..TERMS)
            .flat_map(|m| {
                let at = if TERMS > 1 { -2.0 + 4.0 * m as f64 / (TERMS - 1) as f64 } else { 0.0 };
                std::iter::repeat_n(at, w)
            })
            .collect();
        let offsets = Tensor::from_vec(spread, (1, TERMS, w), &super::net::DEVICE).nn()?;
        Ok(Coupling {
            a: positive(&part(0, 1).nn()?, 0.0)?,
            e: part(1, 1).nn()?,
            b: positive(&terms(2)?, -2.0)?,
            c: positive(&terms(2 + TERMS)?, 0.0)?,
            d: terms(2 + 2 * TERMS)?.broadcast_add(&offsets).nn()?,
        })
    }

    /// Mean negative log-likelihood of standardised `x` (B x W) given contexts `c`.
    fn loss(&self, x: &Tensor, c: &Tensor) -> NnResult<Tensor> {
        self.log_density(x, c)?.mean_all().nn()?.neg().nn()
    }

    /// ln p(x|c) of every row, standardised units (B).
    fn log_density(&self, x: &Tensor, c: &Tensor) -> NnResult<Tensor> {
        let w = self.domain.output_dim as f64;
        let mut z = x.clone();
        let mut log_det: Option<Tensor> = None;
        for l in 0..self.couplings.len() {
            let m = self.mask(l)?;
            let free = m.affine(-1.0, 1.0).nn()?;
            let kept = z.broadcast_mul(&m).nn()?;
            let p = self.coupling(l, &kept, c)?;
            let u = (z.unsqueeze(1).nn()?.broadcast_sub(&p.d).nn()? * &p.c).nn()?;
            let th = u.tanh().nn()?;
            let f = ((&p.e + (&p.a * &z).nn()?).nn()? + (&p.b * &th).nn()?.sum(1).nn()?).nn()?;
            let slope = th.sqr().nn()?.affine(-1.0, 1.0).nn()?;
            let df = (&p.a + ((&p.b * &p.c).nn()? * slope).nn()?.sum(1).nn()?).nn()?;
            z = (kept + f.broadcast_mul(&free).nn()?).nn()?;
            let ld = df.log().nn()?.broadcast_mul(&free).nn()?.sum(D::Minus1).nn()?;
            log_det = Some(match log_det {
                Some(a) => (a + ld).nn()?,
                None => ld,
            });
        }
        let base = (z.sqr().nn()?.sum(D::Minus1).nn()? * -0.5)
            .nn()?
            .affine(1.0, -0.5 * w * (2.0 * std::f64::consts::PI).ln())
            .nn()?;
        match log_det {
            Some(ld) => (base + ld).nn(),
            None => Ok(base),
        }
    }

    /// f^-1(z; c) for standardised base values `z` (B x W, row-major).
    fn generate(&self, mut x: Vec<f64>, rows: usize, c: &Tensor) -> NnResult<Vec<f64>> {
        let w = self.domain.output_dim;
        for l in (0..self.couplings.len()).rev() {
            let kept: Vec<f64> = x
                .iter()
                .enumerate()
                .map(|(q, v)| if keeps(w, l, q % w) { *v } else { 0.0 })
                .collect();
            let p = self.coupling(l, &tensor(kept, rows, w)?, c)?;
            let (a, e, b, cc, d) =
                (flat(&p.a)?, flat(&p.e)?, flat(&p.b)?, flat(&p.c)?, flat(&p.d)?);
            for i in 0..rows {
                for j in (0..w).filter(|&j| !keeps(w, l, j)) {
                    let at = i * w + j;
                    let term = |m: usize| (i * TERMS + m) * w + j;
                    let f = |v: f64| {
                        e[at]
                            + a[at] * v
                            + (0..TERMS)
                                .map(|m| b[term(m)] * (cc[term(m)] * (v - d[term(m)])).tanh())
                                .sum::<f64>()
                    };
                    let reach: f64 = (0..TERMS).map(|m| b[term(m)]).sum();
                    let target = x[at];
                    let (mut lo, mut hi) =
                        ((target - e[at] - reach) / a[at], (target - e[at] + reach) / a[at]);
                    for _ in 0..BISECTIONS {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if f(mid) < target { lo = mid } else { hi = mid }
                    }
                    x[at] = 0.5 * (lo + hi);
                }
            }
        }
        Ok(x)
    }

    /// ln p(w_i|c_i) of every sample of `data`, in its own units.
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] for data of the wrong shape.
    pub fn log_likelihoods(&self, data: &SampleSet) -> NnResult<Vec<f64>> {
        let c = self.domain.contexts_tensor(&data.contexts)?;
        let (_, x) = self.domain.check_samples(data)?;
        let shift = self.domain.samples.log_scale();
        Ok(flat(&self.log_density(&x, &c)?)?.into_iter().map(|v| v - shift).collect())
    }

    /// One prediction per row of `contexts`: g(0; c) (the mode) or g(z; c) for a normal draw
    /// z (a sample). The component is always 0 and the gating 1: a flow has no components.
    ///
    /// # Errors
    ///
    /// [`TrainError::Shape`] for contexts of the wrong width or with a non-finite value;
    /// [`TrainError::Infeasible`] for the highest-peak rule, which needs components.
    pub fn predict_all(&self, contexts: &Mat<f64>, choice: Choice) -> NnResult<Predictions> {
        let (n, w) = (contexts.nrows(), self.domain.output_dim);
        let c = self.domain.contexts_tensor(contexts)?;
        let z = match choice {
            Choice::Mode => vec![0.0; n * w],
            Choice::Peak => {
                return Err(TrainError::Infeasible(
                    "the highest-peak rule picks among components, and a flow has none: predict \
                     its mode (the image of the base mean) or sample it"
                        .into(),
                ));
            }
            Choice::Sample { seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                (0..n * w)
                    .map(|_| rand::RngExt::sample(&mut rng, rand_distr::StandardNormal))
                    .collect()
            }
        };
        let x = self.generate(z, n, &c)?;
        let mut weights = Mat::zeros(n, w);
        let mut row = vec![0.0; w];
        for i in 0..n {
            row.copy_from_slice(&x[i * w..(i + 1) * w]);
            self.domain.samples.invert(&mut row);
            for (j, v) in row.iter().enumerate() {
                weights[(i, j)] = *v;
            }
        }
        Ok(Predictions { component: vec![0; n], gating: Mat::from_fn(n, 1, |_, _| 1.0), weights })
    }
}

/// Fits a conditional flow to `data`.
///
/// # Errors
///
/// [`TrainError::Infeasible`] when the data has too few samples to hold some out, or training
/// diverges.
pub fn fit(data: &SampleSet, params: &FlowValidParams) -> NnResult<FlowFit> {
    fit_observed(data, params, &|_| {})
}

/// [`fit`], telling `observe` after every epoch.
///
/// # Errors
///
/// As [`fit`].
pub fn fit_observed(
    data: &SampleSet,
    params: &FlowValidParams,
    observe: Observer<'_>,
) -> NnResult<FlowFit> {
    let p = params.get();
    super::require_samples(data, p.net.validation)?;
    let domain = Domain::of(data);
    let mut rng = rng(p.net.seed);
    let (c, w) = (domain.context_dim, domain.output_dim);
    let shape = sizes(w + c, &p.net.hidden, conditioner_outputs(w));
    // Last layers at zero: every coupling starts at its bias, a near-identity map.
    let couplings =
        (0..p.couplings).map(|_| Mlp::new(&shape, 0.0, &mut rng)).collect::<NnResult<Vec<_>>>()?;
    let model = Flow { domain, hidden: p.net.hidden.clone(), couplings };
    let (contexts, x) = model.domain.tensors(data)?;
    let (train_rows, valid) = split(data.len(), p.net.validation, &mut rng);
    let vars: Vec<_> = model.couplings.iter().flat_map(Mlp::vars).collect();
    let report = train(
        &p.net,
        &vars,
        &train_rows,
        &valid,
        &mut rng,
        |rows| {
            let idx = index(rows)?;
            model.loss(&x.index_select(&idx, 0).nn()?, &contexts.index_select(&idx, 0).nn()?)
        },
        observe,
    )?;
    Ok(FlowFit { model, report })
}
