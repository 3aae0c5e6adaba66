//! The error type of `spl-core`.

use std::path::PathBuf;

/// Errors raised by the shared types and I/O helpers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O failure on a named file.
    // The I/O error is part of the message, not a `source()`: printed with
    // `{:#}` a chain would repeat it ("…: No space left: No space left").
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A `.npy` file that this reader does not accept.
    #[error("{path}: not a supported .npy file: {reason}")]
    Npy { path: PathBuf, reason: String },
    /// A shape that does not fit what the caller needs.
    #[error("{what}: expected shape {expected}, got {got}")]
    Shape {
        what: String,
        expected: String,
        got: String,
    },
    /// A NaN or infinite value where only finite values are allowed.
    #[error("{what}: non-finite value {value} at row {row}, column {col}")]
    NonFinite {
        what: String,
        row: usize,
        col: usize,
        value: f32,
    },
    /// Descriptor rows whose L2 norm is zero (or too small to normalise), where a
    /// method compares descriptors by cosine, which is undefined for them.
    /// `rows` lists the first few of them.
    #[error(
        "{what}: {count} of {total} row(s) have zero L2 norm (every value 0, or all so \
         small that the norm is below {min_norm:e}), first row {first}{rows}; cosine \
         similarity is undefined for such a descriptor, so this method cannot compare \
         it: leave those frames out or extract them again"
    )]
    ZeroNorm {
        what: String,
        first: usize,
        count: usize,
        total: usize,
        rows: String,
        min_norm: f32,
    },
    /// A CSV (of matches, of positions) that does not parse; `line` is
    /// 1-based and counts every line of the file.
    #[error("{path}: line {line}: {reason}")]
    Csv {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    /// A folder of images that is missing, unreadable or holds no image, or
    /// a list of images that names none ([`crate::images`]).
    #[error("{path}: {reason}")]
    Images { path: PathBuf, reason: String },
    /// An invalid parameter value, named.
    #[error("invalid parameter {name} = {value}: {reason}")]
    Param {
        name: String,
        value: String,
        reason: String,
    },
    /// A run folder that another live process is writing
    /// ([`crate::staging::Claim`]).
    #[error(
        "{path}: another run{} is writing this folder (its claim: {lock}); wait for it to \
         finish or choose another --out",
        pid.map_or(String::new(), |p| format!(" (pid {p})"))
    )]
    Busy {
        path: PathBuf,
        pid: Option<u32>,
        lock: PathBuf,
    },
    /// An output that exists, without permission to overwrite it.
    #[error("{path}: output exists; pass --force to overwrite")]
    Exists { path: PathBuf },
    /// A file of a run folder that its `run.json` does not name as its
    /// run's ([`crate::staging::RunManifest`]).
    #[error("{path}: {reason}")]
    MixedRun { path: PathBuf, reason: String },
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
}
