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
    /// A model file was rejected by the decoder. The message holds the reason, so it is not
    /// also a `source` (an error chain would print it twice).
    #[error("{path}: {reason}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: mlcur_core::DecodeError,
    },
    /// A host-model file (a network) was rejected by its decoder.
    #[error("{path}: {reason}")]
    HostModel {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: crate::nn::HostFileError,
    },
    /// A model could not be encoded (a value breaks a model invariant).
    #[error("cannot write model: {0}")]
    Encode(mlcur_core::EncodeError),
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
    /// A step would need more memory than the limit allows (checked before it allocates).
    #[error(
        "{what} needs an estimated {} but the memory limit is {} (raise it with --max-memory, or \
         mlcur_train::memory::set_limit)",
        needed.map_or_else(|| "more than 16 EiB".into(), crate::memory::human),
        crate::memory::human(*limit)
    )]
    Memory {
        /// What needs it, with the shapes that set its size.
        what: String,
        /// The estimate in bytes (`None`: more than u64 holds).
        needed: Option<u64>,
        /// The limit in bytes.
        limit: u64,
    },
}

impl From<mlcur_core::EncodeError> for TrainError {
    fn from(e: mlcur_core::EncodeError) -> Self {
        TrainError::Encode(e)
    }
}

impl TrainError {
    pub(crate) fn data(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        TrainError::Data { path: path.into(), message: message.into() }
    }

    pub(crate) fn param(name: &'static str, reason: impl Into<String>) -> Self {
        TrainError::InvalidParameter { name, reason: reason.into() }
    }
}
