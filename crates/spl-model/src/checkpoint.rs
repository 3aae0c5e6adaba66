//! Checkpoints: safetensors weights beside a JSON sidecar.
//!
//! `<stem>.safetensors` holds the parameters under their PyTorch names
//! (see [`crate::network`]); `<stem>.json` holds [`CheckpointMeta`]: the
//! architecture, TW, the fitted position transform, whether descriptors are
//! L2-normalised, the descriptor dimension, the reference frame count, the
//! training settings, versions and the device. Loading is strict: a missing,
//! unexpected or mis-shaped tensor is an error naming its key.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::network::{Frames, Model};
use crate::positions::PositionTransform;
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

/// The checkpoint format tag written into every sidecar.
pub const FORMAT: &str = "spl-model checkpoint 1";

/// How raw descriptors and positions become network inputs; fitted on the
/// reference and applied unchanged to queries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preprocess {
    /// Scale each descriptor to unit L2 norm first (SPEC §9: scale matters).
    pub l2_normalize: bool,
    /// The position transform fitted on the reference.
    pub positions: PositionTransform,
}

impl Preprocess {
    /// Checks raw inputs against the model and turns them into [`Frames`].
    /// `what` names the source in errors.
    pub fn frames(
        &self,
        cfg: &Config,
        descriptors: ArrayView2<f32>,
        positions: Option<ArrayView2<f32>>,
        what: &str,
    ) -> Result<Frames> {
        let n = descriptors.nrows();
        let dim = cfg.inputs.descriptors().then_some(cfg.descriptor_dim);
        spl_core::check_descriptors(what, descriptors, dim)?;
        if let Some(p) = positions {
            spl_core::check_descriptors(&format!("{what} positions"), p, Some(2))?;
            if p.nrows() != n {
                return Err(Error::Mismatch {
                    what: format!("{what} positions"),
                    expected: format!("{n} rows, one per descriptor"),
                    got: format!("{} rows", p.nrows()),
                });
            }
        }
        let desc = cfg.inputs.descriptors().then(|| {
            let d = if self.l2_normalize {
                spl_core::l2_normalize_rows(descriptors)
            } else {
                descriptors.to_owned()
            };
            array_to_tensor(d.view())
        });
        let pos = if cfg.inputs.positions() {
            let p = positions.ok_or_else(|| Error::Mismatch {
                what: what.into(),
                expected: "positions (this model uses them)".into(),
                got: "none".into(),
            })?;
            Some(array_to_tensor(self.positions.apply(p).view()))
        } else {
            None
        };
        Ok(Frames {
            descriptors: desc,
            positions: pos,
            n,
        })
    }
}

/// Versions recorded in checkpoints and run records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Versions {
    pub spl_model: String,
    pub tch: String,
    pub libtorch: Option<String>,
}

impl Versions {
    /// The versions of this build.
    pub fn current(rt: &spl_torch::Runtime) -> Self {
        Versions {
            spl_model: env!("CARGO_PKG_VERSION").into(),
            tch: rt.tch_version.into(),
            libtorch: rt.libtorch_version.clone(),
        }
    }
}

/// The JSON sidecar of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// [`FORMAT`].
    pub format: String,
    /// Network shape.
    pub config: Config,
    /// Window length the model was trained with.
    pub tw: usize,
    /// Frames of the reference traversal (`n_places + tw − 1`).
    pub reference_frames: usize,
    /// Input preprocessing.
    pub preprocess: Preprocess,
    /// Epochs trained so far.
    pub epochs_done: u64,
    /// Original frame index of each reference row, when `spl-extract
    /// --skip-bad` left images out of the reference descriptors
    /// ([`spl_core::read_row_frames`]); `None` when row `r` is frame `r`
    /// (and in sidecars written before this field existed).
    #[serde(default)]
    pub reference_row_frames: Option<Vec<usize>>,
    /// Training settings (free-form, as the trainer resolved them).
    pub training: serde_json::Value,
    /// Last epoch's loss, top-1 and learning rate, if trained.
    pub last_epoch: Option<serde_json::Value>,
    /// How the finished network names its own reference windows (written
    /// at the end of training; absent from intermediate checkpoints and from
    /// sidecars written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<Fit>,
    /// Versions.
    pub versions: Versions,
    /// The runtime that trained it (device, threads, …).
    pub runtime: serde_json::Value,
}

/// The trained network on its own reference windows, one forward pass
/// without updates and without augmentation: what the training top-1 of the
/// last epoch (measured before each batch's update) converges to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// Windows (classes).
    pub windows: usize,
    /// Fraction of them whose arg-max is their own class.
    pub top1: f64,
    /// Windows over whose TW frames the position does not change at all (a
    /// robot standing still): one place seen several times, which only the
    /// images (people, traffic) tell apart. `None` without positions.
    pub still_windows: Option<usize>,
    /// Top-1 over the other windows (`None` without positions or when every
    /// window is still).
    pub top1_moving: Option<f64>,
}

/// The weights and sidecar paths for a checkpoint given as a folder (its
/// `model.json`), a `.json` or a `.safetensors` file.
pub fn checkpoint_paths(path: &Path) -> (PathBuf, PathBuf) {
    let json = if path.is_dir() {
        path.join("model.json")
    } else {
        path.with_extension("json")
    };
    (json.with_extension("safetensors"), json)
}

/// Writes `tensors` as safetensors at `path`, atomically: through
/// [`spl_core::write_atomic`], so a failed write (disk full, a folder in the
/// way) leaves neither a temporary file nor a torn `path` behind, and the
/// previous file, if any, stays as it was.
///
/// The bytes are those of `Tensor::write_safetensors` (tensors ordered by
/// descending dtype alignment, then by name; header padded to 8 bytes).
pub fn write_safetensors_atomic(path: &Path, tensors: &[(String, Tensor)]) -> Result<()> {
    write_safetensors_failing_after(path, tensors, None)
}

/// [`write_safetensors_atomic`], with the writer failing as a full disk does
/// (ENOSPC) once `fail_after` bytes are written (for tests).
fn write_safetensors_failing_after(
    path: &Path,
    tensors: &[(String, Tensor)],
    fail_after: Option<usize>,
) -> Result<()> {
    let mut cpu = Vec::with_capacity(tensors.len());
    for (n, t) in tensors {
        let t = t.detach().to_device(Device::Cpu).contiguous();
        let rank = dtype_rank(t.kind()).ok_or_else(|| {
            Error::param(
                "tensor kind",
                format!("{:?}", t.kind()),
                format!("{n}: safetensors cannot hold it"),
            )
        })?;
        cpu.push((rank, n.as_str(), t));
    }
    // Descending alignment, then name: the order of the safetensors crate.
    cpu.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(b.1)));
    let mut header = String::from("{");
    let mut offset = 0usize;
    for (i, (rank, name, t)) in cpu.iter().enumerate() {
        let len = t.numel() * t.kind().elt_size_in_bytes();
        let shape: Vec<String> = t.size().iter().map(|d| d.to_string()).collect();
        header.push_str(&format!(
            "{}{}:{{\"dtype\":\"{}\",\"shape\":[{}],\"data_offsets\":[{},{}]}}",
            if i == 0 { "" } else { "," },
            serde_json::Value::from(*name),
            DTYPES[*rank],
            shape.join(","),
            offset,
            offset + len
        ));
        offset += len;
    }
    header.push('}');
    while header.len() % 8 != 0 {
        header.push(' ');
    }
    spl_core::write_atomic(path, |w| {
        let mut w = FailAfter {
            inner: w,
            left: fail_after,
        };
        w.write_all(&(header.len() as u64).to_le_bytes())?;
        w.write_all(header.as_bytes())?;
        let mut buf = Vec::new();
        for (_, _, t) in &cpu {
            let n = t.numel();
            buf.resize(n * t.kind().elt_size_in_bytes(), 0);
            t.f_copy_data_u8(&mut buf, n)
                .map_err(|e| std::io::Error::other(e.to_string()))?;
            w.write_all(&buf)?;
        }
        Ok(())
    })?;
    Ok(())
}

/// safetensors dtype names in increasing alignment (the crate's order).
const DTYPES: [&str; 10] = [
    "BOOL", "U8", "I8", "I16", "F16", "BF16", "I32", "F32", "F64", "I64",
];

/// Index of a tensor kind in [`DTYPES`].
fn dtype_rank(k: Kind) -> Option<usize> {
    Some(match k {
        Kind::Bool => 0,
        Kind::Uint8 => 1,
        Kind::Int8 => 2,
        Kind::Int16 => 3,
        Kind::Half => 4,
        Kind::BFloat16 => 5,
        Kind::Int => 6,
        Kind::Float => 7,
        Kind::Double => 8,
        Kind::Int64 => 9,
        _ => return None,
    })
}

/// A writer that fails with ENOSPC once its budget of bytes is spent.
struct FailAfter<W> {
    inner: W,
    left: Option<usize>,
}

impl<W: std::io::Write> std::io::Write for FailAfter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = match self.left {
            None => buf.len(),
            Some(0) => return Err(std::io::Error::from_raw_os_error(28)),
            Some(left) => buf.len().min(left),
        };
        let n = self.inner.write(&buf[..n])?;
        if let Some(left) = &mut self.left {
            *left -= n;
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Number of NaN or infinite values in `t`.
pub fn non_finite_count(t: &Tensor) -> i64 {
    if !matches!(
        t.kind(),
        Kind::Float | Kind::Double | Kind::Half | Kind::BFloat16
    ) {
        return 0;
    }
    t.isfinite().logical_not().sum(Kind::Int64).int64_value(&[])
}

/// Writes a JSON value atomically.
pub fn write_json_atomic<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(v).expect("serialisable");
    spl_core::write_atomic(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Saves the model's variables and sidecar at `<stem>.safetensors` / `<stem>.json`.
pub fn save(stem: &Path, vs: &nn::VarStore, meta: &CheckpointMeta) -> Result<()> {
    let (w, j) = checkpoint_paths(&stem.with_extension("json"));
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    write_safetensors_atomic(&w, &vars)?;
    write_json_atomic(&j, meta)
}

/// Reads a sidecar.
pub fn read_meta(json: &Path) -> Result<CheckpointMeta> {
    let text = std::fs::read_to_string(json).map_err(|e| Error::io(json, e))?;
    let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|e| Error::Checkpoint {
        path: json.to_path_buf(),
        reason: format!("not a checkpoint sidecar: {e}"),
    })?;
    if meta.format != FORMAT {
        return Err(Error::Checkpoint {
            path: json.to_path_buf(),
            reason: format!("format {:?}, this build reads {FORMAT:?}", meta.format),
        });
    }
    Ok(meta)
}

/// Copies the tensors of a safetensors file into `vs`, strictly: every
/// variable must be present with its shape, and no other tensor may be; a
/// tensor holding NaN or infinite values is refused, naming it (such a model
/// scores every query NaN).
pub fn load_weights_strict(vs: &nn::VarStore, path: &Path) -> Result<()> {
    let named: HashMap<String, Tensor> = Tensor::read_safetensors(path)?.into_iter().collect();
    let vars = vs.variables();
    let want: BTreeSet<&String> = vars.keys().collect();
    for k in want.iter() {
        if !named.contains_key(*k) {
            return Err(Error::MissingKey {
                path: path.to_path_buf(),
                key: (*k).clone(),
            });
        }
    }
    let mut extra: Vec<&String> = named.keys().filter(|k| !vars.contains_key(*k)).collect();
    extra.sort();
    if let Some(k) = extra.first() {
        return Err(Error::UnexpectedKey {
            path: path.to_path_buf(),
            key: (*k).clone(),
        });
    }
    tch::no_grad(|| {
        for k in want.iter() {
            let (var, src) = (&vars[*k], &named[*k]);
            if src.size() != var.size() {
                return Err(Error::KeyShape {
                    path: path.to_path_buf(),
                    key: (*k).clone(),
                    expected: var.size(),
                    got: src.size(),
                });
            }
            let bad = non_finite_count(src);
            if bad > 0 {
                return Err(Error::NonFinite {
                    path: path.to_path_buf(),
                    key: (*k).clone(),
                    count: bad,
                    total: src.numel() as i64,
                });
            }
            let mut v = var.shallow_clone();
            v.f_copy_(&src.to_kind(var.kind()))?;
        }
        Ok(())
    })
}

/// A model loaded from a checkpoint, ready for inference.
#[derive(Debug)]
pub struct Trained {
    /// Owns the parameters.
    pub vs: nn::VarStore,
    /// The network.
    pub model: Model,
    /// The sidecar.
    pub meta: CheckpointMeta,
}

impl Trained {
    /// Loads a checkpoint (folder, `.json` or `.safetensors`) onto `device`, frozen.
    pub fn load(path: &Path, device: Device) -> Result<Self> {
        let (w, j) = checkpoint_paths(path);
        let meta = read_meta(&j)?;
        let mut vs = nn::VarStore::new(device);
        let model = Model::new(&vs.root(), meta.config.clone())?;
        load_weights_strict(&vs, &w)?;
        vs.freeze();
        Ok(Trained { vs, model, meta })
    }

    /// Turns raw query inputs into frames for this model.
    pub fn frames(
        &self,
        descriptors: ArrayView2<f32>,
        positions: Option<ArrayView2<f32>>,
        what: &str,
    ) -> Result<Frames> {
        let f = self
            .meta
            .preprocess
            .frames(&self.meta.config, descriptors, positions, what)?;
        Ok(f.to_device(self.model.device()))
    }
}

/// A float32 CPU tensor copy of a 2-D array.
pub fn array_to_tensor(a: ArrayView2<f32>) -> Tensor {
    let (r, c) = a.dim();
    let std = a.as_standard_layout();
    Tensor::from_slice(std.as_slice().expect("standard layout")).view([r as i64, c as i64])
}

/// A 2-D float32 tensor copied into an array.
pub fn tensor_to_array(t: &Tensor) -> ndarray::Array2<f32> {
    let t = t
        .detach()
        .to_device(Device::Cpu)
        .to_kind(tch::Kind::Float)
        .contiguous();
    let s = t.size();
    let v: Vec<f32> = Vec::try_from(t.view([-1])).expect("float tensor");
    ndarray::Array2::from_shape_vec((s[0] as usize, s[1] as usize), v).expect("shape")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Arch, Inputs};

    /// Tensors of several kinds, shapes and names (unsorted).
    fn mixed() -> Vec<(String, Tensor)> {
        vec![
            (
                "w".into(),
                Tensor::from_slice(&[1.5f32, -2.0, 3.25, 0.0]).view([2, 2]),
            ),
            ("a.b".into(), Tensor::from_slice(&[7i64, -1])),
            ("step".into(), Tensor::from_slice(&[0.5f64])),
            ("z\"q".into(), Tensor::from_slice(&[1.0f32, 2.0, 3.0])),
            (
                "empty".into(),
                Tensor::zeros([0, 3], (Kind::Float, Device::Cpu)),
            ),
        ]
    }

    fn files(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn safetensors_bytes_are_those_of_the_tch_writer() {
        let dir = tempfile::tempdir().unwrap();
        let (ours, theirs) = (dir.path().join("a.st"), dir.path().join("b.st"));
        let t = mixed();
        write_safetensors_atomic(&ours, &t).unwrap();
        Tensor::write_safetensors(&t, &theirs).unwrap();
        assert!(std::fs::read(&ours).unwrap() == std::fs::read(&theirs).unwrap());
        let back: HashMap<String, Tensor> = Tensor::read_safetensors(&ours)
            .unwrap()
            .into_iter()
            .collect();
        for (k, v) in &t {
            assert!(back[k].equal(v), "{k}");
        }
    }

    #[test]
    fn a_full_disk_leaves_the_previous_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("model-3.safetensors");
        write_safetensors_atomic(&p, &mixed()[..1]).unwrap();
        let before = std::fs::read(&p).unwrap();
        // Fails inside the header and inside the data.
        for budget in [5, 100] {
            let e = write_safetensors_failing_after(&p, &mixed(), Some(budget))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("model-3.safetensors") && e.contains("No space"),
                "{e}"
            );
            assert_eq!(
                files(dir.path()),
                ["model-3.safetensors"],
                "budget {budget}"
            );
            assert!(std::fs::read(&p).unwrap() == before);
        }
    }

    #[test]
    fn a_folder_in_the_way_fails_without_leaving_a_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("optimizer-2.safetensors");
        std::fs::create_dir(&p).unwrap();
        assert!(write_safetensors_atomic(&p, &mixed()).is_err());
        assert_eq!(files(dir.path()), ["optimizer-2.safetensors"]);
    }

    #[test]
    fn a_nan_weight_is_refused_at_load_naming_its_tensor() {
        let cfg = Config {
            arch: Arch::Spl,
            inputs: Inputs::Both,
            descriptor_dim: 4,
            hidden: 3,
            n_places: 5,
        };
        let vs = nn::VarStore::new(Device::Cpu);
        let _m = Model::new(&vs.root(), cfg.clone()).unwrap();
        let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.safetensors");
        write_safetensors_atomic(&p, &vars).unwrap();
        let fresh = || {
            let vs = nn::VarStore::new(Device::Cpu);
            let m = Model::new(&vs.root(), cfg.clone()).unwrap();
            (vs, m)
        };
        load_weights_strict(&fresh().0, &p).unwrap();
        for (k, v) in vars.iter_mut().filter(|(k, _)| k == "spl.bias_hh_l0") {
            let c = v.detach().copy();
            let _ = c.get(1).fill_(f64::NAN);
            *v = c;
            assert_eq!(non_finite_count(v), 1, "{k}");
        }
        write_safetensors_atomic(&p, &vars).unwrap();
        let e = load_weights_strict(&fresh().0, &p).unwrap_err().to_string();
        assert!(
            e.contains("\"spl.bias_hh_l0\"")
                && e.contains("1 non-finite value(s) (NaN or ±inf) of 12"),
            "{e}"
        );
    }
}
