//! Batched, resumable extraction of descriptors from a list of images.
//!
//! Output: `OUT.npy`, float32 `[N, D]`, one row per image in the given order,
//! and `OUT.json`, the sidecar (image names in row order, each row's index in
//! the input list (`frames`, which differ from the row numbers once
//! `skip_bad` left an image out), skipped images, weights id and sha256,
//! preprocessing (with the Bayer demosaic, if any), precision and why,
//! device, timings).
//! Finished batches are kept in `OUT.npy.partial/` until the end, so an
//! interrupted run resumes where it stopped. Each finished batch records its
//! images' size, modification and change times and inode as they were before
//! they were read; a resumed run recomputes every batch whose images no longer
//! match, so a replaced image never keeps its predecessor's descriptor. Both
//! outputs are written atomically, and nothing is overwritten without `force`.
//! With [`ExtractOptions::shard`] only that shard's slice of the images is
//! encoded ([`crate::shard`]), its rows still numbered by frame of the whole
//! list, and the sidecar records the shard for `spl-data merge`.

use crate::bayer::Bayer;
use crate::error::{Error, Result};
use crate::frontend::FrontEnd;
use crate::net::Precision;
use crate::preprocess::{load_image, to_chw_with, Normalise, Resize};
use crate::shard::{ShardRecord, ShardSpec};
use crate::weights::Loaded;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Tensor};

/// A decoded image: CHW floats, width, height.
type Planar = (Vec<f32>, u32, u32);

/// Options of one extraction.
#[derive(Debug, Clone, Serialize)]
pub struct ExtractOptions {
    pub batch_size: usize,
    pub resize: Resize,
    pub precision: Precision,
    /// Why `precision` (e.g. [`crate::PrecisionResolution::reason`]), recorded
    /// in the sidecar.
    pub precision_reason: String,
    /// The Bayer pattern of raw single-channel images, demosaiced before the
    /// resize; `None` reads images as they are (grey ones repeated over RGB).
    pub bayer: Option<Bayer>,
    /// Skip unreadable images (recorded in the sidecar) instead of stopping.
    pub skip_bad: bool,
    /// Replace existing outputs and discard a partial run that does not match.
    pub force: bool,
    /// Encode only this shard of the images ([`crate::shard`]; `spl-extract
    /// --shard`); `None` encodes them all.
    #[serde(skip)]
    pub shard: Option<ShardSpec>,
    /// The run record (`spl_core::record`) written into the sidecar as
    /// `"record"`; `None` writes none. Not part of a partial run's fingerprint.
    #[serde(skip)]
    pub record: Option<spl_core::record::RunRecord>,
}

impl Default for ExtractOptions {
    /// `spl-extract`'s defaults: batches of 8, 224×224, float32, images read
    /// as stored, stop at a bad image, keep existing outputs.
    fn default() -> Self {
        ExtractOptions {
            batch_size: 8,
            resize: Resize::default(),
            precision: Precision::Fp32,
            precision_reason: "fp32: the library's default (ExtractOptions)".into(),
            bayer: None,
            skip_bad: false,
            force: false,
            shard: None,
            record: None,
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
    /// Batches taken from an interrupted run, unchanged.
    pub resumed_batches: usize,
    /// Batches of an interrupted run computed again because one of their
    /// images changed (or the batch was recorded without its images' stamps).
    pub recomputed_batches: usize,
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
    /// For each row, its 0-based index in the input image list (the identity
    /// unless images were skipped); read by [`spl_core::read_row_frames`].
    pub frames: Vec<usize>,
    pub skipped: Vec<Skipped>,
    pub weights: serde_json::Value,
    pub preprocessing: serde_json::Value,
    pub precision: Precision,
    /// Why `precision`: `auto: fp32, CPU has no AMX or AVX512-BF16`, …
    pub precision_reason: String,
    pub device: String,
    pub runtime: serde_json::Value,
    pub timings: Timings,
    pub spl_version: &'static str,
    /// With [`ExtractOptions::shard`]: the shard, the frames of its slice
    /// and the whole list it is a slice of (`frames` are indices in that
    /// whole list).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<ShardRecord>,
    /// What made the descriptors ([`ExtractOptions::record`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record: Option<spl_core::record::RunRecord>,
}

#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct PartialState {
    fingerprint: String,
}

#[derive(Debug, Serialize, Deserialize)]
struct BatchRecord {
    rows: Vec<String>,
    skipped: Vec<Skipped>,
    /// Index in the input list of each row (absent in batches of older runs,
    /// which are recomputed).
    #[serde(default)]
    frames: Option<Vec<usize>>,
    /// Stamp of each image of the batch, taken before it was read.
    #[serde(default)]
    inputs: Option<Vec<InputStamp>>,
}

/// What identifies an image file's contents without reading it: size,
/// modification and status-change times to the nanosecond, and inode. A
/// rewritten file changes its mtime and ctime; one copied over with its
/// mtime kept (`cp -p`, `rsync -t`) still changes its ctime, and one renamed
/// into place changes its inode. An image that cannot be read at all stamps
/// as all `None`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputStamp {
    pub size: Option<u64>,
    /// Seconds and nanoseconds since the epoch.
    pub mtime: Option<(i64, i64)>,
    pub ctime: Option<(i64, i64)>,
    pub inode: Option<(u64, u64)>,
}

impl InputStamp {
    /// Stamps `path` (following symbolic links, as reading it does).
    pub fn of(path: &Path) -> Self {
        let Ok(m) = std::fs::metadata(path) else {
            return InputStamp {
                size: None,
                mtime: None,
                ctime: None,
                inode: None,
            };
        };
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            InputStamp {
                size: Some(m.len()),
                mtime: Some((m.mtime(), m.mtime_nsec())),
                ctime: Some((m.ctime(), m.ctime_nsec())),
                inode: Some((m.dev(), m.ino())),
            }
        }
        #[cfg(not(unix))]
        {
            let since = |t: std::io::Result<std::time::SystemTime>| {
                let d = t.ok()?.duration_since(std::time::UNIX_EPOCH).ok()?;
                Some((d.as_secs() as i64, i64::from(d.subsec_nanos())))
            };
            InputStamp {
                size: Some(m.len()),
                mtime: since(m.modified()),
                ctime: None,
                inode: None,
            }
        }
    }
}

fn read_record(path: &Path) -> Result<BatchRecord> {
    let t = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&t).map_err(|e| Error::Param {
        name: "partial batch".into(),
        value: path.display().to_string(),
        reason: e.to_string(),
    })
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
    if let Some(s) = &opts.shard {
        h.update(format!("shard {} {}", s.shard, s.list_sha256));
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

/// Runs the extraction with our network. `progress(done, total)` is called
/// after each batch.
pub fn extract(
    loaded: &mut Loaded,
    images: &[PathBuf],
    out: &Path,
    opts: &ExtractOptions,
    device: Device,
    runtime: serde_json::Value,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Sidecar> {
    let mut front = FrontEnd::Native(loaded);
    extract_with(&mut front, images, out, opts, device, runtime, progress)
}

/// Runs the extraction with any front-end network ([`extract`] for ours).
pub fn extract_with(
    front: &mut FrontEnd,
    images: &[PathBuf],
    out: &Path,
    opts: &ExtractOptions,
    device: Device,
    runtime: serde_json::Value,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Sidecar> {
    let side = sidecar_path(out);
    check_start(out, &side, opts)?;
    let (images, shard) = match &opts.shard {
        None => (images, None),
        Some(spec) => {
            let (slice, record) =
                spec.select(images, opts.batch_size)
                    .map_err(|reason| Error::Param {
                        name: "--shard".into(),
                        value: spec.shard.to_string(),
                        reason,
                    })?;
            (slice, Some(record))
        }
    };
    let first = shard.as_ref().map_or(0, |s| s.first_frame);
    let t0 = Instant::now();
    let weights_sha = front.sha256()?;
    let pdir = partial_dir(out);
    let key = front.fingerprint_key(&weights_sha);
    open_partial(&pdir, out, fingerprint(images, &key, opts), opts)?;
    front.prepare(opts.precision);
    // Each batch with the index of its first image in the whole list.
    let batches: Vec<(usize, &[PathBuf])> = images
        .chunks(opts.batch_size)
        .enumerate()
        .map(|(bi, c)| (first + bi * opts.batch_size, c))
        .collect();
    let work = run_batches(front, &batches, images.len(), &pdir, opts, device, progress)?;
    let (n, dim) = (images.len(), front.known_dim());
    // A shard whose images were all skipped writes no rows: others have some.
    let (rows, all) = assemble(&pdir, batches.len(), dim, n, shard.is_some())?;
    let total = t0.elapsed().as_secs_f64();
    let sidecar = Sidecar {
        format: spl_core::frames::SIDECAR_FORMAT,
        descriptors: out
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        rows: all.nrows(),
        dim: all.ncols() as i64,
        dtype: "float32",
        row_order: "the order of `images`".into(),
        images: rows.names,
        frames: rows.frames,
        skipped: rows.skipped,
        weights: front.weights_json(&weights_sha),
        preprocessing: preprocessing(front, opts),
        precision: opts.precision,
        precision_reason: opts.precision_reason.clone(),
        device: match device {
            Device::Cuda(i) => format!("cuda:{i}"),
            _ => "cpu".into(),
        },
        runtime,
        timings: work.timings(total),
        spl_version: env!("CARGO_PKG_VERSION"),
        shard,
        record: opts.record.clone(),
    };
    spl_core::npy::write_f32(out, &all)?;
    let text = serde_json::to_string_pretty(&sidecar).unwrap();
    spl_core::write_atomic(&side, |w| w.write_all(text.as_bytes()))?;
    std::fs::remove_dir_all(&pdir).map_err(|e| Error::io(&pdir, e))?;
    Ok(sidecar)
}

/// Checks the options, and that neither output exists unless `force`.
fn check_start(out: &Path, side: &Path, opts: &ExtractOptions) -> Result<()> {
    opts.resize.check()?;
    if opts.batch_size == 0 {
        return Err(Error::Param {
            name: "batch-size".into(),
            value: "0".into(),
            reason: "must be at least 1".into(),
        });
    }
    if !opts.force {
        for p in [out, side] {
            if p.exists() {
                return Err(Error::Param {
                    name: "output".into(),
                    value: p.display().to_string(),
                    reason: "exists; pass --force to overwrite".into(),
                });
            }
        }
    }
    Ok(())
}

/// Opens the partial-run folder `pdir` for a run of fingerprint `fp`: one
/// left by a run of another fingerprint is refused, or discarded with
/// `force`; the fingerprint is recorded in its `state.json`.
fn open_partial(pdir: &Path, out: &Path, fp: String, opts: &ExtractOptions) -> Result<()> {
    let state_path = pdir.join("state.json");
    if pdir.exists() {
        let state: Option<PartialState> = std::fs::read_to_string(&state_path)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        if state.as_ref().map(|s| &s.fingerprint) != Some(&fp) {
            if !opts.force {
                return Err(Error::Param {
                    name: "--out".into(),
                    value: out.display().to_string(),
                    reason: format!(
                        "{} holds a partial run made with other images, weights or settings \
                         (the batch size included: it sets the finished batches); rerun with \
                         those settings to resume, or pass --force to discard it",
                        pdir.display()
                    ),
                });
            }
            std::fs::remove_dir_all(pdir).map_err(|e| Error::io(pdir, e))?;
        }
    }
    std::fs::create_dir_all(pdir).map_err(|e| Error::io(pdir, e))?;
    let st = serde_json::to_string(&PartialState { fingerprint: fp }).unwrap();
    spl_core::write_atomic(&state_path, |w| w.write_all(st.as_bytes()))?;
    Ok(())
}

/// What the batch loop did in this run.
#[derive(Default)]
struct BatchWork {
    seconds_decode: f64,
    seconds_network: f64,
    /// Images decoded and encoded in this run.
    images: usize,
    resumed: usize,
    recomputed: usize,
}

impl BatchWork {
    /// The sidecar's timings, `total` seconds in all.
    fn timings(&self, total: f64) -> Timings {
        Timings {
            seconds_total: total,
            seconds_decode: self.seconds_decode,
            seconds_network: self.seconds_network,
            images_this_run: self.images,
            images_per_second: if total > 0.0 {
                self.images as f64 / total
            } else {
                0.0
            },
            resumed_batches: self.resumed,
            recomputed_batches: self.recomputed,
        }
    }
}

/// Every batch (the index of its first image in the whole list, its images)
/// into `pdir` (`batch-NNNNNN.{npy,json}`): a finished batch whose images
/// are unchanged is kept, any other one computed.
fn run_batches(
    front: &mut FrontEnd,
    batches: &[(usize, &[PathBuf])],
    n_images: usize,
    pdir: &Path,
    opts: &ExtractOptions,
    device: Device,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<BatchWork> {
    let mut work = BatchWork::default();
    for (bi, &(first, chunk)) in batches.iter().enumerate() {
        let npy = pdir.join(format!("batch-{bi:06}.npy"));
        let rec = pdir.join(format!("batch-{bi:06}.json"));
        // Stamped before reading: an image changed while it is read stamps
        // as its old self, so the next resume recomputes it.
        let stamps: Vec<InputStamp> = chunk.iter().map(|p| InputStamp::of(p)).collect();
        if npy.is_file() && rec.is_file() {
            let same = read_record(&rec).is_ok_and(|r| {
                r.frames.is_some() && r.inputs.as_deref() == Some(stamps.as_slice())
            });
            if same {
                work.resumed += 1;
                progress((bi * opts.batch_size + chunk.len()).min(n_images), n_images);
                continue;
            }
            work.recomputed += 1;
        }
        let td = Instant::now();
        let norm = front.normalise();
        let (record, planes) = decode_batch(&norm, chunk, first, opts)?;
        work.seconds_decode += td.elapsed().as_secs_f64();
        let tn = Instant::now();
        let (desc, dim) = encode_planes(front, &planes, device, opts.precision)?;
        work.seconds_network += tn.elapsed().as_secs_f64();
        let dim = dim.or(front.known_dim()).unwrap_or(0);
        let arr = ndarray::Array2::from_shape_vec((record.rows.len(), dim as usize), desc)
            .expect("rows × dim");
        spl_core::npy::write_f32(&npy, &arr)?;
        let r = serde_json::to_string(&BatchRecord {
            inputs: Some(stamps),
            ..record
        })
        .unwrap();
        spl_core::write_atomic(&rec, |w| w.write_all(r.as_bytes()))?;
        work.images += chunk.len();
        progress((bi * opts.batch_size + chunk.len()).min(n_images), n_images);
    }
    Ok(work)
}

/// Decodes the images of one batch, whose first is image `first` of the
/// list, in parallel: its record (rows, frames and, with `skip_bad`, the
/// images skipped; no stamps) and the decoded images of its rows.
fn decode_batch(
    norm: &Normalise,
    chunk: &[PathBuf],
    first: usize,
    opts: &ExtractOptions,
) -> Result<(BatchRecord, Vec<Planar>)> {
    use rayon::prelude::*;
    let decoded: Vec<Result<Planar>> = chunk
        .par_iter()
        .map(|p| load_image(p, opts.bayer).map(|img| to_chw_with(&img, opts.resize, norm)))
        .collect();
    let mut rows = Vec::new();
    let mut frames = Vec::new();
    let mut skipped = Vec::new();
    let mut planes = Vec::new();
    for (j, (p, d)) in chunk.iter().zip(decoded).enumerate() {
        match d {
            Ok(v) => {
                rows.push(p.to_string_lossy().into_owned());
                frames.push(first + j);
                planes.push(v);
            }
            Err(e) if opts.skip_bad => skipped.push(Skipped {
                image: p.to_string_lossy().into_owned(),
                reason: e.to_string(),
            }),
            Err(e) => return Err(e),
        }
    }
    let record = BatchRecord {
        rows,
        skipped,
        frames: Some(frames),
        inputs: None,
    };
    Ok((record, planes))
}

/// The descriptors of decoded images, row after row, and their dimension
/// (`None` when there were no images). Images of one network batch must
/// share a size, so runs of equal size go through together.
fn encode_planes(
    front: &mut FrontEnd,
    planes: &[Planar],
    device: Device,
    precision: Precision,
) -> Result<(Vec<f32>, Option<i64>)> {
    let mut all = Vec::new();
    let mut dim = None;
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
        let y = front
            .forward(&x, precision)?
            .to_device(Device::Cpu)
            .contiguous();
        dim = Some(y.size()[1]);
        all.extend(Vec::<f32>::try_from(y.view([-1]))?);
        i = j;
    }
    Ok((all, dim))
}

/// The rows of the finished batches, in order.
struct Rows {
    names: Vec<String>,
    frames: Vec<usize>,
    skipped: Vec<Skipped>,
}

/// The `n_batches` finished batches of `pdir` put together in order, their
/// records checked against their descriptors (all of one width, `dim` when
/// known) and the frames against the `n_images` images; refused when every
/// image was skipped, unless `empty_ok`.
fn assemble(
    pdir: &Path,
    n_batches: usize,
    dim: Option<i64>,
    n_images: usize,
    empty_ok: bool,
) -> Result<(Rows, ndarray::Array2<f32>)> {
    let mut rows = Rows {
        names: Vec::new(),
        frames: Vec::new(),
        skipped: Vec::new(),
    };
    let mut parts = Vec::new();
    for bi in 0..n_batches {
        let p = pdir.join(format!("batch-{bi:06}.json"));
        let rec = read_record(&p)?;
        let a = spl_core::npy::read_f32_2d(&pdir.join(format!("batch-{bi:06}.npy")))?;
        let f = rec.frames.unwrap_or_default();
        if f.len() != rec.rows.len() || a.nrows() != rec.rows.len() {
            return Err(Error::Param {
                name: "partial batch".into(),
                value: p.display().to_string(),
                reason: format!(
                    "{} rows, {} frame indices and {} descriptors do not agree; pass --force to \
                     start again",
                    rec.rows.len(),
                    f.len(),
                    a.nrows()
                ),
            });
        }
        let width = parts
            .first()
            .map(|p: &ndarray::Array2<f32>| p.ncols() as i64);
        if a.nrows() > 0 && dim.or(width).is_some_and(|d| d != a.ncols() as i64) {
            return Err(Error::Param {
                name: "partial batch".into(),
                value: p.display().to_string(),
                reason: format!(
                    "{} columns where the other batches have {}; pass --force to start again",
                    a.ncols(),
                    dim.or(width).unwrap_or_default()
                ),
            });
        }
        rows.names.extend(rec.rows);
        rows.frames.extend(f);
        rows.skipped.extend(rec.skipped);
        if a.nrows() > 0 {
            parts.push(a);
        }
    }
    spl_core::frames::check_frames(&rows.frames, rows.names.len()).map_err(|reason| {
        Error::Param {
            name: "frames".into(),
            value: pdir.display().to_string(),
            reason,
        }
    })?;
    let views: Vec<_> = parts.iter().map(|a| a.view()).collect();
    let all = if views.is_empty() {
        ndarray::Array2::<f32>::zeros((0, dim.unwrap_or(0) as usize))
    } else {
        ndarray::concatenate(ndarray::Axis(0), &views).expect("same width")
    };
    if all.nrows() == 0 && !empty_ok {
        return Err(Error::Param {
            name: "images".into(),
            value: n_images.to_string(),
            reason: "every image was skipped as unreadable; nothing to write".into(),
        });
    }
    Ok((rows, all))
}

/// The sidecar's `"preprocessing"`.
fn preprocessing(front: &FrontEnd, opts: &ExtractOptions) -> serde_json::Value {
    serde_json::json!({
        "bayer": opts.bayer,
        "demosaic": match opts.bayer {
            Some(_) => "bilinear at full resolution (3x3 mean of each missing colour, clipped at the border), before the resize",
            None => "none (images read as stored; grey repeated over RGB)",
        },
        "resize": opts.resize,
        "filter": "triangle (bilinear, antialiased when shrinking)",
        "input": front.input_json(),
        "batch_size": opts.batch_size,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny encoder (two 3×3 convolutions, one pool, K = 3, no whitening)
    /// with fixed random weights, saved and loaded as `spl-extract` would.
    fn tiny_weights(dir: &Path) -> Loaded {
        use crate::weights::{save, Manifest, MANIFEST_FORMAT};
        use crate::{EncoderConfig, InputNorm};
        use tch::Kind;
        let cfg = EncoderConfig {
            trunk: vec![vec![4], vec![6]],
            in_channels: 3,
            clusters: 3,
            assignment_bias: false,
            whiten_dim: None,
        };
        tch::manual_seed(7);
        let tensors = cfg
            .expected_keys()
            .into_iter()
            .map(|(k, s)| (k, Tensor::randn(s.as_slice(), (Kind::Float, Device::Cpu))))
            .collect();
        let manifest = Manifest {
            format: MANIFEST_FORMAT.into(),
            id: "tiny-random".into(),
            description: "random weights for tests".into(),
            paper_weights: false,
            architecture: cfg,
            input: InputNorm::ImagenetRgb,
            flatten: "cluster-major".into(),
            weights_file: "tiny.safetensors".into(),
            provenance: serde_json::json!({}),
            record: None,
        };
        let mp = dir.join("tiny.json");
        save(&mp, &manifest, &tensors).unwrap();
        crate::weights::load(&mp, Device::Cpu).unwrap()
    }

    /// A 24×20 image of stripes; `seed` changes the pattern.
    fn stripes(path: &Path, seed: u32) {
        image::RgbImage::from_fn(24, 20, |x, y| {
            let v = ((x * (seed + 3) + y * (2 * seed + 1)) % 17) as u8 * 15;
            image::Rgb([v, 255 - v, ((x + seed) % 5) as u8 * 50])
        })
        .save(path)
        .unwrap();
    }

    fn tiny_opts() -> ExtractOptions {
        ExtractOptions {
            batch_size: 2,
            resize: Resize::Exact {
                width: 16,
                height: 16,
            },
            skip_bad: true,
            ..ExtractOptions::default()
        }
    }

    /// Runs `extract` with a progress callback that panics once `stop_at`
    /// images are done, leaving the partial folder of an interrupted run.
    fn interrupted(loaded: &mut Loaded, images: &[PathBuf], out: &Path, stop_at: usize) {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _ = extract(
                loaded,
                images,
                out,
                &tiny_opts(),
                Device::Cpu,
                serde_json::Value::Null,
                &mut |done, _| assert!(done < stop_at, "interrupted"),
            );
        }));
        assert!(r.is_err(), "the run was not interrupted");
        assert!(partial_dir(out).is_dir() && !out.exists());
    }

    fn run(loaded: &mut Loaded, images: &[PathBuf], out: &Path) -> Sidecar {
        extract(
            loaded,
            images,
            out,
            &tiny_opts(),
            Device::Cpu,
            serde_json::Value::Null,
            &mut |_, _| {},
        )
        .unwrap()
    }

    #[test]
    fn resume_recomputes_a_batch_whose_image_was_replaced_and_keeps_frames() {
        let dir = tempfile::tempdir().unwrap();
        let mut loaded = tiny_weights(dir.path());
        let images: Vec<PathBuf> = (0..5)
            .map(|i| dir.path().join(format!("i{i}.png")))
            .collect();
        for (i, p) in images.iter().enumerate() {
            stripes(p, i as u32);
        }
        // Frame 1 is unreadable: rows are frames 0, 2, 3, 4.
        std::fs::write(&images[1], b"not a png").unwrap();
        let out = dir.path().join("d.npy");
        // Batches [0, 1], [2, 3], [4]: interrupted after the second.
        interrupted(&mut loaded, &images, &out, 4);
        let old = spl_core::npy::read_f32_2d(&partial_dir(&out).join("batch-000000.npy")).unwrap();
        // Replace frame 0 (batch 0, finished) and frame 3 (batch 1, finished).
        stripes(&images[0], 11);
        stripes(&images[3], 12);
        let s = run(&mut loaded, &images, &out);
        assert_eq!(s.frames, vec![0, 2, 3, 4]);
        assert_eq!(s.skipped.len(), 1);
        assert_eq!(
            (s.timings.resumed_batches, s.timings.recomputed_batches),
            (0, 2)
        );
        assert_eq!(s.timings.images_this_run, 5);
        assert_eq!(
            spl_core::read_row_frames(&out, 4).unwrap(),
            Some(vec![0, 2, 3, 4])
        );
        let got = spl_core::npy::read_f32_2d(&out).unwrap();
        let fresh_out = dir.path().join("fresh.npy");
        let fresh = spl_core::npy::read_f32_2d(&{
            run(&mut loaded, &images, &fresh_out);
            fresh_out
        })
        .unwrap();
        // Same machine, same batches: the same kernels give the same rows.
        assert_eq!(got, fresh);
        let cos = old.row(0).dot(&got.row(0));
        assert!(
            cos < 0.999,
            "the replaced image's row is still the old one ({cos})"
        );
    }

    #[test]
    fn resume_keeps_unchanged_batches_and_their_frames() {
        let dir = tempfile::tempdir().unwrap();
        let mut loaded = tiny_weights(dir.path());
        let images: Vec<PathBuf> = (0..5)
            .map(|i| dir.path().join(format!("i{i}.png")))
            .collect();
        for (i, p) in images.iter().enumerate() {
            stripes(p, i as u32);
        }
        std::fs::write(&images[2], b"not a png").unwrap();
        let out = dir.path().join("d.npy");
        interrupted(&mut loaded, &images, &out, 4);
        // Batch 1 ([2, 3]) is finished but its record predates content stamps.
        let rec = partial_dir(&out).join("batch-000001.json");
        let mut r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
        r.as_object_mut().unwrap().remove("inputs");
        std::fs::write(&rec, r.to_string()).unwrap();
        let s = run(&mut loaded, &images, &out);
        assert_eq!(s.frames, vec![0, 1, 3, 4]);
        assert_eq!(
            (s.timings.resumed_batches, s.timings.recomputed_batches),
            (1, 1)
        );
        assert_eq!(s.timings.images_this_run, 3);
    }

    #[test]
    fn a_stamp_changes_with_the_contents() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        std::fs::write(&p, b"0123456789").unwrap();
        let t = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000);
        let f = std::fs::File::options().write(true).open(&p).unwrap();
        f.set_modified(t).unwrap();
        drop(f);
        let a = InputStamp::of(&p);
        assert_eq!(a, InputStamp::of(&p));
        // Same size, mtime set back to the same second: ctime still moves.
        std::thread::sleep(std::time::Duration::from_millis(20));
        std::fs::write(&p, b"9876543210").unwrap();
        let f = std::fs::File::options().write(true).open(&p).unwrap();
        f.set_modified(t).unwrap();
        drop(f);
        let b = InputStamp::of(&p);
        assert_eq!((a.size, a.mtime), (b.size, b.mtime));
        assert_ne!(a, b);
        assert_eq!(InputStamp::of(&dir.path().join("missing")).size, None);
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
