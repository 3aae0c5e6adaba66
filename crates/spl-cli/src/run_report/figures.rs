//! The figures section: each experiment's figures and method list, and the
//! AUC-against-latency figure.

use super::draw::{self, Chart, Failure, Figure};
use super::format::{copy_figure, method, Evaluated, Timed};
use crate::graph::MethodKind;
use crate::tools::Device;
use std::fmt::Write as _;
use std::path::Path;

/// An evaluation's figures (`spl-eval evaluate`'s PNGs) that the report
/// shows, with what each shows.
const FIGURES: [(&str, &str); 7] = [
    ("auc_summary.png", "AUC of every method at ±2 and ±10"),
    ("pr.png", "precision–recall, every method"),
    (
        "pr-learned.png",
        "precision–recall, SPL, its ablations and BL",
    ),
    (
        "pr-classical.png",
        "precision–recall, the classical methods",
    ),
    (
        "pr-beyond.png",
        "precision–recall, beyond the paper (fusion)",
    ),
    ("auc_vs_tolerance.png", "AUC against tolerance"),
    (
        "strip.png",
        "top-1 match of 10 evenly spaced queries (green correct, red wrong)",
    ),
];

/// `## Figures`, then per experiment its front-end, training, queries and
/// ground truth, the evaluation's figures (copied into `figures/`) and its
/// methods.
pub(super) fn experiments(o: &mut String, all: &[Evaluated], run_dir: &Path) {
    let _ = writeln!(o, "## Figures\n");
    for (e, r) in all {
        let _ = writeln!(o, "### {}\n", e.title);
        let _ = writeln!(
            o,
            "Front-end: {}. Training: {}.\n",
            e.front_end.line, e.training
        );
        if let Some(r) = r {
            let _ = writeln!(
                o,
                "Queries: {}. Ground truth: {}.\n",
                r.evaluation.queries.summary(),
                r.ground_truth_line()
            );
        } else {
            let _ = writeln!(
                o,
                "**Evaluation missing** ({}).\n",
                e.eval.path("metrics.json").display()
            );
        }
        for (f, cap) in FIGURES {
            if let Some(rel) = copy_figure(&e.eval.path(f), run_dir, &format!("{}-{f}", e.id)) {
                let _ = writeln!(o, "![{} — {cap}]({rel})\n", e.title);
            }
        }
        let side = "figures.provenance.txt";
        if let Some(rel) = copy_figure(&e.eval.path(side), run_dir, &format!("{}-{side}", e.id)) {
            let _ = writeln!(
                o,
                "Provenance of these figures (every input with its SHA-256, the tool): [{rel}]({rel})\n"
            );
        }
        let _ = writeln!(o, "Methods:\n");
        for m in &e.methods {
            let trained = match m.kind {
                MethodKind::Learned { .. } => training_outcome(&m.dir.join("run.json")),
                MethodKind::Classical(_) => String::new(),
            };
            let _ = writeln!(o, "- **{}**: {}{trained}", m.label, m.description);
        }
        let _ = writeln!(o);
    }
}

/// How far a learned model trained, from its localisation's `run.json`
/// (the checkpoint's epochs and last epoch): `"; 25 epochs, training top-1
/// 0.931 (loss 0.253)"`, then, where spl-train recorded it, the finished
/// network's top-1 on its own windows, with and without those in which the
/// position stands still; or what is missing.
fn training_outcome(run_json: &Path) -> String {
    let v: Option<serde_json::Value> = std::fs::read(run_json)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let ck = v.as_ref().map(|v| &v["checkpoint"]);
    let epochs = ck.and_then(|c| c["epochs_done"].as_u64());
    let last = ck.map(|c| &c["last_epoch"]);
    let top1 = last.and_then(|l| l["top1"].as_f64());
    let loss = last.and_then(|l| l["loss"].as_f64());
    let mut out = match (epochs, top1, loss) {
        (Some(e), Some(t), Some(l)) => {
            format!("; {e} epochs, training top-1 {t:.3} (loss {l:.3}) at the last")
        }
        _ => return format!("; training outcome not recorded in {}", run_json.display()),
    };
    let fit = ck.map(|c| &c["fit"]);
    if let Some(t) = fit.and_then(|f| f["top1"].as_f64()) {
        out.push_str(&format!("; top-1 {t:.3} on its own windows once trained"));
        let still = fit.and_then(|f| f["still_windows"].as_u64());
        let moving = fit.and_then(|f| f["top1_moving"].as_f64());
        if let (Some(s @ 1..), Some(m)) = (still, moving) {
            out.push_str(&format!(
                ", {m:.3} without the {s} in which the position stands still"
            ));
        }
    }
    out
}

/// The points of the latency figure, `method,latency_s,auc` lines: the CPU
/// seconds of each Table VI timing that goes with an experiment, beside the
/// same methods' AUC in that experiment.
fn latency_points(all: &[Evaluated], timings: &[Timed]) -> Vec<String> {
    let mut points = Vec::new();
    for (run, v) in timings {
        let Some((id, labels)) = &run.experiment else {
            continue;
        };
        let Some((_, r)) = all.iter().find(|(e, _)| &e.id == id) else {
            continue;
        };
        for row in &v.rows {
            if row.device != Device::Cpu {
                continue;
            }
            let Some((_, label)) = labels.iter().find(|(m, _)| row.method == *m) else {
                continue;
            };
            if let (Some(m), Some(sec)) = (method(r, label), row.seconds) {
                points.push(format!("{label},{sec},{}", m.auc));
            }
        }
    }
    points
}

/// AUC against deployment latency (the paper's Fig. 1), `figures/latency/`;
/// nothing when Table VI has no Nordland CPU row. A figure that cannot be
/// drawn is said so and added to `failed`.
pub(super) fn latency(
    o: &mut String,
    tolerance: usize,
    all: &[Evaluated],
    timings: &[Timed],
    run_dir: &Path,
    failed: &mut Vec<Failure>,
) {
    let points = latency_points(all, timings);
    if points.is_empty() {
        return;
    }
    let f = Figure {
        chart: Chart::Latency,
        csv: run_dir.join("figures/latency.csv"),
        points: format!("method,latency_s,auc\n{}\n", points.join("\n")),
        caption: vec![format!("Nordland 64×32 summer→winter, 3,576 frames, AUC at ±{tolerance} frames; pixel descriptors (no CNN); CPU, this machine")],
        out: run_dir.join("figures/latency"),
        stem: "auc_vs_latency",
    };
    let png = "figures/latency/auc_vs_latency.png";
    let _ = writeln!(
        o,
        "### AUC against deployment latency (paper Fig. 1 shape)\n"
    );
    match draw::draw_or_record(&f, png, failed) {
        Ok(()) => {
            let _ = writeln!(o, "![latency]({png})\n");
        }
        Err(reason) => {
            let _ = writeln!(
                o,
                "Figure {png} not drawn: {reason}; points in `figures/latency.csv`.\n"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_report::fixtures;
    use serde_json::json;

    /// The Nordland timing (its SPL row at `spl_seconds`) and a synthetic
    /// one, which goes with no experiment.
    fn timings(spl_seconds: f64) -> Vec<Timed> {
        let cache = crate::stage::StageCache::new("/nonexistent".into(), "/nonexistent".into());
        let run = |name: &str, experiment| crate::plan::TimingRun {
            stage: cache.stage(name, json!({})),
            experiment,
        };
        let labels = vec![(crate::timing::TimedMethod::Spl, "SPL".to_string())];
        vec![
            (
                run(
                    "timing-nordland-3576",
                    Some(("nordland-summer-winter".into(), labels)),
                ),
                serde_json::from_value(json!({ "rows": [{ "method": "SPL", "frames": 3576, "device": "cpu", "seconds": spl_seconds }]})).unwrap(),
            ),
            (
                run("timing-synthetic-35768", None),
                serde_json::from_value(json!({ "rows": [{ "method": "SPL", "frames": 35768, "device": "cpu", "seconds": 60.0 }]})).unwrap(),
            ),
        ]
    }

    /// A learned model's line says how far it trained, from the checkpoint
    /// its localisation records; a missing record is said, not guessed.
    #[test]
    fn a_learned_model_says_how_far_it_trained() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run.json");
        let v = json!({ "checkpoint": { "epochs_done": 25,
            "last_epoch": { "epoch": 25, "loss": 0.2533, "top1": 0.93131, "lr": 0.003 } } });
        std::fs::write(&run, v.to_string()).unwrap();
        assert_eq!(
            training_outcome(&run),
            "; 25 epochs, training top-1 0.931 (loss 0.253) at the last"
        );
        std::fs::write(&run, json!({ "checkpoint": {} }).to_string()).unwrap();
        let v = json!({ "checkpoint": { "epochs_done": 25,
            "last_epoch": { "epoch": 25, "loss": 0.2533, "top1": 0.93131, "lr": 0.003 },
            "fit": { "windows": 3567, "top1": 0.94953, "still_windows": 247, "top1_moving": 0.99458 } } });
        std::fs::write(&run, v.to_string()).unwrap();
        assert_eq!(
            training_outcome(&run),
            "; 25 epochs, training top-1 0.931 (loss 0.253) at the last; top-1 0.950 on its own \
             windows once trained, 0.995 without the 247 in which the position stands still"
        );
        // a route on which the position never stands still says only the top-1
        let v = json!({ "checkpoint": { "epochs_done": 50,
            "last_epoch": { "epoch": 50, "loss": 0.598, "top1": 0.984, "lr": 0.001 },
            "fit": { "windows": 191, "top1": 0.974, "still_windows": 0, "top1_moving": 0.974 } } });
        std::fs::write(&run, v.to_string()).unwrap();
        assert!(
            training_outcome(&run).ends_with("; top-1 0.974 on its own windows once trained"),
            "{}",
            training_outcome(&run)
        );
        std::fs::write(&run, json!({ "checkpoint": {} }).to_string()).unwrap();
        assert!(training_outcome(&run).contains("not recorded"));
        assert!(training_outcome(&tmp.path().join("absent.json")).contains("not recorded"));
    }

    fn nordland() -> Vec<Evaluated> {
        vec![(
            fixtures::experiment(
                "nordland-summer-winter",
                crate::plan::PaperDataset::Nordland,
                None,
            ),
            Some(fixtures::report(&["SPL"])),
        )]
    }

    #[test]
    fn a_latency_figure_that_cannot_be_drawn_is_reported_and_recorded() {
        let tmp = tempfile::tempdir().unwrap();
        let mut o = String::new();
        let mut failed = Vec::new();
        // A latency of 0 s has no place on the log axis.
        latency(
            &mut o,
            2,
            &nordland(),
            &timings(0.0),
            tmp.path(),
            &mut failed,
        );
        assert_eq!(failed.len(), 1, "{o}");
        assert_eq!(failed[0].figure, "figures/latency/auc_vs_latency.png");
        assert!(
            o.contains("Figure figures/latency/auc_vs_latency.png not drawn: "),
            "{o}"
        );
        assert!(!o.contains("![latency]"), "{o}");
        // The points are kept.
        let csv = std::fs::read_to_string(tmp.path().join("figures/latency.csv")).unwrap();
        assert_eq!(csv, "method,latency_s,auc\nSPL,0,1\n");
    }

    #[test]
    fn no_nordland_cpu_timing_draws_no_latency_figure() {
        let mut o = String::new();
        let mut failed = Vec::new();
        let mut no_rows = timings(1.0);
        no_rows[0].1 = serde_json::from_value(json!({ "rows": [] })).unwrap();
        latency(
            &mut o,
            2,
            &nordland(),
            &no_rows,
            Path::new("/nonexistent"),
            &mut failed,
        );
        assert!(o.is_empty() && failed.is_empty(), "{o}");
    }

    /// The issue-34 check on every figure of a fixture report with the
    /// report's methods: the evaluation's (PR curves of all methods and of
    /// each group, AUC against tolerance, the AUC summary) and the ones the
    /// report draws from points (latency, TW), as drawn on both backends.
    #[test]
    fn every_figure_of_a_fixture_report_passes_the_layout_check() {
        use spl_eval::plot;
        if plot::find_font(None).is_err() {
            eprintln!("no font on this machine: drawing not tested");
            return;
        }
        plot::load_font(None).unwrap();
        let labels = &fixtures::REPORT_METHODS[..];
        let r = fixtures::report_at_level(labels, 1);
        let mut figs: Vec<(String, plot::Figure)> = vec![
            ("pr".into(), plot::pr_chart(&r).into()),
            (
                "auc_vs_tolerance".into(),
                plot::auc_vs_tolerance_chart(&r).into(),
            ),
            ("auc_summary".into(), plot::auc_summary_chart(&r).into()),
        ];
        for (g, c) in plot::pr_group_charts(&r) {
            figs.push((format!("pr-{}", g.key()), c.into()));
        }
        let tmp = tempfile::tempdir().unwrap();
        let latency: String = labels
            .iter()
            .enumerate()
            .map(|(k, m)| format!("{m},{},{}\n", 0.3 + 2.0 * k as f64, 0.9 - 0.02 * k as f64))
            .collect();
        let tw: String = ["SPL", "BL-DeepSeqSLAM"]
            .iter()
            .flat_map(|m| [4, 10, 20].map(|t| format!("{m},{t},{}\n", t as f64 / 25.0)))
            .collect();
        for (chart, x, points, stem) in [
            (Chart::Latency, "latency_s", latency, "auc_vs_latency"),
            (Chart::Tw, "tw", tw, "auc_vs_tw"),
        ] {
            let f = Figure {
                chart,
                csv: tmp.path().join(format!("{stem}.csv")),
                points: format!("method,{x},auc\n{points}"),
                caption: vec!["Nordland 64×32 summer→winter, 3,576 frames, AUC at ±2 frames; pixel descriptors (no CNN); CPU, this machine".into()],
                out: tmp.path().join(stem),
                stem,
            };
            draw::draw(&f).unwrap();
            figs.push((stem.into(), draw::chart(&f).unwrap()));
        }
        assert_eq!(figs.len(), 8);
        for (name, fig) in &figs {
            let (_, drawn) = plot::render_drawn(fig, Path::new(name)).unwrap();
            for d in &drawn {
                d.check().unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
    }

    #[test]
    fn a_drawn_latency_figure_is_linked() {
        if spl_eval::plot::find_font(None).is_err() {
            eprintln!("no font on this machine: drawing not tested");
            return;
        }
        let tmp = tempfile::tempdir().unwrap();
        let mut o = String::new();
        let mut failed = Vec::new();
        latency(
            &mut o,
            2,
            &nordland(),
            &timings(5.0),
            tmp.path(),
            &mut failed,
        );
        assert!(failed.is_empty(), "{failed:?}");
        assert!(
            o.ends_with("![latency](figures/latency/auc_vs_latency.png)\n\n"),
            "{o}"
        );
        assert!(tmp
            .path()
            .join("figures/latency/auc_vs_latency.png")
            .is_file());
    }
}
