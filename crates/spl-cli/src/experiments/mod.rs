//! The experiments of `spl reproduce`, one file per dataset.
//!
//! Each dataset file declares a [`DatasetPlan`] (what it is, where its data
//! is, how to get it, the option that leaves it out) whose `plan` describes
//! its experiments as a [`family::Family`] — traversals, references, pairs,
//! front-end, learned and classical methods, ground truth, costs — and
//! hands it to [`family::plan`]; a per-pair hook adds what is particular to
//! it (Gardens Point's TW figure and sweeps, Nordland's sweeps and timing).
//! [`DATASETS`] lists them in planning order. To add a dataset: a file here
//! and one line in [`DATASETS`].

mod dataset;
mod family;
mod gardens_point;
mod nordland_64x32;
mod nordland_full;
mod nordland_gps;
mod oxford;
mod relocalisation;
pub mod route;
mod st_lucia;
mod sweeps;

use crate::plan::{PaperDataset, Plan, Skipped, TimingRun};
use crate::planner::Planner;
use crate::settings::Settings;
use crate::stage::StageCache;
use crate::tools::ToolHashes;
use anyhow::{Context, Result};
use dataset::DatasetPlan;

/// The datasets, in planning order.
pub(crate) const DATASETS: [fn() -> DatasetPlan; 5] = [
    gardens_point::dataset,
    nordland_64x32::dataset,
    nordland_full::dataset,
    oxford::dataset,
    st_lucia::dataset,
];

fn tool_sha(cache: &StageCache, name: &str, dry: bool) -> Result<String> {
    match cache.tool(name) {
        Ok(p) => cache.file_sha(&p),
        Err(e) if dry => Ok(format!("missing: {e}")),
        Err(e) => Err(e),
    }
}

/// The tools' hashes, part of the stage keys (with `dry`, a missing tool
/// is a placeholder, not an error).
fn tool_hashes(cache: &StageCache, s: &Settings, dry: bool) -> Result<ToolHashes> {
    Ok(ToolHashes {
        extract: tool_sha(cache, "spl-extract", dry)?,
        train: tool_sha(cache, "spl-train", dry)?,
        localize: tool_sha(cache, "spl-localize", dry)?,
        matcher: tool_sha(cache, "spl-match", dry)?,
        eval: tool_sha(cache, "spl-eval", dry)?,
        perturb: if s.sweeps {
            tool_sha(cache, "spl-perturb", dry)?
        } else {
            String::new()
        },
    })
}

/// Sorts the stages by phase, the costliest first within one.
fn sort_stages(plan: &mut Plan) {
    plan.stages.sort_by(|a, b| {
        a.phase.cmp(&b.phase).then(
            b.cost
                .partial_cmp(&a.cost)
                .unwrap_or(std::cmp::Ordering::Equal),
        )
    });
}

/// Builds the plan. With `dry`, missing tools do not stop planning.
pub fn build(cache: &StageCache, s: &Settings, dry: bool) -> Result<Plan> {
    let mut p = Planner {
        cache,
        s,
        tools: tool_hashes(cache, s, dry)?,
        plan: Plan::default(),
    };
    for d in DATASETS {
        plan_dataset(&mut p, &d())?;
    }
    if s.timing && s.full {
        timing_synthetic(&mut p, 35768, 4096);
    }
    let mut plan = p.plan;
    skipped(&mut plan, s);
    sort_stages(&mut plan);
    Ok(plan)
}

/// Plans one dataset, or says in `plan.skipped` why not. A required
/// dataset's missing data or failure to plan is an error; any other
/// dataset that fails to load leaves no stage behind.
fn plan_dataset(p: &mut Planner, d: &DatasetPlan) -> Result<()> {
    let left_out = (d.left_out)(p.s);
    if d.required {
        if left_out.is_some() {
            return Ok(());
        }
        let root = spl_data::locate(d.dataset).context(d.how)?;
        let parts = (d.plan)(p, &root)?;
        p.plan.skipped.extend(parts);
        return Ok(());
    }
    let why = match spl_data::locate(d.dataset) {
        Err(e) => Some(format!("data missing: {e}; {}", d.how)),
        Ok(root) => match ((d.incomplete)(&root), left_out) {
            (Some(e), _) => Some(format!("data missing: {e}; {}", d.how)),
            (None, Some(flag)) => Some(format!(
                "present ({}), but not run: `{flag}` was given",
                root.display()
            )),
            (None, None) => {
                let kept = (
                    p.plan.stages.len(),
                    p.plan.experiments.len(),
                    p.plan.data.len(),
                    p.plan.timing.len(),
                    p.plan.sweeps.len(),
                    p.plan.tw_points.len(),
                );
                match (d.plan)(p, &root) {
                    Ok(parts) => {
                        p.plan.skipped.extend(parts);
                        None
                    }
                    Err(e) => {
                        p.plan.stages.truncate(kept.0);
                        p.plan.experiments.truncate(kept.1);
                        p.plan.data.truncate(kept.2);
                        p.plan.timing.truncate(kept.3);
                        p.plan.sweeps.truncate(kept.4);
                        p.plan.tw_points.truncate(kept.5);
                        Some(format!(
                            "present ({}), but it could not be planned: {e:#}; see data/README.md ({}) for the layout",
                            root.display(),
                            d.dataset.name()
                        ))
                    }
                }
            }
        },
    };
    if let Some(why) = why {
        p.plan.skipped.push(Skipped {
            what: d.what.into(),
            why,
        });
    }
    Ok(())
}

/// Table VI on a synthetic route of `frames` × `dim` descriptors (`--full`).
fn timing_synthetic(p: &mut Planner, frames: usize, dim: usize) {
    let st = p.timing_synthetic(frames, dim);
    p.plan.timing.push(TimingRun {
        stage: st,
        experiment: None,
    });
}

/// The paper's experiments this run does not do, each with why and how
/// (the datasets beyond the mirror said theirs while they were planned).
fn skipped(plan: &mut Plan, s: &Settings) {
    if s.nordland {
        plan.skipped.push(Skipped {
            what: "Table III/V Nordland summer→winter with the paper's NetVLAD front-end".into(),
            why: "the mirror's Nordland frames are 64×32 grey, too small for VGG16-NetVLAD at 224×224; this run uses pixel descriptors instead (said in every Nordland number). Full frames: `make data DATASET=nordland`".into(),
        });
    }
    if !plan.weights.paper && !plan.weights.id.is_empty() {
        let gp_only = plan
            .experiments
            .iter()
            .all(|e| e.dataset == PaperDataset::GardensPoint || !e.front_end.cnn);
        plan.skipped.push(Skipped {
            what: if gp_only {
                "Every Gardens Point number with the paper's weights (NetVLAD + WPCA 4096 trained on Pittsburgh 30k)".into()
            } else {
                "Every NetVLAD-front-end number with the paper's weights (NetVLAD + WPCA 4096 trained on Pittsburgh 30k)".into()
            },
            why: "not available offline; this run uses the offline default weights. To use them: download Patch-NetVLAD's `pitts_WPCA4096.pth.tar` (Hugging Face TobiasRobotics/Patch-NetVLAD, 1.13 GB), convert with `scripts/convert_torch_checkpoint.py pitts_WPCA4096.pth.tar models/built/patchnetvlad-pitts30k-wpca4096 --id patchnetvlad-pitts30k-wpca4096 --paper-weights`, then `spl reproduce --weights models/built/patchnetvlad-pitts30k-wpca4096.json`".into(),
        });
    }
    if s.tw_sweep.is_empty() {
        plan.skipped.push(Skipped {
            what: "Figure: AUC against TW (1…18)".into(),
            why: "not run by default (two SPL trainings per TW); run `spl reproduce --tw-sweep 1,2,4,6,8,10,12,14,16,18` (Gardens Point D-L→N-R, SPL and SPL-descriptors-only)".into(),
        });
    }
    if s.timing && !s.full {
        plan.skipped.push(Skipped {
            what: "Table VI on a 35,768-frame route".into(),
            why: "not run by default (about 9 more minutes on a quiet 2-core machine, 2 × 586 MB of synthetic descriptors and 5 GB score matrices, deleted after timing); run `spl reproduce --full`".into(),
        });
    }
}
