//! Figures with `plotters`, as PNG (300 dpi) and SVG (real text): PR
//! curves (all methods, and each group of methods), AUC against tolerance,
//! the AUC summary dot plot, AUC against TW, a perturbation's level or
//! deployment latency (paper Fig. 1). One style for all of them
//! ([`style`]); the parts of each are laid out ([`layout`]) so that the
//! legend and the caption stay off the axes and on the canvas, and every
//! render returns where they went ([`layout::Drawn`]) to be checked. The
//! provenance of a figure (its inputs' SHA-256, the tools' versions) goes
//! into a sidecar beside it, not onto the image.
//!
//! Text is drawn with `plotters`' pure-Rust `ab_glyph` renderer from a
//! TrueType file loaded at run time ([`load_font`]): `--font FILE`, else
//! `SPL_FONT`, else a list of common system locations (on Debian and Ubuntu,
//! `apt-get install fonts-dejavu-core` provides the first one). No system
//! library (fontconfig, FreeType) is linked.

use crate::error::{Error, Result};
use crate::report::Outputs;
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
pub(crate) const FAMILY: &str = "sans-serif";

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

mod charts;
mod dots;
mod draw;
pub mod layout;
mod line;
pub mod style;
#[cfg(test)]
mod tests;

pub use charts::{
    auc_summary_chart, auc_vs_latency_chart, auc_vs_level_chart, auc_vs_tolerance_chart,
    auc_vs_tw_chart, caption, constant_methods, points_caption, pr_chart, pr_group_charts,
    provenance, short_caption, Captions,
};
pub use dots::{DotChart, DotRow};
pub use layout::{Drawn, LegendAt};
pub use line::{LineChart, Series};
pub use style::{FigureSize, Group};

/// A figure rendered both ways.
pub struct Rendered {
    pub png: Vec<u8>,
    pub svg: String,
}

/// A figure of any kind.
#[derive(Clone, Debug, PartialEq)]
pub enum Figure {
    Line(LineChart),
    Dots(DotChart),
}

impl From<LineChart> for Figure {
    fn from(c: LineChart) -> Figure {
        Figure::Line(c)
    }
}

impl From<DotChart> for Figure {
    fn from(c: DotChart) -> Figure {
        Figure::Dots(c)
    }
}

impl Figure {
    /// Size in pixels (at [`style::DPI`]).
    pub fn pixels(&self) -> (u32, u32) {
        match self {
            Figure::Line(c) => c.size.pixels(),
            Figure::Dots(c) => c.size().pixels(),
        }
    }

    /// Printed size in centimetres.
    pub fn size_cm(&self) -> (f64, f64) {
        let s = match self {
            Figure::Line(c) => c.size,
            Figure::Dots(c) => c.size(),
        };
        (s.width_cm(), s.height_cm())
    }

    /// The lines of the figure's provenance sidecar.
    pub fn provenance(&self) -> &[String] {
        match self {
            Figure::Line(c) => &c.provenance,
            Figure::Dots(c) => &c.provenance,
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
    ) -> std::result::Result<Drawn, String> {
        match self {
            Figure::Line(c) => line::draw_line_chart(root, c),
            Figure::Dots(c) => dots::draw_dot_chart(root, c),
        }
    }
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
    let mut out = Vec::new();
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut out,
        image::codecs::png::CompressionType::Default,
        image::codecs::png::FilterType::Adaptive,
    );
    img.write_with_encoder(enc).map_err(|e| Error::Image {
        path: path.into(),
        source: e,
    })?;
    Ok(out)
}

/// CRC-32 (ISO 3309, as PNG chunks use).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// `png` with a `pHYs` chunk saying [`style::DPI`], after its header.
fn with_dpi(png: Vec<u8>) -> Vec<u8> {
    // Signature (8) + IHDR (4 length + 4 type + 13 data + 4 CRC).
    const AFTER_IHDR: usize = 8 + 25;
    if png.len() < AFTER_IHDR || &png[12..16] != b"IHDR" {
        return png;
    }
    let ppm = (style::DPI / 0.0254).round() as u32;
    let mut chunk = b"pHYs".to_vec();
    chunk.extend(ppm.to_be_bytes());
    chunk.extend(ppm.to_be_bytes());
    chunk.push(1);
    let mut out = png[..AFTER_IHDR].to_vec();
    out.extend(9u32.to_be_bytes());
    out.extend(&chunk);
    out.extend(crc32(&chunk).to_be_bytes());
    out.extend(&png[AFTER_IHDR..]);
    out
}

/// The SVG's printed size in centimetres (its pixels stay its view box).
fn svg_in_cm(svg: String, (w, h): (u32, u32), (wcm, hcm): (f64, f64)) -> String {
    let from = format!("width=\"{w}\" height=\"{h}\"");
    let to = format!("width=\"{wcm:.2}cm\" height=\"{hcm:.2}cm\"");
    svg.replacen(&from, &to, 1)
}

/// Renders a figure to PNG and SVG (`name` is used in error messages), with
/// where its parts went on each.
pub fn render_drawn(fig: &Figure, name: &Path) -> Result<(Rendered, [Drawn; 2])> {
    let plot_err = |reason: String| Error::Plot {
        path: name.into(),
        reason,
    };
    let size = fig.pixels();
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    let png_drawn = fig
        .draw(BitMapBackend::with_buffer(&mut buf, size).into_drawing_area())
        .map_err(plot_err)?;
    let text = fig.provenance().join("\n");
    let png = with_text(with_dpi(encode_png(buf, size, name)?), &text);
    let mut svg = String::new();
    let svg_drawn = fig
        .draw(SVGBackend::with_string(&mut svg, size).into_drawing_area())
        .map_err(plot_err)?;
    let svg = svg_with_desc(svg_in_cm(svg, size, fig.size_cm()), &text);
    Ok((Rendered { png, svg }, [png_drawn, svg_drawn]))
}

/// Renders a figure to PNG and SVG (`name` is used in error messages).
pub fn render(fig: &Figure, name: &Path) -> Result<Rendered> {
    render_drawn(fig, name).map(|(r, _)| r)
}

/// The sidecar of a figure's provenance: `STEM.provenance.txt`.
pub fn provenance_file(stem: &str) -> String {
    format!("{stem}.provenance.txt")
}

/// The provenance sidecar's text.
pub fn provenance_text(lines: &[String]) -> String {
    lines.join("\n") + "\n"
}

/// Writes a rendered figure as `STEM.png` and `STEM.svg` into `out`
/// (created when missing); returns the paths written. Without `force`,
/// refuses (before writing anything) when either exists. The figure's
/// provenance rides in the files' metadata (PNG `iTXt`, SVG `<desc>`),
/// not on the image; [`provenance_file`] is the sidecar that shows it.
pub fn write_chart(fig: &Figure, out: &Path, stem: &str, force: bool) -> Result<Vec<PathBuf>> {
    let r = render(fig, &out.join(stem))?;
    let mut files = Outputs::default();
    files.add(out.join(format!("{stem}.png")), r.png);
    files.add(out.join(format!("{stem}.svg")), r.svg);
    files.write(force)?;
    Ok(files.paths().map(Path::to_path_buf).collect())
}

/// `png` with an `iTXt` chunk (keyword `Comment`) holding `text`, after
/// its header.
fn with_text(png: Vec<u8>, text: &str) -> Vec<u8> {
    const AFTER_IHDR: usize = 8 + 25;
    if text.is_empty() || png.len() < AFTER_IHDR || &png[12..16] != b"IHDR" {
        return png;
    }
    let mut chunk = b"iTXt".to_vec();
    chunk.extend(b"Comment\0\0\0\0\0");
    chunk.extend(text.as_bytes());
    let mut out = png[..AFTER_IHDR].to_vec();
    out.extend(((chunk.len() - 4) as u32).to_be_bytes());
    out.extend(&chunk);
    out.extend(crc32(&chunk).to_be_bytes());
    out.extend(&png[AFTER_IHDR..]);
    out
}

/// `svg` with `text` as its `<desc>`, after the opening tag.
fn svg_with_desc(svg: String, text: &str) -> String {
    let Some(end) = svg
        .find("<svg")
        .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
    else {
        return svg;
    };
    if text.is_empty() {
        return svg;
    }
    let esc = text
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    format!("{}\n<desc>{esc}</desc>{}", &svg[..end], &svg[end..])
}
