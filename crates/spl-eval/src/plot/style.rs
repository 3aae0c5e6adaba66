//! The one figure style of the report and of `spl-eval`'s figures: sizes
//! at print resolution, fonts in points, and the methods' groups, each
//! drawn with its own line style and a colour-blind-safe palette.

use plotters::style::RGBColor;

/// Dots per inch of the PNGs (print resolution).
pub const DPI: f64 = 300.0;

/// Pixels (at [`DPI`]) of `pt` typographic points.
pub fn pt(pt: f64) -> f64 {
    pt * DPI / 72.0
}

/// Pixels (at [`DPI`]) of `cm` centimetres.
pub fn cm(cm: f64) -> u32 {
    (cm / 2.54 * DPI).round() as u32
}

/// A figure's printed size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FigureSize {
    /// One column of a two-column paper: 8.5 cm wide.
    Column { height_cm: f64 },
    /// Across both columns (or a slide): 17.8 cm wide.
    Wide { height_cm: f64 },
}

impl FigureSize {
    /// Width in centimetres.
    pub fn width_cm(self) -> f64 {
        match self {
            FigureSize::Column { .. } => 8.5,
            FigureSize::Wide { .. } => 17.8,
        }
    }

    /// Height in centimetres.
    pub fn height_cm(self) -> f64 {
        match self {
            FigureSize::Column { height_cm } | FigureSize::Wide { height_cm } => height_cm,
        }
    }

    /// Size in pixels at [`DPI`].
    pub fn pixels(self) -> (u32, u32) {
        (cm(self.width_cm()), cm(self.height_cm()))
    }
}

/// Font sizes in points (readable at one column width once printed).
pub const TITLE_PT: f64 = 8.0;
pub const AXIS_PT: f64 = 7.0;
pub const TICK_PT: f64 = 6.5;
pub const LEGEND_PT: f64 = 6.5;
pub const CAPTION_PT: f64 = 6.0;

/// The three groups of methods, each drawn with its own line style.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Group {
    /// SPL, its ablations and augmented variants, and the learned baseline
    /// (BL-DeepSeqSLAM): solid lines.
    Learned,
    /// The paper's classical methods: dashed lines.
    Classical,
    /// Beyond the paper (the fusion filter): dotted lines.
    Beyond,
}

impl Group {
    pub const ALL: [Group; 3] = [Group::Learned, Group::Classical, Group::Beyond];

    /// The group of a method from its label, as the report and `spl-eval`
    /// name methods: `SPL…`, `BL-…` and `…DeepSeqSLAM…` are learned,
    /// `Fusion…` is beyond the paper, anything else is classical.
    pub fn of_label(label: &str) -> Group {
        if label.starts_with("Fusion") {
            Group::Beyond
        } else if label.starts_with("SPL")
            || label.starts_with("BL")
            || label.contains("DeepSeqSLAM")
        {
            Group::Learned
        } else {
            Group::Classical
        }
    }

    /// The legend's heading of the group.
    pub fn heading(self) -> &'static str {
        match self {
            Group::Learned => "Learned (SPL, ablations, BL)",
            Group::Classical => "Classical",
            Group::Beyond => "Beyond the paper",
        }
    }

    /// The group's short name.
    pub fn short(self) -> &'static str {
        match self {
            Group::Learned => "Learned",
            Group::Classical => "Classical",
            Group::Beyond => "Beyond the paper",
        }
    }

    /// A file-name word for the group (`pr-learned.png`).
    pub fn key(self) -> &'static str {
        match self {
            Group::Learned => "learned",
            Group::Classical => "classical",
            Group::Beyond => "beyond",
        }
    }

    /// Colours of the group's methods, in order. Learned: Okabe–Ito;
    /// classical: Paul Tol's muted scheme and a brown; beyond the paper:
    /// black and grey. Each group's colours are distinct; across groups the
    /// line style tells them apart.
    pub fn palette(self) -> &'static [RGBColor] {
        match self {
            Group::Learned => &[
                RGBColor(213, 94, 0),
                RGBColor(0, 114, 178),
                RGBColor(0, 158, 115),
                RGBColor(204, 121, 167),
                RGBColor(230, 159, 0),
                RGBColor(86, 180, 233),
                RGBColor(0, 0, 0),
            ],
            Group::Classical => &[
                RGBColor(51, 34, 136),
                RGBColor(204, 102, 119),
                RGBColor(17, 119, 51),
                RGBColor(136, 34, 85),
                RGBColor(68, 170, 153),
                RGBColor(153, 153, 51),
                RGBColor(170, 68, 153),
                RGBColor(136, 204, 238),
                RGBColor(221, 204, 119),
                RGBColor(120, 72, 24),
            ],
            Group::Beyond => &[RGBColor(0, 0, 0), RGBColor(110, 110, 110)],
        }
    }

    /// Dash and gap lengths in points; `None` for a solid line.
    pub fn dash_pt(self) -> Option<(f64, f64)> {
        match self {
            Group::Learned => None,
            Group::Classical => Some((3.0, 1.5)),
            Group::Beyond => Some((0.8, 1.0)),
        }
    }

    /// Line width in points.
    pub fn width_pt(self) -> f64 {
        match self {
            Group::Learned => 1.1,
            Group::Classical => 0.9,
            Group::Beyond => 1.3,
        }
    }
}

/// Marker shapes, cycled within a group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
    Cross,
    InvTriangle,
}

const MARKERS: [Marker; 6] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::Diamond,
    Marker::Cross,
    Marker::InvTriangle,
];

/// How one series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeriesStyle {
    pub colour: RGBColor,
    /// Width in pixels.
    pub width: u32,
    /// Dash and gap in pixels; `None` for solid.
    pub dash: Option<(u32, u32)>,
    pub marker: Marker,
    /// Marker radius in pixels; 0 for none.
    pub marker_size: u32,
    /// Draw the marker as an outline (so one drawn under it shows).
    pub hollow: bool,
}

/// The style of the `index`-th method of `group`; a constant reference
/// line (`reference`) is thin and dashed whatever its group.
pub fn series_style(group: Group, index: usize, reference: bool) -> SeriesStyle {
    let palette = group.palette();
    let px = |v: f64| pt(v).round().max(1.0) as u32;
    let dash = if reference {
        Some((2.0, 2.0))
    } else {
        group.dash_pt()
    };
    SeriesStyle {
        colour: palette[index % palette.len()],
        width: if reference {
            px(0.6)
        } else {
            px(group.width_pt())
        },
        dash: dash.map(|(d, g)| (px(d), px(g))),
        marker: MARKERS[index % MARKERS.len()],
        marker_size: if reference { 0 } else { px(1.8) },
        hollow: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_s_labels_fall_into_their_groups() {
        for l in [
            "SPL",
            "SPL-descriptors-only",
            "SPL-positions-only",
            "SPL-noise-aug",
            "BL-DeepSeqSLAM",
        ] {
            assert_eq!(Group::of_label(l), Group::Learned, "{l}");
        }
        for l in ["Pairwise", "SeqSLAM-cosine", "DD", "ABLE", "VPR", "MCN"] {
            assert_eq!(Group::of_label(l), Group::Classical, "{l}");
        }
        for l in ["Fusion", "Fusion-descriptors-only"] {
            assert_eq!(Group::of_label(l), Group::Beyond, "{l}");
        }
    }

    #[test]
    fn colours_within_a_group_are_distinct() {
        for g in Group::ALL {
            let p = g.palette();
            for (i, a) in p.iter().enumerate() {
                for b in &p[i + 1..] {
                    assert_ne!(a, b, "{g:?}");
                }
            }
        }
        // The report's largest group (10 classical methods) gets 10 colours.
        assert!(Group::Classical.palette().len() >= 10);
    }
}
