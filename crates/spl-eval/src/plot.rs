//! Figures with `plotters`, as PNG and SVG: PR curves, AUC against
//! tolerance, AUC against TW, AUC against deployment latency (paper Fig. 1).
//!
//! Text is drawn with `plotters`' pure-Rust `ab_glyph` renderer from a
//! TrueType file loaded at run time ([`load_font`]): `--font FILE`, else
//! `SPL_FONT`, else a list of common system locations (on Debian and Ubuntu,
//! `apt-get install fonts-dejavu-core` provides the first one). No system
//! library (fontconfig, FreeType) is linked.

use crate::error::{Error, Result};
use crate::io::Point;
use crate::report::{Experiment, InputFile, Outputs, Provenance, Report};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Font files tried, in order, when neither `--font` nor `SPL_FONT` is given.
pub const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// The family name figures use.
const FAMILY: &str = "sans-serif";

static FONT: OnceLock<PathBuf> = OnceLock::new();

/// Finds a font file: `explicit`, else `$SPL_FONT`, else [`FONT_CANDIDATES`].
pub fn find_font(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = explicit {
        return if p.is_file() {
            Ok(p.into())
        } else {
            Err(Error::Font(format!("--font {}: no such file", p.display())))
        };
    }
    if let Some(p) = std::env::var_os("SPL_FONT") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(Error::Font(format!(
                "SPL_FONT={}: no such file",
                p.display()
            )))
        };
    }
    FONT_CANDIDATES
        .iter()
        .map(PathBuf::from)
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Error::Font(format!(
                "none of {} exists; pass --font FILE.ttf, set SPL_FONT, or install one \
                 (Debian/Ubuntu: apt-get install fonts-dejavu-core)",
                FONT_CANDIDATES.join(", ")
            ))
        })
}

/// Loads the figure font once per process (later calls return the first
/// font's path). The file's bytes live for the rest of the process, as
/// `plotters` needs.
pub fn load_font(explicit: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = FONT.get() {
        return Ok(p.clone());
    }
    let path = find_font(explicit)?;
    let bytes = std::fs::read(&path).map_err(|e| spl_core::Error::io(&path, e))?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    for style in [
        FontStyle::Normal,
        FontStyle::Bold,
        FontStyle::Italic,
        FontStyle::Oblique,
    ] {
        plotters::style::register_font(FAMILY, style, bytes).map_err(|_| {
            Error::Font(format!("{}: not a TrueType/OpenType font", path.display()))
        })?;
    }
    Ok(FONT.get_or_init(|| path).clone())
}

/// A figure rendered both ways.
pub struct Rendered {
    pub png: Vec<u8>,
    pub svg: String,
}

/// Colours for methods, in order: Okabe–Ito (colour-blind-safe), then
/// colours from Paul Tol's muted scheme and a grey, so up to 16 series get
/// distinct colours.
const COLOURS: [RGBColor; 16] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(240, 228, 66),
    RGBColor(51, 34, 136),
    RGBColor(17, 119, 51),
    RGBColor(136, 34, 85),
    RGBColor(153, 153, 51),
    RGBColor(68, 170, 153),
    RGBColor(170, 68, 153),
    RGBColor(221, 204, 119),
    RGBColor(119, 119, 119),
];

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// Line width of series `i`: series past the palette's length are drawn
/// thinner, so a repeated colour is still told apart.
fn stroke(i: usize) -> u32 {
    if (i / COLOURS.len()) % 2 == 0 {
        3
    } else {
        1
    }
}

/// A line chart: named series of (x, y) points.
pub struct LineChart {
    pub title: String,
    /// Small lines under the plot: convention, inputs, settings.
    pub caption: Vec<String>,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Plot x on a log10 axis (values must be > 0).
    pub log_x: bool,
    /// Draw a marker at every point.
    pub markers: bool,
    /// Put the legend in the upper right corner instead of the lower right
    /// (for curves that fall from left to right).
    pub legend_upper: bool,
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

const SIZE: (u32, u32) = (960, 720);

fn draw_err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn draw_caption<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lines: &[String],
) -> std::result::Result<(), String> {
    let style = TextStyle::from((FAMILY, 13).into_font()).color(&RGBColor(60, 60, 60));
    for (i, l) in lines.iter().enumerate() {
        area.draw(&Text::new(
            l.clone(),
            (12, 4 + 17 * i as i32),
            style.clone(),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

fn draw_line_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &LineChart,
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(draw_err)?;
    let cap_h = 10 + 17 * c.caption.len() as u32;
    let (h, _w) = (root.dim_in_pixel().1, root.dim_in_pixel().0);
    let (plot, cap) = root.split_vertically(h.saturating_sub(cap_h));
    let tx = |x: f64| if c.log_x { x.log10() } else { x };
    let (x0, x1) = (tx(c.x_range.0), tx(c.x_range.1));
    let mut chart = ChartBuilder::on(&plot)
        .caption(&c.title, (FAMILY, 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, c.y_range.0..c.y_range.1)
        .map_err(draw_err)?;
    let log_x = c.log_x;
    let fmt_x = move |v: &f64| {
        if log_x {
            let x = 10f64.powf(*v);
            if x >= 10.0 {
                format!("{x:.0}")
            } else if x >= 1.0 {
                format!("{x:.1}")
            } else {
                format!("{x:.2}")
            }
        } else {
            trim_num(*v)
        }
    };
    chart
        .configure_mesh()
        .x_desc(c.x_label.as_str())
        .y_desc(c.y_label.as_str())
        .x_label_formatter(&fmt_x)
        .y_label_formatter(&|v: &f64| trim_num(*v))
        .x_labels(11)
        .y_labels(11)
        .max_light_lines(1)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    for (i, (name, pts)) in c.series.iter().enumerate() {
        let (col, w) = (colour(i), stroke(i));
        let pts: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (tx(x), y)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), col.stroke_width(w)))
            .map_err(draw_err)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(w)));
        if c.markers {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                .map_err(draw_err)?;
        }
    }
    chart
        .configure_series_labels()
        .position(if c.legend_upper {
            SeriesLabelPosition::UpperRight
        } else {
            SeriesLabelPosition::LowerRight
        })
        .label_font((FAMILY, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)?;
    draw_caption(&cap, &c.caption)?;
    root.present().map_err(draw_err)?;
    Ok(())
}

/// A tick label: at most three decimals, no trailing zeros.
fn trim_num(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// Encodes an RGB buffer as PNG.
pub(crate) fn encode_png(buf: Vec<u8>, (w, h): (u32, u32), path: &Path) -> Result<Vec<u8>> {
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| Error::Plot {
        path: path.into(),
        reason: "buffer size does not match the figure size".into(),
    })?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| Error::Image {
            path: path.into(),
            source: e,
        })?;
    Ok(out.into_inner())
}

/// Renders a chart to PNG and SVG (`name` is used in error messages).
pub fn render(chart: &LineChart, name: &Path) -> Result<Rendered> {
    let plot_err = |reason: String| Error::Plot {
        path: name.into(),
        reason,
    };
    let mut buf = vec![255u8; (SIZE.0 * SIZE.1 * 3) as usize];
    draw_line_chart(
        BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area(),
        chart,
    )
    .map_err(plot_err)?;
    let png = encode_png(buf, SIZE, name)?;
    let mut svg = String::new();
    draw_line_chart(
        SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(),
        chart,
    )
    .map_err(plot_err)?;
    Ok(Rendered { png, svg })
}

/// Writes a rendered chart as `STEM.png` and `STEM.svg` into `out`
/// (created when missing); returns the paths written. Without `force`,
/// refuses (before writing anything) when either exists.
pub fn write_chart(chart: &LineChart, out: &Path, stem: &str, force: bool) -> Result<Vec<PathBuf>> {
    let r = render(chart, &out.join(stem))?;
    let mut files = Outputs::default();
    files.add(out.join(format!("{stem}.png")), r.png);
    files.add(out.join(format!("{stem}.svg")), r.svg);
    files.write(force)?;
    Ok(files.paths().map(Path::to_path_buf).collect())
}

/// Caption lines of a figure drawn from a points CSV (`spl-eval plot-tw`,
/// `plot-latency`, `plot-sweep`): `captions`, then the CSV's path and
/// SHA-256, then this library's version and commit.
pub fn points_caption(points: &Path, captions: &[String]) -> Result<Vec<String>> {
    let input = InputFile::hash("", "points", points)?;
    let mut caption = captions.to_vec();
    caption.push(format!(
        "points: {} sha256:{}",
        input.path,
        &input.sha256[..12]
    ));
    caption.push(format!(
        "spl-eval {} ({})",
        env!("CARGO_PKG_VERSION"),
        Provenance::new(vec![], vec![], Experiment::default()).git_commit
    ));
    Ok(caption)
}

/// Caption lines naming the convention, the experiment, the queries and the inputs.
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

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.into()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

fn title_of(report: &Report, what: &str) -> String {
    let e = &report.provenance.experiment;
    match (&e.dataset, &e.reference, &e.query) {
        (Some(d), Some(r), Some(q)) => format!("{what} — {d}: {r} → {q}"),
        _ => what.to_string(),
    }
}

/// PR curves of every method at the ground truth's tolerance.
pub fn pr_chart(report: &Report) -> LineChart {
    let ev = &report.evaluation;
    LineChart {
        title: title_of(
            report,
            &format!("PR curves, tolerance {}", ev.ground_truth.tolerance),
        ),
        caption: caption(report),
        x_label: "Recall".into(),
        y_label: "Precision".into(),
        x_range: (0.0, 1.0),
        y_range: (0.0, 1.02),
        log_x: false,
        markers: false,
        legend_upper: false,
        series: ev
            .methods
            .iter()
            .map(|m| {
                (
                    format!("{} (AUC {:.3})", m.label, m.auc),
                    m.pr.points
                        .iter()
                        .map(|p| (p.recall, p.precision))
                        .collect(),
                )
            })
            .collect(),
    }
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
        title: title_of(report, "AUC vs localisation tolerance"),
        caption: caption(report),
        x_label: format!("Tolerance ({})", ev.ground_truth.tolerance.unit()),
        y_label: "AUC".into(),
        x_range: (lo, hi),
        y_range: (0.0, 1.02),
        log_x: false,
        markers: false,
        legend_upper: false,
        series: ev
            .methods
            .iter()
            .map(|m| {
                (
                    m.label.clone(),
                    m.sweep
                        .iter()
                        .map(|p| (p.tolerance.value(), p.auc))
                        .collect(),
                )
            })
            .collect(),
    }
}

fn point_series(points: &[Point]) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut out: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for p in points {
        match out.iter_mut().find(|s| s.0 == p.method) {
            Some(s) => s.1.push((p.x, p.auc)),
            None => out.push((p.method.clone(), vec![(p.x, p.auc)])),
        }
    }
    for s in &mut out {
        s.1.sort_by(|a, b| a.0.total_cmp(&b.0));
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

/// AUC against TW (the paper's Fig. 3 style) from `(method, TW, AUC)` points.
pub fn auc_vs_tw_chart(points: &[Point], caption: Vec<String>) -> LineChart {
    LineChart {
        title: "AUC vs temporal window (TW)".into(),
        caption,
        x_label: "TW (frames)".into(),
        y_label: "AUC".into(),
        x_range: x_extent(points, false),
        y_range: (0.0, 1.02),
        log_x: false,
        markers: true,
        legend_upper: false,
        series: point_series(points),
    }
}

/// AUC against the level of a query perturbation (position noise, drift,
/// speed ratio) from `(method, level, AUC)` points.
pub fn auc_vs_level_chart(
    points: &[Point],
    title: &str,
    x_label: &str,
    caption: Vec<String>,
) -> LineChart {
    LineChart {
        title: title.into(),
        caption,
        x_label: x_label.into(),
        y_label: "AUC".into(),
        x_range: x_extent(points, false),
        y_range: (0.0, 1.02),
        log_x: false,
        markers: true,
        legend_upper: true,
        series: point_series(points),
    }
}

/// AUC against deployment latency on a log axis (the paper's Fig. 1).
///
/// Errors: a latency ≤ 0 (no place on a log axis).
pub fn auc_vs_latency_chart(points: &[Point], caption: Vec<String>) -> Result<LineChart> {
    if let Some(p) = points.iter().find(|p| p.x <= 0.0) {
        return Err(Error::param(
            "latency_s",
            p.x,
            format!("{}: latency must be > 0 for the log axis", p.method),
        ));
    }
    Ok(LineChart {
        title: "AUC vs deployment latency".into(),
        caption,
        x_label: "Deployment latency (s, log scale)".into(),
        y_label: "AUC".into(),
        x_range: x_extent(points, true),
        y_range: (0.0, 1.02),
        log_x: true,
        markers: true,
        legend_upper: false,
        series: point_series(points),
    })
}
