//! Table VI: deployment time of SPL, SeqSLAM and Delta Descriptors (and,
//! on a real pair with positions, the fusion filter), each run alone with
//! every core, on a real pair and (`--full`) on a synthetic 35,768-frame
//! route.

use crate::graph::TimingInputs;
use crate::settings::Settings;
use crate::stage::{run_logged, StageCache};
use crate::tools::{localize_cmd, match_cmd, Distance, MatchArgs};
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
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

/// Table VI on a real pair (`t`): SPL on the CPU (and CUDA when the
/// libtorch in use has a GPU), SeqSLAM on the image folders, and Delta
/// Descriptors, ISM, VPR, MCN (and the fusion filter when the reference has
/// positions) on the descriptors.
pub(crate) fn real(cache: &StageCache, s: &Settings, dir: &Path, t: &TimingInputs) -> Result<()> {
    let threads = cores().to_string();
    let frames = t.frames;
    let mut rows = Vec::new();
    for device in ["cpu", "cuda"] {
        if device == "cuda" && s.device == "cpu" {
            continue;
        }
        let out = dir.join(format!("spl-{device}"));
        let inputs = (
            t.model.as_path(),
            t.query_descriptors.as_path(),
            Some(t.query_positions.as_path()),
        );
        let mut c = localize_cmd(cache, inputs, &out, device, &threads)?;
        match timed(&mut c, &out, &dir.join(format!("spl-{device}.log"))) {
            Ok((wall, v)) => rows.push(json!({
                "method": "SPL", "device": device, "frames": frames,
                "seconds": v["inference_seconds"], "process_wall_s": wall,
                "what": format!("spl-localize inference over all {frames} query frames (windows of TW), excluding model loading")})),
            Err(e) if device == "cuda" => rows.push(json!({
                "method": "SPL", "device": "cuda", "frames": frames, "seconds": null,
                "unavailable": format!("{e:#}").lines().last().unwrap_or("").to_string()})),
            Err(e) => return Err(e),
        }
    }
    let seqslam = MatchArgs::SeqSlam {
        difference: None,
        resize: None,
        ds: Some(s.tw),
    };
    let fusion = t.reference_positions.as_ref().map(|rp| {
        (
            "Fusion",
            MatchArgs::Fusion {
                positions: Some((rp.clone(), t.query_positions.clone())),
            },
            &t.reference_descriptors,
            &t.query_descriptors,
            "fusion filter over every query frame in order, as it streams: similarities + the bank of 81 models (descriptor load excluded)",
        )
    });
    for (label, args, r, q, what) in [
        (
            "SeqSLAM",
            seqslam,
            &t.reference_images,
            &t.query_images,
            "difference matrix + contrast enhancement + trajectory search (pixel front-end load excluded)",
        ),
        (
            "DD",
            MatchArgs::Delta { l: 16 },
            &t.reference_descriptors,
            &t.query_descriptors,
            "delta transform + cosine matching (descriptor load excluded)",
        ),
        (
            "ISM",
            MatchArgs::Ism,
            &t.reference_descriptors,
            &t.query_descriptors,
            "cosine similarity matrix + shortest path through the whole graph (descriptor load excluded)",
        ),
        (
            "VPR",
            MatchArgs::Vpr,
            &t.reference_descriptors,
            &t.query_descriptors,
            "lazy search with node costs on demand + hashing at every relocalisation (descriptor load excluded)",
        ),
        (
            "MCN",
            MatchArgs::Mcn,
            &t.reference_descriptors,
            &t.query_descriptors,
            "sLSBH codes + minicolumn network learnt on the reference, run on the query + Jaccard matrix (descriptor load excluded)",
        ),
    ]
    .into_iter()
    .chain(fusion)
    {
        let out = dir.join(args.method());
        let mut c = match_cmd(cache, &args, (r, q), &out, &threads)?;
        let log = dir.join(format!("{}.log", args.method()));
        let (wall, v) = timed(&mut c, &out, &log)?;
        let seconds = match_seconds(&v);
        rows.push(json!({"method": label, "device": "cpu", "frames": frames,
            "seconds": seconds, "ms_per_frame": 1e3 * seconds / frames.max(1) as f64,
            "load_s": v["timings_s"]["load"], "process_wall_s": wall, "what": what}));
        // The score matrices are not needed again.
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    let _ = std::fs::remove_file(dir.join("spl-cpu").join("scores.npy"));
    let _ = std::fs::remove_file(dir.join("spl-cuda").join("scores.npy"));
    write_json(
        &dir.join("timing.json"),
        &json!({"threads": cores(), "rows": rows, "data": t.data}),
    )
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
    let model = dir.join("model");
    if !model.join("model.json").exists() {
        let mut c = Command::new(cache.tool("spl-train")?);
        c.arg("--reference")
            .arg(&rd)
            .arg("--positions")
            .arg(&pos)
            .arg("--out")
            .arg(&model)
            .args(["--epochs", "1", "--batch-size", "2048", "--tw"])
            .arg(s.tw.to_string())
            .args([
                "--threads",
                &threads,
                "--device",
                &s.device,
                "--force",
                "--quiet",
            ]);
        run_logged(&mut c, &dir.join("train.log"))?;
    }
    let mut rows = Vec::new();
    for device in ["cpu", "cuda"] {
        if device == "cuda" && s.device == "cpu" {
            continue;
        }
        let out = dir.join(format!("spl-{device}"));
        let mut c = localize_cmd(
            cache,
            (&model, &qd, Some(pos.as_path())),
            &out,
            device,
            &threads,
        )?;
        match timed(&mut c, &out, &dir.join(format!("spl-{device}.log"))) {
            Ok((wall, v)) => rows.push(json!({"method": "SPL", "device": device, "frames": frames,
                "seconds": v["inference_seconds"], "process_wall_s": wall})),
            Err(e) if device == "cuda" => rows.push(json!({"method": "SPL", "device": "cuda", "frames": frames,
                "seconds": null, "unavailable": format!("{e:#}").lines().last().unwrap_or("").to_string()})),
            Err(e) => return Err(e),
        }
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    let seqslam = MatchArgs::SeqSlam {
        difference: Some(Distance::Cosine),
        resize: None,
        ds: None,
    };
    for (label, args) in [("SeqSLAM", seqslam), ("DD", MatchArgs::Delta { l: 16 })] {
        let method = args.method();
        let out = dir.join(method);
        let mut c = match_cmd(cache, &args, (&rd, &qd), &out, &threads)?;
        let (wall, v) = timed(&mut c, &out, &dir.join(format!("{method}.log")))?;
        rows.push(json!({"method": label, "device": "cpu", "frames": frames,
            "seconds": match_seconds(&v), "process_wall_s": wall}));
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    for f in [&rd, &qd] {
        let _ = std::fs::remove_file(f);
    }
    if rows.is_empty() {
        bail!("no timing rows");
    }
    write_json(
        &dir.join("timing.json"),
        &json!({"threads": cores(), "rows": rows,
                "data": format!("synthetic route: {frames} frames of {dim}-d uniform random descriptors (query = reference + noise), NOT real data; SPL model trained 1 epoch (only deployment is timed)")}),
    )
}
