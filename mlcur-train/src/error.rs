//! Errors of the trainer library. Each names what is wrong and, where it helps, how to fix it.

use std::path::PathBuf;

/// Everything that can go wrong in `mlcur-train`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// Reading or writing a file failed (the OS error is the source, so `{:#}` chains show it once).
    #[error("cannot read or write {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A data file is malformed or holds values the trainer cannot use.
    #[error("{path}: {message}")]
    Data {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the array and row where there is one.
        message: String,
    },
    /// A model file was rejected by the decoder.
    #[error("{path}: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: mlcur_core::DecodeError,
    },
    /// A model could not be encoded (a value breaks a model invariant).
    #[error("cannot write model: {0}")]
    Encode(#[from] mlcur_core::EncodeError),
    /// A parameter is outside its domain.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Parameter name as the CLI spells it.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The data cannot support the requested fit (too few samples, a degenerate dimension, ...).
    #[error("{0}")]
    Infeasible(String),
    /// Inputs of the wrong shape for a model.
    #[error("shape mismatch: {0}")]
    Shape(String),
}

impl TrainError {
    pub(crate) fn data(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        TrainError::Data { path: path.into(), message: message.into() }
    }

    pub(crate) fn param(name: &'static str, reason: impl Into<String>) -> Self {
        TrainError::InvalidParameter { name, reason: reason.into() }
    }
}
