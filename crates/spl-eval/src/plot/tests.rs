//! Every figure of a fixture evaluation with the report's sixteen methods,
//! rendered and checked from where its parts were drawn.

use super::layout::{Drawn, Rect, Role, TextBox};
use super::*;
use crate::io::Point;
use crate::{EvalSettings, GroundTruth, MethodInput, QuerySelection, QueryToReference, Report};
use ndarray::Array2;

/// The methods of `make reproduce`'s largest report.
pub(crate) const METHODS: [&str; 16] = [
    "SPL",
    "BL-DeepSeqSLAM",
    "SPL-descriptors-only",
    "SPL-positions-only",
    "Pairwise",
    "SeqSLAM-cosine",
    "SeqSLAM-SAD-pixels",
    "DD",
    "HMM",
    "ABLE",
    "OPR",
    "ISM",
    "MCN",
    "VPR",
    "Fusion",
    "Fusion-descriptors-only",
];

/// An evaluation of `labels` on 200 aligned places, ±2 frames: method k
/// is right on the queries q with (q·7 + k·13) mod 100 ≥ 5·k (the first
/// four always right: their curves coincide), confidence growing with q.
fn fixture_report(labels: &[&str]) -> Report {
    let n = 200;
    let gt = GroundTruth::frames(n, n, 2, QueryToReference::Identity).unwrap();
    let inputs: Vec<MethodInput> = labels
        .iter()
        .enumerate()
        .map(|(k, label)| {
            let k = if k < 4 { 0 } else { k };
            let right = |q: usize| (q * 7 + k * 13) % 100 >= 5 * k;
            let best = |q: usize| if right(q) { q } else { (q + 50) % n };
            let s = Array2::from_shape_fn((n, n), |(r, q)| {
                if r == best(q) {
                    1.0 + ((q * 31 + k) % n) as f32
                } else {
                    0.0
                }
            });
            MethodInput::new(label, Some(spl_core::ScoreMatrix::new(s)), None).unwrap()
        })
        .collect();
    let settings = EvalSettings::paper(&gt);
    let evaluation = crate::evaluate(&inputs, &gt, &QuerySelection::All, &settings).unwrap();
    let mut provenance = crate::Provenance::new(Vec::new(), Vec::new(), Default::default());
    provenance.experiment.dataset = Some("gardens_point".into());
    provenance.experiment.reference = Some("day_left".into());
    provenance.experiment.query = Some("night_right".into());
    provenance.experiment.tw = Some(10);
    provenance.experiment.weights = Some(
        "offline-imagenet-vgg16-netvlad8-gp-dayright (sha256 1393ea963746…), NOT the paper's"
            .into(),
    );
    Report {
        provenance,
        evaluation,
    }
}

/// Sweep points as the report writes them: the learned models fall with
/// the level, the classical methods keep their unperturbed AUC.
fn sweep_points(with_aug: bool) -> Vec<Point> {
    let mut methods: Vec<&str> = METHODS.to_vec();
    if with_aug {
        methods.splice(4..4, ["SPL-noise-aug", "SPL-speed-aug"]);
    }
    let mut out = Vec::new();
    for (k, m) in methods.iter().enumerate() {
        for (i, level) in [0.0, 1.0, 2.0, 5.0, 10.0, 20.0].into_iter().enumerate() {
            let constant = Group::of_label(m) == Group::Classical;
            let auc = if constant {
                0.1 + 0.05 * k as f64
            } else {
                1.0 / (1.0 + i as f64 * (0.2 + 0.1 * k as f64))
            };
            out.push(Point {
                method: m.to_string(),
                x: level,
                auc,
            });
        }
    }
    out
}

fn text() -> Captions {
    Captions {
        caption: vec!["levels: query position noise σ (mean inter-frame steps) at 0, 1, 2, 5, 10, 20 (spl-perturb --unit steps --seed 1)".into()],
        provenance: vec!["points: x.csv sha256:0123".into()],
    }
}

/// Every figure an evaluation and the report's sweeps, TW and latency
/// figures draw, by name.
fn every_figure() -> Vec<(String, Figure)> {
    let r = fixture_report(&METHODS);
    let mut v: Vec<(String, Figure)> = vec![
        ("pr".into(), pr_chart(&r).into()),
        ("auc_vs_tolerance".into(), auc_vs_tolerance_chart(&r).into()),
        ("auc_summary".into(), auc_summary_chart(&r).into()),
    ];
    for (g, c) in pr_group_charts(&r) {
        v.push((format!("pr-{}", g.key()), c.into()));
    }
    for aug in [false, true] {
        let points = sweep_points(aug);
        let c = auc_vs_level_chart(
            &points,
            "Gardens Point D-L→N-R: AUC at ±10 frames",
            "query position noise σ (mean inter-frame steps)",
            text(),
            &constant_methods(&points),
        );
        v.push((format!("sweep-aug{aug}"), c.into()));
    }
    let few: Vec<Point> = sweep_points(false)
        .into_iter()
        .filter(|p| ["SPL", "DD", "Fusion"].contains(&p.method.as_str()))
        .collect();
    v.push((
        "sweep-few".into(),
        auc_vs_level_chart(&few, "AUC against speed", "speed ratio", text(), &[]).into(),
    ));
    let tw: Vec<Point> = [4.0, 10.0, 20.0]
        .iter()
        .flat_map(|&x| {
            ["SPL", "BL-DeepSeqSLAM"].map(|m| Point {
                method: m.into(),
                x,
                auc: x / 25.0,
            })
        })
        .collect();
    v.push(("auc_vs_tw".into(), auc_vs_tw_chart(&tw, text()).into()));
    let lat: Vec<Point> = METHODS
        .iter()
        .enumerate()
        .map(|(k, m)| Point {
            method: m.to_string(),
            x: 0.5 + k as f64 * 3.0,
            auc: 0.9 - 0.03 * k as f64,
        })
        .collect();
    v.push((
        "auc_vs_latency".into(),
        auc_vs_latency_chart(&lat, text()).unwrap().into(),
    ));
    v
}

fn have_font() -> bool {
    if find_font(None).is_err() {
        eprintln!("no font on this machine: drawing not tested");
        return false;
    }
    load_font(None).unwrap();
    true
}

/// The test: every figure of the fixture report, as drawn on both
/// backends, keeps its legend, title and caption off the chart and on the
/// canvas, no two texts on each other, at most three caption lines.
#[test]
fn every_figure_keeps_its_text_off_the_chart_and_on_the_canvas() {
    if !have_font() {
        return;
    }
    let out = std::env::var_os("SPL_FIGURES_OUT").map(std::path::PathBuf::from);
    for (name, fig) in every_figure() {
        let (r, drawn) = render_drawn(&fig, std::path::Path::new(&name)).unwrap();
        for d in &drawn {
            d.check().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(d.legend.is_some(), "{name}: no legend");
            assert!(d.texts.iter().any(|t| t.role == Role::Caption), "{name}");
        }
        assert_eq!(drawn[0], drawn[1], "{name}: PNG and SVG laid out alike");
        // The drawing used the planned rectangles.
        let frame = match &fig {
            Figure::Line(c) => c.frame(),
            Figure::Dots(c) => c.frame(),
        };
        assert_eq!(drawn[0].chart, frame.chart, "{name}");
        assert_eq!(
            drawn[0].legend,
            frame.legend.as_ref().map(|l| l.0),
            "{name}"
        );
        assert!(r.svg.contains("<text"), "{name}: SVG text is text");
        assert!(r.svg.contains("cm\" height="), "{name}");
        if let Some(dir) = &out {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(dir.join(format!("{name}.png")), &r.png).unwrap();
            std::fs::write(dir.join(format!("{name}.svg")), &r.svg).unwrap();
        }
    }
}

/// A method's name too long for the figure is cut to fit, not cut off.
#[test]
fn a_name_too_long_for_the_legend_is_cut_to_fit() {
    if !have_font() {
        return;
    }
    let long = "SPL-".to_string() + &"very-long-name-".repeat(12);
    let points: Vec<Point> = [(long.as_str(), 0.9), ("DD", 0.5)]
        .iter()
        .flat_map(|&(m, a)| {
            [0.0, 1.0].map(|x| Point {
                method: m.into(),
                x,
                auc: a - 0.1 * x,
            })
        })
        .collect();
    let fig: Figure = auc_vs_level_chart(&points, "long", "level", text(), &[]).into();
    let (_, drawn) = render_drawn(&fig, std::path::Path::new("long")).unwrap();
    drawn[0].check().unwrap();
    let entry = drawn[0]
        .texts
        .iter()
        .find(|t| t.role == Role::Legend && t.text.starts_with("SPL-very"))
        .unwrap();
    assert!(entry.text.ends_with('…'), "{}", entry.text);
}

/// A legend with more entries than the figure has room for is caught by
/// the same check: it runs off the canvas or onto the chart.
#[test]
fn a_legend_too_long_for_its_figure_fails_the_check() {
    if !have_font() {
        return;
    }
    let labels: Vec<String> = (0..80).map(|i| format!("Classical-method-{i}")).collect();
    let points: Vec<Point> = labels
        .iter()
        .flat_map(|m| {
            [0.0, 1.0].map(|x| Point {
                method: m.clone(),
                x,
                auc: 0.5 + x * 0.1,
            })
        })
        .collect();
    let fig: Figure = auc_vs_level_chart(&points, "too many", "level", text(), &[]).into();
    let (_, drawn) = render_drawn(&fig, std::path::Path::new("too-many")).unwrap();
    let e = drawn[0].check().unwrap_err();
    assert!(e.contains("legend"), "{e}");
}

fn drawn() -> Drawn {
    Drawn {
        canvas: Rect::new(0, 0, 1000, 800),
        chart: Rect::new(20, 60, 700, 640),
        plotting: Rect::new(120, 70, 590, 540),
        legend: Some(Rect::new(740, 60, 240, 300)),
        texts: vec![TextBox {
            role: Role::Legend,
            text: "SPL".into(),
            rect: Rect::new(760, 70, 100, 30),
        }],
    }
}

/// Each way a part can collide or be cut off is caught.
#[test]
fn the_check_catches_overlaps_and_cut_text() {
    assert_eq!(drawn().check(), Ok(()));
    let mut d = drawn();
    d.legend = Some(Rect::new(600, 60, 240, 300));
    d.texts[0].rect = Rect::new(620, 70, 100, 30);
    assert!(d.check().unwrap_err().contains("overlaps the chart"));
    let mut d = drawn();
    d.texts[0].rect = Rect::new(900, 70, 200, 30);
    let e = d.check().unwrap_err();
    assert!(
        e.contains("leaves the canvas") && e.contains("outside the legend"),
        "{e}"
    );
    let mut d = drawn();
    d.texts.extend((0..4).map(|i| TextBox {
        role: Role::Caption,
        text: format!("line {i}"),
        rect: Rect::new(20, 710 + 20 * i, 300, 20),
    }));
    assert!(d.check().unwrap_err().contains("4 caption lines"));
    let mut d = drawn();
    d.texts.push(TextBox {
        role: Role::AxisLabel,
        text: "SPL".into(),
        rect: Rect::new(100, 100, 60, 20),
    });
    assert!(d.check().unwrap_err().contains("on the plotting area"));
}

/// Curves that coincide are named in the legend; constant sweep lines
/// become thin dashed references; PR curves come per group too.
#[test]
fn coinciding_curves_and_constant_lines_are_marked() {
    let r = fixture_report(&METHODS);
    let pr = pr_chart(&r);
    let same: Vec<(&str, Option<&str>)> = pr
        .series
        .iter()
        .map(|s| (s.method.as_str(), s.same_as.as_deref()))
        .take(4)
        .collect();
    assert_eq!(
        same,
        [
            ("SPL", None),
            ("BL-DeepSeqSLAM", Some("SPL")),
            ("SPL-descriptors-only", Some("SPL")),
            ("SPL-positions-only", Some("SPL"))
        ]
    );
    assert!(pr.series[1].legend_text().ends_with("(≡ SPL)"));
    let groups: Vec<Group> = pr_group_charts(&r).into_iter().map(|g| g.0).collect();
    assert_eq!(groups, Group::ALL);
    let points = sweep_points(false);
    let refs = constant_methods(&points);
    let sw = auc_vs_level_chart(&points, "t", "x", text(), &refs);
    for s in &sw.series {
        assert_eq!(s.reference, s.group == Group::Classical, "{}", s.method);
    }
    let st = sw.styles();
    let (spl, able) = (0, 9);
    assert!(st[able].width < st[spl].width && st[able].dash.is_some());
    assert!(st[spl].dash.is_none());
    // The summary has both tolerances of every method.
    let d = auc_summary_chart(&r);
    assert_eq!(d.rows.len(), 16);
    assert!(d
        .rows
        .iter()
        .all(|row| row.values.iter().all(Option::is_some)));
    assert_eq!(d.columns, ["±2 frames", "±10 frames"]);
}

/// The PNG says its resolution and carries its provenance; the SVG its
/// printed size and provenance.
#[test]
fn the_files_say_their_resolution_and_provenance() {
    if !have_font() {
        return;
    }
    let r = fixture_report(&METHODS[..2]);
    let fig: Figure = pr_chart(&r).into();
    let out = render(&fig, std::path::Path::new("pr")).unwrap();
    let img = image::load_from_memory(&out.png).unwrap();
    assert_eq!((img.width(), img.height()), fig.pixels());
    let phys = out.png.windows(4).position(|w| w == b"pHYs").unwrap();
    let ppm = u32::from_be_bytes(out.png[phys + 4..phys + 8].try_into().unwrap());
    assert_eq!(ppm, 11811, "300 dpi");
    assert!(out.png.windows(4).any(|w| w == b"iTXt"));
    assert!(out.svg.contains("width=\"17.80cm\""), "{}", &out.svg[..200]);
    assert!(out.svg.contains("<desc>convention"));
}
