//! The trainer's model: run-time sizes, f64, heap. It is written and read through `mlcur-core`'s
//! encoder and reader, so the file format has one definition.

use std::io::Write;
use std::path::Path;

use faer::Mat;
use mlcur_core::{Dims, Field, ModelKind, ModelSource, ScalarType, Slot};

use crate::error::TrainError;

/// One mixture component: its context Gaussian and its linear-Gaussian expert.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// p(o).
    pub prior: f64,
    /// Mean of p(c|o), length C.
    pub context_mean: Vec<f64>,
    /// Lower Cholesky factor L of the precision of p(c|o) (C x C, precision = L L^T).
    pub context_precision_cholesky: Mat<f64>,
    /// A_o, (C + 1) x W: row i < C holds the slopes of context entry i, row C the bias.
    pub expert: Mat<f64>,
    /// Lower Cholesky factor of the expert covariance (W x W), if stored.
    pub expert_covariance_cholesky: Option<Mat<f64>>,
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

/// A trained mixture of linear experts.
#[derive(Debug, Clone, PartialEq)]
pub struct MixtureModel {
    /// Context dimension C.
    pub context_dim: usize,
    /// Output dimension W.
    pub output_dim: usize,
    /// Per-dimension range of the training contexts.
    pub context_bounds: Vec<(f64, f64)>,
    /// The components.
    pub components: Vec<Component>,
    /// ProMP settings, for models over ProMP weights.
    pub promp: Option<ProMpSettings>,
}

impl ModelSource for MixtureModel {
    fn dims(&self) -> Dims {
        let covariance = match self.components.first() {
            Some(c) if c.expert_covariance_cholesky.is_some() => self.output_dim,
            _ => 0,
        };
        let (kind, joints, basis) = match &self.promp {
            Some(p) => (ModelKind::ProMp, p.joints, p.centres.len()),
            None => (ModelKind::Vector, 0, 0),
        };
        Dims {
            kind,
            gating: mlcur_core::Gating::Context,
            components: self.components.len(),
            context: self.context_dim,
            output: self.output_dim,
            covariance,
            joints,
            basis,
        }
    }
    fn prior(&self, o: usize) -> f64 {
        self.components[o].prior
    }
    fn context_bounds(&self, dim: usize) -> (f64, f64) {
        self.context_bounds[dim]
    }
    fn context_mean(&self, o: usize, i: usize) -> f64 {
        self.components[o].context_mean[i]
    }
    fn context_precision_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.components[o].context_precision_cholesky[(row, col)]
    }
    fn expert(&self, o: usize, input: usize, output: usize) -> f64 {
        self.components[o].expert[(input, output)]
    }
    fn expert_covariance_cholesky(&self, o: usize, row: usize, col: usize) -> f64 {
        self.components[o].expert_covariance_cholesky.as_ref().map_or(0.0, |l| l[(row, col)])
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
    /// Encodes the model as a model file with scalar type `scalar`.
    pub fn to_bytes(&self, scalar: ScalarType) -> Result<Vec<u8>, TrainError> {
        Ok(match scalar {
            ScalarType::F32 => encode_vec::<f32>(self)?,
            _ => encode_vec::<f64>(self)?,
        })
    }

    /// Writes the model file atomically: to a temporary file beside `path`, then renamed, so a
    /// failure never leaves a partial model where a robot would load it.
    pub fn save(&self, path: &Path, scalar: ScalarType) -> Result<(), TrainError> {
        let bytes = self.to_bytes(scalar)?;
        write_atomically(path, &bytes)
    }

    /// Reads a model file of either scalar type.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let bytes =
            std::fs::read(path).map_err(|source| TrainError::Io { path: path.into(), source })?;
        Self::from_bytes(&bytes).map_err(|source| TrainError::Decode { path: path.into(), source })
    }

    /// Decodes a model file of either scalar type (values widened to f64).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, mlcur_core::DecodeError> {
        let header = mlcur_core::read_header(bytes)?;
        let d = header.dims;
        let component = || Component {
            prior: 0.0,
            context_mean: vec![0.0; d.context],
            context_precision_cholesky: Mat::zeros(d.context, d.context),
            expert: Mat::zeros(d.context + 1, d.output),
            expert_covariance_cholesky: (d.covariance > 0).then(|| Mat::zeros(d.output, d.output)),
        };
        let mut model = MixtureModel {
            context_dim: d.context,
            output_dim: d.output,
            context_bounds: vec![(0.0, 0.0); d.context],
            components: (0..d.components).map(|_| component()).collect(),
            promp: (d.kind == ModelKind::ProMp).then(|| ProMpSettings {
                joints: d.joints,
                centres: vec![0.0; d.basis],
                width: 0.0,
                duration: None,
            }),
        };
        mlcur_core::read_f64(bytes, |slot: &Slot, v| model.store(slot, v))?;
        Ok(model)
    }

    fn store(&mut self, slot: &Slot, v: f64) {
        let Slot { field, component: o, row, col, .. } = *slot;
        match field {
            Field::Prior => self.components[o].prior = v,
            Field::ContextBounds if col == 0 => self.context_bounds[row].0 = v,
            Field::ContextBounds => self.context_bounds[row].1 = v,
            Field::ContextMean => self.components[o].context_mean[row] = v,
            Field::ContextPrecision => {
                self.components[o].context_precision_cholesky[(row, col)] = v
            }
            Field::ExpertMean => self.components[o].expert[(row, col)] = v,
            Field::ExpertCovariance => {
                if let Some(l) = self.components[o].expert_covariance_cholesky.as_mut() {
                    l[(row, col)] = v;
                }
            }
            Field::BasisWidth => {
                if let Some(p) = self.promp.as_mut() {
                    p.width = v;
                }
            }
            Field::BasisCentres => {
                if let Some(p) = self.promp.as_mut() {
                    p.centres[row] = v;
                }
            }
            Field::Duration => {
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

/// Writes `bytes` to a temporary file in the target's folder, syncs it, then renames it over
/// `path`. Readers see the old file or the new one, never a partial one.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let io = |source| TrainError::Io { path: path.into(), source };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "path has no file name"))
    })?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}
