//! Batched, resumable extraction of descriptors from a list of images.
//!
//! Output: `OUT.npy`, float32 `[N, D]`, one row per image in the given order,
//! and `OUT.json`, the sidecar (image names in row order, skipped images,
//! weights id and sha256, preprocessing (with the Bayer demosaic, if any),
//! precision, device, timings).
//! Finished batches are kept in `OUT.npy.partial/` until the end, so an
//! interrupted run resumes where it stopped; both outputs are written
//! atomically, and nothing is overwritten without `force`.

use crate::bayer::Bayer;
use crate::error::{Error, Result};
use crate::net::Precision;
use crate::preprocess::{load_image, to_chw, Resize};
use crate::weights::Loaded;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Tensor};

/// A decoded image: CHW floats, width, height.
type Planar = (Vec<f32>, u32, u32);

/// Image file extensions picked up from a folder (case-insensitive).
pub const IMAGE_EXTENSIONS: &[&str] = &["jpg", "jpeg", "png", "bmp", "tif", "tiff", "ppm", "webp"];

/// Compares names so that embedded numbers sort by value (`img2` < `img10`).
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return Ordering::Equal,
            (None, _) => return Ordering::Less,
            (_, None) => return Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let na = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let nb = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (da, db) = (&a[..na], &b[..nb]);
                let ta: &[u8] = {
                    let z = da.iter().take_while(|&&c| c == b'0').count();
                    &da[z.min(na.saturating_sub(1))..]
                };
                let tb: &[u8] = {
                    let z = db.iter().take_while(|&&c| c == b'0').count();
                    &db[z.min(nb.saturating_sub(1))..]
                };
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then_with(|| ta.cmp(tb))
                    .then(na.cmp(&nb));
                if ord != Ordering::Equal {
                    return ord;
                }
                a = &a[na..];
                b = &b[nb..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

/// The image files of a folder, in natural order of their names.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for entry in rd {
        let p = entry.map_err(|e| Error::io(dir, e))?.path();
        let ok = p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if ok && p.is_file() {
            out.push(p);
        }
    }
    out.sort_by(|a, b| {
        natural_cmp(
            &a.file_name().unwrap().to_string_lossy(),
            &b.file_name().unwrap().to_string_lossy(),
        )
    });
    if out.is_empty() {
        return Err(Error::Param {
            name: "images".into(),
            value: dir.display().to_string(),
            reason: format!(
                "no image files ({}) in this folder",
                IMAGE_EXTENSIONS.join(", ")
            ),
        });
    }
    Ok(out)
}

/// Image paths from a text file, one per line, in file order; relative paths
/// are taken relative to the list's folder; blank lines and `#` comments are skipped.
pub fn read_list(list: &Path) -> Result<Vec<PathBuf>> {
    let text = std::fs::read_to_string(list).map_err(|e| Error::io(list, e))?;
    let base = list.parent().unwrap_or(Path::new("."));
    let out: Vec<PathBuf> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| base.join(l))
        .collect();
    if out.is_empty() {
        return Err(Error::Param {
            name: "list".into(),
            value: list.display().to_string(),
            reason: "the list names no images".into(),
        });
    }
    Ok(out)
}

/// Options of one extraction.
#[derive(Debug, Clone, Serialize)]
pub struct ExtractOptions {
    pub batch_size: usize,
    pub resize: Resize,
    pub precision: Precision,
    /// The Bayer pattern of raw single-channel images, demosaiced before the
    /// resize; `None` reads images as they are (grey ones repeated over RGB).
    pub bayer: Option<Bayer>,
    /// Skip unreadable images (recorded in the sidecar) instead of stopping.
    pub skip_bad: bool,
    /// Replace existing outputs and discard a partial run that does not match.
    pub force: bool,
}

impl Default for ExtractOptions {
    /// `spl-extract`'s defaults: batches of 8, 224×224, float32, images read
    /// as stored, stop at a bad image, keep existing outputs.
    fn default() -> Self {
        ExtractOptions {
            batch_size: 8,
            resize: Resize::default(),
            precision: Precision::Fp32,
            bayer: None,
            skip_bad: false,
            force: false,
        }
    }
}

/// An image that was skipped, and why.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Skipped {
    pub image: String,
    pub reason: String,
}

/// Timings of an extraction (the part done in this run, when resumed).
#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    pub seconds_total: f64,
    pub seconds_decode: f64,
    pub seconds_network: f64,
    pub images_this_run: usize,
    pub images_per_second: f64,
    pub resumed_batches: usize,
}

/// The JSON sidecar written beside the descriptors.
#[derive(Debug, Clone, Serialize)]
pub struct Sidecar {
    pub format: &'static str,
    pub descriptors: String,
    pub rows: usize,
    pub dim: i64,
    pub dtype: &'static str,
    pub row_order: String,
    /// Image paths as given, in row order.
    pub images: Vec<String>,
    pub skipped: Vec<Skipped>,
    pub weights: serde_json::Value,
    pub preprocessing: serde_json::Value,
    pub precision: Precision,
    pub device: String,
    pub runtime: serde_json::Value,
    pub timings: Timings,
    pub spl_version: &'static str,
}

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct PartialState {
    fingerprint: String,
}

#[derive(Debug, Serialize, Deserialize)]
struct BatchRecord {
    rows: Vec<String>,
    skipped: Vec<Skipped>,
}

fn fingerprint(images: &[PathBuf], weights_sha: &str, opts: &ExtractOptions) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for p in images {
        h.update(p.to_string_lossy().as_bytes());
        h.update([0]);
    }
    h.update(weights_sha.as_bytes());
    h.update(
        serde_json::to_string(&(opts.batch_size, opts.resize, opts.precision, opts.skip_bad))
            .unwrap(),
    );
    // Only when set, so that a partial run from before the option resumes.
    if let Some(b) = opts.bayer {
        h.update(format!("bayer {b}"));
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The folder holding finished batches of an interrupted run.
pub fn partial_dir(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// The sidecar path for a descriptor file (`x.npy` → `x.json`).
pub fn sidecar_path(out: &Path) -> PathBuf {
    out.with_extension("json")
}

/// Runs the extraction. `progress(done, total)` is called after each batch.
pub fn extract(
    loaded: &mut Loaded,
    images: &[PathBuf],
    out: &Path,
    opts: &ExtractOptions,
    device: Device,
    runtime: serde_json::Value,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Sidecar> {
    opts.resize.check()?;
    if opts.batch_size == 0 {
        return Err(Error::Param {
            name: "batch-size".into(),
            value: "0".into(),
            reason: "must be at least 1".into(),
        });
    }
    let side = sidecar_path(out);
    if !opts.force {
        for p in [out, side.as_path()] {
            if p.exists() {
                return Err(Error::Param {
                    name: "output".into(),
                    value: p.display().to_string(),
                    reason: "exists; pass --force to overwrite".into(),
                });
            }
        }
    }
    let t0 = Instant::now();
    let weights_sha = spl_core::sha256_file(&loaded.weights_path)?;
    let fp = fingerprint(images, &weights_sha, opts);
    let pdir = partial_dir(out);
    let state_path = pdir.join("state.json");
    if pdir.exists() {
        let state: Option<PartialState> = std::fs::read_to_string(&state_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        if state.as_ref().map(|s| &s.fingerprint) != Some(&fp) {
            if !opts.force {
                return Err(Error::Param {
                    name: "output".into(),
                    value: pdir.display().to_string(),
                    reason: "holds a partial run with other images, weights or settings; \
                             pass --force to discard it"
                        .into(),
                });
            }
            std::fs::remove_dir_all(&pdir).map_err(|e| Error::io(&pdir, e))?;
        }
    }
    std::fs::create_dir_all(&pdir).map_err(|e| Error::io(&pdir, e))?;
    let st = serde_json::to_string(&PartialState { fingerprint: fp }).unwrap();
    spl_core::write_atomic(&state_path, |w| w.write_all(st.as_bytes()))?;

    if opts.precision == Precision::Bf16 {
        loaded.encoder.trunk_to_bf16_channels_last();
    }
    let norm = loaded.manifest.input.clone();
    let dim = loaded.manifest.architecture.descriptor_dim();
    let (mut t_dec, mut t_net) = (0.0f64, 0.0f64);
    let mut resumed = 0;
    let mut done_now = 0;
    let batches: Vec<&[PathBuf]> = images.chunks(opts.batch_size).collect();
    for (bi, chunk) in batches.iter().enumerate() {
        let npy = pdir.join(format!("batch-{bi:06}.npy"));
        let rec = pdir.join(format!("batch-{bi:06}.json"));
        if npy.is_file() && rec.is_file() {
            resumed += 1;
            progress(
                (bi * opts.batch_size + chunk.len()).min(images.len()),
                images.len(),
            );
            continue;
        }
        let td = Instant::now();
        use rayon::prelude::*;
        let decoded: Vec<Result<Planar>> = chunk
            .par_iter()
            .map(|p| load_image(p, opts.bayer).map(|img| to_chw(&img, opts.resize, &norm)))
            .collect();
        let mut rows = Vec::new();
        let mut skipped = Vec::new();
        let mut planes = Vec::new();
        for (p, d) in chunk.iter().zip(decoded) {
            match d {
                Ok(v) => {
                    rows.push(p.to_string_lossy().into_owned());
                    planes.push(v);
                }
                Err(e) if opts.skip_bad => skipped.push(Skipped {
                    image: p.to_string_lossy().into_owned(),
                    reason: e.to_string(),
                }),
                Err(e) => return Err(e),
            }
        }
        t_dec += td.elapsed().as_secs_f64();
        let tn = Instant::now();
        let desc: Vec<f32> = if planes.is_empty() {
            Vec::new()
        } else {
            // Images of one batch must share a size; group runs of equal size.
            let mut all = Vec::with_capacity(planes.len() * dim as usize);
            let mut i = 0;
            while i < planes.len() {
                let (w, h) = (planes[i].1, planes[i].2);
                let j = (i..planes.len())
                    .find(|&j| (planes[j].1, planes[j].2) != (w, h))
                    .unwrap_or(planes.len());
                let mut flat = Vec::with_capacity((j - i) * planes[i].0.len());
                for pl in &planes[i..j] {
                    flat.extend_from_slice(&pl.0);
                }
                let x = Tensor::from_slice(&flat)
                    .view([(j - i) as i64, 3, h as i64, w as i64])
                    .to_device(device);
                let y = tch::no_grad(|| loaded.encoder.forward_with(&x, opts.precision))
                    .to_device(Device::Cpu)
                    .contiguous();
                all.extend(Vec::<f32>::try_from(y.view([-1]))?);
                i = j;
            }
            all
        };
        t_net += tn.elapsed().as_secs_f64();
        let arr =
            ndarray::Array2::from_shape_vec((rows.len(), dim as usize), desc).expect("rows × dim");
        spl_core::npy::write_f32(&npy, &arr)?;
        let r = serde_json::to_string(&BatchRecord { rows, skipped }).unwrap();
        spl_core::write_atomic(&rec, |w| w.write_all(r.as_bytes()))?;
        done_now += chunk.len();
        progress(
            (bi * opts.batch_size + chunk.len()).min(images.len()),
            images.len(),
        );
    }

    // Assemble in order.
    let mut names = Vec::new();
    let mut skipped = Vec::new();
    let mut parts = Vec::new();
    for bi in 0..batches.len() {
        let rec: BatchRecord = {
            let p = pdir.join(format!("batch-{bi:06}.json"));
            let t = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
            serde_json::from_str(&t).map_err(|e| Error::Param {
                name: "partial batch".into(),
                value: p.display().to_string(),
                reason: e.to_string(),
            })?
        };
        let a = spl_core::npy::read_f32_2d(&pdir.join(format!("batch-{bi:06}.npy")))?;
        names.extend(rec.rows);
        skipped.extend(rec.skipped);
        parts.push(a);
    }
    let views: Vec<_> = parts.iter().map(|a| a.view()).collect();
    let all = if views.is_empty() {
        ndarray::Array2::<f32>::zeros((0, dim as usize))
    } else {
        ndarray::concatenate(ndarray::Axis(0), &views).expect("same width")
    };
    if all.nrows() == 0 {
        return Err(Error::Param {
            name: "images".into(),
            value: images.len().to_string(),
            reason: "every image was skipped as unreadable; nothing to write".into(),
        });
    }
    let total = t0.elapsed().as_secs_f64();
    let sidecar = Sidecar {
        format: "spl-descriptors/1",
        descriptors: out
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        rows: all.nrows(),
        dim,
        dtype: "float32",
        row_order: "the order of `images`".into(),
        images: names,
        skipped,
        weights: serde_json::json!({
            "id": loaded.manifest.id,
            "description": loaded.manifest.description,
            "paper_weights": loaded.manifest.paper_weights,
            "manifest": loaded.manifest_path.display().to_string(),
            "file": loaded.weights_path.display().to_string(),
            "sha256": weights_sha,
        }),
        preprocessing: serde_json::json!({
            "bayer": opts.bayer,
            "demosaic": match opts.bayer {
                Some(_) => "bilinear at full resolution (3x3 mean of each missing colour, clipped at the border), before the resize",
                None => "none (images read as stored; grey repeated over RGB)",
            },
            "resize": opts.resize,
            "filter": "triangle (bilinear, antialiased when shrinking)",
            "input": loaded.manifest.input,
            "batch_size": opts.batch_size,
        }),
        precision: opts.precision,
        device: format!("{device:?}"),
        runtime,
        timings: Timings {
            seconds_total: total,
            seconds_decode: t_dec,
            seconds_network: t_net,
            images_this_run: done_now,
            images_per_second: if total > 0.0 {
                done_now as f64 / total
            } else {
                0.0
            },
            resumed_batches: resumed,
        },
        spl_version: env!("CARGO_PKG_VERSION"),
    };
    spl_core::npy::write_f32(out, &all)?;
    let text = serde_json::to_string_pretty(&sidecar).unwrap();
    spl_core::write_atomic(&side, |w| w.write_all(text.as_bytes()))?;
    std::fs::remove_dir_all(&pdir).map_err(|e| Error::io(&pdir, e))?;
    Ok(sidecar)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_sorts_numbers_by_value() {
        let mut v = vec![
            "img10.jpg",
            "img2.jpg",
            "img1.jpg",
            "Image000.jpg",
            "img02.jpg",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            vec![
                "Image000.jpg",
                "img1.jpg",
                "img2.jpg",
                "img02.jpg",
                "img10.jpg"
            ]
        );
    }

    #[test]
    fn list_resolves_relative_to_its_folder() {
        let dir = tempfile::tempdir().unwrap();
        let l = dir.path().join("list.txt");
        std::fs::write(&l, "# two images\na.jpg\n\nsub/b.png\n").unwrap();
        let v = read_list(&l).unwrap();
        assert_eq!(
            v,
            vec![dir.path().join("a.jpg"), dir.path().join("sub/b.png")]
        );
    }

    #[test]
    fn empty_folder_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let err = list_images(dir.path()).unwrap_err().to_string();
        assert!(err.contains(&dir.path().display().to_string()), "{err}");
    }

    #[test]
    fn a_demosaiced_run_never_resumes_a_grey_one() {
        let images = vec![PathBuf::from("a.png"), PathBuf::from("b.png")];
        let mut opts = ExtractOptions::default();
        let grey = fingerprint(&images, "sha", &opts);
        let mut seen = vec![grey];
        for b in Bayer::ALL {
            opts.bayer = Some(b);
            let fp = fingerprint(&images, "sha", &opts);
            assert!(!seen.contains(&fp), "{b}");
            seen.push(fp);
        }
    }
}
