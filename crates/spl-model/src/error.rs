//! The error type of `spl-model`.

use crate::train::fingerprint::FieldDifference;
use std::path::PathBuf;

/// Errors raised while building, training, saving, loading or running a model.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error from the shared I/O and checks of `spl-core`.
    #[error(transparent)]
    Core(#[from] spl_core::Error),
    /// An I/O failure on a named file.
    // The I/O error is part of the message, not a `source()`: printed with
    // `{:#}` a chain would repeat it ("…: No space left: No space left").
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// An invalid parameter value, named.
    #[error("invalid parameter {name} = {value}: {reason}")]
    Param {
        name: String,
        value: String,
        reason: String,
    },
    /// Inputs that do not fit each other or the model.
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        what: String,
        expected: String,
        got: String,
    },
    /// A checkpoint that lacks a tensor the model needs.
    #[error("{path}: missing tensor {key:?}")]
    MissingKey { path: PathBuf, key: String },
    /// A checkpoint holding a tensor the model does not have.
    #[error("{path}: unexpected tensor {key:?} (not a parameter of this model)")]
    UnexpectedKey { path: PathBuf, key: String },
    /// A checkpoint tensor of the wrong shape.
    #[error("{path}: tensor {key:?} has shape {got:?}, the model needs {expected:?}")]
    KeyShape {
        path: PathBuf,
        key: String,
        expected: Vec<i64>,
        got: Vec<i64>,
    },
    /// A checkpoint tensor holding NaN or infinite values.
    #[error(
        "{path}: tensor {key:?} holds {count} non-finite value(s) (NaN or ±inf) of {total}; \
         a model with such weights scores nothing (was it saved from a diverged training?)"
    )]
    NonFinite {
        path: PathBuf,
        key: String,
        count: i64,
        total: i64,
    },
    /// Training whose loss or weights stopped being finite.
    #[error(
        "training diverged at epoch {epoch}: {what} (learning rate {lr:e}); no model and no \
         checkpoint of the diverged epochs were written — try a lower --lr"
    )]
    Diverged { epoch: u64, what: String, lr: f64 },
    /// A checkpoint's JSON sidecar that does not parse or does not fit.
    #[error("{path}: {reason}")]
    Checkpoint { path: PathBuf, reason: String },
    /// A checkpoint written for other inputs or settings than this run's:
    /// one line per differing field ([`FieldDifference`]).
    #[error(
        "{path}: was written for other inputs or settings, so this run cannot resume from it \
         (pass --force to train anew):{}",
        resume_lines(.differences)
    )]
    OtherSettings {
        path: PathBuf,
        differences: Vec<FieldDifference>,
    },
    /// A refused overwrite.
    #[error(
        "{path} already exists; pass --force to overwrite it (or --resume to continue training)"
    )]
    Exists { path: PathBuf },
    /// A libtorch failure.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
}

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Wraps an I/O error with the path it happened on.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error: source,
        }
    }

    /// An invalid parameter.
    pub fn param(name: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Error::Param {
            name: name.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// `\n  --resume: DIFFERENCE` for each difference.
fn resume_lines(differences: &[FieldDifference]) -> String {
    differences
        .iter()
        .map(|d| format!("\n  --resume: {d}"))
        .collect()
}
