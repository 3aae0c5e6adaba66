//! The query-perturbation sweeps' section of `REPORT.md`: a table per
//! sweep, the level at which SPL stops beating the best classical method,
//! and the figures.

use crate::report::auc_at;
use crate::stage::Workspace;
use crate::sweep::Sweep;

fn pct(v: Option<f64>) -> String {
    v.map(crate::report::pct).unwrap_or_else(|| "–".into())
}

/// The tolerances the sweeps report (issue 7: 2 and 10 frames).
pub const TOLERANCES: [usize; 2] = [2, 10];

/// Appends the sweeps' section to the report: a table per sweep, the level
/// at which SPL stops beating the best classical method, and the figures
/// (`figures/sweeps/…`, drawn by `spl-eval plot-sweep`).
pub fn write_section(
    ws: &Workspace,
    sweeps: &[Sweep],
    run_dir: &std::path::Path,
    o: &mut String,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    if sweeps.is_empty() {
        return Ok(());
    }
    let _ = writeln!(o, "## Positional input: noise, drift and speed changes\n");
    let _ = writeln!(o, "The paper's protocol gives the query the reference's own positions. Here the query's positions are perturbed before localisation (`spl-perturb`, seeded; the perturbation of each level is recorded in its stage's `perturbation.json`): Gaussian noise of σ per axis; random-walk drift whose every step adds an error of σ = rate × that step's length (odometry-like, growing with distance); and speed changes, which resample the query (frames skipped or repeated, descriptors and positions together; ground truth follows the original frame of each resampled query). Noise and drift leave the descriptors alone, so the classical methods (which read no positions) keep their unperturbed results and are drawn as reference lines; speed changes re-run them on each resampled query. `SPL-noise-aug` and `SPL-speed-aug` are SPL trained with the robustness options (off by default; they are not the paper's settings). AUC % at ±2 / ±10 frames; all methods of a level are evaluated on the same queries.\n");
    let fig_dir = run_dir.join("figures").join("sweeps");
    std::fs::create_dir_all(&fig_dir)?;
    for sw in sweeps {
        let reports: Vec<(f64, Option<spl_eval::Report>)> = sw
            .points
            .iter()
            .map(|(l, st)| {
                (
                    *l,
                    spl_eval::Report::read_json(&st.path("metrics.json")).ok(),
                )
            })
            .collect();
        let mut labels: Vec<String> = Vec::new();
        for (_, r) in &reports {
            for m in r.iter().flat_map(|r| r.evaluation.methods.iter()) {
                if !labels.contains(&m.label) {
                    labels.push(m.label.clone());
                }
            }
        }
        let _ = writeln!(o, "### {} — {}\n", sw.title, sw.kind.x_label);
        let _ = writeln!(o, "Levels: {}.\n", sw.kind.describe());
        if labels.is_empty() {
            let _ = writeln!(
                o,
                "**Evaluations missing** (no metrics.json under the sweep's stages).\n"
            );
            continue;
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
                        .map(|&t| pct(auc_at(r, label, t)))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    None => "missing".into(),
                };
                let _ = write!(o, " {cell} |");
            }
            let _ = writeln!(o);
        }
        let _ = writeln!(o);
        // Where SPL (and each robust variant) stops beating the best classical method.
        for learned in labels
            .iter()
            .filter(|l| l.starts_with("SPL") && !l.contains("only"))
        {
            for &t in &TOLERANCES {
                let mut verdict = None;
                for (level, r) in &reports {
                    let Some(r) = r else { continue };
                    let best = sw
                        .classical
                        .iter()
                        .filter_map(|c| auc_at(r, c, t).map(|v| (v, c)))
                        .max_by(|a, b| a.0.total_cmp(&b.0));
                    if let (Some(v), Some((b, c))) = (auc_at(r, learned, t), best) {
                        if v <= b {
                            verdict = Some(format!(
                                "from {} = {level} ({} {} ≤ {} {})",
                                sw.kind.key,
                                learned,
                                pct(Some(v)),
                                c,
                                pct(Some(b))
                            ));
                            break;
                        }
                    }
                }
                let _ = writeln!(
                    o,
                    "- **{learned}**, ±{t} frames: {}.",
                    verdict
                        .map(|v| format!("no longer beats the best classical method {v}"))
                        .unwrap_or_else(
                            || "beats the best classical method at every level swept".into()
                        )
                );
            }
        }
        let _ = writeln!(o);
        for &t in &TOLERANCES {
            let stem = format!("{}-{}-tol{t}", sw.id, sw.kind.key);
            let mut csv = format!("method,{},auc\n", sw.kind.key);
            for label in &labels {
                for (level, r) in &reports {
                    if let Some(v) = r.as_ref().and_then(|r| auc_at(r, label, t)) {
                        csv.push_str(&format!("{label},{level},{v}\n"));
                    }
                }
            }
            let path = fig_dir.join(format!("{stem}.csv"));
            spl_core::write_atomic(&path, |w| w.write_all(csv.as_bytes()))?;
            let Ok(tool) = ws.tool("spl-eval") else {
                continue;
            };
            let out = std::process::Command::new(tool)
                .arg("plot-sweep")
                .arg(&path)
                .args(["--x-column", sw.kind.key, "--x-label", &sw.kind.x_label])
                .args(["--title", &format!("{}: AUC at ±{t} frames", sw.title)])
                .args(["--stem", &stem, "--force", "--out"])
                .arg(&fig_dir)
                .args(["--caption", &format!("levels: {}", sw.kind.describe())])
                .output();
            match out {
                Ok(r) if r.status.success() => {
                    let _ = writeln!(
                        o,
                        "![{} — AUC at ±{t} frames against {}](figures/sweeps/{stem}.png)\n",
                        sw.title, sw.kind.key
                    );
                }
                Ok(r) => {
                    let _ = writeln!(
                        o,
                        "Figure {stem} not drawn: {}\n",
                        String::from_utf8_lossy(&r.stderr).trim()
                    );
                }
                Err(e) => {
                    let _ = writeln!(o, "Figure {stem} not drawn: {e}\n");
                }
            }
            let _ = writeln!(
                o,
                "Points: [figures/sweeps/{stem}.csv](figures/sweeps/{stem}.csv)\n"
            );
        }
    }
    Ok(())
}
