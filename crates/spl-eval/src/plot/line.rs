//! Line charts (PR curves, AUC against tolerance, TW, latency or a
//! perturbation's level) in the figure style: methods grouped by line
//! style, the legend outside the axes, coinciding curves marked, constant
//! reference lines thin and dashed.

use super::draw::{self, area_rect, draw_err, DrawResult};
use super::layout::{self, font, line_height, measure, Drawn, Frame, LegendAt, LegendEntry};
use super::style::{series_style, FigureSize, Group, SeriesStyle, AXIS_PT, TICK_PT};
use super::trim_num;
use plotters::coord::Shift;
use plotters::prelude::*;

/// One method's curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The method's label.
    pub method: String,
    /// The legend's text (the label, perhaps with its AUC).
    pub name: String,
    pub group: Group,
    pub points: Vec<(f64, f64)>,
    /// A constant reference line (thin, dashed, no markers).
    pub reference: bool,
    /// The earlier method whose curve this one coincides with.
    pub same_as: Option<String>,
}

impl Series {
    /// A series of `method`, in the group its label names.
    pub fn new(method: &str, name: String, points: Vec<(f64, f64)>) -> Series {
        Series {
            method: method.into(),
            name,
            group: Group::of_label(method),
            points,
            reference: false,
            same_as: None,
        }
    }

    /// Whether every point has the same y (and there are at least two).
    pub fn is_constant(&self) -> bool {
        self.points.len() > 1 && self.points.iter().all(|p| p.1 == self.points[0].1)
    }

    fn coincides(&self, o: &Series) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
        self.points.len() == o.points.len()
            && !self.points.is_empty()
            && self
                .points
                .iter()
                .zip(&o.points)
                .all(|(a, b)| close(a.0, b.0) && close(a.1, b.1))
    }

    /// The legend's text, with what marks it.
    pub fn legend_text(&self) -> String {
        let mut t = self.name.clone();
        if self.reference {
            t.push_str(" (unchanged)");
        }
        if let Some(s) = &self.same_as {
            t.push_str(&format!(" (≡ {s})"));
        }
        t
    }
}

/// A line chart: named series of (x, y) points.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// Up to two lines at the top.
    pub title: String,
    /// Up to three lines under the plot: data, weights, tolerance.
    pub caption: Vec<String>,
    /// The figure's provenance (inputs and their SHA-256, tool versions):
    /// written beside the figure, not on it.
    pub provenance: Vec<String>,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Plot x on a log10 axis (values must be > 0).
    pub log_x: bool,
    /// Draw a marker at every point (else a few along each curve).
    pub markers: bool,
    pub size: FigureSize,
    /// Where the legend goes when it fits both ways.
    pub legend: LegendAt,
    pub series: Vec<Series>,
}

impl LineChart {
    /// Marks the series that coincide with an earlier one, and those of
    /// `references` (methods a sweep leaves alone by construction) as
    /// reference lines.
    pub fn marked(mut self, references: &[String]) -> Self {
        for i in 0..self.series.len() {
            if references.contains(&self.series[i].method) {
                self.series[i].reference = true;
            }
            let same = (0..i)
                .find(|&j| self.series[i].coincides(&self.series[j]))
                .map(|j| self.series[j].method.clone());
            self.series[i].same_as = same;
        }
        self
    }

    /// Each series' style: its group's, by its place in the group.
    pub fn styles(&self) -> Vec<SeriesStyle> {
        let mut seen = std::collections::HashMap::new();
        self.series
            .iter()
            .map(|s| {
                let k = seen.entry(s.group).or_insert(0usize);
                *k += 1;
                series_style(s.group, *k - 1, s.reference)
            })
            .collect()
    }

    /// The legend: group by group, each under its heading when more than
    /// one group is drawn.
    pub fn legend_entries(&self) -> Vec<LegendEntry> {
        let styles = self.styles();
        let groups: Vec<Group> = Group::ALL
            .into_iter()
            .filter(|g| self.series.iter().any(|s| s.group == *g))
            .collect();
        let mut out = Vec::new();
        for g in &groups {
            if groups.len() > 1 {
                out.push(LegendEntry::heading(g.heading()));
            }
            for (s, st) in self.series.iter().zip(&styles) {
                if s.group == *g {
                    out.push(LegendEntry {
                        text: s.legend_text(),
                        style: Some(*st),
                        line: true,
                    });
                }
            }
        }
        out
    }

    /// Where the title, legend, caption and chart go.
    pub fn frame(&self) -> Frame {
        layout::frame(
            self.size.pixels(),
            &self.title,
            &self.caption,
            &self.legend_entries(),
            self.legend,
        )
    }

    fn tx(&self, x: f64) -> f64 {
        if self.log_x {
            x.log10()
        } else {
            x
        }
    }

    fn fmt_x(&self, v: f64) -> String {
        if self.log_x {
            let x = 10f64.powf(v);
            if x >= 10.0 {
                format!("{x:.0}")
            } else if x >= 1.0 {
                format!("{x:.1}")
            } else {
                format!("{x:.2}")
            }
        } else {
            trim_num(v)
        }
    }
}

/// Tick label areas sized from the widest labels, so nothing is cut.
struct Axes {
    x_area: u32,
    y_area: u32,
    top: u32,
    right: u32,
    ticks: usize,
}

fn axes(c: &LineChart) -> Axes {
    let tick_h = line_height(TICK_PT);
    let axis_h = line_height(AXIS_PT);
    let widest = |labels: &[String]| {
        labels
            .iter()
            .map(|l| measure(l, TICK_PT, false).0)
            .max()
            .unwrap_or(0)
    };
    let (x0, x1) = (c.tx(c.x_range.0), c.tx(c.x_range.1));
    let xs: Vec<String> = (0..=20)
        .map(|i| c.fmt_x(x0 + (x1 - x0) * i as f64 / 20.0))
        .collect();
    let ys: Vec<String> = [c.y_range.0, c.y_range.1, 0.95, 0.05]
        .iter()
        .map(|v| trim_num(*v))
        .collect();
    let pad = super::style::pt(2.5) as u32;
    Axes {
        x_area: tick_h + axis_h + pad,
        y_area: widest(&ys) + axis_h + pad,
        top: tick_h / 2 + pad / 2,
        right: widest(&xs) / 2 + pad / 2,
        ticks: match c.size {
            FigureSize::Column { .. } => 6,
            FigureSize::Wide { .. } => 11,
        },
    }
}

/// Points of a curve (pixels) where its markers go: every point, or
/// five along its length from `phase` (0…1) on, so that coinciding curves
/// show each one's markers.
fn marker_points(px: &[(i32, i32)], every: bool, phase: f64) -> Vec<(i32, i32)> {
    if every || px.len() < 3 {
        return px.to_vec();
    }
    let seg: Vec<f64> = px
        .windows(2)
        .map(|w| ((w[1].0 - w[0].0) as f64).hypot((w[1].1 - w[0].1) as f64))
        .collect();
    let total: f64 = seg.iter().sum();
    if total <= 0.0 {
        return vec![px[0]];
    }
    const K: usize = 5;
    let mut out = Vec::new();
    let (mut acc, mut i) = (0.0, 0);
    for j in 0..K {
        let target = total * (j as f64 + phase) / K as f64;
        while i < seg.len() - 1 && acc + seg[i] < target {
            acc += seg[i];
            i += 1;
        }
        let t = if seg[i] > 0.0 {
            ((target - acc) / seg[i]).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (px[i], px[i + 1]);
        out.push((
            a.0 + ((b.0 - a.0) as f64 * t).round() as i32,
            a.1 + ((b.1 - a.1) as f64 * t).round() as i32,
        ));
    }
    out
}

/// Draws `c` on `root`; returns where its parts went.
pub(super) fn draw_line_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &LineChart,
) -> DrawResult<Drawn> {
    root.fill(&WHITE).map_err(draw_err)?;
    let frame = c.frame();
    let (texts, legend) = draw::frame(&root, &frame)?;
    let r = frame.chart;
    let area = root.clone().shrink((r.x0, r.y0), (r.w(), r.h()));
    let ax = axes(c);
    let (x0, x1) = (c.tx(c.x_range.0), c.tx(c.x_range.1));
    let mut chart = ChartBuilder::on(&area)
        .margin_top(ax.top)
        .margin_right(ax.right)
        .x_label_area_size(ax.x_area)
        .y_label_area_size(ax.y_area)
        .build_cartesian_2d(x0..x1, c.y_range.0..c.y_range.1)
        .map_err(draw_err)?;
    let fmt_x = |v: &f64| c.fmt_x(*v);
    chart
        .configure_mesh()
        .x_desc(c.x_label.as_str())
        .y_desc(c.y_label.as_str())
        .x_label_formatter(&fmt_x)
        .y_label_formatter(&|v: &f64| trim_num(*v))
        .x_labels(ax.ticks)
        .y_labels(ax.ticks)
        .max_light_lines(1)
        .label_style(font(TICK_PT, false))
        .axis_desc_style(font(AXIS_PT, false))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(RGBColor(242, 242, 242))
        .axis_style(RGBColor(90, 90, 90).stroke_width(2))
        .draw()
        .map_err(draw_err)?;
    let plotting = area_rect(chart.plotting_area());
    let styles = c.styles();
    // References first, then classical, learned and beyond the paper on top.
    let mut order: Vec<usize> = (0..c.series.len()).collect();
    order.sort_by_key(|&i| {
        let s = &c.series[i];
        let g = match s.group {
            Group::Classical => 1,
            Group::Learned => 2,
            Group::Beyond => 3,
        };
        if s.reference {
            0
        } else {
            g
        }
    });
    for (k, &i) in order.iter().enumerate() {
        let (s, st) = (&c.series[i], &styles[i]);
        let pts: Vec<(f64, f64)> = s.points.iter().map(|&(x, y)| (c.tx(x), y)).collect();
        let line = st.colour.stroke_width(st.width);
        match st.dash {
            None => chart.draw_series(LineSeries::new(pts.clone(), line)),
            Some((d, g)) => chart.draw_series(DashedLineSeries::new(pts.clone(), d, g, line)),
        }
        .map_err(draw_err)?;
        let px: Vec<(i32, i32)> = pts.iter().map(|p| chart.backend_coord(p)).collect();
        let phase = (0.5 + 0.618 * k as f64).fract();
        for p in marker_points(&px, c.markers, phase) {
            let inside = p.0 >= plotting.x0 - 1
                && p.0 <= plotting.x1
                && p.1 >= plotting.y0 - 1
                && p.1 <= plotting.y1;
            if inside {
                draw::marker(&root, p, st)?;
            }
        }
    }
    root.present().map_err(draw_err)?;
    Ok(Drawn {
        canvas: frame.canvas,
        chart: area_rect(&area),
        plotting,
        legend,
        texts,
    })
}
