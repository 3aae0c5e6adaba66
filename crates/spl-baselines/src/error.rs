//! The error type of `spl-baselines`.
//!
//! Matchers return [`spl_core::Error`] (the [`spl_core::Matcher`] trait's error),
//! whose `Param`, `Shape` and `NonFinite` variants name the offending value. This
//! enum adds what only this crate raises: image decoding for the pixel front-end.

use std::path::PathBuf;

/// Errors of the pixel front-end and of anything that wraps a core error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error from `spl-core` (parameters, shapes, I/O, `.npy`).
    #[error(transparent)]
    Core(#[from] spl_core::Error),
    /// An image that could not be read or decoded.
    #[error("{path}: cannot read image: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// No image to load (an empty list of files; a folder without images is
    /// [`spl_core::Error::Images`]).
    #[error("{path}: no .png/.jpg/.jpeg images found")]
    NoImages { path: PathBuf },
    /// An output file that exists, without permission to overwrite it.
    #[error("{path}: output exists; pass --force to overwrite")]
    OutputExists { path: PathBuf },
    /// Images of one traversal that differ in size (without resizing).
    #[error(
        "{path}: image is {got}, expected {expected} like the first image (pass a resize size)"
    )]
    ImageSize {
        path: PathBuf,
        expected: String,
        got: String,
    },
}

/// Result alias for this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
