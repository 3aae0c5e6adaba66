//! The ablations: SPL beside SPL on descriptors only, on positions only,
//! the baseline and pairwise matching.

use super::format::{aucs, method, pct, Evaluated};
use super::select;
use crate::settings::Settings;
use std::fmt::Write as _;

/// A row per experiment judged by frames (nothing when there is none):
/// AUC % at ±2 / 10 / 50 frames and recall % at 100 % precision of each of
/// [`select::ABLATION_COLUMNS`], `not run` where it was not evaluated.
pub(super) fn section(o: &mut String, s: &Settings, by_frames: &[Evaluated]) {
    if by_frames.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Ablations: how much comes from vision, how much from positions\n\nAUC % at ±2 / 10 / 50 frames, and recall % at 100 % precision at ±{} frames. The paper's protocol gives the query the reference's positions (Gardens Point: the same synthetic positions for all three traversals), so *positions only* measures what the positions alone give.\n",
        s.tolerance
    );
    let _ = writeln!(
        o,
        "| Experiment | {} |",
        select::ABLATION_COLUMNS.map(|c| c.0).join(" | ")
    );
    let _ = writeln!(o, "|---|{}", "---|".repeat(select::ABLATION_COLUMNS.len()));
    for (e, r) in by_frames {
        let _ = write!(o, "| {} |", e.title);
        for (_, kind) in select::ABLATION_COLUMNS {
            let m = select::label_of(e, kind).and_then(|l| method(r, l));
            let cell = match m {
                Some(m) => format!(
                    "{} · R@100P {}",
                    aucs(m, &[2, 10, 50]),
                    pct(m.recall_at_100_precision)
                ),
                None => "not run".into(),
            };
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
}
