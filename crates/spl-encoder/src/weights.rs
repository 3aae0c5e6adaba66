//! Weight manifests and strict safetensors loading.
//!
//! A set of encoder weights is two files side by side: `NAME.safetensors`
//! (tensors keyed as Patch-NetVLAD's `state_dict`, float32 or float64) and
//! `NAME.json`, the [`Manifest`] saying what the weights are, where they came
//! from, the architecture and the input normalisation they expect. Loading
//! is strict: a missing, unexpected or mis-shaped key is an error naming it.

use crate::error::{Error, Result};
use crate::net::{Encoder, EncoderConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub use crate::manifest::{Manifest, MANIFEST_FORMAT};

impl Manifest {
    /// Reads and checks a manifest ([`Manifest::parse`]), naming the file
    /// in errors.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::Manifest {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Manifest::parse(&bytes).map_err(|reason| Error::Manifest {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Writes the manifest atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("manifest serialises");
        spl_core::write_atomic(path, |w| w.write_all(text.as_bytes()))?;
        Ok(())
    }
}

/// Given either the `.json` manifest or the `.safetensors` file, returns both paths.
pub fn resolve_pair(path: &Path) -> Result<(PathBuf, PathBuf)> {
    let manifest = if path.extension().is_some_and(|e| e == "json") {
        path.to_path_buf()
    } else {
        path.with_extension("json")
    };
    if !manifest.is_file() {
        return Err(Error::Manifest {
            path: manifest,
            reason:
                "not found (every weight file needs its manifest beside it; see models/README.md)"
                    .into(),
        });
    }
    let m = Manifest::read(&manifest)?;
    let weights = manifest
        .parent()
        .unwrap_or(Path::new("."))
        .join(&m.weights_file);
    Ok((manifest, weights))
}

/// Reads every tensor of a safetensors file, keyed by name. The file is
/// checked by [`spl_core::safetensors::parse`] (header length, shapes,
/// offsets, all against the file's own size) before libtorch sees any of it.
pub fn read_tensors(path: &Path) -> Result<BTreeMap<String, Tensor>> {
    if !path.is_file() {
        return Err(Error::Weights {
            path: path.to_path_buf(),
            reason: "file not found".into(),
        });
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    tensors_of(path, &bytes)
}

/// The tensors of the safetensors bytes `bytes` (`path` names the file in errors).
pub fn tensors_of(path: &Path, bytes: &[u8]) -> Result<BTreeMap<String, Tensor>> {
    use spl_core::safetensors::Dtype;
    let bad = |reason: String| Error::Weights {
        path: path.to_path_buf(),
        reason,
    };
    let views = spl_core::safetensors::parse(bytes).map_err(bad)?;
    let mut out = BTreeMap::new();
    for v in views {
        let kind = match v.dtype {
            Dtype::Bool => Kind::Bool,
            Dtype::U8 => Kind::Uint8,
            Dtype::I8 => Kind::Int8,
            Dtype::I16 => Kind::Int16,
            Dtype::I32 => Kind::Int,
            Dtype::I64 => Kind::Int64,
            Dtype::F16 => Kind::Half,
            Dtype::BF16 => Kind::BFloat16,
            Dtype::F32 => Kind::Float,
            Dtype::F64 => Kind::Double,
            other => {
                return Err(bad(format!(
                    "tensor {:?} has dtype {other:?}, which libtorch does not hold",
                    v.name
                )))
            }
        };
        let shape: Vec<i64> = v.shape.iter().map(|&d| d as i64).collect();
        let t = Tensor::f_from_data_size(v.data, &shape, kind)
            .map_err(|e| bad(format!("tensor {:?}: {e}", v.name)))?;
        out.insert(v.name, t);
    }
    Ok(out)
}

/// Checks that `tensors` holds exactly the keys and shapes `config` needs.
pub fn check_keys(
    path: &Path,
    config: &EncoderConfig,
    tensors: &BTreeMap<String, Tensor>,
) -> Result<()> {
    let expected = config.expected_keys();
    for (key, shape) in &expected {
        match tensors.get(key) {
            None => {
                return Err(Error::MissingKey {
                    path: path.to_path_buf(),
                    key: key.clone(),
                    shape: shape.clone(),
                })
            }
            Some(t) if &t.size() != shape => {
                return Err(Error::KeyShape {
                    path: path.to_path_buf(),
                    key: key.clone(),
                    expected: shape.clone(),
                    got: t.size(),
                })
            }
            Some(t) if !matches!(t.kind(), Kind::Float | Kind::Double) => {
                return Err(Error::Weights {
                    path: path.to_path_buf(),
                    reason: format!(
                        "key {key:?} has dtype {:?}, expected float32 or float64",
                        t.kind()
                    ),
                })
            }
            _ => {}
        }
    }
    if let Some((key, t)) = tensors
        .iter()
        .find(|(k, _)| !expected.iter().any(|(e, _)| e == *k))
    {
        return Err(Error::UnexpectedKey {
            path: path.to_path_buf(),
            key: key.clone(),
            shape: t.size(),
        });
    }
    Ok(())
}

/// Checks that every tensor holds only finite values, naming the first that
/// does not and how many of its values are NaN or infinite.
pub fn check_finite(path: &Path, tensors: &BTreeMap<String, Tensor>) -> Result<()> {
    for (key, t) in tensors {
        if !t.is_floating_point() {
            continue;
        }
        let count = t.isfinite().logical_not().sum(Kind::Int64).int64_value(&[]);
        if count > 0 {
            return Err(Error::NonFinite {
                path: path.to_path_buf(),
                key: key.clone(),
                count,
                total: t.numel() as i64,
            });
        }
    }
    Ok(())
}

/// A loaded, frozen encoder with the store that owns its variables.
pub struct Loaded {
    pub encoder: Encoder,
    pub store: nn::VarStore,
    pub manifest: Manifest,
    pub manifest_path: PathBuf,
    pub weights_path: PathBuf,
}

/// Loads an encoder strictly from a manifest (or its safetensors file) onto
/// `device`: every key and shape must match the architecture, and every
/// value must be finite.
pub fn load(path: &Path, device: Device) -> Result<Loaded> {
    let (manifest_path, weights_path) = resolve_pair(path)?;
    let manifest = Manifest::read(&manifest_path)?;
    let tensors = read_tensors(&weights_path)?;
    check_keys(&weights_path, &manifest.architecture, &tensors)?;
    check_finite(&weights_path, &tensors)?;
    let mut store = nn::VarStore::new(device);
    let encoder = Encoder::new(&store.root(), manifest.architecture.clone());
    let vars = store.variables();
    tch::no_grad(|| {
        for (name, var) in vars.iter() {
            let src = &tensors[name];
            let mut var = var.shallow_clone();
            var.copy_(&src.to_kind(Kind::Float).to_device(device));
        }
    });
    store.freeze();
    Ok(Loaded {
        encoder,
        store,
        manifest,
        manifest_path,
        weights_path,
    })
}

/// Writes tensors to `NAME.safetensors` and the manifest to `NAME.json`
/// (both atomically, tensors first), checking the keys against the manifest's
/// architecture before anything is written.
pub fn save(
    manifest_path: &Path,
    manifest: &Manifest,
    tensors: &BTreeMap<String, Tensor>,
) -> Result<()> {
    let weights_path = manifest_path
        .parent()
        .unwrap_or(Path::new("."))
        .join(&manifest.weights_file);
    check_keys(&weights_path, &manifest.architecture, tensors)?;
    let dir = weights_path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = weights_path.with_extension("safetensors.tmp");
    let list: Vec<(&str, Tensor)> = tensors
        .iter()
        .map(|(k, t)| (k.as_str(), t.to_device(Device::Cpu).contiguous()))
        .collect();
    Tensor::write_safetensors(&list, &tmp)?;
    std::fs::rename(&tmp, &weights_path).map_err(|e| Error::io(&weights_path, e))?;
    manifest.write(manifest_path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::InputNorm;

    fn tiny() -> EncoderConfig {
        EncoderConfig {
            trunk: vec![vec![4], vec![5]],
            in_channels: 3,
            clusters: 2,
            assignment_bias: false,
            whiten_dim: None,
        }
    }

    fn tensors_for(cfg: &EncoderConfig) -> BTreeMap<String, Tensor> {
        cfg.expected_keys()
            .into_iter()
            .map(|(k, s)| (k, Tensor::ones(s.as_slice(), (Kind::Float, Device::Cpu))))
            .collect()
    }

    fn manifest(cfg: EncoderConfig) -> Manifest {
        Manifest {
            format: MANIFEST_FORMAT.into(),
            id: "tiny".into(),
            description: "test".into(),
            paper_weights: false,
            architecture: cfg,
            input: InputNorm::ImagenetRgb,
            flatten: "cluster-major".into(),
            weights_file: "tiny.safetensors".into(),
            provenance: serde_json::json!({}),
            record: None,
        }
    }

    #[test]
    fn missing_key_is_named() {
        let cfg = tiny();
        let mut t = tensors_for(&cfg);
        t.remove("encoder.3.bias");
        let err = check_keys(Path::new("w.safetensors"), &cfg, &t)
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing key \"encoder.3.bias\""), "{err}");
    }

    #[test]
    fn unexpected_key_is_named() {
        let cfg = tiny();
        let mut t = tensors_for(&cfg);
        t.insert(
            "pool.conv.bias".into(),
            Tensor::zeros([2], (Kind::Float, Device::Cpu)),
        );
        let err = check_keys(Path::new("w.safetensors"), &cfg, &t)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unexpected key \"pool.conv.bias\""), "{err}");
    }

    #[test]
    fn wrong_shape_is_named() {
        let cfg = tiny();
        let mut t = tensors_for(&cfg);
        t.insert(
            "pool.centroids".into(),
            Tensor::zeros([2, 4], (Kind::Float, Device::Cpu)),
        );
        let err = check_keys(Path::new("w.safetensors"), &cfg, &t)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("\"pool.centroids\" has shape [2, 4], expected [2, 5]"),
            "{err}"
        );
    }

    #[test]
    fn save_then_load_round_trips_float64() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny();
        let mut t = tensors_for(&cfg);
        t.insert(
            "pool.centroids".into(),
            Tensor::from_slice(&[0.5f64, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5, 9.5]).view([2, 5]),
        );
        let mp = dir.path().join("tiny.json");
        save(&mp, &manifest(cfg), &t).unwrap();
        let loaded = load(&dir.path().join("tiny.safetensors"), Device::Cpu).unwrap();
        let c = loaded.store.variables()["pool.centroids"].shallow_clone();
        assert_eq!(c.kind(), Kind::Float);
        assert!((c.double_value(&[1, 4]) - 9.5).abs() < 1e-6);
    }

    #[test]
    fn a_nan_weight_is_refused_at_load_naming_its_tensor() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = tiny();
        let mut t = tensors_for(&cfg);
        let w = t["encoder.3.weight"].copy();
        let _ = w.get(1).get(2).get(0).get(1).fill_(f64::NAN);
        t.insert("encoder.3.weight".into(), w);
        let mp = dir.path().join("tiny.json");
        save(&mp, &manifest(cfg), &t).unwrap();
        let err = load(&mp, Device::Cpu).err().unwrap().to_string();
        assert!(
            err.contains("\"encoder.3.weight\" has 1 non-finite value(s)")
                && err.contains("of 180")
                && err.contains("tiny.safetensors"),
            "{err}"
        );
        t.insert(
            "pool.centroids".into(),
            Tensor::from_slice(&[f64::INFINITY; 10]).view([2, 5]),
        );
        t.insert(
            "encoder.3.weight".into(),
            Tensor::ones([5, 4, 3, 3], (Kind::Float, Device::Cpu)),
        );
        let err = check_finite(Path::new("w"), &t).unwrap_err().to_string();
        assert!(
            err.contains("\"pool.centroids\" has 10 non-finite"),
            "{err}"
        );
    }

    /// What a weights file declares is checked against its size before
    /// libtorch is handed any of it, and the error names the file.
    #[test]
    fn a_hostile_safetensors_header_is_an_error_naming_the_file() {
        let p = Path::new("w.safetensors");
        let mut past = u64::MAX.to_le_bytes().to_vec();
        past.extend_from_slice(b"{}");
        let huge = br#"{"t":{"dtype":"F32","shape":[4611686018427387904,4],"data_offsets":[0,0]}}"#;
        let mut shape = (huge.len() as u64).to_le_bytes().to_vec();
        shape.extend_from_slice(huge);
        for (bytes, want) in [(past, "past the end"), (shape, "more bytes than any file")] {
            let e = tensors_of(p, &bytes).unwrap_err().to_string();
            assert!(e.contains("w.safetensors") && e.contains(want), "{e}");
        }
        let ok = br#"{"t":{"dtype":"F32","shape":[1,2],"data_offsets":[0,8]}}"#;
        let mut b = (ok.len() as u64).to_le_bytes().to_vec();
        b.extend_from_slice(ok);
        b.extend_from_slice(&[0, 0, 128, 63, 0, 0, 0, 64]);
        let t = tensors_of(p, &b).unwrap();
        assert_eq!(t["t"].size(), vec![1, 2]);
        assert_eq!(t["t"].double_value(&[0, 1]), 2.0);
    }

    #[test]
    fn missing_manifest_explains() {
        let dir = tempfile::tempdir().unwrap();
        let err = resolve_pair(&dir.path().join("x.safetensors"))
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("x.json") && err.contains("not found"), "{err}");
    }
}
