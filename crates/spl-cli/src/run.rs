//! Running a [`Plan`]: phase by phase, independent stages on a pool of jobs.

use crate::graph::{Action, Phase, Planned};
use crate::plan::Plan;
use crate::settings::Settings;
use crate::stage::{run_logged, run_pool, StageCache};
use crate::tools::{eval_cmd, extract_cmd, localize_cmd, match_cmd, perturb_cmd, train_cmd, Torch};
use anyhow::{Context, Result};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// The command of a stage that runs one tool, for the stage folder `dir`;
/// `None` for the stages that run in-process (pixel descriptors, timing).
pub fn command(
    cache: &StageCache,
    s: &Settings,
    action: &Action,
    dir: &Path,
) -> Result<Option<Command>> {
    let threads = s.threads_per_job.to_string();
    let on = Torch {
        weights: &s.weights,
        device: s.device,
    };
    let c = match action {
        Action::Extract { args, .. } => extract_cmd(cache, &on, args, dir, &threads)?,
        Action::Train {
            descriptors,
            positions,
            args,
        } => {
            let inputs = (descriptors.as_path(), positions.as_deref());
            train_cmd(cache, &on, inputs, args, dir, &threads)?
        }
        Action::Perturb {
            descriptors,
            positions,
            args,
        } => perturb_cmd(cache, (descriptors, positions), args, dir)?,
        Action::Localize {
            model,
            query,
            positions,
        } => {
            let inputs = (model.as_path(), query.as_path(), positions.as_deref());
            localize_cmd(cache, inputs, dir, s.device, &threads)?
        }
        Action::Match {
            args,
            reference,
            query,
            positions,
        } => {
            let positions = positions.as_ref().map(|(r, q)| (r.as_path(), q.as_path()));
            match_cmd(cache, args, (reference, query, positions), dir, &threads)?
        }
        Action::Evaluate { methods, args } => eval_cmd(cache, methods, args, dir)?,
        Action::Pixels { .. } | Action::Timing(_) | Action::TimingSynthetic { .. } => {
            return Ok(None)
        }
    };
    Ok(Some(c))
}

/// Runs one planned stage (unless cached).
pub fn run_one(cache: &StageCache, s: &Settings, p: &Planned) -> Result<()> {
    cache.run_stage(&p.stage, |dir| {
        match &p.action {
            Action::Extract { images, .. } => {
                // Absolute: spl-extract reads a relative entry against the list's
                // own folder (the stage's), not the folder this run started in.
                let mut text = String::new();
                for p in images {
                    let abs = std::path::absolute(p)
                        .with_context(|| format!("making {} absolute", p.display()))?;
                    text.push_str(&format!("{}\n", abs.display()));
                }
                let list = dir.join("images.txt");
                spl_core::write_atomic(&list, |w| w.write_all(text.as_bytes()))?;
            }
            Action::Pixels { lists } => {
                for (images, file) in lists {
                    crate::pixels::write(images, &dir.join(file))?;
                }
                return Ok(());
            }
            Action::Timing(t) => return crate::timing::real(cache, s, dir, t),
            Action::TimingSynthetic { frames, dim } => {
                return crate::timing::synthetic(cache, s, dir, *frames, *dim)
            }
            _ => {}
        }
        let mut c = command(cache, s, &p.action, dir)?.expect("a stage that runs a tool");
        run_logged(&mut c, &dir.join("log.txt"))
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
