//! The tools `spl reproduce` runs and the typed options of each. A stage
//! carries its tool's options as values; the one builder per tool here
//! (`to_args`) writes them as that tool's command-line options, and nothing
//! reads them back. A field that is `None` leaves the option out, so the
//! tool's own default applies.
//!
//! The stage keys hash `to_args()`, so a change to a builder's output
//! re-runs the stages it feeds (on purpose: the command changed).
//! [`localize_cmd`] and [`match_cmd`] make the commands that the stages and
//! the Table VI timing share.

mod commands;
mod device;
mod eval;
mod matching;
mod perturb;
#[cfg(test)]
mod tests;
mod train;

pub use commands::{eval_cmd, extract_cmd, localize_cmd, match_cmd, perturb_cmd, train_cmd, Torch};
pub use device::{Device, Precision};
pub use eval::{EvalArgs, GroundTruth};
pub use matching::{Distance, MatchArgs, Matcher};
pub use perturb::{Bayer, ExtractArgs, NoiseUnit, PerturbArgs, Perturbation, TorchModel};
pub use train::{Arch, Augment, LearnedInputs, Schedule, TrainArgs};

/// SHA-256 of each tool binary, part of the keys of the stages that run it.
#[derive(Clone, Debug, Default)]
pub struct ToolHashes {
    pub extract: String,
    pub train: String,
    pub localize: String,
    pub matcher: String,
    pub eval: String,
    /// Empty when the sweeps are off (spl-perturb is not needed then).
    pub perturb: String,
}
