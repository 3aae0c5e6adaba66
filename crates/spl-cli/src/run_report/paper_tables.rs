//! The paper's Tables III, IV and V, ours beside the paper's numbers.

use super::format::{aucs, labels, lookup, method, paper_num, pct, Evaluated};
use super::select;
use crate::plan::PaperTable;
use crate::settings::Settings;
use spl_eval::paper::{self, Metric};
use std::fmt::Write as _;

/// Table III: AUC % at ±2 / 10 / 50 frames of the Table III experiments
/// (nothing when there is none); the rows are the methods of `all`.
pub(super) fn table_iii(o: &mut String, s: &Settings, all: &[Evaluated]) {
    let t3: Vec<&Evaluated> = all
        .iter()
        .filter(|(e, _)| select::in_table_iii(e))
        .collect();
    if t3.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Table III: AUC % at tolerance 2 / 10 / 50 frames, TW {} — ours (paper)\n",
        s.tw
    );
    let _ = write!(o, "| Method |");
    for (e, _) in &t3 {
        let _ = write!(o, " {} |", e.title);
    }
    let _ = writeln!(o, "\n|---|{}", "---|".repeat(t3.len()));
    for l in labels(all) {
        let _ = write!(o, "| {l} |");
        for (e, r) in &t3 {
            let cell = match method(r, &l) {
                Some(m) => {
                    let ours = aucs(m, &[2, 10, 50]);
                    let pap: Vec<Option<String>> = [2, 10, 50]
                        .iter()
                        .map(|&t| {
                            lookup(e, PaperTable::III, &l, Metric::AucPercent, t).map(paper_num)
                        })
                        .collect();
                    if pap.iter().all(|p| p.is_none()) {
                        ours
                    } else {
                        format!(
                            "{ours} ({})",
                            pap.iter()
                                .map(|p| p.clone().unwrap_or("–".into()))
                                .collect::<Vec<_>>()
                                .join(" / ")
                        )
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
        "\n{}. Our SeqSLAM rows both show the paper's SeqSLAM number; the paper's is SeqSLAM-SAD-pixels' setting. Nordland summer→winter: ours on pixel descriptors (the mirror is 64×32), the paper's on NetVLAD.{}\n",
        paper::table_note(PaperTable::III),
        if t3.iter().any(|(e, _)| select::is_oxford(e)) {
            " Oxford RobotCar: our 1,000 reference frames are 2 m apart and each query is synchronised to them by position (the paper does not say which frames it used), and our images are the raw Bayer GBRG frames demosaiced bilinearly, not undistorted; see the Data section."
        } else {
            ""
        }
    );
}

/// Table IV: AUC at the frame tolerance of every Gardens Point experiment
/// (nothing when there is none); a method evaluated on none is left out.
pub(super) fn table_iv(o: &mut String, s: &Settings, all: &[Evaluated]) {
    let gp: Vec<&Evaluated> = all.iter().filter(|(e, _)| select::in_table_iv(e)).collect();
    if gp.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Table IV: Gardens Point AUC at ±{} frames, same front-end for every method — ours (paper)\n",
        s.tolerance
    );
    let _ = write!(o, "| Method |");
    for (e, _) in &gp {
        let _ = write!(o, " {} |", select::table_iv_column(e));
    }
    let _ = writeln!(o, "\n|---|{}", "---:|".repeat(gp.len()));
    for l in labels(all) {
        if !gp.iter().any(|(_, r)| method(r, &l).is_some()) {
            continue;
        }
        let _ = write!(o, "| {l} |");
        for (e, r) in &gp {
            let cell = match method(r, &l) {
                Some(m) => {
                    let p = lookup(e, PaperTable::IV, &l, Metric::AucPercent, s.tolerance)
                        .map(|v| format!(" ({})", paper_num(v / 100.0)))
                        .unwrap_or_default();
                    format!("{:.2}{p}", m.auc)
                }
                None => "–".into(),
            };
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(
        o,
        "\n{}. The paper's SeqSLAM here ran on NetVLAD, as our SeqSLAM-cosine; both our SeqSLAM rows show it.\n",
        paper::table_note(PaperTable::IV)
    );
}

/// Table V: recall % at 100 % precision at the frame tolerance of the
/// experiments judged by frames (nothing when there is none).
pub(super) fn table_v(o: &mut String, s: &Settings, by_frames: &[Evaluated]) {
    if by_frames.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Table V: maximum recall % at 100 % precision, ±{} frames — ours (paper)\n",
        s.tolerance
    );
    let _ = write!(o, "| Method |");
    for (e, _) in by_frames {
        let _ = write!(o, " {} |", e.title);
    }
    let _ = writeln!(o, "\n|---|{}", "---:|".repeat(by_frames.len()));
    for l in labels(by_frames) {
        let _ = write!(o, "| {l} |");
        for (e, r) in by_frames {
            let cell = match method(r, &l) {
                Some(m) => {
                    let p = lookup(
                        e,
                        PaperTable::V,
                        &l,
                        Metric::RecallAt100PrecisionPercent,
                        s.tolerance,
                    )
                    .map(|v| format!(" ({})", paper_num(v)))
                    .unwrap_or_default();
                    format!("{}{p}", pct(m.recall_at_100_precision))
                }
                None => "–".into(),
            };
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o, "\n{}.\n", paper::table_note(PaperTable::V));
}
