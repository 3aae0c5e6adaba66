//! The command of each tool, the one place its options are written on a
//! command line (for the stages, the dry run and the Table VI timing).

use super::{Device, EvalArgs, ExtractArgs, MatchArgs, PerturbArgs, TrainArgs};
use crate::stage::StageCache;
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `spl-localize` of `model` on a query's descriptors and positions (when
/// it has them), into `out`.
pub fn localize_cmd(
    cache: &StageCache,
    (model, query, positions): (&Path, &Path, Option<&Path>),
    out: &Path,
    device: Device,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-localize")?);
    c.arg("--model").arg(model).arg("--query").arg(query);
    if let Some(p) = positions {
        c.arg("--positions").arg(p);
    }
    c.arg("--out")
        .arg(out)
        .args(["--device", device.as_arg(), "--threads", threads, "--force"]);
    Ok(c)
}

/// `spl-match METHOD OPTIONS` on a reference and a query (and their
/// positions, for a method that reads them), into `out`.
pub fn match_cmd(
    cache: &StageCache,
    args: &MatchArgs,
    (reference, query, positions): (&Path, &Path, Option<(&Path, &Path)>),
    out: &Path,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-match")?);
    c.arg(args.method().as_arg()).args(args.to_args());
    if let Some((r, q)) = positions {
        c.arg("--reference-positions")
            .arg(r)
            .arg("--query-positions")
            .arg(q);
    }
    c.arg("--reference")
        .arg(reference)
        .arg("--query")
        .arg(query)
        .arg("--out")
        .arg(out)
        .args(["--threads", threads, "--force", "--quiet"]);
    Ok(c)
}

/// Where the libtorch tools run: the encoder weights, the encoder
/// precision and the device of the run's settings.
pub struct Torch<'a> {
    pub weights: &'a Path,
    pub device: Device,
}

/// `spl-extract` of the stage folder's `images.txt` with the run's weights,
/// precision and device, into `dir/descriptors.npy` (`--force` over a
/// partial file: spl-extract resumes what it can and checks the rest).
pub fn extract_cmd(
    cache: &StageCache,
    on: &Torch,
    args: &ExtractArgs,
    dir: &Path,
    threads: &str,
) -> Result<Command> {
    let out = dir.join("descriptors.npy");
    let mut c = Command::new(cache.tool("spl-extract")?);
    match &args.model {
        Some(m) => {
            c.arg("--model")
                .arg(&m.path)
                .args(["--normalise", &m.normalise]);
            if m.l2_normalise {
                c.arg("--l2-normalise");
            }
        }
        None => {
            c.arg("--weights").arg(on.weights);
        }
    }
    c.arg("--list")
        .arg(dir.join("images.txt"))
        .arg("--out")
        .arg(&out)
        .args(["--precision", args.precision.as_arg()])
        .args(["--device", on.device.as_arg()])
        .args(["--threads", threads, "--quiet"]);
    if let Some(b) = args.bayer {
        c.args(["--bayer", b.as_arg()]);
    }
    if out.exists() {
        c.arg("--force");
    }
    Ok(c)
}

/// `spl-train` on a reference's descriptors (and positions, when it has
/// them) into `dir/run`: resumed from its last checkpoint when a run was
/// interrupted, started afresh over anything else in the way.
pub fn train_cmd(
    cache: &StageCache,
    on: &Torch,
    (descriptors, positions): (&Path, Option<&Path>),
    args: &TrainArgs,
    dir: &Path,
    threads: &str,
) -> Result<Command> {
    let out = dir.join("run");
    let mut c = Command::new(cache.tool("spl-train")?);
    c.arg("--reference").arg(descriptors);
    if let Some(p) = positions {
        c.arg("--positions").arg(p);
    }
    c.arg("--out")
        .arg(&out)
        .args(args.to_args())
        .args([
            "--device",
            on.device.as_arg(),
            "--threads",
            threads,
            "--quiet",
        ])
        // Checkpoints often enough that an interrupted run loses little.
        .args(["--checkpoint-every", "10"]);
    if out.join("checkpoint").is_dir() {
        c.arg("--resume");
    } else if out.exists() {
        c.arg("--force");
    }
    Ok(c)
}

/// `spl-perturb` of a query's descriptors and positions into `dir`.
pub fn perturb_cmd(
    cache: &StageCache,
    (descriptors, positions): (&Path, &Path),
    args: &PerturbArgs,
    dir: &Path,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-perturb")?);
    c.arg("--descriptors")
        .arg(descriptors)
        .arg("--positions")
        .arg(positions)
        .arg("--out")
        .arg(dir)
        .args(args.to_args())
        .arg("--force");
    Ok(c)
}

/// `spl-eval evaluate` of labelled method folders into `dir`.
pub fn eval_cmd(
    cache: &StageCache,
    methods: &[(String, PathBuf)],
    args: &EvalArgs,
    dir: &Path,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-eval")?);
    c.arg("evaluate");
    for (label, d) in methods {
        c.arg("--method").arg(format!("{label}={}", d.display()));
    }
    c.args(args.to_args()).arg("--out").arg(dir).arg("--force");
    Ok(c)
}
