//! Running a [`Plan`]: phase by phase, independent stages on a pool of jobs.

use crate::plan::{Action, Plan, Planned, Settings};
use crate::stage::{run_logged, run_pool, Workspace};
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

/// `spl-localize` of `model` on a query's descriptors and positions, into `out`.
fn localize_cmd(
    ws: &Workspace,
    (model, query, positions): (&Path, &Path, &Path),
    out: &Path,
    device: &str,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(ws.tool("spl-localize")?);
    c.arg("--model")
        .arg(model)
        .arg("--query")
        .arg(query)
        .arg("--positions")
        .arg(positions)
        .arg("--out")
        .arg(out)
        .args(["--device", device, "--threads", threads, "--force"]);
    Ok(c)
}

/// `spl-match METHOD ARGS` on a reference and a query, into `out`.
fn match_cmd<S: AsRef<std::ffi::OsStr>>(
    ws: &Workspace,
    method: &str,
    args: &[S],
    (reference, query): (&Path, &Path),
    out: &Path,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(ws.tool("spl-match")?);
    c.arg(method)
        .args(args)
        .arg("--reference")
        .arg(reference)
        .arg("--query")
        .arg(query)
        .arg("--out")
        .arg(out)
        .args(["--threads", threads, "--force", "--quiet"]);
    Ok(c)
}

/// Runs one planned stage (unless cached).
pub fn run_one(ws: &Workspace, s: &Settings, p: &Planned) -> Result<()> {
    let threads = s.threads_per_job.to_string();
    ws.run_stage(&p.stage, |dir| match &p.action {
        Action::Extract { images, bayer } => {
            let list = dir.join("images.txt");
            let text: String = images
                .iter()
                .map(|p| format!("{}\n", p.display()))
                .collect();
            spl_core::write_atomic(&list, |w| w.write_all(text.as_bytes()))?;
            let out = dir.join("descriptors.npy");
            let mut c = Command::new(ws.tool("spl-extract")?);
            c.arg("--weights")
                .arg(&s.weights)
                .arg("--list")
                .arg(&list)
                .arg("--out")
                .arg(&out)
                .args(["--precision", &s.precision, "--device", &s.device])
                .args(["--threads", &threads, "--quiet"]);
            if let Some(b) = bayer {
                c.args(["--bayer", b]);
            }
            if out.exists() {
                c.arg("--force");
            }
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Pixels { reference, query } => {
            crate::pixels::write(reference, &dir.join("summer.npy"))?;
            crate::pixels::write(query, &dir.join("winter.npy"))
        }
        Action::Train {
            descriptors,
            positions,
            args,
        } => {
            let out = dir.join("run");
            let mut c = Command::new(ws.tool("spl-train")?);
            c.arg("--reference")
                .arg(descriptors)
                .arg("--positions")
                .arg(positions)
                .arg("--out")
                .arg(&out)
                .args(args)
                .args(["--device", &s.device, "--threads", &threads, "--quiet"])
                // Checkpoints often enough that an interrupted run loses little.
                .args(["--checkpoint-every", "10"]);
            // An interrupted training resumes from its last checkpoint.
            if out.join("checkpoint").is_dir() {
                c.arg("--resume");
            } else if out.exists() {
                c.arg("--force");
            }
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Perturb {
            descriptors,
            positions,
            args,
        } => {
            let mut c = Command::new(ws.tool("spl-perturb")?);
            c.arg("--descriptors")
                .arg(descriptors)
                .arg("--positions")
                .arg(positions)
                .arg("--out")
                .arg(dir)
                .args(args)
                .arg("--force");
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Localize {
            model,
            query,
            positions,
        } => {
            let mut c = localize_cmd(ws, (model, query, positions), dir, &s.device, &threads)?;
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Match {
            method,
            args,
            reference,
            query,
        } => {
            let mut c = match_cmd(ws, method, args, (reference, query), dir, &threads)?;
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Evaluate { methods, args } => {
            let mut c = Command::new(ws.tool("spl-eval")?);
            c.arg("evaluate");
            for (label, d) in methods {
                c.arg("--method").arg(format!("{label}={}", d.display()));
            }
            c.args(args).arg("--out").arg(dir).arg("--force");
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Timing {
            model,
            query_descriptors,
            query_positions,
            reference_descriptors,
            reference_images,
            query_images,
        } => timing_nordland(
            ws,
            s,
            dir,
            model,
            query_descriptors,
            query_positions,
            reference_descriptors,
            reference_images,
            query_images,
        ),
        Action::TimingSynthetic { frames, dim } => timing_synthetic(ws, s, dir, *frames, *dim),
    })
}

/// Runs every stage of the plan, phase by phase.
pub fn run_plan(ws: &Workspace, s: &Settings, plan: &Plan) -> Result<()> {
    let mut phases: Vec<u8> = plan.stages.iter().map(|p| p.phase).collect();
    phases.dedup();
    for ph in phases {
        let stages: Vec<&Planned> = plan.stages.iter().filter(|p| p.phase == ph).collect();
        // Timing runs alone, with every core.
        let jobs = if ph == 5 { 1 } else { s.jobs };
        let t = Instant::now();
        ws.say(&format!(
            "phase {ph} ({}): {} stages, {} jobs",
            phase_name(ph),
            stages.len(),
            jobs
        ));
        let work: Vec<Box<dyn FnOnce() -> Result<()> + Send + '_>> = stages
            .into_iter()
            .map(|p| Box::new(move || run_one(ws, s, p)) as Box<dyn FnOnce() -> Result<()> + Send>)
            .collect();
        run_pool(work, jobs)?;
        ws.say(&format!(
            "phase {ph} ({}) finished in {:.1} s",
            phase_name(ph),
            t.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}

/// Name of a phase.
pub fn phase_name(ph: u8) -> &'static str {
    match ph {
        1 => "descriptors",
        2 => "training and classical methods",
        3 => "localisation",
        4 => "evaluation",
        5 => "Table VI timing",
        _ => "?",
    }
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

#[allow(clippy::too_many_arguments)]
fn timing_nordland(
    ws: &Workspace,
    s: &Settings,
    dir: &Path,
    model: &Path,
    qd: &Path,
    qp: &Path,
    rd: &Path,
    ri: &Path,
    qi: &Path,
) -> Result<()> {
    let threads = cores().to_string();
    let mut rows = Vec::new();
    // SPL on the CPU (and CUDA when the libtorch in use has a GPU).
    for device in ["cpu", "cuda"] {
        if device == "cuda" && s.device == "cpu" {
            continue;
        }
        let out = dir.join(format!("spl-{device}"));
        let mut c = localize_cmd(ws, (model, qd, qp), &out, device, &threads)?;
        match timed(&mut c, &out, &dir.join(format!("spl-{device}.log"))) {
            Ok((wall, v)) => rows.push(json!({
                "method": "SPL", "device": device, "frames": 3576,
                "seconds": v["inference_seconds"], "process_wall_s": wall,
                "what": "spl-localize inference over all 3,576 winter queries (windows of TW), excluding model loading"})),
            Err(e) if device == "cuda" => rows.push(json!({
                "method": "SPL", "device": "cuda", "frames": 3576, "seconds": null,
                "unavailable": format!("{e:#}").lines().last().unwrap_or("").to_string()})),
            Err(e) => return Err(e),
        }
    }
    for (label, method, args, r, q) in [
        (
            "SeqSLAM",
            "seqslam",
            vec!["--ds".to_string(), s.tw.to_string()],
            ri,
            qi,
        ),
        (
            "DD",
            "delta",
            vec!["--l".to_string(), "16".to_string()],
            rd,
            qd,
        ),
    ] {
        let out = dir.join(method);
        let mut c = match_cmd(ws, method, &args, (r, q), &out, &threads)?;
        let (wall, v) = timed(&mut c, &out, &dir.join(format!("{method}.log")))?;
        rows.push(json!({"method": label, "device": "cpu", "frames": 3576,
            "seconds": match_seconds(&v), "load_s": v["timings_s"]["load"], "process_wall_s": wall,
            "what": if method == "seqslam" { "difference matrix + contrast enhancement + trajectory search (pixel front-end load excluded)" } else { "delta transform + cosine matching (descriptor load excluded)" }}));
        // The score matrices are not needed again.
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    let _ = std::fs::remove_file(dir.join("spl-cpu").join("scores.npy"));
    let _ = std::fs::remove_file(dir.join("spl-cuda").join("scores.npy"));
    write_json(
        &dir.join("timing.json"),
        &json!({"threads": cores(), "rows": rows, "data": "Nordland 64×32 summer→winter, 3,576 frames (real)"}),
    )
}

fn timing_synthetic(
    ws: &Workspace,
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
        ws.say(&format!(
            "timing: writing synthetic {frames} × {dim} descriptors"
        ));
        let mut rng = rand::rngs::StdRng::seed_from_u64(0);
        let r = ndarray::Array2::from_shape_fn((frames, dim), |_| rng.gen::<f32>() - 0.5);
        spl_core::npy::write_f32(&rd, &r)?;
        let q = r.mapv(|v| v + 0.1 * (rng.gen::<f32>() - 0.5));
        spl_core::npy::write_f32(&qd, &q)?;
        let mut text = String::new();
        for k in 0..frames {
            let a = k as f64 / frames as f64 * 6.0;
            text.push_str(&format!(
                "{},{}\n",
                a.cos() * (1.0 + a),
                a.sin() * (1.0 + a)
            ));
        }
        spl_core::write_atomic(&pos, |w| w.write_all(text.as_bytes()))?;
    }
    // A model with one class per window; one epoch of training (not timed:
    // Table VI is deployment time).
    let model = dir.join("model");
    if !model.join("model.json").exists() {
        let mut c = Command::new(ws.tool("spl-train")?);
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
        let mut c = localize_cmd(ws, (&model, &qd, &pos), &out, device, &threads)?;
        match timed(&mut c, &out, &dir.join(format!("spl-{device}.log"))) {
            Ok((wall, v)) => rows.push(json!({"method": "SPL", "device": device, "frames": frames,
                "seconds": v["inference_seconds"], "process_wall_s": wall})),
            Err(e) if device == "cuda" => rows.push(json!({"method": "SPL", "device": "cuda", "frames": frames,
                "seconds": null, "unavailable": format!("{e:#}").lines().last().unwrap_or("").to_string()})),
            Err(e) => return Err(e),
        }
        let _ = std::fs::remove_file(out.join("scores.npy"));
    }
    for (label, method, args) in [
        ("SeqSLAM", "seqslam", vec!["--difference", "cosine"]),
        ("DD", "delta", vec!["--l", "16"]),
    ] {
        let out = dir.join(method);
        let mut c = match_cmd(ws, method, &args, (&rd, &qd), &out, &threads)?;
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
