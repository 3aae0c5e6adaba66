//! The frozen CNN front-end of SPL: VGG16 conv1_1…conv5_3 + NetVLAD (+ WPCA).
//!
//! This crate owns everything between an image file and its descriptor:
//! preprocessing ([`preprocess`]; raw Bayer images demosaiced by
//! [`bayer`]), the network ([`net`], exactly SPEC §3), weight manifests
//! and strict safetensors loading ([`weights`]), fitting NetVLAD centroids
//! and PCA whitening on a reference traversal for the offline default
//! weights ([`fit`]), and batched, resumable extraction to `.npy`
//! ([`extract`]; one slice of the images on each of many machines with
//! [`shard`]), by our network or by any TorchScript one
//! ([`torchscript`]; the two behind [`frontend::FrontEnd`]). It runs on
//! libtorch through `tch`; it must not know about sequence models, matchers
//! or evaluation.

pub mod bayer;
pub mod error;
pub mod extract;
pub mod fit;
pub mod frontend;
pub mod manifest;
pub mod net;
pub mod preprocess;
pub mod shard;
pub mod torchscript;
pub mod weights;

pub use bayer::Bayer;
pub use error::{Error, Result};
pub use frontend::FrontEnd;
pub use net::{
    resolve_precision, Encoder, EncoderConfig, Precision, PrecisionChoice, PrecisionResolution,
};
pub use preprocess::{InputNorm, Normalise, Resize};
pub use shard::Shard;
pub use torchscript::TorchScript;
pub use weights::Manifest;
