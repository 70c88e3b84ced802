//! Model files evaluated through `mlcur-core`, the firmware's code path: the fixed-size model
//! type is picked at run time from the file's header among the supported component counts.

use mlcur_core::{DecodeError, InputError, Mixture, ModelKind, read_header};

/// A vector model (context -> vector) of any supported size, decoded by `mlcur-core` in f64.
pub trait VectorModel: Send + Sync {
    /// Components K.
    fn components(&self) -> usize;
    /// Whether expert covariances are stored (sampling adds noise).
    fn has_covariance(&self) -> bool;
    /// The mean of the most likely component.
    fn predict(&self, context: &[f64]) -> Result<Vec<f64>, AnswerError>;
    /// A sample with the caller's uniform and standard-normal numbers (`normals` holds W).
    fn sample(
        &self,
        context: &[f64],
        uniform: f64,
        normals: &[f64],
    ) -> Result<Vec<f64>, AnswerError>;
    /// Mean and covariance (row-major C x C) of component `o`'s context Gaussian.
    fn context_gaussian(&self, o: usize) -> Option<(Vec<f64>, Vec<f64>)>;
}

struct Typed<const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize>(
    Box<Mixture<f64, K, C, C1, W, S>>,
);

/// Why a model could not answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnswerError {
    /// The core rejected the input.
    #[error(transparent)]
    Input(#[from] InputError),
    /// A context of the wrong length.
    #[error("a context of {found} values for a model of {expected}")]
    Length {
        /// The model's context dimension.
        expected: usize,
        /// The given length.
        found: usize,
    },
}

fn array<const N: usize>(v: &[f64]) -> Result<[f64; N], AnswerError> {
    v.try_into().map_err(|_| AnswerError::Length { expected: N, found: v.len() })
}

impl<const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize> VectorModel
    for Typed<K, C, C1, W, S>
{
    fn components(&self) -> usize {
        K
    }

    fn has_covariance(&self) -> bool {
        S == W
    }

    fn predict(&self, context: &[f64]) -> Result<Vec<f64>, AnswerError> {
        let mut out = [0.0; W];
        self.0.predict(&array::<C>(context)?, &mut out)?;
        Ok(out.to_vec())
    }

    fn sample(
        &self,
        context: &[f64],
        uniform: f64,
        normals: &[f64],
    ) -> Result<Vec<f64>, AnswerError> {
        let mut out = [0.0; W];
        let mut z = [0.0; S];
        for (zi, n) in z.iter_mut().zip(normals) {
            *zi = *n;
        }
        self.0.sample(&array::<C>(context)?, uniform, &z, &mut out)?;
        Ok(out.to_vec())
    }

    fn context_gaussian(&self, o: usize) -> Option<(Vec<f64>, Vec<f64>)> {
        let mean = self.0.context_mean(o).ok()?.to_vec();
        let l = self.0.context_precision_cholesky(o).ok()?;
        let precision = l * l.transpose();
        let cov = precision.try_inverse()?;
        Some((mean, cov.transpose().as_slice().to_vec()))
    }
}

impl From<DecodeError> for LoadError {
    fn from(e: DecodeError) -> Self {
        LoadError::Decode(e)
    }
}

/// Errors loading a model file for evaluation.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The core rejected the file.
    #[error("the model file is invalid: {0}")]
    Decode(DecodeError),
    /// A valid file of a shape this evaluator was not built for.
    #[error("unsupported model for this task: {0}")]
    Unsupported(String),
}

macro_rules! dispatch {
    ($bytes:expr, $k:expr, $s:expr, $c:literal, $c1:literal, $w:literal, [$($kk:literal),*]) => {
        match ($k, $s) {
            $(
                ($kk, 0) => decode::<$kk, $c, $c1, $w, 0>($bytes),
                ($kk, $w) => decode::<$kk, $c, $c1, $w, $w>($bytes),
            )*
            (k, s) => Err(LoadError::Unsupported(format!(
                "K = {k} components with covariance side {s} (supported: K in {:?}, side 0 or {})",
                [$($kk),*], $w
            ))),
        }
    };
}

fn decode<const K: usize, const C: usize, const C1: usize, const W: usize, const S: usize>(
    bytes: &[u8],
) -> Result<Box<dyn VectorModel>, LoadError> {
    let mut m = Box::new(Mixture::<f64, K, C, C1, W, S>::zeroed());
    m.decode_into(bytes)?;
    Ok(Box::new(Typed(m)))
}

/// Loads a planar-reacher model (C = 2 targets, W = 10 joint angles).
pub fn load_planar(bytes: &[u8]) -> Result<Box<dyn VectorModel>, LoadError> {
    let h = read_header(bytes)?;
    if h.dims.kind != ModelKind::Vector || h.dims.context != 2 || h.dims.output != 10 {
        return Err(LoadError::Unsupported(format!(
            "expected a vector model with 2 contexts and 10 outputs, found {:?}",
            h.dims
        )));
    }
    dispatch!(
        bytes,
        h.dims.components,
        h.dims.covariance,
        2,
        3,
        10,
        [1, 2, 3, 4, 5, 6, 8, 10, 12, 16]
    )
}
