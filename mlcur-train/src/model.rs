//! The trainer's model: run-time sizes, f64, heap. It is written and read through `mlcur-core`'s
//! encoder and reader, so the file format has one definition, and it predicts through
//! `mlcur-core`'s inference over slices ([`mlcur_core::inference`]), so the mixture's inference
//! has one definition too.

use std::path::Path;

use faer::Mat;
use mlcur_core::{Dims, Field, Gating, ModelKind, ModelSource, ScalarType, Slot, inference};

use crate::error::TrainError;
use crate::fastexp::log_sum_exp;
use crate::linalg::{design, gaussian_log_density_rows, half_log_det, residuals};
use crate::prepared::{Prepared, column_major};

/// How a model computes p(o|c).
#[derive(Debug, Clone, PartialEq)]
pub enum GatingModel {
    /// ML-Cur: a Gaussian p(c|o) per component and a prior p(o).
    Context {
        /// p(o).
        prior: Vec<f64>,
        /// Means of p(c|o) (K of them, C each).
        means: Vec<Vec<f64>>,
        /// Lower Cholesky factors L of the precisions (precision = L L^T).
        precision_cholesky: Vec<Mat<f64>>,
    },
    /// Standard mixture of experts: p(o|c) = softmax(G [c; 1]); G is K x (C + 1).
    Softmax {
        /// Gating weights, one row per component (slopes, then bias).
        weights: Mat<f64>,
    },
}

/// A linear-Gaussian expert p(w|c) = N(A^T [c; 1], S).
#[derive(Debug, Clone, PartialEq)]
pub struct Expert {
    /// A, (C + 1) x W: row i < C holds the slopes of context entry i, row C the bias.
    pub matrix: Mat<f64>,
    /// Lower Cholesky factor of S (W x W), if stored.
    pub covariance_cholesky: Option<Mat<f64>>,
    /// 1/2 ln |S|, if known: it outlives a dropped covariance (a firmware file keeps this one
    /// number per component), so the highest-peak rule still works there.
    pub half_log_det: Option<f64>,
}

impl Expert {
    /// An expert with its covariance factor (if any) and the log-determinant that follows.
    pub fn new(matrix: Mat<f64>, covariance_cholesky: Option<Mat<f64>>) -> Self {
        let half_log_det = covariance_cholesky.as_ref().map(|l| half_log_det(l.as_ref()));
        Expert { matrix, covariance_cholesky, half_log_det }
    }
}

/// ProMP settings of a model over ProMP weights.
#[derive(Debug, Clone, PartialEq)]
pub struct ProMpSettings {
    /// Number of joints D.
    pub joints: usize,
    /// Basis centres (B of them).
    pub centres: Vec<f64>,
    /// Basis width h (variance in phase units).
    pub width: f64,
    /// Demonstration duration in seconds, if known.
    pub duration: Option<f64>,
}

impl ProMpSettings {
    /// Checks the settings as a model file of `scalar` would hold them (the decoder's rules,
    /// derived quantities included), so a basis or duration the file could not hold fails
    /// before a fit rather than after it.
    ///
    /// # Errors
    ///
    /// [`TrainError::Encode`] when a value is not finite, or not representable in `scalar`.
    pub fn check(&self, scalar: ScalarType) -> Result<(), TrainError> {
        let result = match scalar {
            ScalarType::F32 => {
                let centres: Vec<f32> = self.centres.iter().map(|&c| c as f32).collect();
                mlcur_core::promp::check_playback(
                    &centres,
                    self.width as f32,
                    self.duration.map(|d| d as f32),
                )
            }
            _ => mlcur_core::promp::check_playback(&self.centres, self.width, self.duration),
        };
        result.map_err(|e| {
            TrainError::Infeasible(format!(
                "the ProMP settings cannot be stored as {scalar}: {e} (basis width {:e}, \
                 duration {:?}; check --basis, --basis-margin, --bandwidth-factor and \
                 --sample-period)",
                self.width, self.duration
            ))
        })
    }
}

/// A mixture of linear experts, as trained and as stored in a model file.
#[derive(Debug, Clone, PartialEq)]
pub struct MixtureModel {
    /// Context dimension C.
    pub context_dim: usize,
    /// Output dimension W.
    pub output_dim: usize,
    /// Per-dimension range of the training contexts.
    pub context_bounds: Vec<(f64, f64)>,
    /// The gating.
    pub gating: GatingModel,
    /// The experts, one per component.
    pub experts: Vec<Expert>,
    /// ProMP settings, for models over ProMP weights.
    pub promp: Option<ProMpSettings>,
}

impl ModelSource for MixtureModel {
    fn dims(&self) -> Dims {
        let covariance = match self.experts.first() {
            Some(e) if e.covariance_cholesky.is_some() => self.output_dim,
            _ => 0,
        };
        let (kind, joints, basis) = match &self.promp {
            Some(p) => (ModelKind::ProMp, p.joints, p.centres.len()),
            None => (ModelKind::Vector, 0, 0),
        };
        let gating = match self.gating {
            GatingModel::Context { .. } => Gating::Context,
            GatingModel::Softmax { .. } => Gating::Softmax,
        };
        Dims {
            kind,
            gating,
            components: self.experts.len(),
            context: self.context_dim,
            output: self.output_dim,
            covariance,
            joints,
            basis,
            expert_log_det: covariance == 0
                && self.experts.iter().all(|e| e.half_log_det.is_some()),
        }
    }
    fn prior(&self, o: usize) -> f64 {
        match &self.gating {
            GatingModel::Context { prior, .. } => prior[o],
            GatingModel::Softmax { .. } => 0.0,
        }
    }
    fn context_bounds(&self, dim: usize) -> (f64, f64) {
        self.context_bounds[dim]
    }
    fn context_mean(&self, o: usize, i: usize) -> f64 {
        match &self.gating {
            GatingModel::Context { means, .. } => means[o][i],
            GatingModel::Softmax { .. } => 0.0,
        }
    }
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        match &self.gating {
            GatingModel::Context { precision_cholesky, .. } => precision_cholesky[o][(row, col)],
            GatingModel::Softmax { .. } => 0.0,
        }
    }
    fn gating_weight(&self, o: usize, input: usize) -> f64 {
        match &self.gating {
            GatingModel::Softmax { weights } => weights[(o, input)],
            GatingModel::Context { .. } => 0.0,
        }
    }
    fn expert(&self, o: usize, input: usize, output: usize) -> f64 {
        self.experts[o].matrix[(input, output)]
    }
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.experts[o].covariance_cholesky.as_ref().map_or(0.0, |l| l[(row, col)])
    }
    fn expert_half_log_det(&self, o: usize) -> f64 {
        self.experts[o].half_log_det.unwrap_or(0.0)
    }
    fn basis_width(&self) -> f64 {
        self.promp.as_ref().map_or(0.0, |p| p.width)
    }
    fn basis_centre(&self, b: usize) -> f64 {
        self.promp.as_ref().map_or(0.0, |p| p.centres[b])
    }
    fn duration(&self) -> Option<f64> {
        self.promp.as_ref().and_then(|p| p.duration)
    }
}

impl MixtureModel {
    /// Number of components K.
    pub fn components(&self) -> usize {
        self.experts.len()
    }

    /// ln p(o|c) for every component (one log-sum-exp per context). Where no component is in
    /// reach (the likelihoods overflow), every component is equally likely.
    pub fn log_gating(&self, context: &[f64]) -> Vec<f64> {
        let prepared = Prepared::new(self);
        let mut g = vec![0.0; self.components()];
        prepared.log_gating(context, &mut prepared.scratch(), &mut g);
        g
    }

    /// Expert mean A_o^T [c; 1].
    pub fn expert_mean(&self, o: usize, context: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.output_dim];
        inference::expert_mean(&column_major(&self.experts[o].matrix), context, &mut out);
        out
    }

    /// Mode prediction: the mean of the most likely component, and that component.
    pub fn predict(&self, context: &[f64]) -> (usize, Vec<f64>) {
        let o = inference::argmax(&self.log_gating(context));
        (o, self.expert_mean(o, context))
    }

    /// Highest-peak prediction: the mean of the component whose term of the mixture,
    /// p(o|c) N(w | A_o^T [c; 1], S_o), is highest at its own mean, i.e. the largest
    /// ln p(o|c) - 1/2 ln |S_o|. Unlike [`Self::predict`] it prefers a component that is sure
    /// of its output over a broad one that is slightly more likely (a broad expert is often one
    /// whose curriculum averaged several ways). `None` when the log-determinants are unknown
    /// (a file with neither covariances nor log-determinants).
    pub fn predict_peak(&self, context: &[f64]) -> Option<(usize, Vec<f64>)> {
        let prepared = Prepared::new(self);
        let mut scratch = prepared.scratch();
        let mut g = vec![0.0; self.components()];
        prepared.log_gating(context, &mut scratch, &mut g);
        let o = prepared.peak(&g, &mut scratch)?;
        Some((o, self.expert_mean(o, context)))
    }

    /// A sample: o ~ p(o|c), then w ~ N(A_o^T [c; 1], S_o) (the mean when no covariance is stored).
    pub fn sample(&self, context: &[f64], rng: &mut impl rand::Rng) -> (usize, Vec<f64>) {
        let prepared = Prepared::new(self);
        let mut scratch = prepared.scratch();
        let mut g = vec![0.0; self.components()];
        prepared.log_gating(context, &mut scratch, &mut g);
        let mut w = vec![0.0; self.output_dim];
        let o = prepared.sample(context, &mut g, rng, &mut scratch, &mut w);
        (o, w)
    }

    /// ln p(w|c) for every row of `contexts`/`samples`, or `None` without stored covariances.
    pub fn log_likelihood(&self, contexts: &Mat<f64>, samples: &Mat<f64>) -> Option<Vec<f64>> {
        let n = contexts.nrows();
        let k = self.components();
        let mut joint = vec![vec![0.0; k]; n];
        let prepared = Prepared::new(self);
        let mut scratch = prepared.scratch();
        let mut c = vec![0.0; self.context_dim];
        for (i, row) in joint.iter_mut().enumerate() {
            for (j, v) in c.iter_mut().enumerate() {
                *v = contexts[(i, j)];
            }
            prepared.log_gating(&c, &mut scratch, row);
        }
        let x = design(contexts.as_ref());
        for o in 0..k {
            let l = self.experts[o].covariance_cholesky.as_ref()?;
            let r = residuals(x.as_ref(), samples.as_ref(), self.experts[o].matrix.as_ref());
            for (i, v) in gaussian_log_density_rows(r.as_ref(), l.as_ref()).into_iter().enumerate()
            {
                joint[i][o] += v;
            }
        }
        Some(joint.iter().map(|row| log_sum_exp(row)).collect())
    }

    /// Drops the expert covariances (firmware models: W^2 values per component otherwise).
    pub fn without_covariance(mut self) -> Self {
        for e in &mut self.experts {
            e.covariance_cholesky = None;
        }
        self
    }

    /// The model without the experts' log-determinants: with no covariance either, its file is
    /// format version 1, for firmware built before version 2 (no highest-peak rule then).
    pub fn without_log_det(mut self) -> Self {
        for e in &mut self.experts {
            if e.covariance_cholesky.is_none() {
                e.half_log_det = None;
            }
        }
        self
    }

    /// Encodes the model as a model file with scalar type `scalar`.
    ///
    /// # Errors
    ///
    /// [`TrainError::Encode`] when a value is not finite or not representable in `scalar`, or the
    /// model breaks an invariant of the format.
    pub fn to_bytes(&self, scalar: ScalarType) -> Result<Vec<u8>, TrainError> {
        Ok(match scalar {
            ScalarType::F32 => encode_vec::<f32>(self)?,
            _ => encode_vec::<f64>(self)?,
        })
    }

    /// Writes the model file atomically: to a temporary file beside `path`, then renamed, so a
    /// failure never leaves a partial model where a robot would load it.
    ///
    /// # Errors
    ///
    /// As [`MixtureModel::to_bytes`]; and [`TrainError::Io`] when the file cannot be written
    /// (nothing is left half-written: the file is replaced atomically).
    pub fn save(&self, path: &Path, scalar: ScalarType) -> Result<(), TrainError> {
        let bytes = self.to_bytes(scalar)?;
        crate::output::write_atomically(path, &bytes)
    }

    /// Reads a model file of either scalar type.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the file cannot be read; [`TrainError::Decode`] for any fault the
    /// core's decoder finds.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        crate::memory::check_file(path)?;
        let bytes =
            std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
        Self::from_bytes(&bytes).map_err(|reason| TrainError::Decode { path: path.into(), reason })
    }

    /// Decodes a model file of either scalar type (values widened to f64).
    ///
    /// # Errors
    ///
    /// Any [`mlcur_core::DecodeError`] of the core's decoder: header, length, CRC-32, values.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, mlcur_core::DecodeError> {
        let header = mlcur_core::read_header(bytes)?;
        let d = header.dims;
        let k = d.components;
        let gating = match d.gating {
            Gating::Softmax => GatingModel::Softmax { weights: Mat::zeros(k, d.context + 1) },
            _ => GatingModel::Context {
                prior: vec![0.0; k],
                means: vec![vec![0.0; d.context]; k],
                precision_cholesky: vec![Mat::zeros(d.context, d.context); k],
            },
        };
        let mut model = MixtureModel {
            context_dim: d.context,
            output_dim: d.output,
            context_bounds: vec![(0.0, 0.0); d.context],
            gating,
            experts: (0..k)
                .map(|_| Expert {
                    matrix: Mat::zeros(d.context + 1, d.output),
                    covariance_cholesky: (d.covariance > 0).then(|| Mat::zeros(d.output, d.output)),
                    half_log_det: None,
                })
                .collect(),
            promp: (d.kind == ModelKind::ProMp).then(|| ProMpSettings {
                joints: d.joints,
                centres: vec![0.0; d.basis],
                width: 0.0,
                duration: None,
            }),
        };
        mlcur_core::read_f64(bytes, |slot: &Slot, v| model.store(slot, v))?;
        for e in &mut model.experts {
            if let Some(l) = &e.covariance_cholesky {
                e.half_log_det = Some(half_log_det(l.as_ref()));
            }
        }
        Ok(model)
    }

    fn store(&mut self, slot: &Slot, v: f64) {
        let Slot { field, component: o, row, col, .. } = *slot;
        match (field, &mut self.gating) {
            (Field::Prior, GatingModel::Context { prior, .. }) => prior[o] = v,
            (Field::ContextMean, GatingModel::Context { means, .. }) => means[o][row] = v,
            (Field::ContextPrecision, GatingModel::Context { precision_cholesky, .. }) => {
                precision_cholesky[o][(row, col)] = v
            }
            (Field::GatingWeights, GatingModel::Softmax { weights }) => weights[(o, row)] = v,
            (Field::ContextBounds, _) if col == 0 => self.context_bounds[row].0 = v,
            (Field::ContextBounds, _) => self.context_bounds[row].1 = v,
            (Field::ExpertMean, _) => self.experts[o].matrix[(row, col)] = v,
            (Field::ExpertCovariance, _) => {
                if let Some(l) = self.experts[o].covariance_cholesky.as_mut() {
                    l[(row, col)] = v;
                }
            }
            (Field::ExpertLogDet, _) => self.experts[o].half_log_det = Some(v),
            (Field::BasisWidth, _) => {
                if let Some(p) = self.promp.as_mut() {
                    p.width = v;
                }
            }
            (Field::BasisCentres, _) => {
                if let Some(p) = self.promp.as_mut() {
                    p.centres[row] = v;
                }
            }
            (Field::Duration, _) => {
                if let Some(p) = self.promp.as_mut() {
                    p.duration = Some(v);
                }
            }
            _ => {}
        }
    }
}

fn encode_vec<T: mlcur_core::Real>(m: &MixtureModel) -> Result<Vec<u8>, TrainError> {
    let mut buf = vec![0u8; mlcur_core::encoded_len::<T>(m)?];
    let n = mlcur_core::encode::<T>(m, &mut buf)?;
    buf.truncate(n);
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two components over a 1-D context and a 2-D output: component 0 centred at c = 0 with a
    /// broad expert (sd 1), component 1 centred at c = 0.5 with a sharp one (sd 0.01).
    fn two_components(with_covariance: bool) -> MixtureModel {
        let expert = |bias: f64, sd: f64| {
            Expert::new(
                Mat::from_fn(2, 2, |i, _| if i == 1 { bias } else { 0.0 }),
                with_covariance.then(|| Mat::from_fn(2, 2, |i, j| if i == j { sd } else { 0.0 })),
            )
        };
        MixtureModel {
            context_dim: 1,
            output_dim: 2,
            context_bounds: vec![(-1.0, 1.0)],
            gating: GatingModel::Context {
                prior: vec![0.5, 0.5],
                means: vec![vec![0.0], vec![0.5]],
                precision_cholesky: vec![Mat::from_fn(1, 1, |_, _| 1.0); 2],
            },
            experts: vec![expert(1.0, 1.0), expert(-1.0, 0.01)],
            promp: None,
        }
    }

    #[test]
    fn the_highest_peak_prefers_a_sharp_expert_over_a_slightly_more_likely_broad_one() {
        let m = two_components(true);
        // At c = 0.1 component 0 is the more likely (ln-gating difference 0.3 nats), but its
        // peak is lower by ln(1 / 0.01^2) = 9.2 nats.
        let g = m.log_gating(&[0.1]);
        assert!(g[0] > g[1]);
        assert_eq!(m.predict(&[0.1]).0, 0);
        let (o, w) = m.predict_peak(&[0.1]).unwrap();
        assert_eq!((o, w), (1, vec![-1.0, -1.0]));
        // Far enough on component 0's side its gating outweighs the peaks' difference (at
        // c = -20 by 10.1 nats).
        assert_eq!(m.predict_peak(&[-20.0]).unwrap().0, 0);
        // Without covariances there are no peaks to compare.
        assert!(two_components(false).predict_peak(&[0.1]).is_none());
    }

    #[test]
    fn the_log_determinants_outlive_a_dropped_covariance_through_a_file() {
        let slim = two_components(true).without_covariance();
        assert_eq!(slim.predict_peak(&[0.1]).unwrap().0, 1);
        let bytes = slim.to_bytes(ScalarType::F32).unwrap();
        assert_eq!(mlcur_core::read_header(&bytes).unwrap().version, 2);
        let back = MixtureModel::from_bytes(&bytes).unwrap();
        assert!(back.dims().expert_log_det && back.dims().covariance == 0);
        assert_eq!(back.predict_peak(&[0.1]).unwrap().0, 1);
        let (h0, h1) = (back.experts[0].half_log_det, back.experts[1].half_log_det);
        assert_eq!((h0, h1), (Some(0.0), Some((2.0 * 0.01f64.ln()) as f32 as f64)));
        // A file with covariances derives them on reading; one without either is version 1.
        let full =
            MixtureModel::from_bytes(&two_components(true).to_bytes(ScalarType::F64).unwrap());
        assert_eq!(full.unwrap().experts[1].half_log_det, Some(2.0 * 0.01f64.ln()));
        let v1 = slim.without_log_det().to_bytes(ScalarType::F32).unwrap();
        assert_eq!(mlcur_core::read_header(&v1).unwrap().version, 1);
        assert!(MixtureModel::from_bytes(&v1).unwrap().predict_peak(&[0.1]).is_none());
    }
}
