//! The SPL and DeepSeqSLAM networks of spl: training by back-propagation
//! through time on precomputed descriptors, checkpoints, localisation and
//! streaming inference.
//!
//! - [`network`]: the networks (SPEC §2) with PyTorch parameter names, a fast
//!   path that computes input-to-hidden products once per frame, and the
//!   `nn::lstm` reference path it is tested against;
//! - [`windows`]: the window/label convention (class `k` = frames
//!   `k … k+TW−1`, reporting frame `k+TW−1`; all `N−TW+1` windows used);
//! - [`positions`]: position files and transforms (standardise × 500,
//!   DeepSeqSLAM's `1000·(2p−1)`, none);
//! - [`train`]: Adam + reduce-on-plateau training runs with checkpoints and resume;
//! - [`augment`]: optional training-time augmentation (windows resampled at
//!   other speeds, noise and drift on the reference positions), off by default;
//! - [`checkpoint`]: safetensors + JSON checkpoints, strict loading;
//! - [`localize`]: score matrices `[reference frames × query frames]` and
//!   the frame-by-frame [`localize::Streamer`].
//!
//! It links libtorch (through `tch`) and builds on `spl-core`'s types; it must
//! not depend on the encoder (descriptors come in as `.npy` files).

pub mod augment;
mod bptt;
pub mod checkpoint;
pub mod config;
pub mod error;
mod kernels;
pub mod localize;
pub mod network;
pub mod optim;
pub mod positions;
pub mod train;
pub mod windows;

pub use augment::Augment;
pub use bptt::{StepGrads, Workspace};
pub use checkpoint::{CheckpointMeta, Fit, Preprocess, Trained};
pub use config::{Arch, Config, Inputs};
pub use error::{Error, Result};
pub use localize::{score_traversal, ScoreKind, StreamMatch, Streamer};
pub use network::{Frames, Model, Windows};
pub use positions::{PositionMode, PositionTransform};
pub use train::{Engine, EpochLog, TrainParams, TrainRun, Trainer};
