//! `report.md`: the Markdown rendering of a [`Report`] (provenance, the
//! metrics table, the paper-shaped tables of [`crate::tables`], inputs and
//! figures). Kept apart from [`crate::report`] so that the tables, which
//! read reports, and the report, which shows the tables, do not import each
//! other.

use crate::report::Report;
use crate::tables::single_run_tables;
use std::fmt::Write as _;

impl Report {
    /// The Markdown report: provenance, metrics table, paper-shaped tables
    /// with the paper's numbers where the experiment matches, figures.
    pub fn markdown(&self, figures: &[&str]) -> String {
        let ev = &self.evaluation;
        let p = &self.provenance;
        let mut s = String::new();
        let _ = writeln!(s, "# Evaluation report\n");
        let _ = writeln!(s, "- **Convention:** `{}`", ev.convention);
        let _ = writeln!(s, "- **Experiment:** {}", self.experiment_line());
        for n in &p.experiment.notes {
            let _ = writeln!(s, "- **Note:** {n}");
        }
        let _ = writeln!(s, "- **Ground truth:** {}", self.ground_truth_line());
        let _ = writeln!(
            s,
            "- **Queries:** {}; {} of them have a true match",
            ev.queries.describe(),
            ev.queries_with_true_match
        );
        let _ = writeln!(s, "- **Tool:** {}", p.tool_line());
        let _ = writeln!(s, "- **Command:** `{}`", p.command.join(" "));
        let _ = writeln!(
            s,
            "\n## Metrics at tolerance {}\n",
            ev.ground_truth.tolerance
        );
        let ks: Vec<usize> = ev
            .methods
            .iter()
            .filter_map(|m| m.recall_at_k.as_ref())
            .flat_map(|v| v.iter().map(|x| x.0))
            .fold(Vec::new(), |mut acc, k| {
                if !acc.contains(&k) {
                    acc.push(k);
                }
                acc
            });
        let _ = write!(s, "| Method | AUC | R@100P | R@1 (best match) |");
        for k in &ks {
            let _ = write!(s, " R@{k} (scores) |");
        }
        let _ = writeln!(s, " matched (set / traversal) |");
        let _ = writeln!(s, "|---|---:|---:|---:|{}---:|", "---:|".repeat(ks.len()));
        for m in &ev.methods {
            let _ = write!(
                s,
                "| {} | {:.3} | {:.3} | {:.3} |",
                m.label, m.auc, m.recall_at_100_precision, m.recall_at_1
            );
            for k in &ks {
                let v = m
                    .recall_at_k
                    .as_ref()
                    .and_then(|v| v.iter().find(|x| x.0 == *k))
                    .map(|x| format!("{:.3}", x.1))
                    .unwrap_or_else(|| "–".into());
                let _ = write!(s, " {v} |");
            }
            let _ = writeln!(s, " {} / {} |", m.matched_in_set, m.matched_in_traversal);
        }
        s.push_str(&single_run_tables(self));
        s.push_str(&relocalisation_table(ev));
        let _ = writeln!(s, "\n## Inputs\n");
        let _ = writeln!(s, "| Method | Role | Path | SHA-256 | Bytes |");
        let _ = writeln!(s, "|---|---|---|---|---:|");
        for i in &p.inputs {
            let _ = writeln!(
                s,
                "| {} | {} | `{}` | `{}` | {} |",
                i.method, i.role, i.path, i.sha256, i.bytes
            );
        }
        if !figures.is_empty() {
            let _ = writeln!(s, "\n## Figures\n");
            for f in figures {
                let _ = writeln!(s, "![{f}]({f})\n");
            }
        }
        s
    }
}

/// Frames to relocalise after each jump, per method (nothing when the query
/// runs in order).
fn relocalisation_table(ev: &crate::Evaluation) -> String {
    let Some(j) = &ev.settings.jumps else {
        return String::new();
    };
    let mut s = format!(
        "\n## Relocalisation\n\nThe query jumps at frames {}; frames after each jump until the first of {} consecutive correct matches at tolerance {} (– not within that piece).\n\n| Method | median | worst | lost | after each jump |\n|---|---:|---:|---:|---|\n",
        j.at.iter().map(|f| f.to_string()).collect::<Vec<_>>().join(", "),
        j.run,
        ev.ground_truth.tolerance
    );
    let dash = |v: Option<String>| v.unwrap_or_else(|| "–".into());
    for m in &ev.methods {
        let Some(r) = &m.relocalisation else { continue };
        let each: Vec<String> = r
            .frames
            .iter()
            .map(|f| dash(f.map(|v| v.to_string())))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            m.label,
            dash(r.median.map(|v| format!("{v:.1}"))),
            dash(r.worst.map(|v| v.to_string())),
            r.lost,
            each.join(" ")
        );
    }
    s
}
