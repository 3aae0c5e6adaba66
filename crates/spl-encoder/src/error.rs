//! The error type of `spl-encoder`.

use std::path::PathBuf;

/// Errors raised while preparing images, loading weights or extracting.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An image that cannot be opened or decoded.
    #[error("image {path}: {reason}")]
    Image { path: PathBuf, reason: String },
    /// A weight file whose contents do not fit the architecture.
    #[error("weights {path}: {reason}")]
    Weights { path: PathBuf, reason: String },
    /// A key the architecture needs but the file lacks.
    #[error("weights {path}: missing key {key:?} (expected shape {shape:?})")]
    MissingKey {
        path: PathBuf,
        key: String,
        shape: Vec<i64>,
    },
    /// A key in the file that the architecture does not have.
    #[error("weights {path}: unexpected key {key:?} (shape {shape:?})")]
    UnexpectedKey {
        path: PathBuf,
        key: String,
        shape: Vec<i64>,
    },
    /// A key whose shape differs from the architecture's.
    #[error("weights {path}: key {key:?} has shape {got:?}, expected {expected:?}")]
    KeyShape {
        path: PathBuf,
        key: String,
        expected: Vec<i64>,
        got: Vec<i64>,
    },
    /// A tensor holding NaN or infinite values (a damaged file, or a fit
    /// that diverged): every descriptor would come out NaN.
    #[error(
        "weights {path}: tensor {key:?} has {count} non-finite value(s) (NaN or infinity) of \
         {total}; the file is damaged or was made by a fit that diverged"
    )]
    NonFinite {
        path: PathBuf,
        key: String,
        count: i64,
        total: i64,
    },
    /// A TorchScript model (`spl-extract --model`) that cannot be loaded,
    /// refuses its input or returns something other than `[B, D]`.
    #[error("model {path}: {reason}")]
    Model { path: PathBuf, reason: String },
    /// A manifest that cannot be read or parsed.
    #[error("manifest {path}: {reason}")]
    Manifest { path: PathBuf, reason: String },
    /// An invalid option value, named.
    #[error("invalid {name} = {value}: {reason}")]
    Param {
        name: String,
        value: String,
        reason: String,
    },
    /// An error from libtorch.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// An error from the shared I/O helpers.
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
}

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error: source,
        }
    }
}
