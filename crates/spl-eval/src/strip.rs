//! The qualitative strip of the paper's Figs. 4–6: for evenly spaced places
//! along the evaluated queries, the query image, the reference image of its
//! true place, and each method's top-1 reference image with a green border
//! when correct, red when wrong (grey box when the method gave no match).

use crate::error::{Error, Result};
use crate::ground_truth::GroundTruth;
use crate::plot::{encode_png, Rendered};
use crate::queries::QuerySet;
use plotters::coord::Shift;
use plotters::prelude::*;
use spl_core::Matches;
use std::path::{Path, PathBuf};

/// Inputs of [`strip`].
pub struct StripInput<'a> {
    pub title: String,
    pub caption: Vec<String>,
    pub methods: Vec<(&'a str, &'a Matches)>,
    pub gt: &'a GroundTruth,
    pub queries: &'a QuerySet,
    /// One image per reference frame, in frame order.
    pub reference_images: &'a [PathBuf],
    /// One image per query frame, in frame order.
    pub query_images: &'a [PathBuf],
    /// Number of places (rows); the paper uses 10.
    pub n_places: usize,
}

/// `n` evenly spaced entries of `v` (first and last included).
pub fn evenly_spaced(v: &[usize], n: usize) -> Vec<usize> {
    if v.is_empty() || n == 0 {
        return vec![];
    }
    if n == 1 || v.len() == 1 {
        return vec![v[0]];
    }
    let n = n.min(v.len());
    (0..n)
        .map(|i| v[((i * (v.len() - 1)) as f64 / (n - 1) as f64).round() as usize])
        .collect()
}

struct Thumb {
    rgb: Vec<u8>,
}

fn thumb(path: &Path, (w, h): (u32, u32)) -> Result<Thumb> {
    let img = image::open(path).map_err(|e| Error::Image {
        path: path.into(),
        source: e,
    })?;
    let rgb = img
        .resize_exact(w, h, image::imageops::FilterType::Triangle)
        .to_rgb8()
        .into_raw();
    Ok(Thumb { rgb })
}

enum Cell {
    Image(Thumb, RGBColor, String),
    Empty(String),
}

const TW: u32 = 176;
const GAP: i32 = 14;
const BORDER: i32 = 5;
const LABEL_W: i32 = 110;
const HEAD_H: i32 = 70;
const GREEN: RGBColor = RGBColor(0, 170, 60);
const RED: RGBColor = RGBColor(220, 30, 30);
const GREY: RGBColor = RGBColor(150, 150, 150);

struct Layout {
    th: u32,
    cols: Vec<String>,
    rows: Vec<(String, Vec<Cell>)>,
    title: String,
    caption: Vec<String>,
}

impl Layout {
    fn cell_h(&self) -> i32 {
        self.th as i32 + 2 * BORDER + 18
    }

    fn size(&self) -> (u32, u32) {
        let w = LABEL_W + self.cols.len() as i32 * (TW as i32 + 2 * BORDER + GAP) + GAP;
        let h = HEAD_H
            + self.rows.len() as i32 * (self.cell_h() + GAP)
            + 20
            + 17 * self.caption.len() as i32;
        (w as u32, h as u32)
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    l: &Layout,
) -> std::result::Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| format!("{x:?}");
    root.fill(&WHITE).map_err(e)?;
    let font = |s: u32| ("sans-serif", s).into_font();
    root.draw(&Text::new(l.title.clone(), (GAP, 10), font(22)))
        .map_err(e)?;
    let col_x = |c: usize| LABEL_W + c as i32 * (TW as i32 + 2 * BORDER + GAP);
    for (c, name) in l.cols.iter().enumerate() {
        root.draw(&Text::new(
            name.clone(),
            (col_x(c) + BORDER, HEAD_H - 24),
            font(17),
        ))
        .map_err(e)?;
    }
    for (r, (label, cells)) in l.rows.iter().enumerate() {
        let y = HEAD_H + r as i32 * (l.cell_h() + GAP);
        root.draw(&Text::new(
            label.clone(),
            (GAP, y + l.th as i32 / 2),
            font(16),
        ))
        .map_err(e)?;
        for (c, cell) in cells.iter().enumerate() {
            let x = col_x(c);
            let outer = [
                (x, y),
                (x + TW as i32 + 2 * BORDER, y + l.th as i32 + 2 * BORDER),
            ];
            match cell {
                Cell::Image(t, border, text) => {
                    root.draw(&Rectangle::new(outer, border.filled()))
                        .map_err(e)?;
                    let bm = BitMapElement::with_ref((x + BORDER, y + BORDER), (TW, l.th), &t.rgb)
                        .ok_or("thumbnail buffer too small")?;
                    root.draw(&bm).map_err(e)?;
                    root.draw(&Text::new(
                        text.clone(),
                        (x, y + l.th as i32 + 2 * BORDER + 2),
                        font(14),
                    ))
                    .map_err(e)?;
                }
                Cell::Empty(text) => {
                    root.draw(&Rectangle::new(outer, GREY.mix(0.3).filled()))
                        .map_err(e)?;
                    root.draw(&Text::new(
                        text.clone(),
                        (x + BORDER + 6, y + l.th as i32 / 2),
                        font(15),
                    ))
                    .map_err(e)?;
                }
            }
        }
    }
    let cy = HEAD_H + l.rows.len() as i32 * (l.cell_h() + GAP) + 6;
    for (i, line) in l.caption.iter().enumerate() {
        root.draw(&Text::new(
            line.clone(),
            (GAP, cy + 17 * i as i32),
            font(13).color(&RGBColor(60, 60, 60)),
        ))
        .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Renders the strip (PNG and SVG; the SVG embeds the thumbnails as PNG).
///
/// Errors: image lists shorter than the traversals, unreadable images, no
/// query to show.
pub fn strip(input: &StripInput, name: &Path) -> Result<Rendered> {
    let gt = input.gt;
    // The image lists hold one image per original frame; rows that stand for
    // other frames (`spl-extract --skip-bad`) show the image of their frame.
    let frames = gt.row_frames();
    for (what, list, n, skipped) in [
        (
            "reference images",
            input.reference_images,
            gt.n_reference(),
            frames.reference.as_ref(),
        ),
        (
            "query images",
            input.query_images,
            gt.n_query(),
            frames.query.as_ref(),
        ),
    ] {
        let ok = match skipped.and_then(|f| f.last()) {
            None => list.len() == n,
            Some(&last) => list.len() > last,
        };
        if !ok {
            return Err(Error::Shape {
                what: what.into(),
                expected: match skipped.and_then(|f| f.last()) {
                    None => format!("{n} images (one per frame)"),
                    Some(last) => format!("one image per original frame, at least {}", last + 1),
                },
                got: format!("{} images", list.len()),
            });
        }
    }
    let (rf, qf) = (|r| gt.reference_frame(r), |q| gt.query_frame(q));
    let places = evenly_spaced(&input.queries.indices, input.n_places);
    if places.is_empty() {
        return Err(Error::Empty("no query to show in the strip".into()));
    }
    // Thumbnail height from the first query image's aspect ratio.
    let first = &input.query_images[qf(places[0])];
    let (w0, h0) = image::image_dimensions(first).map_err(|e| Error::Image {
        path: first.clone(),
        source: e,
    })?;
    let th = ((TW as f64 * h0 as f64 / w0.max(1) as f64).round() as u32).clamp(24, 2 * TW);
    let size = (TW, th);
    let mut cols = vec!["query".to_string(), "true place".to_string()];
    cols.extend(input.methods.iter().map(|m| m.0.to_string()));
    let mut rows = Vec::new();
    for &q in &places {
        let mut cells = vec![Cell::Image(
            thumb(&input.query_images[qf(q)], size)?,
            GREY,
            format!("query {}", qf(q)),
        )];
        cells.push(match gt.true_place(q) {
            Some(r) => Cell::Image(
                thumb(&input.reference_images[rf(r)], size)?,
                GREY,
                format!("reference {}", rf(r)),
            ),
            None => Cell::Empty("no true place".into()),
        });
        for (_, m) in &input.methods {
            cells.push(match m.best[q] {
                Some(b) => {
                    let ok = gt.is_correct(q, b.reference);
                    Cell::Image(
                        thumb(&input.reference_images[rf(b.reference)], size)?,
                        if ok { GREEN } else { RED },
                        format!(
                            "reference {} ({})",
                            rf(b.reference),
                            if ok { "correct" } else { "wrong" }
                        ),
                    )
                }
                None => Cell::Empty("no match".into()),
            });
        }
        rows.push((format!("place {}", rows.len() + 1), cells));
    }
    let layout = Layout {
        th,
        cols,
        rows,
        title: input.title.clone(),
        caption: input.caption.clone(),
    };
    let dim = layout.size();
    let plot_err = |reason: String| Error::Plot {
        path: name.into(),
        reason,
    };
    let mut buf = vec![255u8; (dim.0 * dim.1 * 3) as usize];
    draw(
        BitMapBackend::with_buffer(&mut buf, dim).into_drawing_area(),
        &layout,
    )
    .map_err(plot_err)?;
    let png = encode_png(buf, dim, name)?;
    let mut svg = String::new();
    draw(
        SVGBackend::with_string(&mut svg, dim).into_drawing_area(),
        &layout,
    )
    .map_err(plot_err)?;
    Ok(Rendered { png, svg })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evenly_spaced_includes_both_ends() {
        let v: Vec<usize> = (9..200).collect();
        let s = evenly_spaced(&v, 10);
        assert_eq!(s.len(), 10);
        assert_eq!((s[0], s[9]), (9, 199));
        assert_eq!(evenly_spaced(&[1, 2, 3], 10), vec![1, 2, 3]);
        assert!(evenly_spaced(&[], 10).is_empty());
    }
}
