//! VGG16 trunk + NetVLAD + optional WPCA, exactly as SPEC §3.
//!
//! Variable paths reproduce the Patch-NetVLAD `state_dict` keys, so a
//! converted checkpoint loads with no mapping table: `encoder.{i}.weight` /
//! `encoder.{i}.bias` with `i` the index in torchvision's `vgg16.features`
//! (0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28), `pool.centroids`
//! `[K, D]`, `pool.conv.weight` `[K, D, 1, 1]` (and `pool.conv.bias` when
//! the soft assignment has a bias), `WPCA.0.weight` `[out, K·D, 1, 1]` and
//! `WPCA.0.bias` `[out]`.

use serde::{Deserialize, Serialize};
use tch::{nn, Kind, Tensor};

pub use crate::manifest::EncoderConfig;

/// Numerical precision of a forward pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// float32 everywhere (default).
    #[default]
    Fp32,
    /// bfloat16 channels-last convolutions (oneDNN/AMX on CPUs that have it);
    /// NetVLAD and whitening still run in float32.
    Bf16,
}

/// The `--precision` option: a [`Precision`], or `auto` to let the device decide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum PrecisionChoice {
    /// bf16 where it is fast (CUDA, or a CPU with AMX or AVX512-BF16), else fp32.
    #[default]
    Auto,
    /// float32 everywhere.
    Fp32,
    /// bfloat16 trunk, even where it is slow.
    Bf16,
}

/// The precision a run uses, why, and any warning to print.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PrecisionResolution {
    /// What was asked for.
    pub asked: PrecisionChoice,
    /// What runs.
    pub used: Precision,
    /// One line, e.g. `auto: fp32, CPU has no AMX or AVX512-BF16`.
    pub reason: String,
    /// Set when the choice will be slow (bf16 asked for on a CPU without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

/// Resolves `--precision` for a device: `cuda` says whether the network runs
/// on a GPU, `cpu` is the CPU it runs on otherwise (read by
/// [`spl_torch::cpu::detect`]; recorded in [`spl_torch::Runtime`]).
///
/// bfloat16 pays only with hardware for it: on an AVX2-only CPU oneDNN
/// emulates it and the VGG16 trunk ran 9× slower than in float32 (SPEC §9),
/// while with AMX it ran 3–7× faster (docs/benchmarks/encoder.md). So `auto` is
/// bf16 on CUDA and on CPUs with AMX or AVX512-BF16, fp32 elsewhere.
pub fn resolve_precision(
    asked: PrecisionChoice,
    cuda: bool,
    cpu: &spl_torch::cpu::CpuInfo,
) -> PrecisionResolution {
    let f = &cpu.flags;
    let (fast, why) = if cuda {
        (true, "CUDA".to_string())
    } else if f.amx_bf16 && f.amx_tile {
        (true, "CPU has AMX (amx_bf16, amx_tile)".to_string())
    } else if f.avx512_bf16 {
        (true, "CPU has AVX512-BF16".to_string())
    } else {
        (false, "CPU has no AMX or AVX512-BF16".to_string())
    };
    let model = cpu.model_name.as_deref().unwrap_or("this CPU");
    match asked {
        PrecisionChoice::Auto => PrecisionResolution {
            asked,
            used: if fast {
                Precision::Bf16
            } else {
                Precision::Fp32
            },
            reason: format!("auto: {}, {why}", if fast { "bf16" } else { "fp32" }),
            warning: None,
        },
        PrecisionChoice::Fp32 => PrecisionResolution {
            asked,
            used: Precision::Fp32,
            reason: format!("fp32 as asked ({why})"),
            warning: None,
        },
        PrecisionChoice::Bf16 => PrecisionResolution {
            asked,
            used: Precision::Bf16,
            reason: format!("bf16 as asked ({why})"),
            warning: (!fast).then(|| {
                format!(
                    "--precision bf16 on {model}, which has no AMX or AVX512-BF16: bf16 \
                     convolutions are emulated there and run several times slower than fp32 \
                     (6-9x on an AVX2-only AMD EPYC); --precision auto or fp32 is faster"
                )
            }),
        },
    }
}

/// The encoder network. Build it inside a `VarStore`, then load weights with
/// [`crate::weights::load_strict`].
#[derive(Debug)]
pub struct Encoder {
    pub config: EncoderConfig,
    convs: Vec<nn::Conv2D>,
    centroids: Tensor,
    assign: nn::Conv2D,
    wpca: Option<nn::Conv2D>,
}

/// `x / max(‖x‖₂, 1e-12)` along `dim`, as `torch.nn.functional.normalize`.
pub fn l2n(x: &Tensor, dim: i64) -> Tensor {
    let n = x
        .norm_scalaropt_dim(2, [dim].as_slice(), true)
        .clamp_min(1e-12);
    x / n
}

impl Encoder {
    /// Creates the variables under `p` (zero-initialised; load weights next).
    pub fn new(p: &nn::Path, config: EncoderConfig) -> Self {
        let enc = p / "encoder";
        let idx = config.conv_indices();
        let mut cin = config.in_channels;
        let mut convs = Vec::new();
        let cc = nn::ConvConfig {
            padding: 1,
            ws_init: nn::Init::Const(0.0),
            bs_init: nn::Init::Const(0.0),
            ..Default::default()
        };
        for (n, &cout) in config.trunk.iter().flatten().enumerate() {
            convs.push(nn::conv2d(&enc / idx[n], cin, cout, 3, cc));
            cin = cout;
        }
        let (k, d) = (config.clusters, config.feature_dim());
        let pool = p / "pool";
        let centroids = pool.zeros("centroids", &[k, d]);
        let assign = nn::conv2d(
            &pool / "conv",
            d,
            k,
            1,
            nn::ConvConfig {
                bias: config.assignment_bias,
                ws_init: nn::Init::Const(0.0),
                bs_init: nn::Init::Const(0.0),
                ..Default::default()
            },
        );
        let wpca = config.whiten_dim.map(|w| {
            nn::conv2d(
                p / "WPCA" / 0,
                k * d,
                w,
                1,
                nn::ConvConfig {
                    ws_init: nn::Init::Const(0.0),
                    bs_init: nn::Init::Const(0.0),
                    ..Default::default()
                },
            )
        });
        Encoder {
            config,
            convs,
            centroids,
            assign,
            wpca,
        }
    }

    /// The trunk's output: conv5_3 **before** its ReLU.
    ///
    /// # Shapes
    /// `x`: `[B, 3, H, W]` → `[B, D, H/16, W/16]` (floor at each pool).
    pub fn features(&self, x: &Tensor) -> Tensor {
        let mut x = x.shallow_clone();
        let mut n = 0;
        let last_block = self.config.trunk.len() - 1;
        for (b, block) in self.config.trunk.iter().enumerate() {
            for j in 0..block.len() {
                x = x.apply(&self.convs[n]);
                n += 1;
                if !(b == last_block && j + 1 == block.len()) {
                    x = x.relu();
                }
            }
            if b < last_block {
                x = x.max_pool2d([2, 2], [2, 2], [0, 0], [1, 1], false);
            }
        }
        x
    }

    /// NetVLAD of trunk features: normalise locations, soft-assign, aggregate
    /// residuals, intra-normalise, flatten cluster-major, L2-normalise.
    ///
    /// # Shapes
    /// `f`: `[B, D, H, W]` → `[B, K·D]`.
    pub fn vlad(&self, f: &Tensor) -> Tensor {
        let f = l2n(&f.to_kind(Kind::Float), 1);
        let (b, d) = (f.size()[0], f.size()[1]);
        let k = self.config.clusters;
        let a = f
            .apply(&self.assign)
            .view([b, k, -1])
            .softmax(1, Kind::Float);
        let x = f.view([b, d, -1]);
        // Σ_i a_k(i)·x_i − c_k·Σ_i a_k(i)
        let v = a.bmm(&x.transpose(1, 2))
            - self.centroids.unsqueeze(0) * a.sum_dim_intlist([2].as_slice(), true, Kind::Float);
        let v = l2n(&v, 2).view([b, k * d]);
        l2n(&v, 1)
    }

    /// Whitening (when configured) and the final L2 normalisation.
    ///
    /// # Shapes
    /// `v`: `[B, K·D]` → `[B, out]`.
    pub fn whiten(&self, v: &Tensor) -> Tensor {
        match &self.wpca {
            None => v.shallow_clone(),
            Some(w) => {
                let b = v.size()[0];
                let y = v.view([b, -1, 1, 1]).apply(w).view([b, -1]);
                l2n(&y, 1)
            }
        }
    }

    /// The full descriptor of preprocessed images.
    ///
    /// # Shapes
    /// `x`: `[B, 3, H, W]` → `[B, descriptor_dim]`, unit L2 rows, float32.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.whiten(&self.vlad(&self.features(x)))
    }

    /// Runs the trunk in `precision`; with bf16 the trunk's weights must have
    /// been converted with [`Encoder::trunk_to_bf16_channels_last`].
    pub fn forward_with(&self, x: &Tensor, precision: Precision) -> Tensor {
        match precision {
            Precision::Fp32 => self.forward(x),
            Precision::Bf16 => {
                let x = channels_last(&x.to_kind(Kind::BFloat16));
                let f = self.features(&x).to_kind(Kind::Float);
                self.whiten(&self.vlad(&f))
            }
        }
    }

    /// Converts the trunk's convolutions to bfloat16 in channels-last layout
    /// (NetVLAD and whitening stay float32).
    pub fn trunk_to_bf16_channels_last(&mut self) {
        tch::no_grad(|| {
            for c in &mut self.convs {
                c.ws = channels_last(&c.ws.to_kind(Kind::BFloat16));
                if let Some(b) = &c.bs {
                    c.bs = Some(b.to_kind(Kind::BFloat16));
                }
            }
        });
    }
}

/// A `[N, C, H, W]` tensor with channels-last strides (same shape and values).
pub fn channels_last(x: &Tensor) -> Tensor {
    x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vgg16_conv_indices_match_torchvision() {
        assert_eq!(
            EncoderConfig::vgg16(64, None).conv_indices(),
            vec![0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28]
        );
    }

    #[test]
    fn patch_netvlad_key_layout() {
        let keys = EncoderConfig::vgg16(64, Some(4096)).expected_keys();
        assert_eq!(keys.len(), 13 * 2 + 2 + 2);
        assert!(keys.contains(&("WPCA.0.weight".into(), vec![4096, 32768, 1, 1])));
        assert!(keys.contains(&("pool.conv.weight".into(), vec![64, 512, 1, 1])));
        assert!(keys.contains(&("encoder.28.weight".into(), vec![512, 512, 3, 3])));
        assert_eq!(EncoderConfig::vgg16(64, Some(4096)).descriptor_dim(), 4096);
        assert_eq!(EncoderConfig::vgg16(8, None).descriptor_dim(), 4096);
    }

    fn cpu(flags: spl_torch::cpu::CpuFlags) -> spl_torch::cpu::CpuInfo {
        spl_torch::cpu::CpuInfo {
            vendor: None,
            model_name: Some("Test CPU".into()),
            flags,
            source: "test",
        }
    }

    fn avx2_only() -> spl_torch::cpu::CpuInfo {
        cpu(spl_torch::cpu::CpuFlags {
            avx2: true,
            ..Default::default()
        })
    }

    fn amx() -> spl_torch::cpu::CpuInfo {
        cpu(spl_torch::cpu::CpuFlags {
            avx2: true,
            avx512f: true,
            amx_bf16: true,
            amx_tile: true,
            ..Default::default()
        })
    }

    #[test]
    fn auto_is_fp32_on_a_cpu_without_bf16_hardware() {
        let r = resolve_precision(PrecisionChoice::Auto, false, &avx2_only());
        assert_eq!(r.used, Precision::Fp32);
        assert_eq!(r.reason, "auto: fp32, CPU has no AMX or AVX512-BF16");
        assert_eq!(r.warning, None);
        // AVX-512 without its BF16 extension is not enough either.
        let mut c = avx2_only();
        c.flags.avx512f = true;
        assert_eq!(
            resolve_precision(PrecisionChoice::Auto, false, &c).used,
            Precision::Fp32
        );
    }

    #[test]
    fn auto_is_bf16_with_amx_avx512_bf16_or_cuda() {
        let r = resolve_precision(PrecisionChoice::Auto, false, &amx());
        assert_eq!(r.used, Precision::Bf16);
        assert_eq!(r.reason, "auto: bf16, CPU has AMX (amx_bf16, amx_tile)");
        let mut c = avx2_only();
        c.flags.avx512_bf16 = true;
        let r = resolve_precision(PrecisionChoice::Auto, false, &c);
        assert_eq!(
            (r.used, r.reason.as_str()),
            (Precision::Bf16, "auto: bf16, CPU has AVX512-BF16")
        );
        let r = resolve_precision(PrecisionChoice::Auto, true, &avx2_only());
        assert_eq!(
            (r.used, r.reason.as_str()),
            (Precision::Bf16, "auto: bf16, CUDA")
        );
    }

    #[test]
    fn explicit_choices_are_kept_and_slow_bf16_warns() {
        let r = resolve_precision(PrecisionChoice::Bf16, false, &avx2_only());
        assert_eq!(r.used, Precision::Bf16);
        let w = r.warning.unwrap();
        assert!(w.contains("Test CPU") && w.contains("slower"), "{w}");
        let r = resolve_precision(PrecisionChoice::Bf16, false, &amx());
        assert_eq!((r.used, r.warning), (Precision::Bf16, None));
        let r = resolve_precision(PrecisionChoice::Fp32, true, &amx());
        assert_eq!(r.used, Precision::Fp32);
        assert_eq!(r.reason, "fp32 as asked (CUDA)");
    }

    #[test]
    fn variables_match_expected_keys() {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let cfg = EncoderConfig {
            trunk: vec![vec![4], vec![6, 5]],
            in_channels: 3,
            clusters: 3,
            assignment_bias: true,
            whiten_dim: Some(7),
        };
        let _e = Encoder::new(&vs.root(), cfg.clone());
        let vars = vs.variables();
        let expected = cfg.expected_keys();
        assert_eq!(vars.len(), expected.len());
        for (k, shape) in expected {
            assert_eq!(vars[&k].size(), shape, "{k}");
        }
    }
}
