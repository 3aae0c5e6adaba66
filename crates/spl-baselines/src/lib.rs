//! Classical place-recognition matchers of spl, each behind [`spl_core::Matcher`].
//!
//! This crate owns the methods the paper compares against (SPEC §4): single-frame
//! pairwise matching ([`pairwise`]), SeqSLAM exactly as OpenSeqSLAM ([`seqslam`]),
//! Delta Descriptors ([`delta`]), an HMM/Viterbi sequence matcher after Hansen &
//! Browning ([`hmm`]), ABLE's concatenated-sequence matching ([`able`]) and
//! Vysotska & Stachniss's lazy graph search OPR ([`opr`]) and its offline
//! shortest-path predecessor ISM ([`ism`]), Neubert et al.'s minicolumn
//! network MCN ([`mcn`]), a filter beyond the paper that fuses vision with
//! imperfect positions ([`fusion`]), plus the
//! patch-normalised pixel front-end that lets SeqSLAM run on raw images
//! ([`pixel`]). Every method follows the same shape (linfa's): an `XParams`
//! builder holding the reference defaults, `check()` that rejects invalid values
//! with an error naming the value, and the validated matcher that does the work.
//!
//! All outputs are `[reference × query]` score matrices, **higher = better**, with
//! NaN columns for queries a method cannot score. Sequence methods return their
//! matrices in column-major memory order (each query's column is contiguous), which
//! is how they are computed; indexing and iteration are unaffected.
//!
//! The heavy methods are computed in bands of query columns ([`difference`]), in
//! parallel across cores with rayon, so that no full difference matrix is ever held:
//! only the output score matrix (`4·N_ref·N_query` bytes) and one band per worker.
//!
//! [`naive`] holds straightforward single-threaded transcriptions of the reference
//! code (OpenSeqSLAM's MATLAB, Delta Descriptors' numpy) used to cross-check the
//! fast versions and as the benchmark baseline.
//!
//! This crate must not depend on libtorch or on any other spl crate than `spl-core`.
//!
//! ```
//! use spl_baselines::{SeqSlamParams, SearchWindow};
//! use spl_core::Matcher;
//!
//! // 40 frames of 16-d descriptors (hashed values); the query is the reference, brighter.
//! let h = |x: u64| (x.wrapping_mul(0x9E3779B97F4A7C15) >> 56) as f32;
//! let reference = ndarray::Array2::from_shape_fn((40, 16), |(t, k)| h((t * 16 + k) as u64));
//! let query = reference.mapv(|v| v + 3.0);
//!
//! let seqslam = SeqSlamParams::new().ds(10).window(SearchWindow::Centred).check()?;
//! let out = seqslam.match_traversals(reference.view(), query.view())?;
//! assert_eq!(out.scores.scores.dim(), (40, 40)); // [reference × query], higher = better
//! assert!(out.matches.best[0].is_none()); // border queries are not scored
//! assert_eq!(out.matches.best[20].map(|m| m.reference), Some(20));
//!
//! // Invalid parameters fail before any work, naming the value.
//! let err = SeqSlamParams::new().ds(9).check().unwrap_err();
//! assert!(err.to_string().contains("ds = 9"));
//! # Ok::<(), spl_core::Error>(())
//! ```

pub mod able;
pub mod delta;
pub mod difference;
pub mod error;
pub mod fusion;
pub mod hmm;
pub mod ism;
pub mod length;
pub mod mcn;
pub mod naive;
pub mod opr;
pub mod pairwise;
pub mod pixel;
pub mod quick;
pub mod run;
pub mod seqslam;
mod simd;
mod validate;
pub mod vpr;

pub use able::{Able, AbleDistance, AbleParams};
pub use delta::{delta_descriptors, DeltaDescriptors, DeltaParams};
pub use difference::{Difference, DifferenceSource};
pub use error::{Error, Result};
pub use fusion::{Fusion, FusionFilter, FusionParams, FusionStep};
pub use hmm::{Hmm, HmmParams};
pub use ism::{FanOutWindow, Ism, IsmParams, IsmSolution};
pub use length::MinFrames;
pub use mcn::{Mcn, McnParams, McnProjection, McnTies};
pub use opr::{Opr, OprOutput, OprParams};
pub use pairwise::{Metric, Pairwise, PairwiseParams};
pub use pixel::{PixelFrontEnd, PixelParams};
pub use seqslam::{SearchWindow, SeqSlam, SeqSlamParams};
pub use vpr::{Vpr, VprParams};
