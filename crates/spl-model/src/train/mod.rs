//! BPTT training on a reference traversal, with checkpoints and resume.
//!
//! Cross-entropy over the `N − TW + 1` windows (class `k` = window of frames
//! `k … k+TW−1`, see [`crate::windows`]), Adam (lr 1e-3, weight decay 0),
//! reduce-on-plateau on top-1 accuracy (factor 0.1, patience 100, min lr
//! 1e-6, stepped once per epoch), the whole traversal as one batch (paper
//! §III-B and DeepSeqSLAM). The top-1 of an epoch is measured on that epoch's
//! forward pass, before its update (as DeepSeqSLAM reports it).
//!
//! Optional augmentation ([`crate::augment`]: windows resampled at other
//! speeds, noise and drift on the reference positions), off by default,
//! changes what an epoch trains on and what its loss and top-1 mean.
//!
//! A run folder holds `model.{safetensors,json}` (final), `checkpoint/`
//! (weights, Adam moments and trainer state, written every
//! `checkpoint_every` epochs and at the end), `train_log.csv` and `run.json`.
//! A run resumes from `checkpoint/` and continues bit-for-bit as the
//! uninterrupted run would on the same machine and thread count; settings
//! that differ from the checkpoint's are refused, each named with both values.
//! A run claims its folder first ([`spl_core::staging::Claim`]): a second
//! training into the same folder fails at once, naming the first one's pid.
//! `force` over an existing run trains beside it and swaps the finished run
//! in ([`spl_core::staging`]), so a kill never leaves the folder without a
//! complete run. Training whose loss or weights stop being finite stops
//! with [`Error::Diverged`](crate::Error::Diverged) before anything of the
//! diverged epoch is written.
//!
//! When `spl-extract --skip-bad` left images out, reference row `r` is frame
//! `reference_row_frames[r]` of the traversal; the caller pairs rows with
//! their positions ([`crate::positions::positions_of_rows`]). Windows are
//! runs of `TW` consecutive *rows*: a window across a skipped image simply
//! steps over it, as the robot's sequence of usable images does.
//!
//! The parts: `params` (hyper-parameters and their checks), `trainer` (the
//! network, its epochs and batches), `state` (checkpoint save, load and the
//! resume check), `fingerprint` (what differs between two fingerprints, by
//! field path; `spl-train` names the fields by its options), `log`
//! (`train_log.csv`) and `run` (a whole run into a folder).

pub(crate) mod fingerprint;
mod log;
mod params;
mod run;
mod state;
mod trainer;

pub use fingerprint::{fingerprint_differences, FieldDifference};
pub use log::{read_log, write_log, EpochLog};
pub use params::{Engine, TrainParams};
pub use run::TrainRun;
pub use state::TrainState;
pub use trainer::Trainer;

#[cfg(test)]
mod tests;
