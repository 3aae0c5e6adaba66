//! The error type of `spl-data`.
//!
//! Every variant names the file (and, where there is one, the line) that is at
//! fault, so that a user can open it and see the problem.

use std::path::PathBuf;

/// Errors raised while locating, reading or checking a dataset.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An I/O failure on a named file or folder.
    // The I/O error is part of the message, not a `source()`: printed with
    // `{:#}` a chain would repeat it ("…: No space left: No space left").
    #[error("{path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A text file with a line that does not parse and that no documented
    /// repair applies to. `line` is 1-based and counts every line of the file.
    #[error("{path}: line {line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    /// Frames that the layout requires are not in the folder.
    #[error("{dir}: {} of {expected} expected frames missing (first: {})", missing.len(), preview(missing))]
    MissingFrames {
        dir: PathBuf,
        expected: usize,
        missing: Vec<String>,
    },
    /// Image files that the layout does not expect (they would shift every
    /// later frame if they were listed).
    #[error("{dir}: {} unexpected image file(s): {}", extra.len(), preview(extra))]
    UnexpectedFrames { dir: PathBuf, extra: Vec<String> },
    /// A file that exists but cannot be used (truncated, not an image, …).
    #[error("{path}: unreadable: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    /// Two things that must have the same number of entries do not.
    #[error("{what}: {left} has {left_len} entries but {right} has {right_len}")]
    LengthMismatch {
        what: String,
        left: String,
        left_len: usize,
        right: String,
        right_len: usize,
    },
    /// Two traversals whose frames should correspond one to one do not.
    #[error("{what}: frame {index} is `{left}` in one traversal and `{right}` in the other")]
    Misaligned {
        what: String,
        index: usize,
        left: String,
        right: String,
    },
    /// A folder or file that does not have the layout the loader expects.
    #[error("{path}: {reason}")]
    Layout { path: PathBuf, reason: String },
    /// A dataset that is not present anywhere this crate looks.
    #[error("dataset `{dataset}` not found (looked in: {}). {hint}", tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    NotFound {
        dataset: String,
        tried: Vec<PathBuf>,
        hint: String,
    },
    /// A dataset or traversal name that this crate does not know.
    #[error("unknown {kind} `{name}`; known: {}", known.join(", "))]
    Unknown {
        kind: &'static str,
        name: String,
        known: Vec<String>,
    },
    /// An invalid option value, named.
    #[error("invalid parameter {name} = {value}: {reason}")]
    Param {
        name: String,
        value: String,
        reason: String,
    },
    /// A file whose contents differ from the recorded checksum.
    #[error("{path}: sha256 {got} does not match the recorded {expected}")]
    Checksum {
        path: PathBuf,
        expected: String,
        got: String,
    },
    /// A dataset copy that failed verification, with every problem found.
    #[error("{root}: {} problem(s) found:\n  {}", problems.len(), problems.join("\n  "))]
    Verify {
        root: PathBuf,
        problems: Vec<String>,
    },
    /// A download that failed.
    #[error("download of {url} failed: {reason}")]
    Download { url: String, reason: String },
    /// An error of a file format shared by the workspace (image folders, the
    /// positions CSV), from `spl-core`; its I/O and CSV errors become
    /// [`Error::Io`] and [`Error::Parse`].
    #[error(transparent)]
    Core(spl_core::Error),
}

impl From<spl_core::Error> for Error {
    fn from(e: spl_core::Error) -> Self {
        match e {
            spl_core::Error::Io { path, error } => Error::Io { path, error },
            spl_core::Error::Csv { path, line, reason } => Error::Parse { path, line, reason },
            e => Error::Core(e),
        }
    }
}

fn preview(names: &[String]) -> String {
    const SHOW: usize = 5;
    let mut s = names
        .iter()
        .take(SHOW)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOW {
        s.push_str(&format!(", … ({} more)", names.len() - SHOW));
    }
    s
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

    /// A parse error at a 1-based line of a file.
    pub fn parse(path: impl Into<PathBuf>, line: usize, reason: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            reason: reason.into(),
        }
    }

    /// A layout error on a file or folder.
    pub fn layout(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Layout {
            path: path.into(),
            reason: reason.into(),
        }
    }

    /// An invalid parameter.
    pub fn param(name: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Error::Param {
            name: name.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
