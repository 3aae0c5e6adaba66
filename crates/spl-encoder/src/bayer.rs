//! Demosaicing raw Bayer images into RGB.
//!
//! Some cameras record one colour per pixel through a colour filter array
//! (CFA): a 2×2 cell of red, green, green and blue repeated over the sensor.
//! Oxford RobotCar's centre stereo camera (Bumblebee XB3) stores its frames
//! so, as single-channel PNGs with the cell G B / R G (`gbrg`); read as grey,
//! the network would see the mosaic, not the colour image.
//!
//! The demosaic here is bilinear at full resolution, the standard one: each
//! pixel keeps its own colour, and each missing colour is the mean of the
//! pixels of that colour in its 3×3 neighbourhood (on a Bayer grid this is
//! exactly bilinear interpolation: two neighbours for red or blue at a
//! green site, four diagonals for red at blue and blue at red, four
//! horizontal/vertical neighbours for green). At the border the
//! neighbourhood is cut to the image, so the mean is over the neighbours
//! that exist; every clipped neighbourhood of an image of at least 2×2
//! pixels holds a whole 2×2 cell, so every colour is always defined, and
//! odd sizes need no special case. Values are rounded to the nearest 8-bit
//! level (16-bit input is divided by 257, mapping 65,535 to 255); a region
//! of one flat colour comes back exactly.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A Bayer pattern, named by the colours of its top-left 2×2 cell in
/// reading order (top-left, top-right, bottom-left, bottom-right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Bayer {
    /// R G / G B.
    Rggb,
    /// B G / G R.
    Bggr,
    /// G R / B G.
    Grbg,
    /// G B / R G (Oxford RobotCar's Bumblebee XB3 stereo camera).
    Gbrg,
}

/// Colour channel indices in an RGB pixel.
const R: usize = 0;
const G: usize = 1;
const B: usize = 2;

impl Bayer {
    /// Every pattern.
    pub const ALL: [Bayer; 4] = [Bayer::Rggb, Bayer::Bggr, Bayer::Grbg, Bayer::Gbrg];

    /// The lowercase name (`gbrg`), as the command-line option spells it.
    pub fn name(self) -> &'static str {
        match self {
            Bayer::Rggb => "rggb",
            Bayer::Bggr => "bggr",
            Bayer::Grbg => "grbg",
            Bayer::Gbrg => "gbrg",
        }
    }

    /// The channels of the 2×2 cell in reading order.
    fn cell(self) -> [usize; 4] {
        match self {
            Bayer::Rggb => [R, G, G, B],
            Bayer::Bggr => [B, G, G, R],
            Bayer::Grbg => [G, R, B, G],
            Bayer::Gbrg => [G, B, R, G],
        }
    }

    /// The channel (0 red, 1 green, 2 blue) the sensor records at `(x, y)`.
    pub fn channel_at(self, x: u32, y: u32) -> usize {
        self.cell()[((y % 2) * 2 + (x % 2)) as usize]
    }
}

impl fmt::Display for Bayer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Demosaics a `width × height` single-channel mosaic (row-major) into 8-bit
/// RGB, bilinearly (see the module notes). `divisor` maps the samples to
/// 8 bits: 1 for 8-bit samples, 257 for 16-bit ones. The caller checks that
/// `raw` holds `width × height` samples and that both sides are at least 2.
pub fn demosaic<T: Copy + Into<u32>>(
    raw: &[T],
    width: u32,
    height: u32,
    pattern: Bayer,
    divisor: u32,
) -> image::RgbImage {
    assert_eq!(raw.len(), width as usize * height as usize, "mosaic size");
    assert!(
        width >= 2 && height >= 2,
        "a mosaic needs at least 2×2 pixels"
    );
    let at = |x: u32, y: u32| -> u32 { raw[(y * width + x) as usize].into() };
    // Rounds sum / (count · divisor) to the nearest integer.
    let level = |sum: u32, count: u32| -> u8 {
        let d = count * divisor;
        ((2 * sum as u64 + d as u64) / (2 * d as u64)) as u8
    };
    let mut out = image::RgbImage::new(width, height);
    for y in 0..height {
        let rows = y.saturating_sub(1)..=(y + 1).min(height - 1);
        for x in 0..width {
            let cols = x.saturating_sub(1)..=(x + 1).min(width - 1);
            let own = pattern.channel_at(x, y);
            let (mut sum, mut count) = ([0u32; 3], [0u32; 3]);
            for yy in rows.clone() {
                for xx in cols.clone() {
                    let c = pattern.channel_at(xx, yy);
                    sum[c] += at(xx, yy);
                    count[c] += 1;
                }
            }
            sum[own] = at(x, y);
            count[own] = 1;
            out.put_pixel(x, y, image::Rgb([0, 1, 2].map(|c| level(sum[c], count[c]))));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{Rgb, RgbImage};

    /// The mosaic a sensor with `pattern` would record of `img`.
    fn mosaic(img: &RgbImage, pattern: Bayer) -> Vec<u8> {
        img.enumerate_pixels()
            .map(|(x, y, p)| p.0[pattern.channel_at(x, y)])
            .collect()
    }

    /// Four flat quadrants of distinct colours, with odd sides.
    fn quadrants(w: u32, h: u32) -> RgbImage {
        const COLOURS: [[u8; 3]; 4] = [[200, 40, 10], [20, 180, 60], [30, 70, 220], [250, 250, 5]];
        RgbImage::from_fn(w, h, |x, y| {
            Rgb(COLOURS[(2 * (y >= h / 2) as usize) + (x >= w / 2) as usize])
        })
    }

    #[test]
    fn pattern_names_put_each_colour_where_the_name_says() {
        // Top-left, top-right, bottom-left, bottom-right of the 2×2 cell.
        let cell = |p: Bayer| {
            [(0, 0), (1, 0), (0, 1), (1, 1)]
                .map(|(x, y)| ['R', 'G', 'B'][p.channel_at(x, y)])
                .iter()
                .collect::<String>()
        };
        for p in Bayer::ALL {
            assert_eq!(cell(p).to_lowercase(), p.name());
            // The cell repeats.
            assert_eq!(p.channel_at(4, 6), p.channel_at(0, 0));
            assert_eq!(p.channel_at(7, 3), p.channel_at(1, 1));
        }
        assert_eq!(cell(Bayer::Gbrg), "GBRG");
        assert_eq!(Bayer::Gbrg.to_string(), "gbrg");
    }

    #[test]
    fn flat_regions_come_back_exactly_and_edges_approximately() {
        let (w, h) = (21, 15);
        let img = quadrants(w, h);
        for p in Bayer::ALL {
            let back = demosaic(&mosaic(&img, p), w, h, p, 1);
            let mut worst_edge = 0i32;
            for (x, y, got) in back.enumerate_pixels() {
                // Pixels whose 3×3 neighbourhood lies in one quadrant.
                let near_edge = x.abs_diff(w / 2) <= 1
                    || (x + 1).abs_diff(w / 2) <= 1
                    || y.abs_diff(h / 2) <= 1
                    || (y + 1).abs_diff(h / 2) <= 1;
                let want = img.get_pixel(x, y);
                if near_edge {
                    let d = (0..3)
                        .map(|c| (got.0[c] as i32 - want.0[c] as i32).abs())
                        .max()
                        .unwrap();
                    worst_edge = worst_edge.max(d);
                    // The recorded channel is kept as it was.
                    let c = p.channel_at(x, y);
                    assert_eq!(got.0[c], want.0[c], "{p} at ({x}, {y})");
                } else {
                    assert_eq!(got, want, "{p} at ({x}, {y})");
                }
            }
            // Across an edge a missing colour mixes both sides: off, but
            // never further than the two colours apart.
            assert!(worst_edge > 0 && worst_edge <= 245, "{p}: {worst_edge}");
        }
    }

    #[test]
    fn a_smooth_gradient_comes_back_closely() {
        let (w, h) = (32, 24);
        let img = RgbImage::from_fn(w, h, |x, y| {
            Rgb([(x * 8) as u8, (y * 10) as u8, (255 - x * 4 - y * 3) as u8])
        });
        for p in Bayer::ALL {
            let back = demosaic(&mosaic(&img, p), w, h, p, 1);
            // Inside, bilinear interpolation of a linear ramp is exact; at
            // the border the one-sided mean is off by at most the ramp's
            // step from one pixel to the next (10 levels here).
            for (x, y, got) in back.enumerate_pixels() {
                let inner = x > 0 && y > 0 && x + 1 < w && y + 1 < h;
                let tol = if inner { 0 } else { 10 };
                let want = img.get_pixel(x, y);
                for c in 0..3 {
                    let d = (got.0[c] as i32 - want.0[c] as i32).abs();
                    assert!(d <= tol, "{p} ({x}, {y}) channel {c}: {d}");
                }
            }
        }
    }

    #[test]
    fn a_mosaic_decoded_with_the_wrong_pattern_gives_other_colours() {
        let img = RgbImage::from_pixel(8, 6, Rgb([220, 90, 15]));
        let raw = mosaic(&img, Bayer::Gbrg);
        assert_eq!(
            demosaic(&raw, 8, 6, Bayer::Gbrg, 1).get_pixel(3, 3),
            &Rgb([220, 90, 15])
        );
        for wrong in [Bayer::Rggb, Bayer::Bggr, Bayer::Grbg] {
            let back = demosaic(&raw, 8, 6, wrong, 1);
            assert!(
                back.pixels().all(|p| p != &Rgb([220, 90, 15])),
                "{wrong} gave the colours back"
            );
        }
        // RGGB read as GBRG: red and blue sites become greens, and the
        // greens are read as red and blue.
        let raw = mosaic(&img, Bayer::Rggb);
        let back = demosaic(&raw, 8, 6, Bayer::Gbrg, 1);
        assert_ne!(back.get_pixel(3, 3).0[0], 220);
        assert_eq!(back.get_pixel(3, 3).0[0], 90);
    }

    #[test]
    fn sixteen_bit_samples_are_scaled_to_eight_bits() {
        let img = RgbImage::from_pixel(6, 4, Rgb([255, 128, 1]));
        let raw: Vec<u16> = mosaic(&img, Bayer::Bggr)
            .into_iter()
            .map(|v| v as u16 * 257)
            .collect();
        let back = demosaic(&raw, 6, 4, Bayer::Bggr, 257);
        assert!(back.pixels().all(|p| p == &Rgb([255, 128, 1])));
    }
}
