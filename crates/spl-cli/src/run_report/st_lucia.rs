//! The St Lucia section: the experiments judged by position.

use super::format::{all_labels, at_tolerance, lookup_at, method, paper_num, pct, Evaluated};
use super::select;
use crate::plan::PaperTable;
use crate::settings::Settings;
use spl_eval::paper::{self, Metric};
use spl_eval::Tolerance;
use std::fmt::Write as _;

/// AUC % and recall % at 100 % precision at their metre tolerance, one
/// column per query traversal, the paper's AUC beside ours; nothing when no
/// experiment is judged by position.
pub(super) fn section(o: &mut String, s: &Settings, rs: &[Evaluated]) {
    let sl: Vec<&Evaluated> = rs.iter().filter(|(e, _)| select::by_position(e)).collect();
    let Some((first, _)) = sl.first() else {
        return;
    };
    let m = first.ground_truth.metres().unwrap_or(f64::NAN);
    let tol = Tolerance::Metres(m);
    let _ = writeln!(
        o,
        "## St Lucia: AUC % at {m} m, TW {}, reference {} — ours (paper)\n",
        s.tw, first.reference
    );
    let labels = all_labels(sl.iter().map(|(_, r)| r));
    let header = |o: &mut String| {
        let _ = write!(o, "| Method |");
        for (e, _) in &sl {
            let _ = write!(o, " {} |", e.query);
        }
        let _ = writeln!(o, "\n|---|{}", "---:|".repeat(sl.len()));
    };
    header(o);
    for l in &labels {
        let _ = write!(o, "| {l} |");
        for (e, r) in &sl {
            let cell = match method(r, l) {
                Some(x) => {
                    let ours = at_tolerance(x, tol)
                        .map(|p| pct(p.auc))
                        .unwrap_or("–".into());
                    match lookup_at(e, PaperTable::StLucia, l, Metric::AucPercent, tol) {
                        Some(v) => format!("{ours} ({})", paper_num(v)),
                        None => ours,
                    }
                }
                None => "–".into(),
            };
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(
        o,
        "\n{}; the paper reports SeqSLAM, DD and SPL only (our SeqSLAM rows both show its SeqSLAM). Ours: the first 4,000 frames of each traversal, VGG16-NetVLAD descriptors for every method but SeqSLAM-SAD-pixels, the query's own GPS as the learned models' positions, a match correct within {m} m of the query's GPS; every method on the same query set (below). Missing traversals are listed under Skipped.\n",
        paper::table_note(PaperTable::StLucia)
    );
    let _ = writeln!(o, "Recall % at 100 % precision, {m} m:\n");
    header(o);
    for l in &labels {
        let _ = write!(o, "| {l} |");
        for (_, r) in &sl {
            let cell = method(r, l)
                .map(|x| pct(x.recall_at_100_precision))
                .unwrap_or("–".into());
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_report::fixtures;

    #[test]
    fn st_lucia_section_shows_ours_at_twenty_metres_beside_the_papers() {
        let experiment = |q: &str, metres| {
            let mut e = fixtures::experiment(
                &format!("st-lucia-{q}"),
                crate::plan::PaperDataset::StLucia,
                metres,
            );
            e.reference = "190809_0845".into();
            e.query = q.into();
            e.title = format!("St Lucia 190809_0845→{q}");
            e
        };
        let s = fixtures::settings();
        let rs = vec![
            (
                experiment("110909_1545", Some(20.0)),
                Some(fixtures::report(&["SPL", "DD", "SPL-positions-only"])),
            ),
            // Judged by frames: not in the St Lucia section.
            (
                experiment("100909_1000", None),
                Some(fixtures::report(&["SPL"])),
            ),
        ];
        let mut o = String::new();
        section(&mut o, &s, &rs);
        assert!(
            o.contains("## St Lucia: AUC % at 20 m, TW 10, reference 190809_0845"),
            "{o}"
        );
        assert!(o.contains("| Method | 110909_1545 |\n"), "{o}");
        // SPL right everywhere, DD 10 m off (within 20 m): both 100 %; the
        // positions-only model 30 m off: 0 %. Paper values where it has them.
        assert!(o.contains("| SPL | 100.0 (96.65) |"), "{o}");
        assert!(o.contains("| DD | 100.0 (57.47) |"), "{o}");
        assert!(o.contains("| SPL-positions-only | 0.0 |"), "{o}");
        // No experiment judged by position: no section.
        let mut none = String::new();
        section(&mut none, &s, &rs[1..]);
        assert!(none.is_empty(), "{none}");
    }
}
