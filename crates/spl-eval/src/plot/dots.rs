//! The summary dot plot of an experiment: every method's AUC at a few
//! tolerances (±2 and ±10 frames), one row a method, grouped as the
//! paper's Table III is read.

use super::draw::{self, area_rect, draw_err, DrawResult};
use super::layout::{
    self, font, line_height, margin, measure, Drawn, Frame, LegendAt, LegendEntry, Role,
    MAX_CAPTION_LINES,
};
use super::style::{
    pt, FigureSize, Group, Marker, SeriesStyle, AXIS_PT, CAPTION_PT, LEGEND_PT, TICK_PT, TITLE_PT,
};
use super::trim_num;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One method's values, one per column.
#[derive(Clone, Debug, PartialEq)]
pub struct DotRow {
    pub method: String,
    pub group: Group,
    pub values: Vec<Option<f64>>,
}

/// A dot plot: a row per method, a marker per column (tolerance).
#[derive(Clone, Debug, PartialEq)]
pub struct DotChart {
    pub title: String,
    /// Up to three lines under the plot.
    pub caption: Vec<String>,
    /// Written beside the figure, not on it.
    pub provenance: Vec<String>,
    pub x_label: String,
    /// The columns' names (the legend: "AUC at ±2 frames").
    pub columns: Vec<String>,
    pub rows: Vec<DotRow>,
}

/// A row of the plot: a group's heading or a method.
enum Item<'a> {
    Heading(Group),
    Method(&'a DotRow),
}

/// The style of column `j`'s markers.
fn column_style(j: usize) -> SeriesStyle {
    const COLOURS: [RGBColor; 3] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
    ];
    const MARKERS: [Marker; 3] = [Marker::Circle, Marker::Triangle, Marker::Square];
    SeriesStyle {
        colour: COLOURS[j % 3],
        width: pt(1.0).round() as u32,
        dash: None,
        marker: MARKERS[j % 3],
        marker_size: pt(if j == 0 { 1.6 } else { 2.6 }).round() as u32,
        hollow: j > 0,
    }
}

fn row_pitch() -> u32 {
    line_height(TICK_PT) + pt(1.5).round() as u32
}

impl DotChart {
    fn items(&self) -> Vec<Item<'_>> {
        let mut out = Vec::new();
        for g in Group::ALL {
            let rows: Vec<&DotRow> = self.rows.iter().filter(|r| r.group == g).collect();
            if rows.is_empty() {
                continue;
            }
            out.push(Item::Heading(g));
            out.extend(rows.into_iter().map(Item::Method));
        }
        out
    }

    /// One column wide, as tall as its rows need.
    pub fn size(&self) -> FigureSize {
        let rows = self.items().len() as u32;
        let px = 2 * margin() as u32
            + 2 * line_height(TITLE_PT)
            + rows * row_pitch()
            + line_height(TICK_PT) * 2
            + line_height(AXIS_PT)
            + line_height(LEGEND_PT) * 2
            + MAX_CAPTION_LINES as u32 * line_height(CAPTION_PT)
            + pt(24.0) as u32;
        FigureSize::Column {
            height_cm: px as f64 / super::style::DPI * 2.54,
        }
    }

    pub fn legend_entries(&self) -> Vec<LegendEntry> {
        self.columns
            .iter()
            .enumerate()
            .map(|(j, c)| LegendEntry {
                text: c.clone(),
                style: Some(column_style(j)),
                line: false,
            })
            .collect()
    }

    pub fn frame(&self) -> Frame {
        layout::frame(
            self.size().pixels(),
            &self.title,
            &self.caption,
            &self.legend_entries(),
            LegendAt::Below,
        )
    }
}

fn heading(g: Group) -> &'static str {
    g.short()
}

/// Draws `c` on `root`; returns where its parts went.
pub(super) fn draw_dot_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &DotChart,
) -> DrawResult<Drawn> {
    root.fill(&WHITE).map_err(draw_err)?;
    let frame = c.frame();
    let (mut texts, legend) = draw::frame(&root, &frame)?;
    let r = frame.chart;
    let area = root.clone().shrink((r.x0, r.y0), (r.w(), r.h()));
    let items = c.items();
    let n = items.len().max(1) as f64;
    let pad = pt(3.0).round() as u32;
    let names_w = items
        .iter()
        .map(|i| match i {
            Item::Heading(g) => measure(heading(*g), TICK_PT, true).0,
            Item::Method(m) => measure(&m.method, TICK_PT, false).0 + pad,
        })
        .max()
        .unwrap_or(0);
    let tick_h = line_height(TICK_PT);
    let mut chart = ChartBuilder::on(&area)
        .margin_top(pad)
        .margin_right(measure("1", TICK_PT, false).0 / 2 + pad)
        .x_label_area_size(tick_h + line_height(AXIS_PT) + pad)
        .y_label_area_size(names_w + pad)
        .build_cartesian_2d(0.0..1.0, -0.5..(n - 0.5))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_label_formatter(&|_| String::new())
        .x_label_formatter(&|v: &f64| trim_num(*v))
        .x_labels(6)
        .max_light_lines(1)
        .x_desc(c.x_label.as_str())
        .label_style(font(TICK_PT, false))
        .axis_desc_style(font(AXIS_PT, false))
        .bold_line_style(RGBColor(225, 225, 225))
        .light_line_style(RGBColor(242, 242, 242))
        .axis_style(RGBColor(90, 90, 90).stroke_width(2))
        .draw()
        .map_err(draw_err)?;
    let plotting = area_rect(chart.plotting_area());
    let lh = line_height(TICK_PT);
    for (k, item) in items.iter().enumerate() {
        let y = n - 1.0 - k as f64;
        let py = chart.backend_coord(&(0.0, y)).1;
        let (label, bold) = match item {
            Item::Heading(g) => (heading(*g).to_string(), true),
            Item::Method(m) => (m.method.clone(), false),
        };
        let w = measure(&label, TICK_PT, bold).0;
        let x = match item {
            Item::Heading(_) => r.x0,
            Item::Method(_) => plotting.x0 - pad as i32 - w as i32,
        };
        let style = TextStyle::from(font(TICK_PT, bold))
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        let mut t = draw::text(&root, Role::AxisLabel, &label, (x, py), &style, lh)?;
        // Centred on the row: the box spans half a line above and below.
        t.rect = layout::Rect::new(x, py - lh as i32 / 2, t.rect.w(), lh);
        texts.push(t);
        let Item::Method(m) = item else { continue };
        let guide = RGBColor(215, 215, 215).stroke_width(1);
        root.draw(&PathElement::new(
            vec![(plotting.x0, py), (plotting.x1 - 1, py)],
            guide,
        ))
        .map_err(draw_err)?;
        let xs: Vec<i32> = m
            .values
            .iter()
            .flatten()
            .map(|v| chart.backend_coord(&(v.clamp(0.0, 1.0), y)).0)
            .collect();
        if let (Some(lo), Some(hi)) = (xs.iter().min(), xs.iter().max()) {
            let bar = RGBColor(120, 120, 120).stroke_width(pt(0.8) as u32);
            root.draw(&PathElement::new(vec![(*lo, py), (*hi, py)], bar))
                .map_err(draw_err)?;
        }
        for (j, v) in m.values.iter().enumerate() {
            if let Some(v) = v {
                let px = chart.backend_coord(&(v.clamp(0.0, 1.0), y)).0;
                draw::marker(&root, (px, py), &column_style(j))?;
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
