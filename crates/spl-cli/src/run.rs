//! Running a [`Plan`]: phase by phase, independent stages on a pool of jobs.

use crate::graph::{Action, Phase, Planned};
use crate::plan::Plan;
use crate::settings::Settings;
use crate::stage::{run_logged, run_pool, StageCache};
use crate::tools::{localize_cmd, match_cmd};
use anyhow::{Context, Result};
use std::process::Command;
use std::time::Instant;

/// Runs one planned stage (unless cached).
pub fn run_one(cache: &StageCache, s: &Settings, p: &Planned) -> Result<()> {
    let threads = s.threads_per_job.to_string();
    cache.run_stage(&p.stage, |dir| match &p.action {
        Action::Extract { images, bayer } => {
            // Absolute: spl-extract reads a relative entry against the list's
            // own folder (the stage's), not the folder this run started in.
            let list = dir.join("images.txt");
            let mut text = String::new();
            for p in images {
                let abs = std::path::absolute(p)
                    .with_context(|| format!("making {} absolute", p.display()))?;
                text.push_str(&format!("{}\n", abs.display()));
            }
            spl_core::write_atomic(&list, |w| w.write_all(text.as_bytes()))?;
            let out = dir.join("descriptors.npy");
            let mut c = Command::new(cache.tool("spl-extract")?);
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
        Action::Pixels { lists } => {
            for (images, file) in lists {
                crate::pixels::write(images, &dir.join(file))?;
            }
            Ok(())
        }
        Action::Train {
            descriptors,
            positions,
            args,
        } => {
            let out = dir.join("run");
            let mut c = Command::new(cache.tool("spl-train")?);
            c.arg("--reference").arg(descriptors);
            if let Some(p) = positions {
                c.arg("--positions").arg(p);
            }
            c.arg("--out")
                .arg(&out)
                .args(args.to_args())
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
            let mut c = Command::new(cache.tool("spl-perturb")?);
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
            let inputs = (model.as_path(), query.as_path(), positions.as_deref());
            let mut c = localize_cmd(cache, inputs, dir, &s.device, &threads)?;
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Match {
            args,
            reference,
            query,
        } => {
            let mut c = match_cmd(cache, args, (reference, query), dir, &threads)?;
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Evaluate { methods, args } => {
            let mut c = Command::new(cache.tool("spl-eval")?);
            c.arg("evaluate");
            for (label, d) in methods {
                c.arg("--method").arg(format!("{label}={}", d.display()));
            }
            c.args(args.to_args()).arg("--out").arg(dir).arg("--force");
            run_logged(&mut c, &dir.join("log.txt"))
        }
        Action::Timing(t) => crate::timing::real(cache, s, dir, t),
        Action::TimingSynthetic { frames, dim } => {
            crate::timing::synthetic(cache, s, dir, *frames, *dim)
        }
    })
}
/// Runs every stage of the plan, phase by phase.
pub fn run_plan(cache: &StageCache, s: &Settings, plan: &Plan) -> Result<()> {
    let mut phases: Vec<Phase> = plan.stages.iter().map(|p| p.phase).collect();
    phases.dedup();
    for ph in phases {
        let stages: Vec<&Planned> = plan.stages.iter().filter(|p| p.phase == ph).collect();
        // Timing runs alone, with every core.
        let jobs = if ph == Phase::Timing { 1 } else { s.jobs };
        let t = Instant::now();
        cache.say(&format!(
            "phase {} ({}): {} stages, {} jobs",
            ph.number(),
            ph.name(),
            stages.len(),
            jobs
        ));
        let work: Vec<Box<dyn FnOnce() -> Result<()> + Send + '_>> = stages
            .into_iter()
            .map(|p| {
                Box::new(move || run_one(cache, s, p)) as Box<dyn FnOnce() -> Result<()> + Send>
            })
            .collect();
        run_pool(work, jobs)?;
        cache.say(&format!(
            "phase {} ({}) finished in {:.1} s",
            ph.number(),
            ph.name(),
            t.elapsed().as_secs_f64()
        ));
    }
    Ok(())
}
