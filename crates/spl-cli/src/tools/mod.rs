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
mod eval;
mod matching;
mod perturb;
#[cfg(test)]
mod tests;
mod train;

pub use commands::{eval_cmd, extract_cmd, localize_cmd, match_cmd, perturb_cmd, train_cmd, Torch};
pub use eval::{EvalArgs, GroundTruth};
pub use matching::{Distance, MatchArgs, Matcher};
pub use perturb::{Bayer, ExtractArgs, NoiseUnit, PerturbArgs, Perturbation};
pub use train::{Arch, Augment, LearnedInputs, Schedule, TrainArgs};

/// Where extraction, training and localisation run (`--device` of the
/// libtorch tools).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Device {
    /// CUDA when the libtorch in use has it and a GPU is visible, else CPU.
    Auto,
    /// Always the CPU.
    Cpu,
    /// The first CUDA GPU.
    Cuda,
}

impl Device {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Device::Auto => "auto",
            Device::Cpu => "cpu",
            Device::Cuda => "cuda",
        }
    }
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_arg())
    }
}

/// The encoder's precision (`spl-extract --precision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// float32 (default here, so the report's numbers are the same on every machine).
    Fp32,
    /// bfloat16 convolutions in the encoder trunk (fast only with AMX, AVX512-BF16 or CUDA;
    /// spl-extract warns where it is slow).
    Bf16,
    /// spl-extract's choice: bf16 on CUDA or a CPU with AMX or AVX512-BF16, fp32 elsewhere. The
    /// descriptors, and so every number, then depend on the machine; each sidecar records what ran.
    Auto,
}

impl Precision {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Precision::Fp32 => "fp32",
            Precision::Bf16 => "bf16",
            Precision::Auto => "auto",
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_arg())
    }
}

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
