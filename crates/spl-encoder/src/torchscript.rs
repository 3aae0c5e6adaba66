//! Any TorchScript descriptor network as the front-end (`spl-extract --model`).
//!
//! A traced or scripted module (`torch.jit.trace` / `torch.jit.script`,
//! saved with `.save`) is loaded with libtorch's `CModule` and fed the same
//! preprocessed `[B, 3, H, W]` float32 batches as our VGG16-NetVLAD, with the
//! normalisation given on the command line ([`Normalise`]). Its output must
//! be one descriptor row per image: a 2-D floating-point tensor `[B, D]`, the
//! same `D` for every batch; anything else, and an input the module refuses,
//! is an error naming the model file and what was fed.

use crate::error::{Error, Result};
use crate::net::l2n;
use crate::preprocess::Normalise;
use std::path::{Path, PathBuf};
use tch::{CModule, Device, IValue, Kind, Tensor};

/// A loaded TorchScript network and how its input and output are treated.
pub struct TorchScript {
    module: CModule,
    /// The model file.
    pub path: PathBuf,
    /// The model file's sha256 (hex).
    pub sha256: String,
    /// The normalisation of its input.
    pub input: Normalise,
    /// Whether its output rows are scaled to unit L2 norm.
    pub l2_normalise: bool,
    device: Device,
    /// The descriptor dimension, once a batch has gone through.
    dim: Option<i64>,
}

impl TorchScript {
    /// Loads the module at `path` onto `device`, in evaluation mode.
    pub fn load(path: &Path, device: Device, input: Normalise, l2_normalise: bool) -> Result<Self> {
        let sha256 = spl_core::sha256_file(path)?;
        let mut module = CModule::load_on_device(path, device).map_err(|e| Error::Model {
            path: path.to_path_buf(),
            reason: format!(
                "cannot be loaded as a TorchScript module (one saved by torch.jit.script(..).save \
                 or torch.jit.trace(..).save, with a PyTorch whose format libtorch {} reads): {e}",
                spl_torch::libtorch_version().unwrap_or_else(|| "?".into())
            ),
        })?;
        module.f_set_eval()?;
        Ok(TorchScript {
            module,
            path: path.to_path_buf(),
            sha256,
            input,
            l2_normalise,
            device,
            dim: None,
        })
    }

    /// The id written as the weights id: `torchscript:<file name>@<first 12
    /// hex digits of its sha256>`.
    pub fn id(&self) -> String {
        let name = self
            .path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        format!("torchscript:{name}@{}", &self.sha256[..12])
    }

    /// Converts the module's parameters and buffers to bfloat16: batches are
    /// then fed as bfloat16 and the output read back as float32.
    pub fn to_bf16(&mut self) {
        self.module.to(self.device, Kind::BFloat16, false);
    }

    fn error(&self, reason: String) -> Error {
        Error::Model {
            path: self.path.clone(),
            reason,
        }
    }

    /// The descriptors `[B, D]` (float32, unit rows with `l2_normalise`) of
    /// the batch `x` (`[B, 3, H, W]`, float32 or bfloat16), checked.
    pub fn forward(&mut self, x: &Tensor) -> Result<Tensor> {
        let b = x.size()[0];
        let fed = format!(
            "a {} {} tensor on {} ({} images, normalised as {})",
            shape(&x.size()),
            kind_name(x.kind()),
            device_name(x.device()),
            b,
            serde_json::to_string(&self.input).unwrap_or_default()
        );
        let out = tch::no_grad(|| self.module.forward_is(&[IValue::Tensor(x.shallow_clone())]))
            .map_err(|e| {
                // libtorch's message ends with the error itself, after the
                // TorchScript traceback: that line first, the whole after.
                let text = e.to_string();
                let last = text.lines().rev().find(|l| !l.trim().is_empty());
                self.error(format!(
                    "refused its input, {fed}: {}\nlibtorch's whole message:\n{text}",
                    last.unwrap_or("(no message)").trim()
                ))
            })?;
        let y = match out {
            IValue::Tensor(t) => t,
            other => {
                return Err(self.error(format!(
                    "returned {} for {fed}; spl-extract needs one tensor [B, D], a descriptor row \
                     per image",
                    ivalue_name(&other)
                )))
            }
        };
        let size = y.size();
        if size.len() != 2 || size[0] != b {
            return Err(self.error(format!(
                "returned a {} tensor for {fed}; spl-extract needs [B, D] = [{b}, D], a \
                 descriptor row per image",
                shape(&size)
            )));
        }
        if !matches!(
            y.kind(),
            Kind::Float | Kind::Double | Kind::Half | Kind::BFloat16
        ) {
            return Err(self.error(format!(
                "returned {} values for {fed}; descriptors must be floating point",
                kind_name(y.kind())
            )));
        }
        match self.dim {
            Some(d) if d != size[1] => {
                return Err(self.error(format!(
                    "returned {} columns for {fed}, but {d} for an earlier batch; the descriptor \
                     dimension must not depend on the input",
                    size[1]
                )))
            }
            _ => self.dim = Some(size[1]),
        }
        let y = y.to_kind(Kind::Float);
        Ok(if self.l2_normalise { l2n(&y, 1) } else { y })
    }
}

/// `[2, 3, 224, 224]`.
fn shape(s: &[i64]) -> String {
    let dims: Vec<String> = s.iter().map(i64::to_string).collect();
    format!("[{}]", dims.join(", "))
}

fn kind_name(k: Kind) -> String {
    match k {
        Kind::Float => "float32".into(),
        Kind::Double => "float64".into(),
        Kind::Half => "float16".into(),
        Kind::BFloat16 => "bfloat16".into(),
        other => format!("{other:?}"),
    }
}

fn device_name(d: Device) -> String {
    match d {
        Device::Cuda(i) => format!("cuda:{i}"),
        Device::Cpu => "cpu".into(),
        other => format!("{other:?}"),
    }
}

/// What a module returned that is not a tensor, in words.
fn ivalue_name(v: &IValue) -> String {
    match v {
        IValue::Tuple(t) => format!("a tuple of {} values", t.len()),
        IValue::TensorList(t) => format!("a list of {} tensors", t.len()),
        IValue::GenericList(t) => format!("a list of {} values", t.len()),
        IValue::GenericDict(_) => "a dict".into(),
        IValue::None => "None".into(),
        IValue::Double(_) | IValue::Int(_) | IValue::Bool(_) => "a number".into(),
        IValue::String(_) => "a string".into(),
        _ => "a value that is not a tensor".into(),
    }
}
