//! The error type of `spl-eval`.

/// Errors raised while evaluating, reporting or plotting.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error from the shared types (I/O, `.npy`, CSV of matches).
    #[error(transparent)]
    Core(#[from] spl_core::Error),
    /// Two inputs whose shapes do not agree.
    #[error("{what}: expected {expected}, got {got}")]
    Shape {
        what: String,
        expected: String,
        got: String,
    },
    /// A best match whose confidence is NaN: thresholding it is undefined.
    #[error("{method}: query {query} has a best match (reference {reference}) with a NaN score; give it no match instead")]
    NanScore {
        method: String,
        query: usize,
        reference: usize,
    },
    /// A best match pointing outside the reference traversal.
    #[error("{method}: query {query} is matched to reference {reference}, but there are only {n_reference} reference places")]
    ReferenceOutOfRange {
        method: String,
        query: usize,
        reference: usize,
        n_reference: usize,
    },
    /// Nothing to evaluate.
    #[error("empty input: {0}")]
    Empty(String),
    /// Recall has no denominator: no query of the set has a true match.
    #[error(
        "no query of the evaluated set ({n_queries} queries) has {what}, so recall is undefined"
    )]
    NoPositives { n_queries: usize, what: String },
    /// An invalid parameter value, named.
    #[error("invalid {name} = {value}: {reason}")]
    Param {
        name: String,
        value: String,
        reason: String,
    },
    /// A file that does not parse.
    #[error("{path}: line {line}: {reason}")]
    Parse {
        path: std::path::PathBuf,
        line: usize,
        reason: String,
    },
    /// An input that cannot be used, with the whole message (which names the
    /// option or file).
    #[error("{0}")]
    Input(String),
    /// A failure while drawing a figure.
    #[error("figure {path}: {reason}")]
    Plot {
        path: std::path::PathBuf,
        reason: String,
    },
    /// No font could be found for text in figures.
    #[error("no font for figure text: {0}")]
    Font(String),
    /// An image that cannot be read.
    #[error("image {path}: {source}")]
    Image {
        path: std::path::PathBuf,
        #[source]
        source: image::ImageError,
    },
}

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn param(
        name: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Error::Param {
            name: name.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
