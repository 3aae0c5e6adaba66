//! The network that turns a preprocessed batch into descriptors: our
//! VGG16-NetVLAD ([`Loaded`] weights) or a TorchScript module
//! ([`TorchScript`]). [`crate::extract`] only sees this.

use crate::error::Result;
use crate::net::Precision;
use crate::preprocess::Normalise;
use crate::torchscript::TorchScript;
use crate::weights::Loaded;
use std::path::Path;
use tch::Tensor;

/// The front-end network of an extraction.
pub enum FrontEnd<'a> {
    /// Our VGG16-NetVLAD(+WPCA) with weights from a manifest.
    Native(&'a mut Loaded),
    /// Any TorchScript descriptor network (`spl-extract --model`).
    TorchScript(&'a mut TorchScript),
}

impl FrontEnd<'_> {
    /// The file whose sha256 identifies the network's weights.
    pub fn weights_file(&self) -> &Path {
        match self {
            FrontEnd::Native(l) => &l.weights_path,
            FrontEnd::TorchScript(t) => &t.path,
        }
    }

    /// The sha256 of [`FrontEnd::weights_file`].
    pub fn sha256(&self) -> Result<String> {
        Ok(match self {
            FrontEnd::Native(l) => spl_core::sha256_file(&l.weights_path)?,
            FrontEnd::TorchScript(t) => t.sha256.clone(),
        })
    }

    /// What a partial run's fingerprint holds of the network, its weights
    /// being `sha256`: the sha alone for ours (as before TorchScript models
    /// were taken, so that older partial runs resume), the kind, sha,
    /// normalisation and L2 option for a TorchScript model.
    pub fn fingerprint_key(&self, sha256: &str) -> String {
        match self {
            FrontEnd::Native(_) => sha256.to_string(),
            FrontEnd::TorchScript(t) => format!(
                "torchscript {sha256} {} l2 {}",
                serde_json::to_string(&t.input).unwrap_or_default(),
                t.l2_normalise
            ),
        }
    }

    /// How images are normalised for it.
    pub fn normalise(&self) -> Normalise {
        match self {
            FrontEnd::Native(l) => Normalise::from(&l.manifest.input),
            FrontEnd::TorchScript(t) => t.input.clone(),
        }
    }

    /// The descriptor dimension when known before any batch (ours).
    pub fn known_dim(&self) -> Option<i64> {
        match self {
            FrontEnd::Native(l) => Some(l.manifest.architecture.descriptor_dim()),
            FrontEnd::TorchScript(_) => None,
        }
    }

    /// Readies the network for `precision` (bf16: our trunk, or the whole
    /// TorchScript module, in bfloat16).
    pub fn prepare(&mut self, precision: Precision) {
        if precision != Precision::Bf16 {
            return;
        }
        match self {
            FrontEnd::Native(l) => l.encoder.trunk_to_bf16_channels_last(),
            FrontEnd::TorchScript(t) => t.to_bf16(),
        }
    }

    /// The descriptors `[B, D]` (float32) of the float32 batch `x`.
    pub fn forward(&mut self, x: &Tensor, precision: Precision) -> Result<Tensor> {
        match self {
            FrontEnd::Native(l) => Ok(tch::no_grad(|| l.encoder.forward_with(x, precision))),
            FrontEnd::TorchScript(t) => match precision {
                Precision::Fp32 => t.forward(x),
                Precision::Bf16 => t.forward(&x.to_kind(tch::Kind::BFloat16)),
            },
        }
    }

    /// The sidecar's `"weights"` (`sha256` of the weights file).
    pub fn weights_json(&self, sha256: &str) -> serde_json::Value {
        match self {
            FrontEnd::Native(l) => serde_json::json!({
                "id": l.manifest.id,
                "description": l.manifest.description,
                "paper_weights": l.manifest.paper_weights,
                "manifest": l.manifest_path.display().to_string(),
                "file": l.weights_path.display().to_string(),
                "sha256": sha256,
            }),
            FrontEnd::TorchScript(t) => serde_json::json!({
                "id": t.id(),
                "kind": "torchscript",
                "description": "a TorchScript descriptor network (spl-extract --model), not \
                                VGG16-NetVLAD",
                "paper_weights": false,
                "file": t.path.display().to_string(),
                "sha256": sha256,
                "l2_normalise": t.l2_normalise,
            }),
        }
    }

    /// The sidecar's `"preprocessing"."input"`.
    pub fn input_json(&self) -> serde_json::Value {
        match self {
            FrontEnd::Native(l) => serde_json::to_value(&l.manifest.input),
            FrontEnd::TorchScript(t) => serde_json::to_value(&t.input),
        }
        .unwrap_or_default()
    }
}
