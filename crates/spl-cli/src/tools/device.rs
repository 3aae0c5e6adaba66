//! Where the libtorch tools run and at what precision the encoder does.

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
