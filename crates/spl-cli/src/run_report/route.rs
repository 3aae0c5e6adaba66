//! The sections only `spl run`'s report has: what was chosen and why, and
//! the results table of the route's one experiment.

use super::format::{pct, Evaluated};
use crate::settings::Settings;
use std::fmt::Write as _;

/// The settings line of a route: TW, training, evaluation convention, jobs.
pub(super) fn settings(o: &mut String, s: &Settings) {
    let _ = writeln!(
        o,
        "\n**Settings**: TW {} for the learned models and the sequence length of SeqSLAM (ds), HMM and ABLE (Delta Descriptors: L 16, its default); training {} epochs; evaluation as SPEC §5 (single best match per query, every distinct score a threshold, recall over queries with a true match); every method is evaluated on the same query set (the queries every method can match: a sequence method has no match for its first frames); {} parallel jobs × {} threads; device `{}`; encoder precision {}.\n",
        s.tw, s.large_epochs, s.jobs, s.threads_per_job, s.device, s.precision
    );
}

/// `## Results`: one row per method — AUC, recall at 100 % precision,
/// recall@1 and @5, the queries it matched — and the query set.
pub(super) fn results(o: &mut String, all: &[Evaluated]) {
    let _ = writeln!(o, "## Results\n");
    for (e, r) in all {
        let Some(r) = r else {
            let _ = writeln!(
                o,
                "**{}: evaluation missing** ({}); see the stages below.\n",
                e.title,
                e.eval.path("metrics.json").display()
            );
            continue;
        };
        let ev = &r.evaluation;
        let _ = writeln!(
            o,
            "{} — {} queries evaluated ({}); ground truth: {}.\n",
            e.title,
            ev.queries.len(),
            ev.queries.describe(),
            r.ground_truth_line()
        );
        let _ = writeln!(
            o,
            "| Method | AUC % | recall@100 % precision % | recall@1 % | recall@5 % | queries matched |"
        );
        let _ = writeln!(o, "|---|---:|---:|---:|---:|---:|");
        for m in &ev.methods {
            let at5 = m
                .recall_at_k
                .iter()
                .flatten()
                .find(|(k, _)| *k == 5)
                .map_or("–".into(), |(_, v)| pct(*v));
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} | {} of {} |",
                m.label,
                pct(m.auc),
                pct(m.recall_at_100_precision),
                pct(m.recall_at_1),
                at5,
                m.matched_in_set,
                ev.queries.len()
            );
        }
        let best = ev
            .methods
            .iter()
            .map(|m| m.auc)
            .filter(|a| a.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let top: Vec<&str> = ev
            .methods
            .iter()
            .filter(|m| m.auc == best)
            .map(|m| m.label.as_str())
            .collect();
        if !top.is_empty() {
            let _ = writeln!(
                o,
                "\nHighest AUC ({} %): **{}**.",
                pct(best),
                top.join("**, **")
            );
        }
        let _ = writeln!(o);
    }
}
