//! What the sections share: number formats, metric look-ups in an
//! evaluation, the paper's numbers, and the evaluations and timings of the
//! plan.

use super::select;
use crate::plan::{Experiment, PaperTable, Plan, TimingRun};
use crate::timing::TimingFile;
use spl_eval::paper::{self, Metric};
use spl_eval::{MethodResult, Report, SweepPoint, Tolerance};
use std::path::Path;

pub(super) use spl_eval::tables::paper_num;

/// An experiment with its evaluation (`None`: `metrics.json` missing or
/// unreadable).
pub(super) type Evaluated = (Experiment, Option<Report>);

/// A fraction as a percentage with one decimal, `–` when not finite.
///
/// Not `spl_eval::tables`' percentage, which prints a non-finite value as
/// `NaN` or `inf`.
pub(super) fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", v * 100.0)
    } else {
        "–".into()
    }
}

/// [`pct`] of a value that may be missing (`–`).
pub(super) fn pct_or_dash(v: Option<f64>) -> String {
    v.map(pct).unwrap_or_else(|| "–".into())
}

/// The point of a method's table or sweep at ±`tol` frames.
pub(super) fn at(m: &MethodResult, tol: usize) -> Option<&SweepPoint> {
    at_tolerance(m, Tolerance::Frames(tol))
}

/// The point of a method's table or sweep at a tolerance.
pub(super) fn at_tolerance(m: &MethodResult, tol: Tolerance) -> Option<&SweepPoint> {
    m.table
        .iter()
        .chain(m.sweep.iter())
        .find(|p| p.tolerance == tol)
}

/// A method's AUC % at each of `tols` frames, `a / b / c` (`–` where it was
/// not evaluated).
pub(super) fn aucs(m: &MethodResult, tols: &[usize]) -> String {
    tols.iter()
        .map(|&t| at(m, t).map(|p| pct(p.auc)).unwrap_or("–".into()))
        .collect::<Vec<_>>()
        .join(" / ")
}

/// AUC of the method `label` at ±`tol` frames in an evaluation, when it was
/// evaluated and is finite.
pub(super) fn auc_at(r: &Report, label: &str, tol: usize) -> Option<f64> {
    let m = r.evaluation.methods.iter().find(|m| m.label == label)?;
    at(m, tol).map(|p| p.auc).filter(|v| v.is_finite())
}

/// The paper's number for `label` in one of its tables at ±`tol` frames.
pub(super) fn lookup(
    e: &Experiment,
    table: PaperTable,
    label: &str,
    metric: Metric,
    tol: usize,
) -> Option<f64> {
    lookup_at(e, table, label, metric, Tolerance::Frames(tol))
}

/// The paper's number for `label` in one of its tables at a tolerance, at
/// TW 10; none for an ablation.
pub(super) fn lookup_at(
    e: &Experiment,
    table: PaperTable,
    label: &str,
    metric: Metric,
    tol: Tolerance,
) -> Option<f64> {
    if select::is_ablation(e, label) {
        return None;
    }
    paper::lookup(
        table,
        e.dataset.key(),
        &e.reference,
        &e.query,
        label,
        metric,
        tol,
        Some(10),
    )
    .map(|v| v.value)
}

/// Loads the evaluation of each experiment.
pub(super) fn reports(plan: &Plan) -> Vec<Evaluated> {
    plan.experiments
        .iter()
        .map(|e| {
            let r = Report::read_json(&e.eval.path("metrics.json")).ok();
            (e.clone(), r)
        })
        .collect()
}

/// The Table VI timings that were measured (`timing.json` of each timing
/// stage that has one).
pub(super) fn timings(plan: &Plan) -> Vec<Timed> {
    plan.timing
        .iter()
        .filter_map(|t| {
            TimingFile::read(&t.stage.path("timing.json"))
                .ok()
                .map(|v| (t.clone(), v))
        })
        .collect()
}

/// A timing stage and its `timing.json`.
pub(super) type Timed = (TimingRun, TimingFile);

/// Labels of the main tables: every method but the positions-only ablation
/// (SPL on descriptors only stands beside the paper's protocol, issue 7).
pub(super) fn labels(rs: &[Evaluated]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for (e, r) in rs {
        if let Some(r) = r {
            for m in &r.evaluation.methods {
                if !select::is_positions_only(e, &m.label) && !v.contains(&m.label) {
                    v.push(m.label.clone());
                }
            }
        }
    }
    v
}

/// Every method label of some evaluations, in order of first appearance.
pub(super) fn all_labels<'a>(rs: impl IntoIterator<Item = &'a Option<Report>>) -> Vec<String> {
    let mut labels: Vec<String> = Vec::new();
    for r in rs {
        for m in r.iter().flat_map(|r| &r.evaluation.methods) {
            if !labels.contains(&m.label) {
                labels.push(m.label.clone());
            }
        }
    }
    labels
}

/// The result of the method `label` in an evaluation.
pub(super) fn method<'a>(r: &'a Option<Report>, label: &str) -> Option<&'a MethodResult> {
    r.as_ref()?
        .evaluation
        .methods
        .iter()
        .find(|m| m.label == label)
}

/// Copies a stage's figure into the run's figures folder; returns its
/// path relative to the run folder.
pub(super) fn copy_figure(src: &Path, run_dir: &Path, name: &str) -> Option<String> {
    if !src.is_file() {
        return None;
    }
    let rel = format!("figures/{name}");
    let dst = run_dir.join(&rel);
    std::fs::create_dir_all(dst.parent()?).ok()?;
    std::fs::copy(src, &dst).ok()?;
    Some(rel)
}
