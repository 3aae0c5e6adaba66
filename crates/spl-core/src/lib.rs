//! Shared types of spl, free of libtorch and of any dataset or method.
//!
//! This crate owns the data that flows between the stages of the pipeline:
//! descriptor matrices `[frames × dim]` (row `t` is frame `t` of a traversal),
//! score matrices `[reference × query]` (higher = better match), the best match
//! per query, the [`Matcher`] trait every place-recognition method implements,
//! `.npy` reading and writing, atomic file output, the original frame of each
//! descriptor row ([`frames`]), the image folders every tool lists frames
//! from ([`images`]), the positions CSV the tools exchange ([`positions`]),
//! and the query position
//! models (noise, drift, offset, speed changes) of [`perturb`], and run folders
//! written and swapped in as one unit ([`staging`]). It must not depend on
//! libtorch, on image decoding or on any other crate of the workspace.

pub mod atomic;
pub mod error;
pub mod frames;
pub mod images;
pub mod matcher;
pub mod npy;
pub mod paths;
pub mod perturb;
pub mod positions;
pub mod record;
pub mod safetensors;
pub mod scores;
pub mod staging;
pub mod text;
pub mod threads;

pub use atomic::{sha256_file, write_atomic};
pub use error::{Error, Result};
pub use frames::{read_row_frames, RunFrames};
pub use matcher::{check_descriptors, l2_normalize_rows, MatchOutput, Matcher};
pub use paths::data_mirror;
pub use perturb::{Perturbation, Perturbed, Unit};
pub use scores::{Match, Matches, ScoreMatrix};
