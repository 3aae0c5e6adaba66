//! Table VI: deployment time of SPL, SeqSLAM and Delta Descriptors (and,
//! on a real pair with positions, the fusion filter), each run alone with
//! every core, on a real pair and (`--full`) on a synthetic 35,768-frame
//! route.

use crate::graph::TimingInputs;
use crate::settings::Settings;
use crate::stage::{run_logged, StageCache};
use crate::tools::{
    localize_cmd, match_cmd, train_cmd, Arch, Device, Distance, LearnedInputs, MatchArgs, Torch,
    TrainArgs,
};
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

fn read_json(p: &Path) -> Result<Value> {
    let b = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_slice(&b).with_context(|| format!("{} is not JSON", p.display()))
}

fn write_json(p: &Path, v: &Value) -> Result<()> {
    let b = serde_json::to_vec_pretty(v)?;
    spl_core::write_atomic(p, |w| w.write_all(&b))?;
    Ok(())
}

fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Runs a timed command; returns (wall seconds, its run.json).
fn timed(cmd: &mut Command, out: &Path, log: &Path) -> Result<(f64, Value)> {
    let t = Instant::now();
    run_logged(cmd, log)?;
    let wall = t.elapsed().as_secs_f64();
    Ok((wall, read_json(&out.join("run.json"))?))
}

fn match_seconds(v: &Value) -> f64 {
    v["timings_s"]["match"].as_f64().unwrap_or(f64::NAN)
}

/// A method of Table VI.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TimedMethod {
    #[serde(rename = "SPL")]
    Spl,
    #[serde(rename = "SeqSLAM")]
    SeqSlam,
    #[serde(rename = "DD")]
    Dd,
    #[serde(rename = "ISM")]
    Ism,
    #[serde(rename = "VPR")]
    Vpr,
    #[serde(rename = "MCN")]
    Mcn,
    Fusion,
}

/// One row of `timing.json`, written and read by this type.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TimingRow {
    pub method: TimedMethod,
    /// `cpu` or `cuda`.
    pub device: Device,
    pub frames: usize,
    /// Seconds of the method's own work (None: it could not run, `unavailable` says why).
    pub seconds: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms_per_frame: Option<f64>,
    /// Seconds spent loading the inputs (spl-match's own timing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load_s: Option<f64>,
    /// The whole process, wall clock.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process_wall_s: Option<f64>,
    /// What the seconds cover.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub what: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unavailable: Option<String>,
}

/// A timing stage's `timing.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TimingFile {
    /// Threads every row ran with.
    #[serde(default)]
    pub threads: usize,
    pub rows: Vec<TimingRow>,
    /// What the data is.
    #[serde(default)]
    pub data: String,
}

impl TimingFile {
    /// Reads `timing.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let v = read_json(path)?;
        serde_json::from_value(v)
            .with_context(|| format!("{} is not a timing file", path.display()))
    }

    fn write(&self, path: &Path) -> Result<()> {
        write_json(path, &serde_json::to_value(self)?)
    }
}

/// SPL's rows: `spl-localize` of `model` on the CPU (and CUDA when the
/// run's device allows), each alone with every core.
fn spl_rows(
    cache: &StageCache,
    s: &Settings,
    dir: &Path,
    (model, query, positions): (&Path, &Path, &Path),
    (frames, what): (usize, Option<String>),
) -> Result<Vec<TimingRow>> {
    let threads = cores().to_string();
    let mut rows = Vec::new();
    for device in [Device::Cpu, Device::Cuda] {
        if device == Device::Cuda && s.device == Device::Cpu {
            continue;
        }
        let out = dir.join(format!("spl-{device}"));
        let inputs = (model, query, Some(positions));
        let mut c = localize_cmd(cache, inputs, &out, device, &threads)?;
        let row = |seconds, wall, unavailable| TimingRow {
            method: TimedMethod::Spl,
            device,
            frames,
            seconds,
            ms_per_frame: None,
            load_s: None,
            process_wall_s: wall,
            what: what.clone(),
            unavailable,
        };
        match timed(&mut c, &out, &dir.join(format!("spl-{device}.log"))) {
            Ok((wall, v)) => rows.push(row(v["inference_seconds"].as_f64(), Some(wall), None)),
            Err(e) if device == Device::Cuda => {
                let why = format!("{e:#}").lines().last().unwrap_or("").to_string();
                rows.push(row(None, None, Some(why)))
            }
            Err(e) => return Err(e),
        }
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    Ok(rows)
}

/// The row of `spl-match` `args` on `(reference, query, positions)`, alone
/// with every core; `what`: what its seconds cover (None: no per-frame
/// figures, as on the synthetic route).
fn match_row(
    cache: &StageCache,
    dir: &Path,
    (method, args): (TimedMethod, &MatchArgs),
    inputs: (&Path, &Path, Option<(&Path, &Path)>),
    (frames, what): (usize, Option<&str>),
) -> Result<TimingRow> {
    let threads = cores().to_string();
    let name = args.method().as_arg();
    let out = dir.join(name);
    let mut c = match_cmd(cache, args, inputs, &out, &threads)?;
    let (wall, v) = timed(&mut c, &out, &dir.join(format!("{name}.log")))?;
    // The score matrices are not needed again.
    let _ = std::fs::remove_file(out.join("scores.npy"));
    let seconds = match_seconds(&v);
    Ok(TimingRow {
        method,
        device: Device::Cpu,
        frames,
        seconds: Some(seconds),
        ms_per_frame: what.map(|_| 1e3 * seconds / frames.max(1) as f64),
        load_s: what.and_then(|_| v["timings_s"]["load"].as_f64()),
        process_wall_s: Some(wall),
        what: what.map(String::from),
        unavailable: None,
    })
}

/// Table VI on a real pair (`t`): SPL on the CPU (and CUDA when the
/// libtorch in use has a GPU), SeqSLAM on the image folders, and Delta
/// Descriptors, ISM, VPR, MCN (and the fusion filter when the reference has
/// positions) on the descriptors.
pub(crate) fn real(cache: &StageCache, s: &Settings, dir: &Path, t: &TimingInputs) -> Result<()> {
    let frames = t.frames;
    let spl_what = format!("spl-localize inference over all {frames} query frames (windows of TW), excluding model loading");
    let query = (t.query_descriptors.as_path(), t.query_positions.as_path());
    let mut rows = spl_rows(
        cache,
        s,
        dir,
        (&t.model, query.0, query.1),
        (frames, Some(spl_what)),
    )?;
    let seqslam = MatchArgs::SeqSlam {
        difference: None,
        resize: None,
        ds: Some(s.tw),
    };
    let on_images = (t.reference_images.as_path(), t.query_images.as_path(), None);
    let on_descriptors = (t.reference_descriptors.as_path(), query.0, None);
    let mut runs = vec![
        (TimedMethod::SeqSlam, seqslam, on_images, "difference matrix + contrast enhancement + trajectory search (pixel front-end load excluded)"),
        (TimedMethod::Dd, MatchArgs::Delta { l: 16 }, on_descriptors, "delta transform + cosine matching (descriptor load excluded)"),
        (TimedMethod::Ism, MatchArgs::Ism, on_descriptors, "cosine similarity matrix + shortest path through the whole graph (descriptor load excluded)"),
        (TimedMethod::Vpr, MatchArgs::Vpr, on_descriptors, "lazy search with node costs on demand + hashing at every relocalisation (descriptor load excluded)"),
        (TimedMethod::Mcn, MatchArgs::Mcn, on_descriptors, "sLSBH codes + minicolumn network learnt on the reference, run on the query + Jaccard matrix (descriptor load excluded)"),
    ];
    if let Some(rp) = &t.reference_positions {
        let with_positions = (
            on_descriptors.0,
            on_descriptors.1,
            Some((rp.as_path(), query.1)),
        );
        runs.push((TimedMethod::Fusion, MatchArgs::Fusion, with_positions, "fusion filter over every query frame in order, as it streams: similarities + the bank of 81 models (descriptor load excluded)"));
    }
    for (method, args, inputs, what) in runs {
        rows.push(match_row(
            cache,
            dir,
            (method, &args),
            inputs,
            (frames, Some(what)),
        )?);
    }
    let file = TimingFile {
        threads: cores(),
        rows,
        data: t.data.clone(),
    };
    file.write(&dir.join("timing.json"))
}

/// Table VI on a synthetic route of `frames` × `dim` random descriptors.
pub(crate) fn synthetic(
    cache: &StageCache,
    s: &Settings,
    dir: &Path,
    frames: usize,
    dim: usize,
) -> Result<()> {
    use rand::{Rng, SeedableRng};
    let threads = cores().to_string();
    let rd = dir.join("reference.npy");
    let qd = dir.join("query.npy");
    let pos = dir.join("positions.csv");
    if !qd.exists() {
        cache.say(&format!(
            "timing: writing synthetic {frames} × {dim} descriptors"
        ));
        let mut rng = rand::rngs::StdRng::seed_from_u64(0);
        let r = ndarray::Array2::from_shape_fn((frames, dim), |_| rng.gen::<f32>() - 0.5);
        spl_core::npy::write_f32(&rd, &r)?;
        let q = r.mapv(|v| v + 0.1 * (rng.gen::<f32>() - 0.5));
        spl_core::npy::write_f32(&qd, &q)?;
        // A widening spiral.
        let xy = ndarray::Array2::from_shape_fn((frames, 2), |(k, c)| {
            let a = k as f64 / frames as f64 * 6.0;
            if c == 0 {
                a.cos() * (1.0 + a)
            } else {
                a.sin() * (1.0 + a)
            }
        });
        spl_core::positions::write(&pos, xy.view())?;
    }
    // A model with one class per window; one epoch of training (not timed:
    // Table VI is deployment time).
    if !dir.join("model").join("model.json").exists() {
        let mut args = TrainArgs::model(Arch::Spl, LearnedInputs::Both, s.tw, 1);
        (args.arch, args.inputs) = (None, None);
        args.schedule.batch = Some(2048);
        let on = Torch {
            weights: &s.weights,
            device: s.device,
        };
        // train_cmd trains into `<dir>/run`; the model folder is `model`.
        let mut c = train_cmd(cache, &on, (&rd, Some(&pos)), &args, dir, &threads)?;
        run_logged(&mut c, &dir.join("train.log"))?;
        std::fs::rename(dir.join("run"), dir.join("model"))
            .with_context(|| format!("renaming {}/run to model", dir.display()))?;
    }
    let model = dir.join("model");
    let mut rows = spl_rows(cache, s, dir, (&model, &qd, &pos), (frames, None))?;
    let seqslam = MatchArgs::SeqSlam {
        difference: Some(Distance::Cosine),
        resize: None,
        ds: None,
    };
    for (method, args) in [
        (TimedMethod::SeqSlam, seqslam),
        (TimedMethod::Dd, MatchArgs::Delta { l: 16 }),
    ] {
        rows.push(match_row(
            cache,
            dir,
            (method, &args),
            (&rd, &qd, None),
            (frames, None),
        )?);
    }
    for f in [&rd, &qd] {
        let _ = std::fs::remove_file(f);
    }
    if rows.is_empty() {
        bail!("no timing rows");
    }
    let file = TimingFile {
        threads: cores(),
        rows,
        data: format!("synthetic route: {frames} frames of {dim}-d uniform random descriptors (query = reference + noise), NOT real data; SPL model trained 1 epoch (only deployment is timed)"),
    };
    file.write(&dir.join("timing.json"))
}
