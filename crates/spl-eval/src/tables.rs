//! Markdown tables in the shape of the paper's Tables III–V (and St Lucia),
//! with the paper's own numbers beside ours where the experiment matches.

use crate::ground_truth::Tolerance;
use crate::paper::{self, Metric, Table};
use crate::recall::SweepPoint;
use crate::report::Report;
use std::fmt::Write as _;

/// A paper number as printed there (up to two decimals, no trailing zeros).
pub fn paper_num(v: f64) -> String {
    let s = format!("{:.2}", v);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn pct(v: f64) -> String {
    format!("{:.1}", v * 100.0)
}

struct RunKey<'a> {
    dataset: &'a str,
    reference: &'a str,
    query: &'a str,
    tw: Option<usize>,
}

impl<'a> RunKey<'a> {
    fn of(r: &'a Report) -> Option<Self> {
        let e = &r.provenance.experiment;
        Some(RunKey {
            dataset: e.dataset.as_deref()?,
            reference: e.reference.as_deref()?,
            query: e.query.as_deref()?,
            tw: e.tw,
        })
    }

    fn lookup(&self, table: Table, label: &str, metric: Metric, t: Tolerance) -> Option<f64> {
        paper::lookup(
            table,
            self.dataset,
            self.reference,
            self.query,
            label,
            metric,
            t,
            self.tw,
        )
        .map(|v| v.value)
    }

    /// Whether the paper's `table` has any number for this experiment.
    fn in_table(&self, table: Table) -> bool {
        let Some(ds) = paper::dataset_key(self.dataset) else {
            return false;
        };
        let (r, q) = (
            paper::traversal_key(self.reference),
            paper::traversal_key(self.query),
        );
        paper::all()
            .iter()
            .any(|v| v.table == table && v.dataset == ds && v.reference == r && v.query == q)
    }

    fn column(&self) -> String {
        format!("{}: {} → {}", self.dataset, self.reference, self.query)
    }
}

fn joined(vals: &[Option<String>]) -> String {
    if vals.iter().all(|v| v.is_none()) {
        return "–".into();
    }
    vals.iter()
        .map(|v| v.clone().unwrap_or_else(|| "–".into()))
        .collect::<Vec<_>>()
        .join(" / ")
}

fn tol_list(points: &[SweepPoint]) -> String {
    points
        .iter()
        .map(|p| format!("{}", p.tolerance.value()))
        .collect::<Vec<_>>()
        .join(" / ")
}

/// Tables for one report (appended to its `report.md`).
pub fn single_run_tables(report: &Report) -> String {
    let ev = &report.evaluation;
    let key = RunKey::of(report);
    let mut s = String::new();
    let Some(first) = ev.methods.first() else {
        return s;
    };
    let _ = writeln!(s, "\n## Paper-shaped tables\n");
    if key.is_none() {
        let _ = writeln!(
            s,
            "No `--dataset/--reference/--query` given: the paper's numbers cannot be matched.\n"
        );
    }
    let unit = ev.ground_truth.tolerance.unit();
    let tt = &first.table;
    if !tt.is_empty() {
        let _ = writeln!(
            s,
            "### Table III shape: AUC % at tolerance {} {unit}\n",
            tol_list(tt)
        );
        let _ = writeln!(s, "| Method | ours | paper (Table III) |");
        let _ = writeln!(s, "|---|---|---|");
        for m in &ev.methods {
            let ours = joined(&m.table.iter().map(|p| Some(pct(p.auc))).collect::<Vec<_>>());
            let paper = joined(
                &m.table
                    .iter()
                    .map(|p| {
                        key.as_ref()?
                            .lookup(Table::III, &m.label, Metric::AucPercent, p.tolerance)
                            .map(paper_num)
                    })
                    .collect::<Vec<_>>(),
            );
            let _ = writeln!(s, "| {} | {ours} | {paper} |", m.label);
        }
        let _ = writeln!(s, "\n{}.\n", paper::table_note(Table::III));
    }
    let t = ev.ground_truth.tolerance;
    let Some(key) = key else { return s };
    for (table, metric, title) in [
        (Table::IV, Metric::AucPercent, "Table IV shape: AUC %"),
        (
            Table::V,
            Metric::RecallAt100PrecisionPercent,
            "Table V shape: maximum recall % at 100 % precision",
        ),
        (
            Table::StLucia,
            Metric::AucPercent,
            "St Lucia table shape: AUC %",
        ),
    ] {
        if !key.in_table(table) {
            continue;
        }
        let _ = writeln!(s, "### {title} (ours at tolerance {t})\n");
        let _ = writeln!(s, "| Method | ours | paper (Table {table}) |");
        let _ = writeln!(s, "|---|---:|---:|");
        for m in &ev.methods {
            let ours = match metric {
                Metric::AucPercent => m.auc,
                Metric::RecallAt100PrecisionPercent => m.recall_at_100_precision,
            };
            let paper = key
                .lookup(table, &m.label, metric, t)
                .map(paper_num)
                .unwrap_or_else(|| "–".into());
            let _ = writeln!(s, "| {} | {} | {paper} |", m.label, pct(ours));
        }
        let _ = writeln!(s, "\n{}.\n", paper::table_note(table));
    }
    s
}

/// Tables across several reports: one column per experiment, one row per
/// method (merged by the paper's method name), `ours (paper)` in each cell.
pub fn multi_run_tables(reports: &[Report]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Results beside the paper\n");
    let _ = writeln!(
        s,
        "| Column | Convention | Queries | Ground truth | Weights | Report made by |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    let cols: Vec<String> = reports
        .iter()
        .enumerate()
        .map(|(i, r)| {
            RunKey::of(r)
                .map(|k| k.column())
                .unwrap_or_else(|| format!("run {}", i + 1))
        })
        .collect();
    for (r, c) in reports.iter().zip(&cols) {
        let _ = writeln!(
            s,
            "| {c} | `{}` | {} | {} | {} | {} |",
            r.evaluation.convention,
            r.evaluation.queries.summary(),
            r.ground_truth_line(),
            r.provenance.experiment.weights.as_deref().unwrap_or("?"),
            r.provenance.tool_line()
        );
    }
    // Rows: methods in order of first appearance, merged by paper name.
    let mut rows: Vec<String> = Vec::new();
    for r in reports {
        for m in &r.evaluation.methods {
            let k = row_key(&m.label);
            if !rows.contains(&k) {
                rows.push(k);
            }
        }
    }
    let find = |r: &'_ Report, row: &str| -> Option<crate::MethodResult> {
        r.evaluation
            .methods
            .iter()
            .find(|m| row_key(&m.label) == row)
            .cloned()
    };
    let header = |s: &mut String, title: &str| {
        let _ = writeln!(s, "\n## {title}\n");
        let _ = writeln!(s, "| Method | {} |", cols.join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(cols.len()));
    };
    header(
        &mut s,
        "Table III shape: AUC % at the table tolerances — ours (paper)",
    );
    for row in &rows {
        let _ = write!(s, "| {row} |");
        for r in reports {
            let key = RunKey::of(r);
            let cell = match find(r, row) {
                Some(m) => {
                    let ours =
                        joined(&m.table.iter().map(|p| Some(pct(p.auc))).collect::<Vec<_>>());
                    let paper = joined(
                        &m.table
                            .iter()
                            .map(|p| {
                                key.as_ref()?
                                    .lookup(Table::III, &m.label, Metric::AucPercent, p.tolerance)
                                    .map(paper_num)
                            })
                            .collect::<Vec<_>>(),
                    );
                    format!(
                        "{ours} ({paper}) @ {} {}",
                        tol_list(&m.table),
                        r.evaluation.ground_truth.tolerance.unit()
                    )
                }
                None => "–".into(),
            };
            let _ = write!(s, " {cell} |");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\n{}.", paper::table_note(Table::III));
    for (table, metric, title) in [
        (
            Table::IV,
            Metric::AucPercent,
            "Table IV shape: AUC % at each run's tolerance — ours (paper)",
        ),
        (
            Table::V,
            Metric::RecallAt100PrecisionPercent,
            "Table V shape: maximum recall % at 100 % precision — ours (paper)",
        ),
    ] {
        header(&mut s, title);
        for row in &rows {
            let _ = write!(s, "| {row} |");
            for r in reports {
                let t = r.evaluation.ground_truth.tolerance;
                let cell = match find(r, row) {
                    Some(m) => {
                        let ours = match metric {
                            Metric::AucPercent => m.auc,
                            Metric::RecallAt100PrecisionPercent => m.recall_at_100_precision,
                        };
                        let paper = RunKey::of(r)
                            .and_then(|k| k.lookup(table, &m.label, metric, t))
                            .map(paper_num)
                            .unwrap_or_else(|| "–".into());
                        format!("{} ({paper}) @ {t}", pct(ours))
                    }
                    None => "–".into(),
                };
                let _ = write!(s, " {cell} |");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s, "\n{}.", paper::table_note(table));
    }
    s
}

fn row_key(label: &str) -> String {
    paper::method_name(label)
        .map(str::to_string)
        .unwrap_or_else(|| label.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::{evaluate, EvalSettings, MethodInput};
    use crate::ground_truth::{GroundTruth, QueryToReference};
    use crate::queries::QuerySelection;
    use crate::report::{Experiment, Provenance};
    use ndarray::Array2;
    use spl_core::ScoreMatrix;

    fn report(dataset: &str, reference: &str, query: &str, tw: Option<usize>) -> Report {
        let n = 60;
        let eye = Array2::from_shape_fn((n, n), |(r, q)| if r == q { 1.0f32 } else { 0.0 });
        let gt = GroundTruth::frames(n, n, 10, QueryToReference::Identity).unwrap();
        let methods = [
            MethodInput::new("SPL", Some(ScoreMatrix::new(eye.clone())), None).unwrap(),
            MethodInput::new("seqslam-cosine", Some(ScoreMatrix::new(eye)), None).unwrap(),
        ];
        let evaluation = evaluate(
            &methods,
            &gt,
            &QuerySelection::Common,
            &EvalSettings::paper(&gt),
        )
        .unwrap();
        Report {
            provenance: Provenance::new(
                vec!["spl-eval".into()],
                vec![],
                Experiment {
                    dataset: Some(dataset.into()),
                    reference: Some(reference.into()),
                    query: Some(query.into()),
                    tw,
                    weights: Some("test".into()),
                    notes: vec![],
                },
            ),
            evaluation,
        }
    }

    #[test]
    fn single_run_shows_paper_numbers_beside_ours() {
        let md = single_run_tables(&report(
            "gardens_point",
            "day_left",
            "night_right",
            Some(10),
        ));
        assert!(
            md.contains("| SPL | 100.0 / 100.0 / 100.0 | 100 / 100 / 100 |"),
            "{md}"
        );
        assert!(
            md.contains("| seqslam-cosine | 100.0 / 100.0 / 100.0 | 5.2 / 12.8 / 46.2 |"),
            "{md}"
        );
        assert!(md.contains("Table IV shape") && !md.contains("| SeqSLAM |"));
        assert!(md.contains("| seqslam-cosine | 100.0 | 15 |"), "{md}");
        assert!(
            md.contains("Table V shape") && md.contains("| SPL | 100.0 | 100 |"),
            "{md}"
        );
    }

    #[test]
    fn other_tw_shows_no_table_iii_numbers() {
        let md = single_run_tables(&report("gardens_point", "day_left", "night_right", Some(5)));
        assert!(md.contains("| SPL | 100.0 / 100.0 / 100.0 | – |"), "{md}");
    }

    #[test]
    fn unknown_experiment_has_no_paper_tables() {
        let md = single_run_tables(&report("somewhere", "a", "b", None));
        assert!(
            !md.contains("Table IV shape") && md.contains("| SPL | 100.0 / 100.0 / 100.0 | – |")
        );
    }

    #[test]
    fn multi_run_has_one_column_per_experiment() {
        let md = multi_run_tables(&[
            report("gardens_point", "day_left", "night_right", Some(10)),
            report("nordland", "summer", "winter", Some(10)),
        ]);
        assert!(
            md.contains("gardens_point: day_left → night_right | nordland: summer → winter"),
            "{md}"
        );
        assert!(
            md.contains("100.0 / 100.0 / 100.0 (37.8 / 82.4 / 97.8)"),
            "{md}"
        );
        assert!(
            md.contains("| SeqSLAM |"),
            "rows merge by the paper's method name: {md}"
        );
    }

    #[test]
    fn paper_numbers_print_as_in_the_paper() {
        assert_eq!(paper_num(41.00000000000001), "41");
        assert_eq!(paper_num(12.8), "12.8");
        assert_eq!(paper_num(99.94), "99.94");
    }
}
