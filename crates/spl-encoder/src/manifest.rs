//! The weights manifest (`NAME.json`) and the architecture it describes:
//! plain data and its checks, free of libtorch, so that the parsing of a
//! manifest can be tested and fuzzed on its own (`fuzz/`, which includes
//! this file by path; it names nothing of this crate but its own items).
//! [`crate::weights`] reads and writes manifests and loads the tensors.

use serde::{Deserialize, Serialize};

/// The manifest format written and accepted by this crate.
pub const MANIFEST_FORMAT: &str = "spl-encoder-weights/1";

/// What a weight file is and how to use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`MANIFEST_FORMAT`].
    pub format: String,
    /// Short identifier recorded with every descriptor file.
    pub id: String,
    /// One sentence for people: what these weights are (and are not).
    pub description: String,
    /// True only for the weights the paper used (NetVLAD trained on Pitts30k).
    pub paper_weights: bool,
    /// The architecture the tensors belong to.
    pub architecture: EncoderConfig,
    /// The input normalisation the trunk was trained with.
    pub input: InputNorm,
    /// Order of the flattened VLAD vector: `cluster-major` (index k·D + d).
    pub flatten: String,
    /// File name of the tensors, relative to the manifest.
    pub weights_file: String,
    /// Where the tensors came from: source files and their sha256, fitting
    /// settings, converter version.
    pub provenance: serde_json::Value,
    /// The run record (`spl_core::record`) of the `spl-weights fit` that
    /// made the weights; `None` for manifests written by the converters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record: Option<spl_core::record::RunRecord>,
}

impl Manifest {
    /// A manifest from the bytes of its file, checked: the format and
    /// flatten order this crate knows, and an architecture within bounds
    /// ([`EncoderConfig::check`]). The error is the reason, for the caller
    /// to name the file.
    pub fn parse(bytes: &[u8]) -> std::result::Result<Self, String> {
        let m: Manifest = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        if m.format != MANIFEST_FORMAT {
            return Err(format!(
                "format {:?}, expected {MANIFEST_FORMAT:?}",
                m.format
            ));
        }
        if m.flatten != "cluster-major" {
            return Err(format!(
                "flatten {:?} is not supported (only cluster-major, as Patch-NetVLAD)",
                m.flatten
            ));
        }
        if m.weights_file.is_empty() || m.weights_file.contains('\0') {
            return Err(format!(
                "weights_file {:?} is not a file name",
                m.weights_file
            ));
        }
        m.architecture
            .check()
            .map_err(|e| format!("architecture: {e}"))?;
        Ok(m)
    }
}

/// The most blocks in a trunk, and convolutions in a block.
pub const MAX_BLOCKS: usize = 16;
/// The most channels of a convolution.
pub const MAX_CHANNELS: i64 = 4096;
/// The most NetVLAD clusters.
pub const MAX_CLUSTERS: i64 = 1024;
/// The most values of a VLAD vector (K·D).
pub const MAX_VLAD: i64 = 1 << 20;

/// Architecture of the encoder. [`EncoderConfig::vgg16`] gives the paper's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EncoderConfig {
    /// Output channels of each 3×3 convolution, per block; 2×2 max pooling
    /// follows every block but the last. VGG16: `[[64,64],[128,128],[256;3],[512;3],[512;3]]`.
    pub trunk: Vec<Vec<i64>>,
    /// Input channels (3).
    pub in_channels: i64,
    /// NetVLAD clusters K.
    pub clusters: i64,
    /// Whether the soft-assignment 1×1 convolution has a bias (the released
    /// NetVLAD models have none, SPEC §3).
    pub assignment_bias: bool,
    /// Output dimension of the whitening layer, or `None` for no whitening.
    pub whiten_dim: Option<i64>,
}

impl EncoderConfig {
    /// VGG16 conv1_1…conv5_3 + NetVLAD with `clusters` clusters (+ WPCA).
    pub fn vgg16(clusters: i64, whiten_dim: Option<i64>) -> Self {
        EncoderConfig {
            trunk: vec![
                vec![64, 64],
                vec![128, 128],
                vec![256, 256, 256],
                vec![512, 512, 512],
                vec![512, 512, 512],
            ],
            in_channels: 3,
            clusters,
            assignment_bias: false,
            whiten_dim,
        }
    }

    /// Checks that the architecture is one a manifest can mean: at most
    /// [`MAX_BLOCKS`] blocks of at most [`MAX_BLOCKS`] convolutions, channel
    /// counts in 1..=[`MAX_CHANNELS`], 1 to 4 input channels, 1 to
    /// [`MAX_CLUSTERS`] clusters, a VLAD of at most [`MAX_VLAD`] values and
    /// a whitening dimension in 1..=K·D. Every size this type computes
    /// (descriptor dimension, key shapes) is then free of overflow.
    pub fn check(&self) -> std::result::Result<(), String> {
        let blocks = self.trunk.len();
        if !(1..=MAX_BLOCKS).contains(&blocks) {
            return Err(format!(
                "a trunk of {blocks} blocks (need 1 to {MAX_BLOCKS})"
            ));
        }
        for (b, block) in self.trunk.iter().enumerate() {
            if !(1..=MAX_BLOCKS).contains(&block.len()) {
                return Err(format!(
                    "trunk block {b} has {} convolutions (need 1 to {MAX_BLOCKS})",
                    block.len()
                ));
            }
            if let Some(c) = block.iter().find(|&&c| !(1..=MAX_CHANNELS).contains(&c)) {
                return Err(format!(
                    "trunk block {b} has a convolution of {c} channels (need 1 to {MAX_CHANNELS})"
                ));
            }
        }
        if !(1..=4).contains(&self.in_channels) {
            return Err(format!("in_channels {} (need 1 to 4)", self.in_channels));
        }
        if !(1..=MAX_CLUSTERS).contains(&self.clusters) {
            return Err(format!(
                "clusters {} (need 1 to {MAX_CLUSTERS})",
                self.clusters
            ));
        }
        let vlad = self.clusters * self.feature_dim();
        if vlad > MAX_VLAD {
            return Err(format!(
                "a VLAD of {} clusters × {} channels = {vlad} values (at most {MAX_VLAD})",
                self.clusters,
                self.feature_dim()
            ));
        }
        if let Some(w) = self.whiten_dim.filter(|w| !(1..=vlad).contains(w)) {
            return Err(format!("whiten_dim {w} (need 1 to K·D = {vlad})"));
        }
        Ok(())
    }

    /// Channels of the trunk's output (NetVLAD's D).
    pub fn feature_dim(&self) -> i64 {
        self.trunk
            .last()
            .and_then(|b| b.last())
            .copied()
            .unwrap_or(self.in_channels)
    }

    /// Dimension of the final descriptor.
    pub fn descriptor_dim(&self) -> i64 {
        self.whiten_dim
            .unwrap_or(self.clusters * self.feature_dim())
    }

    /// Indices of the convolutions in torchvision's `features` numbering:
    /// each conv is followed by a ReLU, each block but the last by a pool.
    pub fn conv_indices(&self) -> Vec<usize> {
        let mut out = Vec::new();
        let mut i = 0;
        for (b, block) in self.trunk.iter().enumerate() {
            for _ in block {
                out.push(i);
                i += 2;
            }
            if b + 1 < self.trunk.len() {
                i += 1;
            }
        }
        out
    }

    /// Every parameter the architecture has, with its shape, in file order.
    pub fn expected_keys(&self) -> Vec<(String, Vec<i64>)> {
        let mut keys = Vec::new();
        let mut cin = self.in_channels;
        let idx = self.conv_indices();
        for (n, &cout) in self.trunk.iter().flatten().enumerate() {
            keys.push((format!("encoder.{}.weight", idx[n]), vec![cout, cin, 3, 3]));
            keys.push((format!("encoder.{}.bias", idx[n]), vec![cout]));
            cin = cout;
        }
        let (k, d) = (self.clusters, self.feature_dim());
        keys.push(("pool.centroids".into(), vec![k, d]));
        keys.push(("pool.conv.weight".into(), vec![k, d, 1, 1]));
        if self.assignment_bias {
            keys.push(("pool.conv.bias".into(), vec![k]));
        }
        if let Some(w) = self.whiten_dim {
            keys.push(("WPCA.0.weight".into(), vec![w, k * d, 1, 1]));
            keys.push(("WPCA.0.bias".into(), vec![w]));
        }
        keys
    }
}

/// How pixel values are mapped before the first convolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum InputNorm {
    /// RGB scaled to [0, 1], minus [`IMAGENET_MEAN`], divided by [`IMAGENET_STD`].
    ImagenetRgb,
    /// Channels in BGR order, 0…255, minus `mean` (given in BGR order).
    CaffeBgr { mean: [f32; 3] },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(architecture: &str) -> String {
        format!(
            r#"{{"format":"spl-encoder-weights/1","id":"t","description":"d","paper_weights":false,
            "architecture":{architecture},"input":{{"kind":"imagenet-rgb"}},"flatten":"cluster-major",
            "weights_file":"t.safetensors","provenance":{{}}}}"#
        )
    }

    const TINY: &str = r#"{"trunk":[[4],[5]],"in_channels":3,"clusters":2,"assignment_bias":false,"whiten_dim":null}"#;

    #[test]
    fn a_valid_manifest_parses() {
        let m = Manifest::parse(text(TINY).as_bytes()).unwrap();
        assert_eq!(m.architecture.descriptor_dim(), 10);
        assert_eq!(m.input, InputNorm::ImagenetRgb);
    }

    /// Sizes a manifest declares overflowed the descriptor dimension and
    /// the key shapes (K·D in i64), or meant no network at all.
    #[test]
    fn architectures_out_of_bounds_are_errors_naming_the_field() {
        let arch = |trunk: &str, cin: i64, k: i64, w: &str| {
            format!(
                r#"{{"trunk":{trunk},"in_channels":{cin},"clusters":{k},"assignment_bias":false,"whiten_dim":{w}}}"#
            )
        };
        for (arch, want) in [
            (arch("[[512]]", 3, i64::MAX, "null"), "clusters"),
            (arch("[[4096]]", 3, 1024, "null"), "VLAD"),
            (arch("[]", 3, 2, "null"), "0 blocks"),
            (arch("[[]]", 3, 2, "null"), "0 convolutions"),
            (arch("[[-4]]", 3, 2, "null"), "-4 channels"),
            (arch("[[4]]", 0, 2, "null"), "in_channels"),
            (arch("[[4]]", 3, 0, "null"), "clusters 0"),
            (arch("[[4]]", 3, 2, "9"), "whiten_dim 9"),
        ] {
            let e = Manifest::parse(text(&arch).as_bytes()).unwrap_err();
            assert!(
                e.contains("architecture") && e.contains(want),
                "{arch}: {e}"
            );
        }
        let e = Manifest::parse(text(TINY).replace("t.safetensors", "").as_bytes()).unwrap_err();
        assert!(e.contains("weights_file"), "{e}");
        let e = Manifest::parse(b"{\"format\":").unwrap_err();
        assert!(e.contains("EOF"), "{e}");
    }
}
