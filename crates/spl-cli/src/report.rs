//! `REPORT.md`: the paper-shaped tables with the paper's numbers beside
//! ours, the ablations, Table VI, the figures and every skipped experiment.

use crate::plan::{Experiment, Plan, Settings};
use crate::stage::Workspace;
use anyhow::{Context, Result};
use serde_json::Value;
use spl_eval::paper::{self, Metric};
use spl_eval::{MethodResult, Report, Tolerance};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Run-level facts for the header.
pub struct RunInfo {
    /// The command line.
    pub command: String,
    /// Run name.
    pub run: String,
    /// UTC date.
    pub date: String,
    /// Seconds this invocation took.
    pub wall_s: f64,
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// A fraction as a percentage with one decimal, `–` when not finite.
pub(crate) fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", v * 100.0)
    } else {
        "–".into()
    }
}

fn paper_num(v: f64) -> String {
    let s = format!("{:.2}", v);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn is_ablation(label: &str) -> bool {
    label.contains("only")
}

fn at(m: &MethodResult, tol: usize) -> Option<&spl_eval::SweepPoint> {
    at_tolerance(m, Tolerance::Frames(tol))
}

fn at_tolerance(m: &MethodResult, tol: Tolerance) -> Option<&spl_eval::SweepPoint> {
    m.table
        .iter()
        .chain(m.sweep.iter())
        .find(|p| p.tolerance == tol)
}

/// AUC of the method `label` at ±`tol` frames in an evaluation, when it was
/// evaluated and is finite.
pub(crate) fn auc_at(r: &Report, label: &str, tol: usize) -> Option<f64> {
    let m = r.evaluation.methods.iter().find(|m| m.label == label)?;
    at(m, tol).map(|p| p.auc).filter(|v| v.is_finite())
}

fn lookup(e: &Experiment, table: &str, label: &str, metric: Metric, tol: usize) -> Option<f64> {
    lookup_at(e, table, label, metric, Tolerance::Frames(tol))
}

fn lookup_at(
    e: &Experiment,
    table: &str,
    label: &str,
    metric: Metric,
    tol: Tolerance,
) -> Option<f64> {
    if is_ablation(label) {
        return None;
    }
    paper::lookup(
        table,
        &e.dataset,
        &e.reference,
        &e.query,
        label,
        metric,
        tol,
        Some(10),
    )
    .map(|v| v.value)
}

/// Loads the evaluation of each experiment.
fn reports(plan: &Plan) -> Vec<(Experiment, Option<Report>)> {
    plan.experiments
        .iter()
        .map(|e| {
            let r = Report::read_json(&e.eval.path("metrics.json")).ok();
            (e.clone(), r)
        })
        .collect()
}

/// Labels of the main tables: every method but the positions-only ablation
/// (SPL on descriptors only stands beside the paper's protocol, issue 7).
fn labels(rs: &[(Experiment, Option<Report>)]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for (_, r) in rs {
        if let Some(r) = r {
            for m in &r.evaluation.methods {
                if !m.label.contains("positions-only") && !v.contains(&m.label) {
                    v.push(m.label.clone());
                }
            }
        }
    }
    v
}

fn method<'a>(r: &'a Option<Report>, label: &str) -> Option<&'a MethodResult> {
    r.as_ref()?
        .evaluation
        .methods
        .iter()
        .find(|m| m.label == label)
}

/// Copies a stage's figure into the run's figures folder; returns its
/// path relative to the run folder.
fn copy_figure(src: &Path, run_dir: &Path, name: &str) -> Option<String> {
    if !src.is_file() {
        return None;
    }
    let rel = format!("figures/{name}");
    let dst = run_dir.join(&rel);
    std::fs::create_dir_all(dst.parent()?).ok()?;
    std::fs::copy(src, &dst).ok()?;
    Some(rel)
}

/// Writes `run_dir/REPORT.md` (and the figures beside it).
pub fn write(
    ws: &Workspace,
    s: &Settings,
    plan: &Plan,
    run_dir: &Path,
    info: &RunInfo,
) -> Result<PathBuf> {
    let rs = reports(plan);
    let mut o = String::new();
    let _ = writeln!(o, "# Sequential Place Learning — reproduction report\n");
    let _ = writeln!(
        o,
        "Run `{}`, {} · `{}` · {} ({} logical cores) · git {} · this invocation took {:.1} min (stages reused from the cache count 0).\n",
        info.run,
        info.date,
        info.command,
        cpu_model(),
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        git_commit(),
        info.wall_s / 60.0
    );
    if plan.weights.id.is_empty() {
        let _ = writeln!(
            o,
            "**Weights**: none used (no CNN experiment in this run).\n"
        );
    } else {
        let mut netvlad: Vec<&str> = Vec::new();
        for e in &plan.experiments {
            let name = dataset_name(&e.dataset);
            if e.front_end.starts_with("VGG16-NetVLAD") && !netvlad.contains(&name) {
                netvlad.push(name);
            }
        }
        let _ = writeln!(
            o,
            "**Weights** (every {} number): {} — {}{}\n",
            if netvlad.len() > 1 {
                format!("NetVLAD-front-end ({})", netvlad.join(", "))
            } else {
                netvlad
                    .first()
                    .copied()
                    .unwrap_or("Gardens Point")
                    .to_string()
            },
            plan.weights.line(),
            plan.weights.description,
            if plan.weights.paper {
                ""
            } else {
                " **These are not the paper's weights** (NetVLAD + WPCA trained on Pittsburgh 30k), so the front-end is weaker and every number below differs from the paper's for that reason first."
            }
        );
    }
    let _ = writeln!(o, "**Data**:\n");
    for d in &plan.data {
        let _ = writeln!(o, "- {d}");
    }
    let _ = writeln!(
        o,
        "\n**Settings**: TW {} for SPL/BL and the sequence length of SeqSLAM (ds), HMM and ABLE (Delta Descriptors: L 16, its default); single-tolerance metrics (Tables IV, V) at ±{} frames; Table III at ±2/10/50 frames; evaluation exactly as SPEC §5 (single best match per query, every distinct score a threshold, recall over queries with a true match); every method of an experiment is evaluated on the same query set (the queries every method can match, listed per experiment below); {} parallel jobs × {} threads; device `{}`.\n",
        s.tw, s.tolerance, s.jobs, s.threads_per_job, s.device
    );

    // ---------------------------------------------------------------- Table III
    let t3: Vec<&(Experiment, Option<Report>)> = rs
        .iter()
        .filter(|(e, _)| {
            e.id == "gp-dl-nr"
                || e.id == "gp-dr-dl"
                || e.dataset == "nordland"
                || e.dataset == "oxford_robotcar"
        })
        .collect();
    if !t3.is_empty() {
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
        for l in labels(&rs) {
            let _ = write!(o, "| {l} |");
            for (e, r) in &t3 {
                let cell = match method(r, &l) {
                    Some(m) => {
                        let ours: Vec<String> = [2, 10, 50]
                            .iter()
                            .map(|&t| at(m, t).map(|p| pct(p.auc)).unwrap_or("–".into()))
                            .collect();
                        let pap: Vec<Option<String>> = [2, 10, 50]
                            .iter()
                            .map(|&t| lookup(e, "III", &l, Metric::AucPercent, t).map(paper_num))
                            .collect();
                        if pap.iter().all(|p| p.is_none()) {
                            ours.join(" / ")
                        } else {
                            format!(
                                "{} ({})",
                                ours.join(" / "),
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
            paper::table_note("III"),
            if t3.iter().any(|(e, _)| e.dataset == "oxford_robotcar") {
                " Oxford RobotCar: our 1,000 reference frames are 2 m apart and each query is synchronised to them by position (the paper does not say which frames it used), and our images are the raw Bayer GBRG frames demosaiced bilinearly, not undistorted; see the Data section."
            } else {
                ""
            }
        );
    }

    // ---------------------------------------------------------------- Table IV
    let gp: Vec<&(Experiment, Option<Report>)> = rs
        .iter()
        .filter(|(e, _)| e.dataset == "gardens_point")
        .collect();
    if !gp.is_empty() {
        let _ = writeln!(
            o,
            "## Table IV: Gardens Point AUC at ±{} frames, same front-end for every method — ours (paper)\n",
            s.tolerance
        );
        let _ = write!(o, "| Method |");
        for (e, _) in &gp {
            let _ = write!(o, " {} |", e.title.trim_start_matches("Gardens Point "));
        }
        let _ = writeln!(o, "\n|---|{}", "---:|".repeat(gp.len()));
        for l in labels(&rs) {
            if !gp.iter().any(|(_, r)| method(r, &l).is_some()) {
                continue;
            }
            let _ = write!(o, "| {l} |");
            for (e, r) in &gp {
                let cell = match method(r, &l) {
                    Some(m) => {
                        let p = lookup(e, "IV", &l, Metric::AucPercent, s.tolerance)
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
            paper::table_note("IV")
        );
    }

    // ---------------------------------------------------------------- St Lucia
    st_lucia_section(s, &rs, &mut o);

    // The frame-tolerance tables below leave out the experiments judged by
    // position (St Lucia has its own section above).
    let all_rs = rs;
    let rs: Vec<(Experiment, Option<Report>)> = all_rs
        .iter()
        .filter(|(e, _)| e.metres.is_none())
        .cloned()
        .collect();

    // ---------------------------------------------------------------- Table V
    if !rs.is_empty() {
        let _ = writeln!(
            o,
            "## Table V: maximum recall % at 100 % precision, ±{} frames — ours (paper)\n",
            s.tolerance
        );
        let _ = write!(o, "| Method |");
        for (e, _) in &rs {
            let _ = write!(o, " {} |", e.title);
        }
        let _ = writeln!(o, "\n|---|{}", "---:|".repeat(rs.len()));
        for l in labels(&rs) {
            let _ = write!(o, "| {l} |");
            for (e, r) in &rs {
                let cell = match method(r, &l) {
                    Some(m) => {
                        let p =
                            lookup(e, "V", &l, Metric::RecallAt100PrecisionPercent, s.tolerance)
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
        let _ = writeln!(o, "\n{}.\n", paper::table_note("V"));
    }

    // ---------------------------------------------------------------- ablations
    if !rs.is_empty() {
        let _ = writeln!(
            o,
            "## Ablations: how much comes from vision, how much from positions\n\nAUC % at ±2 / 10 / 50 frames, and recall % at 100 % precision at ±{} frames. The paper's protocol gives the query the reference's positions (Gardens Point: the same synthetic positions for all three traversals), so *positions only* measures what the positions alone give.\n",
            s.tolerance
        );
        let _ = writeln!(o, "| Experiment | SPL | SPL-descriptors-only | SPL-positions-only | BL-DeepSeqSLAM | Pairwise |");
        let _ = writeln!(o, "|---|---|---|---|---|---|");
        for (e, r) in &rs {
            let _ = write!(o, "| {} |", e.title);
            for l in [
                "SPL",
                "SPL-descriptors-only",
                "SPL-positions-only",
                "BL-DeepSeqSLAM",
                "Pairwise",
            ] {
                let cell = match method(r, l) {
                    Some(m) => format!(
                        "{} · R@100P {}",
                        [2, 10, 50]
                            .iter()
                            .map(|&t| at(m, t).map(|p| pct(p.auc)).unwrap_or("–".into()))
                            .collect::<Vec<_>>()
                            .join(" / "),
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

    // ---------------------------------------------------------------- sweeps
    crate::sweep_report::write_section(ws, &plan.sweeps, run_dir, &mut o)?;

    // ---------------------------------------------------------------- Table VI
    let timing: Vec<Value> = plan
        .timing
        .iter()
        .filter_map(|st| {
            std::fs::read(st.path("timing.json"))
                .ok()
                .and_then(|b| serde_json::from_slice(&b).ok())
        })
        .collect();
    let _ = writeln!(
        o,
        "## Table VI: deployment time — ours (paper, i7-8700K 6 cores)\n"
    );
    if timing.is_empty() {
        let _ = writeln!(o, "Not run (`--skip-timing`, or Nordland was skipped).\n");
    } else {
        let _ = writeln!(o, "Each row ran alone (no other stage in parallel) with every core. Seconds of the method's own work as the tool reports it (model/image loading excluded), the whole process in brackets.\n");
        let _ = writeln!(o, "| Method | frames | device | ours (s) | paper |");
        let _ = writeln!(o, "|---|---:|---|---:|---:|");
        for t in &timing {
            for r in t["rows"].as_array().into_iter().flatten() {
                let m = r["method"].as_str().unwrap_or("?");
                let frames = r["frames"].as_u64().unwrap_or(0);
                let big = frames > 10_000;
                let paper = match (m, big) {
                    ("SPL", false) => "5.7 s",
                    ("SPL", true) => "1 min",
                    ("SeqSLAM", false) => "57 s",
                    ("SeqSLAM", true) => "70 min",
                    ("DD", false) => "33 s",
                    ("DD", true) => "51 min",
                    _ => "–",
                };
                let ours = match r["seconds"].as_f64() {
                    Some(v) => format!(
                        "{v:.2} ({:.1})",
                        r["process_wall_s"].as_f64().unwrap_or(f64::NAN)
                    ),
                    None => format!("unavailable: {}", r["unavailable"].as_str().unwrap_or("?")),
                };
                let _ = writeln!(
                    o,
                    "| {m} | {frames} | {} | {ours} | {paper} |",
                    r["device"].as_str().unwrap_or("?")
                );
            }
            let _ = writeln!(
                o,
                "\nData: {}; {} threads.\n",
                t["data"].as_str().unwrap_or("?"),
                t["threads"]
            );
        }
        let _ = writeln!(o, "The paper's 3,577 frames are Nordland at 0.1 fps from frame 1; ours are the mirror's 3,576 (frames 10, 20, …). SeqSLAM here is the pixel front-end (2,048-d), SPL and DD run on 2,048-d pixel descriptors; the paper's SPL and DD ran on 4,096-d NetVLAD descriptors.\n");
    }

    // ---------------------------------------------------------------- figures
    let _ = writeln!(o, "## Figures\n");
    let mut latency_pts = Vec::new();
    for (e, r) in &all_rs {
        let _ = writeln!(o, "### {}\n", e.title);
        let _ = writeln!(o, "Front-end: {}. Training: {}.\n", e.front_end, e.training);
        if let Some(r) = r {
            let _ = writeln!(
                o,
                "Queries: {}. Ground truth: {}.\n",
                r.evaluation.queries.describe(),
                r.ground_truth_line()
            );
        } else {
            let _ = writeln!(
                o,
                "**Evaluation missing** ({}).\n",
                e.eval.path("metrics.json").display()
            );
        }
        for (f, cap) in [
            ("pr.png", "precision–recall"),
            ("auc_vs_tolerance.png", "AUC against tolerance"),
            (
                "strip.png",
                "top-1 match of 10 evenly spaced queries (green correct, red wrong)",
            ),
        ] {
            if let Some(rel) = copy_figure(&e.eval.path(f), run_dir, &format!("{}-{f}", e.id)) {
                let _ = writeln!(o, "![{} — {cap}]({rel})\n", e.title);
            }
        }
        let _ = writeln!(o, "Methods:\n");
        for m in &e.methods {
            let _ = writeln!(o, "- **{}**: {}", m.label, m.description);
        }
        let _ = writeln!(o);
        if e.id == "nordland-summer-winter" {
            for t in &timing {
                for row in t["rows"].as_array().into_iter().flatten() {
                    if row["frames"].as_u64() != Some(3576) || row["device"] != "cpu" {
                        continue;
                    }
                    let label = match row["method"].as_str() {
                        Some("SPL") => "SPL",
                        Some("SeqSLAM") => "SeqSLAM-SAD-pixels",
                        Some("DD") => "DD",
                        _ => continue,
                    };
                    if let (Some(m), Some(sec)) = (method(r, label), row["seconds"].as_f64()) {
                        latency_pts.push(format!("{label},{sec},{}", m.auc));
                    }
                }
            }
        }
    }
    if !latency_pts.is_empty() {
        let csv = run_dir.join("figures/latency.csv");
        let text = format!("method,latency_s,auc\n{}\n", latency_pts.join("\n"));
        spl_core::write_atomic(&csv, |w| w.write_all(text.as_bytes()))?;
        let out = run_dir.join("figures/latency");
        if let Ok(tool) = ws.tool("spl-eval") {
            let st = std::process::Command::new(tool)
                .arg("plot-latency")
                .arg(&csv)
                .arg("--out")
                .arg(&out)
                .arg("--force")
                .args(["--caption", &format!("Nordland 64×32 summer→winter, 3,576 frames, AUC at ±{} frames; pixel descriptors (no CNN); CPU, this machine", s.tolerance)])
                .output();
            if let Ok(st) = st {
                if st.status.success() {
                    if let Ok(rd) = std::fs::read_dir(&out) {
                        for f in rd.flatten() {
                            if f.path().extension().is_some_and(|x| x == "png") {
                                let _ = writeln!(
                                    o,
                                    "### AUC against deployment latency (paper Fig. 1 shape)\n\n![latency](figures/latency/{})\n",
                                    f.file_name().to_string_lossy()
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    // ---------------------------------------------------------------- AUC vs TW
    if !plan.tw_points.is_empty() {
        let _ = writeln!(
            o,
            "### AUC against TW (paper Fig. 3 shape), Gardens Point D-L→N-R\n\nSPL and SPL on descriptors alone, trained on day_left at each TW ({} epochs, seed 0), localising night_right with the reference's positions (the paper's protocol). AUC % at ±2 / ±10 frames:\n",
            s.gp_epochs
        );
        let mut tws: Vec<usize> = plan.tw_points.iter().map(|p| p.1).collect();
        tws.sort_unstable();
        tws.dedup();
        let mut labels: Vec<&str> = Vec::new();
        for (l, _, _) in &plan.tw_points {
            if !labels.contains(&l.as_str()) {
                labels.push(l);
            }
        }
        let auc = |label: &str, tw: usize, tol: usize| -> Option<f64> {
            let st = &plan.tw_points.iter().find(|p| p.0 == label && p.1 == tw)?.2;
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
                    auc(l, tw, 2).map(pct).unwrap_or("–".into()),
                    auc(l, tw, 10).map(pct).unwrap_or("–".into())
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
            let path = run_dir.join(format!("figures/auc_vs_tw_tol{tol}.csv"));
            spl_core::write_atomic(&path, |w| w.write_all(csv.as_bytes()))?;
            let out = run_dir.join(format!("figures/auc_vs_tw_tol{tol}"));
            let drawn = ws.tool("spl-eval").ok().and_then(|tool| {
                std::process::Command::new(tool)
                    .arg("plot-tw")
                    .arg(&path)
                    .arg("--out")
                    .arg(&out)
                    .arg("--force")
                    .args([
                        "--caption",
                        &format!(
                            "Gardens Point D-L→N-R, AUC at ±{tol} frames; weights {}",
                            plan.weights.line()
                        ),
                    ])
                    .output()
                    .ok()
                    .filter(|r| r.status.success())
            });
            match drawn {
                Some(_) => {
                    let _ = writeln!(o, "![AUC against TW at ±{tol} frames](figures/auc_vs_tw_tol{tol}/auc_vs_tw.png)\n");
                }
                None => {
                    let _ = writeln!(o, "Figure at ±{tol} frames not drawn (spl-eval plot-tw failed); points in `figures/auc_vs_tw_tol{tol}.csv`.\n");
                }
            }
        }
    }

    // ---------------------------------------------------------------- skipped
    let _ = writeln!(o, "## Skipped (never silently)\n");
    for k in &plan.skipped {
        let _ = writeln!(o, "- **{}** — skipped: {}", k.what, k.why);
    }
    let _ = writeln!(o);

    // ---------------------------------------------------------------- why the gaps
    let _ = writeln!(o, "## Why our numbers differ from the paper's\n");
    if !plan.weights.paper && !plan.weights.id.is_empty() {
        let _ = writeln!(o, "- **Weights**: the offline default front-end (HED-fine-tuned VGG16 trunk, NetVLAD K=8 fitted on Gardens Point day_right, no whitening) is much weaker than Pittsburgh-30k NetVLAD + WPCA 4096 (SPEC §3 measured recall@1 0.62 / 0.23 / 0.41 on D-R→D-L / D-L→N-R / D-R→N-R for it); every descriptor-based number (Pairwise, DD, SeqSLAM-cosine, HMM, ABLE, OPR, SPL-descriptors-only) drops with it.");
    }
    let _ = writeln!(o, "- **Positions**: SPL and BL see the query's positions. On Gardens Point these are the reference's own synthetic positions (the paper's protocol), so SPL and BL can reach the paper's 100 % largely from positions — compare with *SPL-positions-only* above.");
    let _ = writeln!(o, "- **Nordland**: the mirror holds 64×32 grey frames, so the learned models and DD use pixel descriptors, not NetVLAD, and training was cut to fit the time budget: the experiment's training line gives the epochs (the paper trains ~200 epochs for ~200 frames and up to 3,000 for 35K frames, so our Nordland models are far from converged). And the query's positions are wrong: the per-second GPS logs of the two seasons do not line up with the synchronised frames (the Data section gives the measured disagreement), so SPL, BL and above all SPL-positions-only are fed positions that point tens of frames away from the query's place; with the reference's own positions as the query's (the Gardens Point protocol) the same positions-only model does better. The paper's code uses the same row-aligned logs.");
    if all_rs
        .iter()
        .any(|(e, _)| e.id.starts_with("nordland-full"))
    {
        let _ = writeln!(o, "- **Nordland full frames**: our summer→fall models were trained for {} epochs (`--large-epochs`); the paper trains up to 3,000 epochs on its larger Nordland sets. The learned models get the fall GPS log as the query's positions, which disagrees with summer's at the same frame as on winter (the Data section gives the measured disagreement).", s.large_epochs);
    }
    if all_rs.iter().any(|(e, _)| e.dataset == "oxford_robotcar") {
        let _ = writeln!(o, "- **Oxford RobotCar**: the paper does not say which 1,000 frames it used; ours are 2 m apart along the overcast run from its first frame, each query synchronised to them by position, and the images are the raw Bayer GBRG frames demosaiced bilinearly by spl-extract (`--bayer gbrg`) but not undistorted (the paper does not say how it prepared them).");
    }
    if all_rs.iter().any(|(e, _)| e.metres.is_some()) {
        let _ = writeln!(o, "- **St Lucia**: the learned models get the query traversal's own GPS as positions (the only positions a St Lucia query has) and are judged within 20 m of the query's GPS, so SPL and BL can localise largely from positions; compare *SPL-positions-only* in the St Lucia section.");
    }
    let _ = writeln!(o, "- **Evaluation conventions**: the paper does not state the tolerance of Tables IV and V; ours is ±{} frames. Our PR curves use every distinct score as a threshold and recall over queries with a true match (SPEC §5); other conventions give other numbers.\n", s.tolerance);

    // ---------------------------------------------------------------- stages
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
    let _ = writeln!(o, "\nStage folders: `{}/<stage>-<key>/` (key = hash of the tool binary, arguments, input contents and upstream keys); each holds the tool's outputs, its `run.json`/`metrics.json` and `log.txt`.", ws.cache.display());

    let path = run_dir.join("REPORT.md");
    spl_core::write_atomic(&path, |w| w.write_all(o.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// The dataset's name in the report.
fn dataset_name(key: &str) -> &str {
    match key {
        "gardens_point" => "Gardens Point",
        "nordland" => "Nordland",
        "oxford_robotcar" => "Oxford RobotCar",
        "st_lucia" => "St Lucia",
        other => other,
    }
}

/// The experiments judged by position (St Lucia): AUC % and recall % at 100 %
/// precision at their metre tolerance, one column per query traversal, the
/// paper's AUC beside ours.
fn st_lucia_section(s: &Settings, rs: &[(Experiment, Option<Report>)], o: &mut String) {
    let sl: Vec<&(Experiment, Option<Report>)> =
        rs.iter().filter(|(e, _)| e.metres.is_some()).collect();
    let Some((first, _)) = sl.first() else {
        return;
    };
    let m = first.metres.unwrap_or(f64::NAN);
    let tol = Tolerance::Metres(m);
    let _ = writeln!(
        o,
        "## St Lucia: AUC % at {m} m, TW {}, reference {} — ours (paper)\n",
        s.tw, first.reference
    );
    let mut labels: Vec<String> = Vec::new();
    for (_, r) in &sl {
        for x in r.iter().flat_map(|r| &r.evaluation.methods) {
            if !labels.contains(&x.label) {
                labels.push(x.label.clone());
            }
        }
    }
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
                    match lookup_at(e, "St Lucia", l, Metric::AucPercent, tol) {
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
        paper::table_note("St Lucia")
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
    use crate::stage::Workspace;
    use ndarray::Array2;
    use spl_eval::MethodInput;

    /// An evaluation of up to three methods on 10 reference and 10 query
    /// places 10 m apart: the first always right, the second one place
    /// (10 m) off, the third at least 30 m off.
    fn st_lucia_report(labels: &[&str]) -> Report {
        let pos =
            Array2::from_shape_fn((10, 2), |(i, c)| if c == 0 { 10.0 * i as f64 } else { 0.0 });
        let gt = spl_eval::GroundTruth::positions(
            pos.clone(),
            pos,
            20.0,
            spl_eval::Coordinates::PlanarMetres,
        )
        .unwrap();
        let methods: Vec<MethodInput> = labels
            .iter()
            .enumerate()
            .map(|(k, l)| {
                // Right; one place (10 m) back; three or more places on (≥ 30 m).
                let best = |q: usize| [q, q.saturating_sub(1), (q + 3) % 10][k];
                let s = Array2::from_shape_fn((10, 10), |(r, q)| {
                    if r == best(q) {
                        1.0 + q as f32
                    } else {
                        0.0
                    }
                });
                MethodInput::new(l, Some(spl_core::ScoreMatrix::new(s)), None).unwrap()
            })
            .collect();
        let settings = spl_eval::EvalSettings::paper(&gt);
        let evaluation =
            spl_eval::evaluate(&methods, &gt, &spl_eval::QuerySelection::All, &settings).unwrap();
        Report {
            provenance: spl_eval::Provenance::new(Vec::new(), Vec::new(), Default::default()),
            evaluation,
        }
    }

    #[test]
    fn st_lucia_section_shows_ours_at_twenty_metres_beside_the_papers() {
        let ws = Workspace::new("/nonexistent".into(), "/nonexistent/cache".into());
        let experiment = |q: &str, metres| Experiment {
            id: format!("st-lucia-{q}"),
            dataset: "st_lucia".into(),
            reference: "190809_0845".into(),
            query: q.into(),
            title: format!("St Lucia 190809_0845→{q}"),
            methods: Vec::new(),
            eval: ws.stage("eval", serde_json::json!({ "q": q })),
            front_end: "VGG16-NetVLAD".into(),
            training: String::new(),
            metres,
        };
        let s = crate::plan::Settings {
            weights: "w.json".into(),
            tw: 10,
            gp_epochs: 1,
            nordland_epochs: 1,
            nordland_batch: None,
            large_epochs: 1,
            tolerance: 2,
            jobs: 1,
            threads_per_job: 1,
            device: "cpu".into(),
            precision: "fp32".into(),
            full: false,
            gardens_point: false,
            nordland: false,
            oxford: false,
            st_lucia: true,
            timing: false,
            sweeps: false,
            tw_sweep: Vec::new(),
        };
        let rs = vec![
            (
                experiment("110909_1545", Some(20.0)),
                Some(st_lucia_report(&["SPL", "DD", "SPL-positions-only"])),
            ),
            // Judged by frames: not in the St Lucia section.
            (
                experiment("100909_1000", None),
                Some(st_lucia_report(&["SPL"])),
            ),
        ];
        let mut o = String::new();
        st_lucia_section(&s, &rs, &mut o);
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
        st_lucia_section(&s, &rs[1..], &mut none);
        assert!(none.is_empty(), "{none}");
    }
}
