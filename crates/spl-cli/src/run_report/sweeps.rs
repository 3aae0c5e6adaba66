//! The query-perturbation sweeps: a table per sweep, the level at which SPL
//! stops beating the best classical method, and the figures.

use super::draw::{self, Chart, Failure, Figure};
use super::format::{all_labels, auc_at, pct_or_dash};
use super::select;
use crate::graph::MethodKind;
use crate::sweep::Sweep;
use crate::tools::Matcher;
use spl_eval::Report;
use std::fmt::Write as _;
use std::path::Path;

/// The tolerances the sweeps report (issue 7: 2 and 10 frames).
const TOLERANCES: [usize; 2] = [2, 10];

/// The sweeps' section (nothing when no sweep was planned); the figures go
/// to `figures/sweeps/`, and a figure that cannot be drawn is said so in
/// the report and added to `failed`.
pub(super) fn section(o: &mut String, sweeps: &[Sweep], run_dir: &Path, failed: &mut Vec<Failure>) {
    if sweeps.is_empty() {
        return;
    }
    let _ = writeln!(
        o,
        "## Positional input: noise, drift and speed changes; relocalisation\n"
    );
    let _ = writeln!(o, "The paper's protocol gives the query the reference's own positions. Here the query's positions are perturbed before localisation (`spl-perturb`, seeded; the perturbation of each level is recorded in its stage's `perturbation.json`): Gaussian noise of σ per axis; random-walk drift whose every step adds an error of σ = rate × that step's length (odometry-like, growing with distance); and speed changes, which resample the query (frames skipped or repeated, descriptors and positions together; ground truth follows the original frame of each resampled query). Noise and drift leave the descriptors alone, so the classical methods (which read no positions) keep their unperturbed results and are drawn as reference lines; speed changes re-run them on each resampled query. Relocalisation cuts the query into pieces played out of order (`spl-perturb --pieces N`, seeded; no piece is followed by the next): the query starts mid-route and jumps to another part of the route N − 1 times, positions and descriptors together, and every method runs again on each cut query. `SPL-noise-aug` and `SPL-speed-aug` are SPL trained with the robustness options (off by default; they are not the paper's settings). `Fusion` (not in the paper: the fusion filter of vision and positions, `spl-match fusion`) reads the positions, so it runs again at every level with that level's positions; `Fusion-descriptors-only` is the same filter without them, and `Fusion-positions-only` the same filter on the positions alone (`--no-vision`). AUC % at ±2 / ±10 frames; all methods of a level are evaluated on the same queries.\n");
    for sw in sweeps {
        sweep(o, sw, run_dir, failed);
    }
}

/// One sweep's table, verdicts and figures.
fn sweep(o: &mut String, sw: &Sweep, run_dir: &Path, failed: &mut Vec<Failure>) {
    let reports: Vec<(f64, Option<Report>)> = sw
        .points
        .iter()
        .map(|(l, st)| (*l, Report::read_json(&st.path("metrics.json")).ok()))
        .collect();
    let labels = all_labels(reports.iter().map(|(_, r)| r));
    let _ = writeln!(o, "### {} — {}\n", sw.title, sw.kind.x_label);
    let _ = writeln!(o, "Levels: {}.\n", sw.kind.describe());
    if labels.is_empty() {
        let _ = writeln!(
            o,
            "**Evaluations missing** (no metrics.json under the sweep's stages).\n"
        );
        return;
    }
    let _ = write!(o, "| Method |");
    for (l, _) in &reports {
        let _ = write!(o, " {} = {l} |", sw.kind.key);
    }
    let _ = writeln!(o, "\n|---|{}", "---|".repeat(reports.len()));
    for label in &labels {
        let _ = write!(o, "| {label} |");
        for (_, r) in &reports {
            let cell = match r {
                Some(r) => TOLERANCES
                    .iter()
                    .map(|&t| pct_or_dash(auc_at(r, label, t)))
                    .collect::<Vec<_>>()
                    .join(" / "),
                None => "missing".into(),
            };
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
    relocalisation(o, sw, &reports, &labels);
    for learned in labels.iter().filter(|l| select::is_learned_spl(sw, l)) {
        for &t in &TOLERANCES {
            let _ = writeln!(
                o,
                "- **{learned}**, ±{t} frames: {}.",
                verdict(sw, &reports, learned, t)
                    .map(|v| format!("no longer beats the best classical method {v}"))
                    .unwrap_or_else(
                        || "beats the best classical method at every level swept".into()
                    )
            );
        }
    }
    for fused in labels.iter().filter(|l| sw.fusion.contains(l)) {
        for &t in &TOLERANCES {
            let _ = writeln!(
                o,
                "- **{fused}**, ±{t} frames: {}.",
                fusion_verdict(sw, &reports, fused, t)
            );
        }
        let alone = format!("{fused}-descriptors-only");
        if labels.contains(&alone) {
            let _ = writeln!(
                o,
                "- Where **{fused}** gets its advantage: {}.",
                positions_gain(sw, &reports, fused, &alone)
            );
        }
        let modes = [alone, format!("{fused}-positions-only")];
        if modes.iter().all(|m| labels.contains(m)) {
            let _ = writeln!(
                o,
                "- **{fused}** against its own inputs: {}.",
                own_inputs_verdict(sw, &reports, fused, &modes)
            );
        }
    }
    let _ = writeln!(o);
    for &t in &TOLERANCES {
        figure(o, sw, &reports, &labels, t, run_dir, failed);
    }
}

/// What the positions add to the fusion filter at each level: AUC points
/// at ±2 frames of `fused` over `alone`, the same filter on descriptors.
fn positions_gain(
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    fused: &str,
    alone: &str,
) -> String {
    let t = TOLERANCES[0];
    let cells: Vec<String> = reports
        .iter()
        .filter_map(|(level, r)| {
            let r = r.as_ref()?;
            let gain = auc_at(r, fused, t)? - auc_at(r, alone, t)?;
            Some(format!("{} = {level}: {:+.1}", sw.kind.key, 100.0 * gain))
        })
        .collect();
    if cells.is_empty() {
        return "not measured".into();
    }
    format!(
        "the query's positions add (AUC points at ±{t} frames over {alone}, the same filter on descriptors alone) {}; where they add nothing, vision carries it",
        cells.join(", ")
    )
}

/// Issue 33's test of the fusion filter `fused`: at every level and both
/// tolerances, at least the better of its own single-input `modes`
/// (descriptors only, positions only) less 1 point. The levels where it
/// falls short, with the numbers, or that it never does.
fn own_inputs_verdict(
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    fused: &str,
    modes: &[String],
) -> String {
    let mut short = Vec::new();
    for (level, r) in reports {
        let Some(r) = r else { continue };
        for &t in &TOLERANCES {
            let Some(v) = auc_at(r, fused, t) else {
                continue;
            };
            let best = modes
                .iter()
                .filter_map(|m| auc_at(r, m, t).map(|a| (a, m)))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((b, m)) = best {
                if v < b - 0.01 {
                    short.push(format!(
                        "{} = {level}, ±{t}: {} against {m} {}",
                        sw.kind.key,
                        pct_or_dash(Some(v)),
                        pct_or_dash(Some(b))
                    ));
                }
            }
        }
    }
    match short.is_empty() {
        true => "within 1 point of the better of its descriptors-only and positions-only modes at every level, at ±2 and ±10 frames".into(),
        false => format!(
            "more than 1 point below the better of its descriptors-only and positions-only modes at {}",
            short.join("; ")
        ),
    }
}

/// Issue 17's test of the fusion filter `fused` at ±`t` frames: at every
/// level at least max(SPL, best classical method) − 1 point, and at the
/// unperturbed level at least SPL. The levels where it falls short, with
/// the numbers, or that it never does.
fn fusion_verdict(sw: &Sweep, reports: &[(f64, Option<Report>)], fused: &str, t: usize) -> String {
    let mut short = Vec::new();
    for (level, r) in reports {
        let Some(r) = r else { continue };
        let Some(v) = auc_at(r, fused, t) else {
            continue;
        };
        let spl = sw
            .learned
            .iter()
            .filter(|(_, k)| k.is_paper_spl())
            .find_map(|(l, _)| auc_at(r, l, t));
        let classical = best_classical(sw, r, t);
        let (target, what) = match (spl, classical) {
            (Some(s), Some((c, _))) if s >= c => (s, "SPL".to_string()),
            (_, Some((c, name))) => (c, name.to_string()),
            (Some(s), None) => (s, "SPL".to_string()),
            (None, None) => continue,
        };
        let unperturbed = sw.kind.is_identity(*level);
        let need = if unperturbed {
            spl.map_or(target - 0.01, |s| s.max(target - 0.01))
        } else {
            target - 0.01
        };
        if v < need {
            short.push(format!(
                "{} = {level}: {} against {what} {}",
                sw.kind.key,
                pct_or_dash(Some(v)),
                pct_or_dash(Some(target))
            ));
        }
    }
    if short.is_empty() {
        "within 1 point of the better of SPL and the best classical method (and at least SPL unperturbed) at every level".into()
    } else {
        format!(
            "below the better of SPL and the best classical method by more than 1 point at {}",
            short.join("; ")
        )
    }
}

/// The best classical method of a level at ±`t` frames: its AUC and label.
/// The frames each method needs to relocalise after the jumps of each cut
/// query (`spl-eval --jumps`): median / worst, and how many jumps it did not
/// recover from within the piece; nothing when no level has them.
fn relocalisation(
    o: &mut String,
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    labels: &[String],
) {
    let with: Vec<(f64, &Report)> = reports
        .iter()
        .filter_map(|(l, r)| r.as_ref().map(|r| (*l, r)))
        .filter(|(_, r)| r.evaluation.settings.jumps.is_some())
        .collect();
    let Some((_, first)) = with.first() else {
        return;
    };
    let run = first
        .evaluation
        .settings
        .jumps
        .as_ref()
        .map_or(0, |j| j.run);
    let _ = writeln!(
        o,
        "Frames to relocalise after the query's start and each jump (to the first of {run} consecutive correct matches at the evaluation's tolerance; median / worst, and the jumps after which the method did not relocalise within the piece):\n"
    );
    // The same for every method of a level: the cut, not the method.
    let short: Vec<String> = with
        .iter()
        .filter_map(|(l, r)| {
            let m = r.evaluation.methods.iter();
            let s = m.filter_map(|m| m.relocalisation.as_ref()).next()?.short;
            (s > 0).then(|| format!("{} = {l}: {s}", sw.kind.key))
        })
        .collect();
    if !short.is_empty() {
        let _ = writeln!(
            o,
            "Pieces shorter than {run} frames cannot show {run} consecutive matches and are left out of the counts ({}).\n",
            short.join(", ")
        );
    }
    let _ = write!(o, "| Method |");
    for (l, _) in &with {
        let _ = write!(o, " {} = {l} |", sw.kind.key);
    }
    let _ = writeln!(o, "\n|---|{}", "---|".repeat(with.len()));
    for label in labels {
        let _ = write!(o, "| {label} |");
        for (_, r) in &with {
            let cell = r
                .evaluation
                .methods
                .iter()
                .find(|m| &m.label == label)
                .and_then(|m| m.relocalisation.as_ref())
                .map_or("–".to_string(), |x| {
                    let dash = |v: Option<String>| v.unwrap_or_else(|| "–".into());
                    format!(
                        "{} / {}{}",
                        dash(x.median.map(|v| format!("{v:.0}"))),
                        dash(x.worst.map(|v| v.to_string())),
                        if x.lost > 0 {
                            format!(" ({} lost)", x.lost)
                        } else {
                            String::new()
                        }
                    )
                });
            let _ = write!(o, " {cell} |");
        }
        let _ = writeln!(o);
    }
    let _ = writeln!(o);
}

/// The fusion filter's own rows (`Fusion-descriptors-only`, not in the
/// paper) are sweep references too, but not classical methods: they are
/// left out, so "the best classical method" is one of the paper's.
fn best_classical<'a>(sw: &'a Sweep, r: &Report, t: usize) -> Option<(f64, &'a str)> {
    sw.classical
        .iter()
        .filter(|(_, k)| *k != MethodKind::Classical(Matcher::Fusion))
        .filter_map(|(c, _)| auc_at(r, c, t).map(|v| (v, c.as_str())))
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// The first level at which `learned` is no better than the best classical
/// method at ±`t` frames, with both numbers; `None` when it beats it at
/// every level.
fn verdict(
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    learned: &str,
    t: usize,
) -> Option<String> {
    for (level, r) in reports {
        let Some(r) = r else { continue };
        let best = best_classical(sw, r, t);
        if let (Some(v), Some((b, c))) = (auc_at(r, learned, t), best) {
            if v <= b {
                return Some(format!(
                    "from {} = {level} ({} {} ≤ {} {})",
                    sw.kind.key,
                    learned,
                    pct_or_dash(Some(v)),
                    c,
                    pct_or_dash(Some(b))
                ));
            }
        }
    }
    None
}

/// The methods a sweep leaves alone by construction, drawn as reference
/// lines: under a perturbation that keeps the query's descriptors (noise,
/// drift), those whose AUC at ±`t` frames is the same at every level (the
/// ones that read no positions); none when the query is resampled.
fn references(
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    labels: &[String],
    t: usize,
) -> Vec<String> {
    if sw.kind.resamples() {
        return Vec::new();
    }
    labels
        .iter()
        .filter(|l| {
            let v: Vec<f64> = reports
                .iter()
                .filter_map(|(_, r)| r.as_ref().and_then(|r| auc_at(r, l, t)))
                .collect();
            v.len() > 1 && v.iter().all(|x| *x == v[0])
        })
        .cloned()
        .collect()
}

/// The sweep's figure at ±`t` frames and the links to its points and its
/// provenance. A method the perturbation leaves alone (the same AUC at
/// every level) is drawn as a thin dashed reference line.
fn figure(
    o: &mut String,
    sw: &Sweep,
    reports: &[(f64, Option<Report>)],
    labels: &[String],
    t: usize,
    run_dir: &Path,
    failed: &mut Vec<Failure>,
) {
    let stem = format!("{}-{}-tol{t}", sw.id, sw.kind.key);
    let mut csv = format!("method,{},auc\n", sw.kind.key);
    for label in labels {
        for (level, r) in reports {
            if let Some(v) = r.as_ref().and_then(|r| auc_at(r, label, t)) {
                csv.push_str(&format!("{label},{level},{v}\n"));
            }
        }
    }
    let fig_dir = run_dir.join("figures").join("sweeps");
    let title = format!("{}: AUC at ±{t} frames", sw.title);
    let references = references(sw, reports, labels, t);
    let f = Figure {
        chart: Chart::Level {
            x_column: sw.kind.key,
            title: &title,
            x_label: &sw.kind.x_label,
            references: &references,
        },
        csv: fig_dir.join(format!("{stem}.csv")),
        points: csv,
        caption: vec![format!("levels: {}", sw.kind.describe())],
        out: fig_dir,
        stem: &stem,
    };
    match draw::draw_or_record(&f, &format!("figures/sweeps/{stem}.png"), failed) {
        Ok(()) => {
            let _ = writeln!(
                o,
                "![{} — AUC at ±{t} frames against {}](figures/sweeps/{stem}.png)\n",
                sw.title, sw.kind.key
            );
        }
        Err(reason) => {
            let _ = writeln!(o, "Figure {stem} not drawn: {reason}\n");
        }
    }
    let _ = writeln!(
        o,
        "Points: [figures/sweeps/{stem}.csv](figures/sweeps/{stem}.csv); provenance (the points' SHA-256, the tool): [figures/sweeps/{stem}.provenance.txt](figures/sweeps/{stem}.provenance.txt)\n"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::graph::MethodKind;
    use crate::tools::{Arch, LearnedInputs};
    use ndarray::Array2;

    /// An evaluation on 20 aligned places, ±2 frames: each method right on
    /// its first `right` queries (the rest 10 places off), confidence
    /// growing with the query.
    fn report(methods: &[(&str, usize)]) -> Report {
        let gt =
            spl_eval::GroundTruth::frames(20, 20, 2, spl_eval::QueryToReference::Identity).unwrap();
        let inputs: Vec<spl_eval::MethodInput> = methods
            .iter()
            .map(|&(label, right)| {
                let best = |q: usize| if q < right { q } else { (q + 10) % 20 };
                let s = Array2::from_shape_fn((20, 20), |(r, q)| {
                    if r == best(q) {
                        1.0 + q as f32
                    } else {
                        0.0
                    }
                });
                spl_eval::MethodInput::new(label, Some(spl_core::ScoreMatrix::new(s)), None)
                    .unwrap()
            })
            .collect();
        let settings = spl_eval::EvalSettings::paper(&gt);
        let evaluation =
            spl_eval::evaluate(&inputs, &gt, &spl_eval::QuerySelection::All, &settings).unwrap();
        Report {
            provenance: spl_eval::Provenance::new(Vec::new(), Vec::new(), Default::default()),
            evaluation,
        }
    }

    /// Issue 17's test: within 1 point of max(SPL, best classical) at every
    /// level, and at least SPL where the query is not perturbed.
    #[test]
    fn the_fusion_verdict_names_the_levels_it_falls_short_at() {
        let spl = MethodKind::Learned {
            arch: Arch::Spl,
            inputs: LearnedInputs::Both,
            augmented: false,
        };
        let mut sw = super::super::fixtures::sweep(&[("SPL", spl)]);
        sw.classical = vec![("ABLE".into(), MethodKind::Classical(Matcher::Able))];
        sw.fusion = vec!["Fusion".into()];
        // Noise 0: SPL all right, Fusion one query short (below SPL, though
        // within a point of nothing else). Noise 5: SPL collapses, ABLE
        // half right, Fusion 9 of 20 (below ABLE by more than a point).
        // Noise 10: Fusion above both.
        let reports = vec![
            (
                0.0,
                Some(report(&[("SPL", 20), ("ABLE", 10), ("Fusion", 19)])),
            ),
            (
                5.0,
                Some(report(&[("SPL", 2), ("ABLE", 10), ("Fusion", 9)])),
            ),
            (
                10.0,
                Some(report(&[("SPL", 1), ("ABLE", 10), ("Fusion", 18)])),
            ),
        ];
        let v = fusion_verdict(&sw, &reports, "Fusion", 2);
        assert!(v.contains("noise = 0:") && v.contains("against SPL"), "{v}");
        assert!(
            v.contains("noise = 5:") && v.contains("against ABLE"),
            "{v}"
        );
        assert!(!v.contains("noise = 10"), "{v}");
        let good = vec![
            (
                0.0,
                Some(report(&[("SPL", 20), ("ABLE", 10), ("Fusion", 20)])),
            ),
            (
                5.0,
                Some(report(&[("SPL", 2), ("ABLE", 10), ("Fusion", 10)])),
            ),
        ];
        let v = fusion_verdict(&sw, &good, "Fusion", 2);
        assert!(v.starts_with("within 1 point"), "{v}");
        // What the positions add over the same filter on descriptors alone.
        let with_alone = vec![
            (
                0.0,
                Some(report(&[("Fusion", 20), ("Fusion-descriptors-only", 20)])),
            ),
            (
                5.0,
                Some(report(&[("Fusion", 20), ("Fusion-descriptors-only", 0)])),
            ),
        ];
        let g = positions_gain(&sw, &with_alone, "Fusion", "Fusion-descriptors-only");
        assert!(
            g.contains("noise = 0: +0.0") && g.contains("noise = 5: +100.0"),
            "{g}"
        );
        // Against its own single-input modes: the better of the two at each level.
        let modes = ["Fusion-descriptors-only", "Fusion-positions-only"].map(String::from);
        let own = |f, d, p| Some(report(&[("Fusion", f), (&modes[0], d), (&modes[1], p)]));
        let levels = vec![
            (0.0, own(20, 10, 20)),
            (5.0, own(5, 18, 2)),
            (10.0, own(12, 2, 12)),
        ];
        let v = own_inputs_verdict(&sw, &levels, "Fusion", &modes);
        assert!(
            v.contains("noise = 5, ±2:") && v.contains("against Fusion-descriptors-only"),
            "{v}"
        );
        assert!(
            !v.contains("noise = 0,") && !v.contains("noise = 10,"),
            "{v}"
        );
        let v = own_inputs_verdict(&sw, &levels[..1], "Fusion", &modes);
        assert!(v.starts_with("within 1 point"), "{v}");
    }

    /// The fusion filter on descriptors alone is a sweep reference, but
    /// "the best classical method" of both verdicts is one of the paper's.
    #[test]
    fn the_fusion_filter_is_not_a_classical_method() {
        let spl = MethodKind::Learned {
            arch: Arch::Spl,
            inputs: LearnedInputs::Both,
            augmented: false,
        };
        let mut sw = super::super::fixtures::sweep(&[("SPL", spl)]);
        sw.classical = vec![
            ("ABLE".into(), MethodKind::Classical(Matcher::Able)),
            (
                "Fusion-descriptors-only".into(),
                MethodKind::Classical(Matcher::Fusion),
            ),
        ];
        sw.fusion = vec!["Fusion".into()];
        let row = [
            ("SPL", 15),
            ("ABLE", 10),
            ("Fusion-descriptors-only", 18),
            ("Fusion", 14),
        ];
        let reports = vec![
            (0.0, Some(report(&row))),
            (
                5.0,
                Some(report(&[
                    ("SPL", 9),
                    ("ABLE", 10),
                    ("Fusion-descriptors-only", 18),
                    ("Fusion", 12),
                ])),
            ),
        ];
        let v = verdict(&sw, &reports, "SPL", 2).expect("SPL falls below ABLE");
        assert!(v.contains("noise = 5") && v.contains("ABLE"), "{v}");
        assert!(!v.contains("Fusion"), "{v}");
        let f = fusion_verdict(&sw, &reports, "Fusion", 2);
        assert!(f.contains("noise = 0:") && f.contains("against SPL"), "{f}");
        assert!(!f.contains("noise = 5"), "{f}");
    }

    /// The issue-34 check on the report's own sweep figures: with the
    /// report's 18 methods, both tolerances' figures keep legend, title and
    /// caption off the chart and on the canvas; the methods that read no
    /// positions are reference lines; each figure links its provenance.
    #[test]
    fn every_sweep_figure_of_a_fixture_report_passes_the_layout_check() {
        use super::super::fixtures::{report_at_level, REPORT_METHODS};
        use spl_eval::plot;
        if plot::find_font(None).is_err() {
            eprintln!("no font on this machine: drawing not tested");
            return;
        }
        let sw = super::super::fixtures::sweep(&[]);
        let labels: Vec<String> = REPORT_METHODS.iter().map(|s| s.to_string()).collect();
        let reports: Vec<(f64, Option<Report>)> = [0, 1, 2, 5, 10, 20]
            .into_iter()
            .map(|l| (l as f64, Some(report_at_level(&REPORT_METHODS, l))))
            .collect();
        let tmp = tempfile::tempdir().unwrap();
        let (mut o, mut failed) = (String::new(), Vec::new());
        for &t in &TOLERANCES {
            figure(&mut o, &sw, &reports, &labels, t, tmp.path(), &mut failed);
        }
        assert!(failed.is_empty(), "{failed:?}");
        let dir = tmp.path().join("figures/sweeps");
        for &t in &TOLERANCES {
            let stem = format!("{}-{}-tol{t}", sw.id, sw.kind.key);
            let side = format!("figures/sweeps/{stem}.provenance.txt");
            assert!(o.contains(&format!("[{side}]({side})")), "{o}");
            assert!(tmp.path().join(&side).is_file());
            let title = format!("{}: AUC at ±{t} frames", sw.title);
            let refs = references(&sw, &reports, &labels, t);
            let f = Figure {
                chart: Chart::Level {
                    x_column: sw.kind.key,
                    title: &title,
                    x_label: &sw.kind.x_label,
                    references: &refs,
                },
                csv: dir.join(format!("{stem}.csv")),
                points: String::new(),
                caption: vec![format!("levels: {}", sw.kind.describe())],
                out: dir.clone(),
                stem: &stem,
            };
            let chart = draw::chart(&f).unwrap();
            let (_, drawn) = plot::render_drawn(&chart, &dir.join(&stem)).unwrap();
            for d in &drawn {
                d.check().unwrap_or_else(|e| panic!("{stem}: {e}"));
            }
            let plot::Figure::Line(c) = &chart else {
                panic!("{stem}: not a line chart")
            };
            assert_eq!(c.series.len(), 18);
            for s in &c.series {
                let learned = s.method.starts_with("SPL")
                    || s.method.starts_with("BL")
                    || s.method == "Fusion";
                assert_eq!(s.reference, !learned, "{stem}: {}", s.method);
            }
        }
        // A resampled query runs every method again: no reference lines.
        let mut speed = sw.clone();
        speed.kind = crate::sweep::kinds(
            crate::tools::NoiseUnit::Steps,
            vec![0.0],
            vec![0.0],
            vec![1.0],
        )
        .into_iter()
        .find(|k| k.resamples())
        .unwrap();
        assert!(references(&speed, &reports, &labels, 2).is_empty());
    }

    #[test]
    fn no_sweep_writes_nothing() {
        let mut o = String::new();
        let mut failed = Vec::new();
        section(&mut o, &[], Path::new("/nonexistent"), &mut failed);
        assert!(o.is_empty() && failed.is_empty(), "{o}");
    }

    /// A cut query's evaluation (`--jumps`) gets a table of the frames each
    /// method needs to relocalise: median / worst, and the jumps it lost.
    #[test]
    fn the_frames_to_relocalise_are_tabled_for_the_levels_that_have_them() {
        use spl_eval::relocalisation::{Jumps, Relocalisation};
        let sw = super::super::fixtures::sweep(&[]);
        let mut cut = report(&[("SPL", 20), ("ABLE", 10)]);
        cut.evaluation.settings.jumps = Some(Jumps::new(vec![5, 12], 10, 20).unwrap());
        cut.evaluation.methods[0].relocalisation = Some(Relocalisation {
            frames: vec![Some(3), None, Some(7)],
            median: Some(5.0),
            worst: Some(7),
            lost: 1,
            short: 1,
        });
        let reports = vec![(1.0, Some(report(&[("SPL", 20)]))), (4.0, Some(cut))];
        let labels = vec!["SPL".to_string(), "ABLE".to_string()];
        let mut o = String::new();
        relocalisation(&mut o, &sw, &reports, &labels);
        assert!(o.contains("first of 10 consecutive correct matches"), "{o}");
        assert!(o.contains("| Method | noise = 4 |"), "{o}");
        assert!(o.contains("| SPL | 5 / 7 (1 lost) |"), "{o}");
        assert!(
            o.contains("Pieces shorter than 10 frames cannot show 10 consecutive matches and are left out of the counts (noise = 4: 1)."),
            "{o}"
        );
        assert!(o.contains("| ABLE | – |"), "{o}");
        let mut none = String::new();
        relocalisation(&mut none, &sw, &reports[..1], &labels);
        assert!(none.is_empty(), "{none}");
    }
}
