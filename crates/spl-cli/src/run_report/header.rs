//! The report's head: title and run line, weights, data, settings.

use super::{select, RunInfo};
use crate::plan::{PaperDataset, Plan};
use crate::settings::Settings;
use std::fmt::Write as _;

/// The build's commit (12 digits, `+dirty` when the tree had changes then),
/// as the run record has it.
fn git_commit() -> String {
    let c = spl_core::record::git_commit();
    let short = &c[..c.len().min(12)];
    match spl_core::record::git_dirty() {
        Some(true) => format!("{short}+dirty"),
        _ => short.to_string(),
    }
}

/// The title, and the run line: run, date, command, machine, commit, and
/// the seconds this invocation took.
pub(super) fn title(o: &mut String, heading: &str, info: &super::RunInfo) {
    let RunInfo {
        run,
        date,
        command,
        wall_s,
    } = info;
    let _ = writeln!(o, "# {heading}\n");
    let _ = writeln!(
        o,
        "Run `{}`, {} · `{}` · {} ({} logical cores) · git {} · this invocation took {:.1} min (stages reused from the cache count 0).\n",
        run,
        date,
        command,
        spl_core::record::cpu_model().unwrap_or_else(|| "unknown CPU".into()),
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        git_commit(),
        wall_s / 60.0
    );
}

/// Which weights made the CNN numbers, and whether they are the paper's.
pub(super) fn weights(o: &mut String, plan: &Plan) {
    if plan.weights.id.is_empty() {
        // A route of `spl run` extracts unless its descriptors are given.
        let why = match plan
            .experiments
            .iter()
            .any(|e| e.dataset == PaperDataset::Route)
        {
            true => "the descriptors were given, not extracted",
            false => "no CNN experiment in this run",
        };
        let _ = writeln!(o, "**Weights**: none used ({why}).\n");
        return;
    }
    let mut netvlad: Vec<&str> = Vec::new();
    for e in &plan.experiments {
        let name = e.dataset.name();
        if select::is_netvlad(e) && !netvlad.contains(&name) {
            netvlad.push(name);
        }
    }
    let _ = writeln!(
        o,
        "**Weights** (every {} number): {} — {}{}\n",
        if netvlad.len() > 1 {
            format!("NetVLAD-front-end ({})", netvlad.join(", "))
        } else {
            match netvlad.first().copied() {
                Some(n) if n == crate::plan::PaperDataset::Route.name() => {
                    "descriptor-based".into()
                }
                n => n.unwrap_or("Gardens Point").to_string(),
            }
        },
        plan.weights.line(),
        plan.weights.description,
        if plan.weights.paper {
            ""
        } else {
            " **These are not the paper's weights** (NetVLAD + WPCA trained on Pittsburgh 30k), so the front-end differs and every number below differs from the paper's for that reason first."
        }
    );
    if let Some(f) = &plan.weights.fitted_on {
        let _ = write!(
            o,
            "**NetVLAD fitted on**: `{}` ({} images{}). ",
            f.folder,
            f.images,
            if f.digest.is_some() {
                ""
            } else {
                "; the manifest has no digest of them, so they were not compared with this run's queries"
            }
        );
        match plan.weights.not_held_out() {
            Some(w) => {
                let _ = writeln!(o, "**Not held out**: {w}.\n");
            }
            None if f.digest.is_some() => {
                let _ = writeln!(o, "None of this run's query traversals is among them (compared by the images' names and contents).\n");
            }
            None => {
                let _ = writeln!(o, "\n");
            }
        }
    }
}

/// The data's provenance, a line per dataset.
pub(super) fn data(o: &mut String, plan: &Plan) {
    let _ = writeln!(o, "**Data**:\n");
    for d in &plan.data {
        let _ = writeln!(o, "- {d}");
    }
}

/// The settings every table shares.
pub(super) fn settings(o: &mut String, s: &Settings) {
    let _ = writeln!(
        o,
        "\n**Settings**: TW {} for SPL/BL and the sequence length of SeqSLAM (ds), HMM and ABLE (Delta Descriptors: L 16, its default); single-tolerance metrics (Tables IV, V) at ±{} frames; Table III at ±2/10/50 frames; evaluation exactly as SPEC §5 (single best match per query, every distinct score a threshold, recall over queries with a true match); every method of an experiment is evaluated on the same query set (the queries every method can match, listed per experiment below); {} parallel jobs × {} threads; device `{}`.\n",
        s.tw, s.tolerance, s.jobs, s.threads_per_job, s.device
    );
}
