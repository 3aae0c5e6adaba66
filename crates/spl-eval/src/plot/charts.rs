//! The figures' contents: PR curves (all methods, and per group), AUC
//! against tolerance, the AUC summary dot plot, and the points figures
//! (AUC against TW, a perturbation's level, latency); their captions (one
//! line on the image) and provenance (the sidecar).

use super::dots::{DotChart, DotRow};
use super::layout::LegendAt;
use super::line::{LineChart, Series};
use super::style::{FigureSize, Group};
use crate::error::{Error, Result};
use crate::io::Point;
use crate::report::{Experiment, InputFile, Provenance, Report};
use crate::Tolerance;

/// A figure's text beyond its title and legend: the caption on the image
/// and the provenance beside it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Captions {
    pub caption: Vec<String>,
    pub provenance: Vec<String>,
}

/// The text of a figure drawn from a points CSV (`spl-eval plot-tw`,
/// `plot-latency`, `plot-sweep`): `captions` on the image; the CSV's path
/// and SHA-256 and this library's version and commit in the provenance.
pub fn points_caption(points: &std::path::Path, captions: &[String]) -> Result<Captions> {
    let input = InputFile::hash("", "points", points)?;
    let mut provenance = captions.to_vec();
    provenance.push(format!("points: {} sha256:{}", input.path, input.sha256));
    provenance.push(format!(
        "spl-eval {} ({})",
        env!("CARGO_PKG_VERSION"),
        Provenance::new(vec![], vec![], Experiment::default()).git_commit
    ));
    Ok(Captions {
        caption: captions.to_vec(),
        provenance,
    })
}

/// Every line of an evaluation's provenance: convention, experiment,
/// ground truth, queries, each input with its SHA-256, the tool.
pub fn provenance(report: &Report) -> Vec<String> {
    let ev = &report.evaluation;
    let mut v = vec![
        format!("convention {}", ev.convention),
        format!("experiment: {}", report.experiment_line()),
        format!("ground truth: {}", report.ground_truth_line()),
        format!("queries: {}", ev.queries.summary()),
    ];
    for i in &report.provenance.inputs {
        v.push(format!(
            "input: {} {} {} sha256:{}",
            i.method, i.role, i.path, i.sha256
        ));
    }
    v.push(report.provenance.tool_line());
    v
}

/// Caption lines naming the convention, the experiment, the queries and
/// the inputs (short hashes): the strip's caption.
pub fn caption(report: &Report) -> Vec<String> {
    let ev = &report.evaluation;
    let mut v = vec![
        format!(
            "convention {} | {}",
            ev.convention,
            report.experiment_line()
        ),
        format!("ground truth: {}", report.ground_truth_line()),
        format!("queries: {}", shorten(&ev.queries.summary(), 150)),
    ];
    let inputs: Vec<String> = report
        .provenance
        .inputs
        .iter()
        .map(|i| {
            format!(
                "{} {} sha256:{}",
                i.method,
                i.role,
                &i.sha256[..12.min(i.sha256.len())]
            )
        })
        .collect();
    for chunk in inputs.chunks(3) {
        v.push(format!("inputs: {}", chunk.join("; ")));
    }
    v.push(report.provenance.tool_line());
    v
}

/// The one caption line of an evaluation's figures: data (dataset,
/// traversals, queries), tolerance, TW, weights; the rest is in the
/// sidecar.
pub fn short_caption(report: &Report) -> Vec<String> {
    short_caption_at(report, true)
}

/// [`short_caption`], naming the evaluation's tolerance or not (a figure
/// of several tolerances names its own).
fn short_caption_at(report: &Report, tolerance: bool) -> Vec<String> {
    let ev = &report.evaluation;
    let e = &report.provenance.experiment;
    let mut parts = Vec::new();
    let queries = format!(
        "{} of {} queries",
        ev.queries.indices.len(),
        ev.queries.n_query
    );
    let data = match (&e.dataset, &e.reference, &e.query) {
        (Some(d), Some(r), Some(q)) => format!("{d} {r} → {q}, "),
        (None, Some(r), Some(q)) => format!("{r} → {q}, "),
        (Some(d), _, _) => format!("{d}, "),
        _ => String::new(),
    };
    parts.push(format!("{data}{queries}"));
    // Second, so that a narrow figure cuts the settings rather than the
    // weights' name and whether they are the paper's; their sha256 is in the
    // provenance file beside the figure.
    if let Some(w) = &e.weights {
        parts.push(format!("weights {}", without_digest(w)));
    }
    if tolerance {
        parts.push(format!(
            "tolerance {} ({})",
            ev.ground_truth.tolerance, ev.ground_truth.kind
        ));
    } else {
        parts.push(format!("{} ground truth", ev.ground_truth.kind));
    }
    if let Some(t) = e.tw {
        parts.push(format!("TW {t}"));
    }
    vec![parts.join("; ")]
}

/// `w` without a parenthesised `(sha256 …)` part.
fn without_digest(w: &str) -> String {
    match w.find(" (sha256 ") {
        Some(i) => match w[i..].find(')') {
            Some(j) => format!("{}{}", &w[..i], &w[i + j + 1..]),
            None => w[..i].to_string(),
        },
        None => w.to_string(),
    }
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.into()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// A figure's title: what it shows (the data is in its caption).
fn title_of(_report: &Report, what: &str) -> String {
    what.to_string()
}

fn pr_series(report: &Report, group: Option<Group>) -> Vec<Series> {
    report
        .evaluation
        .methods
        .iter()
        .map(|m| {
            Series::new(
                &m.label,
                format!("{} (AUC {:.3})", m.label, m.auc),
                m.pr.points
                    .iter()
                    .map(|p| (p.recall, p.precision))
                    .collect(),
            )
        })
        .filter(|s| group.is_none_or(|g| s.group == g))
        .collect()
}

fn pr(report: &Report, what: &str, series: Vec<Series>, size: FigureSize) -> LineChart {
    let legend = match size {
        FigureSize::Column { .. } => LegendAt::Below,
        FigureSize::Wide { .. } => LegendAt::Right,
    };
    let ev = &report.evaluation;
    LineChart {
        title: title_of(report, &format!("{what}, ±{}", ev.ground_truth.tolerance)),
        caption: short_caption(report),
        provenance: provenance(report),
        x_label: "Recall".into(),
        y_label: "Precision".into(),
        x_range: (0.0, 1.0),
        y_range: (0.0, 1.04),
        log_x: false,
        markers: false,
        size,
        legend,
        series,
    }
    .marked(&[])
}

/// PR curves of every method at the ground truth's tolerance (both
/// columns wide).
pub fn pr_chart(report: &Report) -> LineChart {
    pr(
        report,
        "PR curves, every method",
        pr_series(report, None),
        FigureSize::Wide { height_cm: 9.5 },
    )
}

/// PR curves of each group of methods that the evaluation has (one column
/// wide each): SPL and its ablations with BL, the classical methods, and
/// those beyond the paper.
pub fn pr_group_charts(report: &Report) -> Vec<(Group, LineChart)> {
    Group::ALL
        .into_iter()
        .filter_map(|g| {
            let s = pr_series(report, Some(g));
            let rows = s.len() as f64;
            (!s.is_empty()).then(|| {
                let what = match g {
                    Group::Beyond => "PR, beyond the paper".to_string(),
                    _ => format!("PR, {} methods", g.short().to_lowercase()),
                };
                let size = FigureSize::Column {
                    height_cm: 8.0 + 0.3 * rows,
                };
                (g, pr(report, &what, s, size))
            })
        })
        .collect()
}

/// AUC against localisation tolerance (the paper's sweep, 1…50 frames).
pub fn auc_vs_tolerance_chart(report: &Report) -> LineChart {
    let ev = &report.evaluation;
    let xs: Vec<f64> = ev
        .methods
        .iter()
        .flat_map(|m| m.sweep.iter().map(|p| p.tolerance.value()))
        .collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    LineChart {
        title: title_of(report, "AUC against localisation tolerance"),
        caption: short_caption_at(report, false),
        provenance: provenance(report),
        x_label: format!("Tolerance ({})", ev.ground_truth.tolerance.unit()),
        y_label: "AUC".into(),
        x_range: (lo, hi),
        y_range: (0.0, 1.04),
        log_x: false,
        markers: false,
        size: FigureSize::Wide { height_cm: 9.5 },
        legend: LegendAt::Right,
        series: ev
            .methods
            .iter()
            .map(|m| {
                Series::new(
                    &m.label,
                    m.label.clone(),
                    m.sweep
                        .iter()
                        .map(|p| (p.tolerance.value(), p.auc))
                        .collect(),
                )
            })
            .collect(),
    }
    .marked(&[])
}

/// The tolerances of the summary dot plot: ±2 and ±10 in the ground
/// truth's unit.
pub const SUMMARY_TOLERANCES: [f64; 2] = [2.0, 10.0];

/// Every method's AUC at ±2 and ±10 (frames, or metres for a ground truth
/// by position) as a dot plot grouped like the paper's Table III.
pub fn auc_summary_chart(report: &Report) -> DotChart {
    let ev = &report.evaluation;
    let unit = ev.ground_truth.tolerance.unit();
    let value = |t: &Tolerance| t.value();
    let rows = ev
        .methods
        .iter()
        .map(|m| DotRow {
            method: m.label.clone(),
            group: Group::of_label(&m.label),
            values: SUMMARY_TOLERANCES
                .iter()
                .map(|&t| {
                    m.table
                        .iter()
                        .chain(&m.sweep)
                        .find(|p| value(&p.tolerance) == t && p.tolerance.unit() == unit)
                        .map(|p| p.auc)
                        .filter(|v| v.is_finite())
                })
                .collect(),
        })
        .collect();
    DotChart {
        title: title_of(report, "AUC of every method"),
        caption: short_caption_at(report, false),
        provenance: provenance(report),
        x_label: "AUC".into(),
        columns: SUMMARY_TOLERANCES
            .iter()
            .map(|t| format!("±{t} {unit}"))
            .collect(),
        rows,
    }
}

fn point_series(points: &[Point]) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    for p in points {
        match out.iter_mut().find(|s| s.method == p.method) {
            Some(s) => s.points.push((p.x, p.auc)),
            None => out.push(Series::new(&p.method, p.method.clone(), vec![(p.x, p.auc)])),
        }
    }
    for s in &mut out {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    out
}

fn x_extent(points: &[Point], log: bool) -> (f64, f64) {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.x), b.max(p.x))
        });
    if log {
        (lo / 1.5, hi * 1.5)
    } else if hi > lo {
        let pad = (hi - lo) * 0.03;
        (lo - pad, hi + pad)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

/// The size of a points figure: one column for up to 6 methods, else both.
fn points_size(points: &[Point]) -> FigureSize {
    let mut methods: Vec<&str> = points.iter().map(|p| p.method.as_str()).collect();
    methods.sort_unstable();
    methods.dedup();
    if methods.len() <= 6 {
        FigureSize::Column { height_cm: 8.0 }
    } else {
        FigureSize::Wide { height_cm: 9.5 }
    }
}

fn points_chart(points: &[Point], title: &str, x_label: &str, text: Captions) -> LineChart {
    LineChart {
        title: title.into(),
        caption: text.caption,
        provenance: text.provenance,
        x_label: x_label.into(),
        y_label: "AUC".into(),
        x_range: x_extent(points, false),
        y_range: (0.0, 1.04),
        log_x: false,
        markers: true,
        size: points_size(points),
        legend: match points_size(points) {
            FigureSize::Column { .. } => LegendAt::Below,
            FigureSize::Wide { .. } => LegendAt::Right,
        },
        series: point_series(points),
    }
}

/// AUC against TW (the paper's Fig. 3 style) from `(method, TW, AUC)` points.
pub fn auc_vs_tw_chart(points: &[Point], text: Captions) -> LineChart {
    points_chart(
        points,
        "AUC against temporal window (TW)",
        "TW (frames)",
        text,
    )
    .marked(&[])
}

/// AUC against the level of a query perturbation (position noise, drift,
/// speed ratio) from `(method, level, AUC)` points. The methods of
/// `references` (those the perturbation leaves alone by construction, as
/// position noise and drift leave the methods that read no positions) are
/// drawn as thin dashed reference lines.
pub fn auc_vs_level_chart(
    points: &[Point],
    title: &str,
    x_label: &str,
    text: Captions,
    references: &[String],
) -> LineChart {
    points_chart(points, title, x_label, text).marked(references)
}

/// The methods whose AUC is the same at every level (and that have at
/// least two): under a perturbation that leaves the descriptors alone,
/// those that read no positions.
pub fn constant_methods(points: &[Point]) -> Vec<String> {
    point_series(points)
        .into_iter()
        .filter(Series::is_constant)
        .map(|s| s.method)
        .collect()
}

/// AUC against deployment latency on a log axis (the paper's Fig. 1).
///
/// Errors: a latency ≤ 0 (no place on a log axis).
pub fn auc_vs_latency_chart(points: &[Point], text: Captions) -> Result<LineChart> {
    if let Some(p) = points.iter().find(|p| p.x <= 0.0) {
        return Err(Error::param(
            "latency_s",
            p.x,
            format!("{}: latency must be > 0 for the log axis", p.method),
        ));
    }
    let mut c = points_chart(
        points,
        "AUC against deployment latency",
        "Deployment latency (s, log scale)",
        text,
    );
    c.x_range = x_extent(points, true);
    c.log_x = true;
    Ok(c.marked(&[]))
}

#[cfg(test)]
mod caption_tests {
    #[test]
    fn the_caption_drops_the_weights_digest_and_keeps_the_rest() {
        let w = "offline-x (sha256 72a05901925b...), NOT the paper's weights";
        assert_eq!(
            super::without_digest(w),
            "offline-x, NOT the paper's weights"
        );
        assert_eq!(super::without_digest("mine"), "mine");
    }
}
