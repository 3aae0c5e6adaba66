//! `REPORT.md`: the paper-shaped tables with the paper's numbers beside
//! ours, the ablations, the sweeps, Table VI, the figures and every skipped
//! experiment.
//!
//! [`write`] puts the sections in order; each section is one function in a
//! file of its group, appending to the report. Section files share only
//! `format` (number formats, metric look-ups), `select` (which experiment
//! or method goes where: every check of an id, dataset or label against a
//! string) and `draw` (the figures drawn here); no section file uses
//! another.
//!
//! A figure that cannot be drawn does not stop the report: the report says
//! which and why, is written in full, and then [`write`] returns an error
//! naming every such figure.

mod ablations;
mod closing;
mod draw;
mod figures;
mod format;
mod header;
mod paper_tables;
mod route;
mod select;
mod st_lucia;
mod sweeps;
mod timing;
mod tw;

#[cfg(test)]
mod fixtures;

use crate::plan::Plan;
use crate::settings::Settings;
use crate::stage::StageCache;
use anyhow::{Context, Result};
use draw::Failure;
use format::Evaluated;
use std::path::{Path, PathBuf};

/// Run-level facts for the header.
pub struct RunInfo {
    /// The command line.
    pub command: String,
    /// Run name.
    pub run: String,
    /// UTC date.
    pub date: String,
    /// Seconds this invocation took.
    pub wall_s: f64,
}

/// Writes `run_dir/REPORT.md` (and the figures beside it).
///
/// Errors: writing the report; and, after the report is written, any figure
/// that could not be drawn (each named, with why).
pub fn write(
    ws: &StageCache,
    s: &Settings,
    plan: &Plan,
    run_dir: &Path,
    info: &RunInfo,
) -> Result<PathBuf> {
    let all = format::reports(plan);
    // The frame-tolerance tables leave out the experiments judged by
    // position (St Lucia has its own section).
    let by_frames: Vec<Evaluated> = all
        .iter()
        .filter(|(e, _)| !select::by_position(e))
        .cloned()
        .collect();
    let timings = format::timings(plan);
    let mut failed = Vec::new();
    let mut o = String::new();
    header::title(
        &mut o,
        "Sequential Place Learning — reproduction report",
        info,
    );
    header::weights(&mut o, plan);
    header::data(&mut o, plan);
    header::settings(&mut o, s);
    paper_tables::table_iii(&mut o, s, &all);
    paper_tables::table_iv(&mut o, s, &all);
    st_lucia::section(&mut o, s, &all);
    paper_tables::table_v(&mut o, s, &by_frames);
    ablations::section(&mut o, s, &by_frames);
    sweeps::section(&mut o, &plan.sweeps, run_dir, &mut failed);
    timing::table_vi(&mut o, &timings);
    figures::experiments(&mut o, &all, run_dir);
    figures::latency(&mut o, s.tolerance, &all, &timings, run_dir, &mut failed);
    let weights = plan.weights.line();
    tw::section(
        &mut o,
        s.gp_epochs,
        &weights,
        &plan.tw_points,
        run_dir,
        &mut failed,
    );
    closing::skipped(&mut o, plan);
    closing::why_differ(&mut o, s, plan, &all);
    closing::stages(&mut o, ws);
    finish(&run_dir.join("REPORT.md"), &o, &failed)
}

/// Writes `run_dir/REPORT.md` of `spl run` (a user's route): what was
/// chosen and why, the results table, the figures, what did not run.
///
/// Errors: as [`write`].
pub fn write_route(
    ws: &StageCache,
    s: &Settings,
    plan: &Plan,
    run_dir: &Path,
    info: &RunInfo,
) -> Result<PathBuf> {
    let all = format::reports(plan);
    let mut o = String::new();
    header::title(&mut o, "Sequential Place Learning — your route", info);
    header::weights(&mut o, plan);
    header::data(&mut o, plan);
    route::settings(&mut o, s);
    route::results(&mut o, &all);
    figures::experiments(&mut o, &all, run_dir);
    closing::skipped(&mut o, plan);
    closing::stages(&mut o, ws);
    finish(&run_dir.join("REPORT.md"), &o, &[])
}

/// Writes the report to `path`; then fails, naming them, if any figure
/// could not be drawn.
fn finish(path: &Path, report: &str, failed: &[Failure]) -> Result<PathBuf> {
    spl_core::write_atomic(path, |w| w.write_all(report.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    if failed.is_empty() {
        Ok(path.into())
    } else {
        Err(draw::failures_error(path, failed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_figure_fails_the_report_after_it_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("REPORT.md");
        let failed = vec![Failure {
            figure: "figures/latency/auc_vs_latency.png".into(),
            reason: "no font".into(),
        }];
        let e = finish(&path, "# report\n", &failed)
            .unwrap_err()
            .to_string();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "# report\n");
        assert!(
            e.contains(
                "1 figure(s) could not be drawn: figures/latency/auc_vs_latency.png (no font)"
            ),
            "{e}"
        );
        assert_eq!(finish(&path, "# again\n", &[]).unwrap(), path);
    }
}
