//! Drawing a [`Frame`]'s title, legend and caption, and markers, on any
//! `plotters` backend; each text's box is measured by the backend as it is
//! drawn.

use super::layout::{font, line_height, Frame, LegendSlot, Rect, Role, TextBox};
use super::style::{pt, Marker, SeriesStyle, CAPTION_PT, LEGEND_PT, TITLE_PT};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub(super) type DrawResult<T> = std::result::Result<T, String>;

pub(super) fn draw_err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws `text` with its top left at `at` and returns its box as the
/// backend measures it.
pub(super) fn text<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    role: Role,
    s: &str,
    at: (i32, i32),
    style: &TextStyle,
    line_h: u32,
) -> DrawResult<TextBox> {
    root.draw(&Text::new(s.to_string(), at, style.clone()))
        .map_err(draw_err)?;
    let (w, h) = root.estimate_text_size(s, style).map_err(draw_err)?;
    Ok(TextBox {
        role,
        text: s.into(),
        rect: Rect::new(at.0, at.1, w, h.max(line_h)),
    })
}

/// The title, caption and legend of `frame`; returns the texts' boxes and
/// the legend's box.
pub(super) fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frame: &Frame,
) -> DrawResult<(Vec<TextBox>, Option<Rect>)> {
    let mut boxes = Vec::new();
    let title = TextStyle::from(font(TITLE_PT, true)).color(&BLACK);
    for (l, at) in &frame.title {
        boxes.push(text(
            root,
            Role::Title,
            l,
            *at,
            &title,
            line_height(TITLE_PT),
        )?);
    }
    let cap = TextStyle::from(font(CAPTION_PT, false)).color(&RGBColor(70, 70, 70));
    for (l, at) in &frame.caption {
        boxes.push(text(
            root,
            Role::Caption,
            l,
            *at,
            &cap,
            line_height(CAPTION_PT),
        )?);
    }
    let Some((r, slots)) = &frame.legend else {
        return Ok((boxes, None));
    };
    let edge = RGBColor(150, 150, 150).stroke_width(2);
    root.draw(&Rectangle::new([(r.x0, r.y0), (r.x1 - 1, r.y1 - 1)], edge))
        .map_err(draw_err)?;
    for s in slots {
        boxes.push(legend_slot(root, s)?);
    }
    Ok((boxes, Some(*r)))
}

fn legend_slot<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &LegendSlot,
) -> DrawResult<TextBox> {
    let lh = line_height(LEGEND_PT);
    // Text centred on its row, the box the row's.
    let centred = |style: TextStyle| -> DrawResult<TextBox> {
        let style = style.pos(Pos::new(HPos::Left, VPos::Center));
        let (x, y) = s.text_at;
        let mut t = text(
            root,
            Role::Legend,
            &s.entry.text,
            (x, y + lh as i32 / 2),
            &style,
            lh,
        )?;
        t.rect = Rect::new(x, y, t.rect.w(), lh);
        Ok(t)
    };
    let (Some(st), Some(sw)) = (&s.entry.style, &s.swatch) else {
        return centred(TextStyle::from(font(LEGEND_PT, true)).color(&BLACK));
    };
    let y = (sw.y0 + sw.y1) / 2;
    let (x0, x1) = (sw.x0 + 2, sw.x1 - 2);
    if s.entry.line {
        line(root, &[(x0, y), (x1, y)], st)?;
    }
    marker(root, ((x0 + x1) / 2, y), st)?;
    centred(TextStyle::from(font(LEGEND_PT, false)).color(&BLACK))
}

/// A polyline in pixels, solid or dashed as `st` says.
pub(super) fn line<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pts: &[(i32, i32)],
    st: &SeriesStyle,
) -> DrawResult<()> {
    let s = st.colour.stroke_width(st.width);
    match st.dash {
        None => root.draw(&PathElement::new(pts.to_vec(), s)),
        Some((d, g)) => root.draw(&DashedPathElement::new(pts.iter().copied(), d, g, s)),
    }
    .map_err(draw_err)
}

/// `st`'s marker centred on `c` (pixels).
pub(super) fn marker<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    st: &SeriesStyle,
) -> DrawResult<()> {
    if st.marker_size == 0 {
        return Ok(());
    }
    let r = st.marker_size as i32;
    let fill = if st.hollow {
        st.colour.stroke_width(pt(0.6).round().max(1.0) as u32)
    } else {
        st.colour.filled()
    };
    let open = st.colour.stroke_width((st.width / 2).max(2));
    let poly = |v: Vec<(i32, i32)>| {
        if st.hollow {
            let mut closed = v.clone();
            closed.push(v[0]);
            root.draw(&PathElement::new(closed, fill))
        } else {
            root.draw(&Polygon::new(v, fill))
        }
    };
    match st.marker {
        Marker::Circle => root.draw(&Circle::new((x, y), r, fill)),
        Marker::Square => root.draw(&Rectangle::new([(x - r, y - r), (x + r, y + r)], fill)),
        Marker::Triangle => poly(vec![(x, y - r - 1), (x + r + 1, y + r), (x - r - 1, y + r)]),
        Marker::InvTriangle => poly(vec![(x, y + r + 1), (x + r + 1, y - r), (x - r - 1, y - r)]),
        Marker::Diamond => poly(vec![
            (x, y - r - 2),
            (x + r + 1, y),
            (x, y + r + 2),
            (x - r - 1, y),
        ]),
        Marker::Cross => {
            let r = r + 1;
            root.draw(&PathElement::new(
                vec![(x - r, y - r), (x + r, y + r)],
                open,
            ))
            .and_then(|_| {
                root.draw(&PathElement::new(
                    vec![(x - r, y + r), (x + r, y - r)],
                    open,
                ))
            })
        }
    }
    .map_err(draw_err)
}

/// A drawing area's box in the backend's pixels.
pub(super) fn area_rect<DB: DrawingBackend, C: plotters::coord::CoordTranslate>(
    a: &DrawingArea<DB, C>,
) -> Rect {
    let (xs, ys) = a.get_pixel_range();
    Rect {
        x0: xs.start,
        y0: ys.start,
        x1: xs.end,
        y1: ys.end,
    }
}
