//! Where a figure's parts go, in pixels: title, plot, legend (outside the
//! axes, at the right or below) and caption; and the check that what was
//! drawn keeps them apart and on the canvas ([`Drawn::check`]).
//!
//! Text is measured with the figure font (`plotters`' own layout of the
//! glyphs), so the boxes are the ones the backends draw.

use super::style::{pt, SeriesStyle, CAPTION_PT, LEGEND_PT, TITLE_PT};
use super::FAMILY;
use plotters::style::{FontStyle, IntoFont};

/// At most this many caption lines under a figure (the rest of its
/// provenance goes into the sidecar).
pub const MAX_CAPTION_LINES: usize = 3;

/// A rectangle of pixels, `x0..x1` × `y0..y1` (ends excluded).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    pub fn new(x0: i32, y0: i32, w: u32, h: u32) -> Rect {
        Rect {
            x0,
            y0,
            x1: x0 + w as i32,
            y1: y0 + h as i32,
        }
    }

    pub fn w(&self) -> u32 {
        (self.x1 - self.x0).max(0) as u32
    }

    pub fn h(&self) -> u32 {
        (self.y1 - self.y0).max(0) as u32
    }

    /// Whether the two share any pixel.
    pub fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    /// Whether `o` lies inside this one.
    pub fn contains(&self, o: &Rect) -> bool {
        o.x0 >= self.x0 && o.x1 <= self.x1 && o.y0 >= self.y0 && o.y1 <= self.y1
    }
}

/// What a text box is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Title,
    Legend,
    Caption,
    /// A label the figure draws itself beside the axes (the dot plot's
    /// method names): inside the chart, outside its plotting area.
    AxisLabel,
}

/// A text as drawn: its box from where it was drawn and the backend's
/// measure of it.
#[derive(Clone, Debug, PartialEq)]
pub struct TextBox {
    pub role: Role,
    pub text: String,
    pub rect: Rect,
}

/// Where a figure's parts were drawn, in the backend's pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Drawn {
    pub canvas: Rect,
    /// The chart: axes, tick labels, axis descriptions and plotting area.
    pub chart: Rect,
    /// Inside the axes (`plotters`' plotting area).
    pub plotting: Rect,
    /// The legend's box, when there is a legend.
    pub legend: Option<Rect>,
    pub texts: Vec<TextBox>,
}

impl Drawn {
    /// Every way the figure's parts could collide or be cut off: a text,
    /// the legend or the chart past the canvas; the legend, the title or a
    /// caption line on the chart; a legend entry outside the legend's box;
    /// a label the figure draws beside the axes on the plotting area; two
    /// texts on each other; more than [`MAX_CAPTION_LINES`] caption lines.
    pub fn check(&self) -> Result<(), String> {
        let mut bad = Vec::new();
        let c = &self.canvas;
        if !c.contains(&self.chart) {
            bad.push(format!("chart {:?} leaves the canvas {c:?}", self.chart));
        }
        if !self.chart.contains(&self.plotting) {
            bad.push(format!(
                "plotting area {:?} leaves the chart {:?}",
                self.plotting, self.chart
            ));
        }
        if let Some(l) = &self.legend {
            if !c.contains(l) {
                bad.push(format!("legend {l:?} leaves the canvas {c:?}"));
            }
            if l.overlaps(&self.chart) {
                bad.push(format!("legend {l:?} overlaps the chart {:?}", self.chart));
            }
        }
        for t in &self.texts {
            let r = &t.rect;
            if !c.contains(r) {
                bad.push(format!("{:?} {:?} {r:?} leaves the canvas", t.role, t.text));
            }
            let beside_axes = self.chart.contains(r) && !r.overlaps(&self.plotting);
            match t.role {
                Role::AxisLabel if !beside_axes => {
                    bad.push(format!("label {:?} {r:?} is on the plotting area", t.text));
                }
                Role::AxisLabel => {}
                _ if r.overlaps(&self.chart) => {
                    bad.push(format!(
                        "{:?} {:?} {r:?} overlaps the chart",
                        t.role, t.text
                    ));
                }
                _ => {}
            }
            if t.role == Role::Legend && !self.legend.is_some_and(|l| l.contains(r)) {
                bad.push(format!(
                    "legend entry {:?} {r:?} outside the legend",
                    t.text
                ));
            }
        }
        for (i, a) in self.texts.iter().enumerate() {
            for b in &self.texts[i + 1..] {
                if a.rect.overlaps(&b.rect) {
                    bad.push(format!("{:?} and {:?} overlap", a.text, b.text));
                }
            }
        }
        let captions = self
            .texts
            .iter()
            .filter(|t| t.role == Role::Caption)
            .count();
        if captions > MAX_CAPTION_LINES {
            bad.push(format!(
                "{captions} caption lines (at most {MAX_CAPTION_LINES})"
            ));
        }
        if bad.is_empty() {
            Ok(())
        } else {
            Err(bad.join("; "))
        }
    }
}

/// `plotters` takes a font's size as its line (1.24 em): the size that
/// gives an em of the points asked for.
const PLOTTERS_EM: f64 = 1.24;

/// A font of the figure family whose em is `size_pt` points at the PNG's
/// resolution.
pub fn font(size_pt: f64, bold: bool) -> plotters::style::FontDesc<'static> {
    let style = if bold {
        FontStyle::Bold
    } else {
        FontStyle::Normal
    };
    (FAMILY, pt(size_pt) * PLOTTERS_EM).into_font().style(style)
}

/// The height given to one line of text of `size_pt` points (ascent and
/// descent of the figure fonts, with room to spare).
pub fn line_height(size_pt: f64) -> u32 {
    (pt(size_pt) * 1.3).ceil() as u32
}

/// Width and height of `text` in the figure font; without a loaded font, a
/// generous estimate (0.65 em a character).
pub fn measure(text: &str, size_pt: f64, bold: bool) -> (u32, u32) {
    let est = (
        (pt(size_pt) * 0.65 * text.chars().count() as f64).ceil() as u32,
        line_height(size_pt),
    );
    if text.is_empty() {
        return (0, est.1);
    }
    match font(size_pt, bold).box_size(text) {
        Ok((w, h)) => (w + 2, h.max(est.1)),
        Err(_) => est,
    }
}

/// `text` broken at spaces into lines no wider than `max_w`, at most
/// `max_lines` of them (the last one cut with "…" when it does not fit).
pub fn wrap(text: &str, size_pt: f64, bold: bool, max_w: u32, max_lines: usize) -> Vec<String> {
    let fits = |s: &str| measure(s, size_pt, bold).0 <= max_w;
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        let cand = if cur.is_empty() {
            word.to_string()
        } else {
            format!("{cur} {word}")
        };
        if fits(&cand) || cur.is_empty() {
            cur = cand;
        } else {
            lines.push(std::mem::take(&mut cur));
            cur = word.to_string();
        }
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    if lines.len() > max_lines {
        let rest = lines.split_off(max_lines - 1).join(" ");
        lines.push(rest);
    }
    for l in &mut lines {
        if !fits(l) {
            *l = cut(l, &fits);
        }
    }
    lines
}

/// The longest start of `s` that fits, with "…".
fn cut(s: &str, fits: &dyn Fn(&str) -> bool) -> String {
    let chars: Vec<char> = s.chars().collect();
    let mut n = chars.len();
    while n > 0 {
        let c = format!("{}…", chars[..n].iter().collect::<String>().trim_end());
        if fits(&c) {
            return c;
        }
        n -= 1;
    }
    "…".into()
}

/// One entry of a legend: a group's heading, or a series (its line, its
/// marker or both).
#[derive(Clone, Debug, PartialEq)]
pub struct LegendEntry {
    pub text: String,
    pub style: Option<SeriesStyle>,
    /// Draw the style's line in the swatch (else only its marker).
    pub line: bool,
}

impl LegendEntry {
    pub fn heading(text: &str) -> LegendEntry {
        LegendEntry {
            text: text.into(),
            style: None,
            line: false,
        }
    }

    fn is_heading(&self) -> bool {
        self.style.is_none()
    }
}

/// Where a legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegendAt {
    Right,
    Below,
}

/// The planned places of a figure's parts.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub canvas: Rect,
    /// Title lines and where each starts (centred).
    pub title: Vec<(String, (i32, i32))>,
    pub caption: Vec<(String, (i32, i32))>,
    /// The legend's box and each entry's swatch and text positions.
    pub legend: Option<(Rect, Vec<LegendSlot>)>,
    /// What is left for the chart.
    pub chart: Rect,
}

/// One legend entry's place: its swatch box (none for a heading) and
/// where its text starts.
#[derive(Clone, Debug, PartialEq)]
pub struct LegendSlot {
    pub entry: LegendEntry,
    pub swatch: Option<Rect>,
    pub text_at: (i32, i32),
}

/// Outer margin of every figure, pixels.
pub fn margin() -> i32 {
    pt(5.0).round() as i32
}

/// The gap between parts (title, chart, legend, caption), pixels.
fn gap() -> i32 {
    pt(4.0).round() as i32
}

/// Lays out a figure of `size` pixels: the title at the top (up to two
/// lines), the caption at the bottom (up to [`MAX_CAPTION_LINES`]), the
/// legend at the right when `prefer` says so and it takes at most 45 % of
/// the width and fits the height, else below in columns; the chart gets
/// the rest.
pub fn frame(
    size: (u32, u32),
    title: &str,
    caption: &[String],
    legend: &[LegendEntry],
    prefer: LegendAt,
) -> Frame {
    let (w, h) = (size.0 as i32, size.1 as i32);
    let (m, g) = (margin(), gap());
    let inner_w = (w - 2 * m).max(1) as u32;
    let title_h = line_height(TITLE_PT) as i32;
    let title: Vec<(String, (i32, i32))> = wrap(title, TITLE_PT, true, inner_w, 2)
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let tw = measure(&l, TITLE_PT, true).0 as i32;
            (l, ((w - tw) / 2, m + i as i32 * title_h))
        })
        .collect();
    let top = m + title.len() as i32 * title_h + if title.is_empty() { 0 } else { g };
    let mut lines = Vec::new();
    for c in caption {
        let left = MAX_CAPTION_LINES.saturating_sub(lines.len());
        if left == 0 {
            break;
        }
        lines.extend(wrap(c, CAPTION_PT, false, inner_w, left));
    }
    let cap_h = line_height(CAPTION_PT) as i32;
    let cap_top = h - m - lines.len() as i32 * cap_h;
    let caption: Vec<(String, (i32, i32))> = lines
        .into_iter()
        .enumerate()
        .map(|(i, l)| (l, (m, cap_top + i as i32 * cap_h)))
        .collect();
    let bottom = if caption.is_empty() {
        h - m
    } else {
        cap_top - g
    };
    let mut chart = Rect {
        x0: m,
        y0: top,
        x1: w - m,
        y1: bottom,
    };
    // An entry wider than the figure is cut to fit, with "…".
    let max_text = inner_w.saturating_sub(swatch_w() + 3 * legend_pad() as u32 + pt(3.0) as u32);
    let legend: Vec<LegendEntry> = legend
        .iter()
        .map(|e| {
            let bold = e.is_heading();
            let fits = |s: &str| measure(s, LEGEND_PT, bold).0 <= max_text;
            let mut e = e.clone();
            if !fits(&e.text) {
                e.text = cut(&e.text, &fits);
            }
            e
        })
        .collect();
    let legend = &legend[..];
    let legend = (!legend.is_empty()).then(|| {
        let (col_w, rows) = legend_size(legend);
        let row_h = line_height(LEGEND_PT) as i32;
        let pad = legend_pad();
        let right_w = col_w as i32 + 2 * pad;
        let right_h = rows as i32 * row_h + 2 * pad;
        let fits_right = right_h <= bottom - top && right_w * 10 <= w * 45 / 10;
        if prefer == LegendAt::Right && fits_right {
            let r = Rect::new(w - m - right_w, top, right_w as u32, right_h as u32);
            chart.x1 = r.x0 - g;
            (r, place_column(legend, r, pad, row_h))
        } else {
            let (r, slots) = place_below(legend, chart, pad, row_h, col_w);
            chart.y1 = r.y0 - g;
            (r, slots)
        }
    });
    Frame {
        canvas: Rect::new(0, 0, size.0, size.1),
        title,
        caption,
        legend,
        chart,
    }
}

/// Padding inside the legend's box, pixels.
fn legend_pad() -> i32 {
    pt(2.5).round() as i32
}

/// Width of a legend swatch (line and marker), pixels.
pub fn swatch_w() -> u32 {
    pt(14.0).round() as u32
}

/// Width of the widest entry and the number of entries.
fn legend_size(entries: &[LegendEntry]) -> (u32, usize) {
    let sw = swatch_w() + pt(3.0).round() as u32;
    let w = entries
        .iter()
        .map(|e| {
            let t = measure(&e.text, LEGEND_PT, e.is_heading()).0;
            if e.is_heading() {
                t
            } else {
                t + sw
            }
        })
        .max()
        .unwrap_or(0);
    (w, entries.len())
}

fn slot(e: &LegendEntry, x: i32, y: i32, row_h: i32) -> LegendSlot {
    let sw = swatch_w();
    if e.is_heading() {
        LegendSlot {
            entry: e.clone(),
            swatch: None,
            text_at: (x, y),
        }
    } else {
        LegendSlot {
            entry: e.clone(),
            swatch: Some(Rect::new(x, y, sw, row_h as u32)),
            text_at: (x + sw as i32 + pt(3.0).round() as i32, y),
        }
    }
}

fn place_column(entries: &[LegendEntry], r: Rect, pad: i32, row_h: i32) -> Vec<LegendSlot> {
    entries
        .iter()
        .enumerate()
        .map(|(i, e)| slot(e, r.x0 + pad, r.y0 + pad + i as i32 * row_h, row_h))
        .collect()
}

/// The legend in columns under the chart area `area`: a heading has a
/// row of its own.
fn place_below(
    entries: &[LegendEntry],
    area: Rect,
    pad: i32,
    row_h: i32,
    col_w: u32,
) -> (Rect, Vec<LegendSlot>) {
    let col_gap = pt(6.0).round() as i32;
    let avail = area.w() as i32 - 2 * pad;
    let cols = ((avail + col_gap) / (col_w as i32 + col_gap)).max(1);
    // Rows and columns of each entry.
    let mut cells = Vec::new();
    let (mut row, mut col) = (0i32, 0i32);
    for (i, e) in entries.iter().enumerate() {
        if (e.is_heading() && col > 0) || col >= cols {
            row += 1;
            col = 0;
        }
        cells.push((row, col));
        col += 1;
        // A heading has its row to itself; its entries start the next.
        if e.is_heading() && i + 1 < entries.len() {
            col = cols;
        }
    }
    let rows = row + 1;
    let h = rows * row_h + 2 * pad;
    let used_cols = cells.iter().map(|c| c.1 + 1).max().unwrap_or(1);
    let w = (used_cols * (col_w as i32 + col_gap) - col_gap + 2 * pad).min(area.w() as i32);
    let r = Rect::new(area.x0, area.y1 - h, w as u32, h as u32);
    let slots = entries
        .iter()
        .zip(cells)
        .map(|(e, (row, col))| {
            let x = r.x0 + pad + col * (col_w as i32 + col_gap);
            slot(e, x, r.y0 + pad + row * row_h, row_h)
        })
        .collect();
    (r, slots)
}
