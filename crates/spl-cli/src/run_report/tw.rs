//! AUC against TW (the paper's Fig. 3): a table and a figure per tolerance.

use super::draw::{self, Chart, Failure, Figure};
use super::format::{auc_at, pct_or_dash};
use crate::stage::Stage;
use spl_eval::Report;
use std::fmt::Write as _;
use std::path::Path;

/// The table of AUC % at ±2 / ±10 frames per method and TW, and the figure
/// at each tolerance (`figures/auc_vs_tw_tol{2,10}/`); nothing when no TW
/// was swept. `points` are the plan's `(label, TW, evaluation stage)`. A
/// figure that cannot be drawn is said so and added to `failed`.
pub(super) fn section(
    o: &mut String,
    gp_epochs: usize,
    weights_line: &str,
    points: &[(String, usize, Stage)],
    run_dir: &Path,
    failed: &mut Vec<Failure>,
) {
    if points.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "### AUC against TW (paper Fig. 3 shape), Gardens Point D-L→N-R\n\nSPL and SPL on descriptors alone, trained on day_left at each TW ({gp_epochs} epochs, seed 0), localising night_right with the reference's positions (the paper's protocol). AUC % at ±2 / ±10 frames:\n"
    );
    let mut tws: Vec<usize> = points.iter().map(|p| p.1).collect();
    tws.sort_unstable();
    tws.dedup();
    let mut labels: Vec<&str> = Vec::new();
    for (l, _, _) in points {
        if !labels.contains(&l.as_str()) {
            labels.push(l);
        }
    }
    let auc = |label: &str, tw: usize, tol: usize| -> Option<f64> {
        let st = &points.iter().find(|p| p.0 == label && p.1 == tw)?.2;
        let r = Report::read_json(&st.path("metrics.json")).ok()?;
        auc_at(&r, label, tol)
    };
    let _ = write!(o, "| Method |");
    for tw in &tws {
        let _ = write!(o, " TW {tw} |");
    }
    let _ = writeln!(o, "\n|---|{}", "---|".repeat(tws.len()));
    for l in &labels {
        let _ = write!(o, "| {l} |");
        for &tw in &tws {
            let _ = write!(
                o,
                " {} / {} |",
                pct_or_dash(auc(l, tw, 2)),
                pct_or_dash(auc(l, tw, 10))
            );
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
    for tol in [2usize, 10] {
        let mut csv = String::from("method,tw,auc\n");
        for l in &labels {
            for &tw in &tws {
                if let Some(v) = auc(l, tw, tol) {
                    csv.push_str(&format!("{l},{tw},{v}\n"));
                }
            }
        }
        let f = Figure {
            chart: Chart::Tw,
            csv: run_dir.join(format!("figures/auc_vs_tw_tol{tol}.csv")),
            points: csv,
            caption: vec![format!(
                "Gardens Point D-L→N-R, AUC at ±{tol} frames; weights {weights_line}"
            )],
            out: run_dir.join(format!("figures/auc_vs_tw_tol{tol}")),
            stem: "auc_vs_tw",
        };
        let png = format!("figures/auc_vs_tw_tol{tol}/auc_vs_tw.png");
        match draw::draw_or_record(&f, &png, failed) {
            Ok(()) => {
                let _ = writeln!(o, "![AUC against TW at ±{tol} frames]({png})\n");
            }
            Err(reason) => {
                let _ = writeln!(o, "Figure at ±{tol} frames not drawn: {reason}; points in `figures/auc_vs_tw_tol{tol}.csv`.\n");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_tw_point_writes_nothing() {
        let mut o = String::new();
        let mut failed = Vec::new();
        section(&mut o, 1, "w", &[], Path::new("/nonexistent"), &mut failed);
        assert!(o.is_empty() && failed.is_empty(), "{o}");
    }
}
