//! Errors of the trainer library.

use std::path::PathBuf;

/// Everything that can go wrong in `mlcur-train`, each naming what to fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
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
}
