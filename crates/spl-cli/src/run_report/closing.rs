//! The report's end: what was skipped, why our numbers differ from the
//! paper's, and the stages of this run.

use super::format::Evaluated;
use super::select;
use crate::plan::Plan;
use crate::settings::Settings;
use crate::stage::StageCache;
use std::fmt::Write as _;

/// Every experiment of the paper this run did not do, and why.
pub(super) fn skipped(o: &mut String, plan: &Plan) {
    let _ = writeln!(o, "## Skipped (never silently)\n");
    for k in &plan.skipped {
        let _ = writeln!(o, "- **{}** — skipped: {}", k.what, k.why);
    }
    let _ = writeln!(o);
}

/// Why our numbers differ from the paper's: a point per cause that applies
/// to this run.
pub(super) fn why_differ(o: &mut String, s: &Settings, plan: &Plan, all: &[Evaluated]) {
    let _ = writeln!(o, "## Why our numbers differ from the paper's\n");
    if !plan.weights.paper && !plan.weights.id.is_empty() {
        let _ = writeln!(o, "- **Weights**: `{}` ({}) are not the paper's Pittsburgh-30k NetVLAD + WPCA 4096, so every descriptor-based number (Pairwise, DD, SeqSLAM-cosine, HMM, ABLE, OPR, ISM, VPR, MCN, SPL-descriptors-only) differs with the front-end; Table IV's Pairwise row compares the two front-ends most directly.", plan.weights.id, plan.weights.description);
    }
    let _ = writeln!(o, "- **Positions**: SPL and BL see the query's positions. On Gardens Point these are the reference's own synthetic positions (the paper's protocol), so SPL and BL can reach the paper's 100 % largely from positions — compare with *SPL-positions-only* above.");
    let _ = writeln!(o, "- **Nordland**: the mirror holds 64×32 grey frames, so the learned models and DD use pixel descriptors, not NetVLAD, and training was cut to fit the time budget (the experiment's training line gives the schedule, and each learned model's line in its method list the epochs it trained and its training top-1; the paper trains ~200 epochs for ~200 frames and up to 3,000 for 35K frames). Positions follow the paper's protocol: both seasons get summer's time-aligned GPS, which is frame j's position in every season since the frames are synchronised, so *SPL-positions-only* sees the same inputs on both seasons and measures what the positions alone give; where SPL and BL fall below it, what they learnt from summer's pixels does not carry over to winter's (docs/results/nordland-training.md measures longer schedules). The variant experiment gives the query winter's own (unsynchronised) log instead. The noise sweep shows what GPS-like errors around those positions do.");
    if all.iter().any(|(e, _)| select::is_nordland_full(e)) {
        let _ = writeln!(o, "- **Nordland full frames**: our summer→fall models were trained for {} epochs (`--large-epochs`); the paper trains up to 3,000 epochs on its larger Nordland sets. Both seasons get summer's time-aligned GPS, as on the mirror's summer→winter.", s.large_epochs);
    }
    if all.iter().any(|(e, _)| select::is_oxford(e)) {
        let _ = writeln!(o, "- **Oxford RobotCar**: the paper does not say which 1,000 frames it used; ours are 2 m apart along the overcast run from its first frame, each query synchronised to them by position, and the images are the raw Bayer GBRG frames demosaiced bilinearly by spl-extract (`--bayer gbrg`) but not undistorted (the paper does not say how it prepared them).");
    }
    if all.iter().any(|(e, _)| select::by_position(e)) {
        let _ = writeln!(o, "- **St Lucia**: the learned models get the query traversal's own GPS as positions (the only positions a St Lucia query has) and are judged within 20 m of the query's GPS, so SPL and BL can localise largely from positions; compare *SPL-positions-only* in the St Lucia section.");
    }
    let _ = writeln!(o, "- **Evaluation conventions**: the paper does not state the tolerance of Tables IV and V; ours is ±{} frames. Our PR curves use every distinct score as a threshold and recall over queries with a true match (SPEC §5); other conventions give other numbers.\n", s.tolerance);
}

/// The stages of this run: status and seconds, now and when each ran.
pub(super) fn stages(o: &mut String, ws: &StageCache) {
    let _ = writeln!(o, "## Stages of this run\n");
    let _ = writeln!(o, "| Stage | status | seconds now | seconds when it ran |");
    let _ = writeln!(o, "|---|---|---:|---:|");
    let mut log = ws.log.lock().unwrap().clone();
    log.sort_by(|a, b| a.name.cmp(&b.name));
    for r in &log {
        let _ = writeln!(
            o,
            "| {} | {} | {:.1} | {:.1} |",
            r.name, r.status, r.seconds, r.original_seconds
        );
    }
    let _ = writeln!(o, "\nStage folders: `{}/<stage>-<key>/` (key = hash of the tool binary, arguments, input contents and upstream keys); each holds the tool's outputs, its `run.json`/`metrics.json` and `log.txt`.", ws.root.display());
}
