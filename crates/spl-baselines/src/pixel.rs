//! OpenSeqSLAM's pixel front-end (`openSeqSLAM.m`: `preprocessing`,
//! `patchNormalize`), so SeqSLAM runs on raw images without any CNN.
//!
//! Per image: grey (`rgb2gray`), optionally resize (`imresize`, Lanczos3),
//! then patch normalisation over non-overlapping `s × s` patches:
//! `127 + round((p − mean)/std)` stored as uint8, standard deviation with N − 1.
//! The result, one row of `height·width` values 0…255 per frame, is what
//! [`crate::seqslam`] compares with [`crate::Difference::Sad`].
//!
//! # Conventions
//!
//! - **Grey**: MATLAB's `rgb2gray` weights (0.298936021293775, 0.587043074451121,
//!   0.114020904255103), rounded; grey images are used as they are.
//! - **Flat patches** (SPEC §9): a patch with standard deviation 0 (black tunnel
//!   frames) gives `(p − mean)/0 = NaN` in OpenSeqSLAM, and MATLAB stores NaN
//!   into a uint8 image as **0**; so does this front-end (documented, no NaN).
//! - Pixels outside whole patches (when a side is not a multiple of `s`) keep
//!   their grey value, as in `patchNormalize` (its loops cover whole patches only).
//! - **Resize** uses the `image` crate's Lanczos3, which is close to but not
//!   bit-identical with MATLAB's `imresize(…, 'lanczos3')` (antialiasing
//!   kernels differ slightly). Nordland 64×32 needs no resize.
//! - Files of a folder are listed by [`spl_core::images`]: natural order
//!   (`img2` before `img10`), hidden files skipped.

use crate::error::{Error, Result};
use crate::validate;
use image::imageops::FilterType;
use ndarray::Array2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Parameters of the pixel front-end, with OpenSeqSLAM's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PixelParams {
    resize: Option<(u32, u32)>,
    patch: usize,
    patch_normalise: bool,
}

impl Default for PixelParams {
    fn default() -> Self {
        PixelParams {
            resize: None,
            patch: 8,
            patch_normalise: true,
        }
    }
}

impl PixelParams {
    /// OpenSeqSLAM's defaults (no resize, 8×8 patch normalisation).
    pub fn new() -> Self {
        Self::default()
    }

    /// Resize every image to `width × height` first. Default none
    /// (`params.DO_RESIZE = 0`); OpenSeqSLAM's size when resizing is 64×32
    /// (`params.downsample.size = [32 64]`, height then width).
    pub fn resize(mut self, size: Option<(u32, u32)>) -> Self {
        self.resize = size;
        self
    }

    /// Side of the normalisation patches. Default 8 (`params.normalization.sideLength = 8`).
    pub fn patch(mut self, s: usize) -> Self {
        self.patch = s;
        self
    }

    /// Whether to patch-normalise. Default on (`params.DO_PATCHNORMALIZATION = 1`).
    pub fn patch_normalise(mut self, on: bool) -> Self {
        self.patch_normalise = on;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> spl_core::Result<PixelFrontEnd> {
        if self.patch_normalise && self.patch < 2 {
            return Err(validate::param(
                "patch",
                self.patch,
                "must be at least 2 (a standard deviation needs two pixels)",
            ));
        }
        if let Some((w, h)) = self.resize {
            if w == 0 || h == 0 {
                return Err(validate::param(
                    "resize",
                    format!("{w}x{h}"),
                    "sides must be positive",
                ));
            }
        }
        Ok(PixelFrontEnd {
            params: self.clone(),
        })
    }
}

/// Bumped when the recipe of [`PixelFrontEnd::descriptors`] changes (the
/// driver keys its pixel-descriptor stages by it).
pub const DESCRIPTORS_VERSION: u32 = 1;

/// Validated pixel front-end.
#[derive(Debug, Clone)]
pub struct PixelFrontEnd {
    params: PixelParams,
}

/// A traversal after the front-end: one row per frame, and the files it came from.
#[derive(Debug, Clone)]
pub struct PixelTraversal {
    /// `[frames × (height·width)]`, values 0…255.
    pub pixels: Array2<f32>,
    pub files: Vec<PathBuf>,
    /// Image size after the front-end, `(width, height)`.
    pub size: (u32, u32),
}

/// MATLAB's `rgb2gray` of one pixel, rounded.
pub fn rgb2gray(r: u8, g: u8, b: u8) -> u8 {
    let y =
        0.298936021293775 * r as f64 + 0.587043074451121 * g as f64 + 0.114020904255103 * b as f64;
    y.round().clamp(0.0, 255.0) as u8
}

/// OpenSeqSLAM's `patchNormalize` (mode 1) on a row-major grey image, in place.
pub fn patch_normalise(img: &mut [u8], width: usize, height: usize, s: usize) {
    let mut p = vec![0f64; s * s];
    for y0 in (0..height / s * s).step_by(s) {
        for x0 in (0..width / s * s).step_by(s) {
            for dy in 0..s {
                for dx in 0..s {
                    p[dy * s + dx] = img[(y0 + dy) * width + x0 + dx] as f64;
                }
            }
            let n = p.len() as f64;
            let mean = p.iter().sum::<f64>() / n;
            let std = (p.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            for dy in 0..s {
                for dx in 0..s {
                    let z = 127.0 + ((p[dy * s + dx] - mean) / std).round();
                    // MATLAB's uint8(): saturate, and NaN (a flat patch) → 0.
                    img[(y0 + dy) * width + x0 + dx] = if z.is_nan() {
                        0
                    } else {
                        z.clamp(0.0, 255.0) as u8
                    };
                }
            }
        }
    }
}

impl PixelFrontEnd {
    /// The validated parameters.
    pub fn params(&self) -> &PixelParams {
        &self.params
    }

    /// One image through the front-end: `(pixels row-major, width, height)`.
    pub fn process_image(&self, path: &Path) -> Result<(Vec<u8>, u32, u32)> {
        let img = image::open(path).map_err(|source| Error::Image {
            path: path.into(),
            source,
        })?;
        let grey = match img {
            image::DynamicImage::ImageLuma8(g) => g,
            other => {
                let rgb = other.to_rgb8();
                image::GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
                    let p = rgb.get_pixel(x, y).0;
                    image::Luma([rgb2gray(p[0], p[1], p[2])])
                })
            }
        };
        let grey = match self.params.resize {
            Some((w, h)) if (w, h) != grey.dimensions() => {
                image::imageops::resize(&grey, w, h, FilterType::Lanczos3)
            }
            _ => grey,
        };
        let (w, h) = grey.dimensions();
        let mut px = grey.into_raw();
        if self.params.patch_normalise {
            patch_normalise(&mut px, w as usize, h as usize, self.params.patch);
        }
        Ok((px, w, h))
    }

    /// Every image of a folder, in parallel, listed by
    /// [`spl_core::images::list_images`] (natural order; `.png`, `.jpg`,
    /// `.jpeg`; hidden files skipped).
    pub fn load_folder(&self, dir: &Path) -> Result<PixelTraversal> {
        let files = spl_core::images::list_images(dir)?;
        self.load_files(files)
    }

    /// Pixel descriptors of `files` for the methods that read descriptors
    /// (the learned models, Delta Descriptors on the 64×32 Nordland
    /// mirror): this front-end's grey patch-normalised pixels (`127 +
    /// round(z)`), centred by subtracting 127 (so a pixel is its patch
    /// z-score), flattened row-major and L2-normalised, `[frames ×
    /// (width·height)]`. The recipe's version is [`DESCRIPTORS_VERSION`].
    pub fn descriptors(&self, files: Vec<PathBuf>) -> Result<Array2<f32>> {
        let t = self.load_files(files)?;
        let centred = t.pixels.mapv(|p| p - 127.0);
        Ok(spl_core::l2_normalize_rows(centred.view()))
    }

    /// The given images, in the given order, in parallel. All must have one size
    /// after the front-end.
    pub fn load_files(&self, files: Vec<PathBuf>) -> Result<PixelTraversal> {
        let imgs: Vec<(Vec<u8>, u32, u32)> = files
            .par_iter()
            .map(|f| self.process_image(f))
            .collect::<Result<_>>()?;
        let (w, h) = match imgs.first() {
            Some((_, w, h)) => (*w, *h),
            None => {
                return Err(Error::NoImages {
                    path: PathBuf::from("(no files given)"),
                })
            }
        };
        let dim = (w * h) as usize;
        let mut pixels = Array2::<f32>::zeros((imgs.len(), dim));
        for (t, ((px, iw, ih), f)) in imgs.iter().zip(&files).enumerate() {
            if (*iw, *ih) != (w, h) {
                return Err(Error::ImageSize {
                    path: f.clone(),
                    expected: format!("{w}x{h}"),
                    got: format!("{iw}x{ih}"),
                });
            }
            for (o, &v) in pixels.row_mut(t).iter_mut().zip(px) {
                *o = v as f32;
            }
        }
        Ok(PixelTraversal {
            pixels,
            files,
            size: (w, h),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patch_normalisation_by_hand() {
        // One 2×2 patch [0, 2, 4, 6]: mean 3, std √(20/3) = 2.582 → z = −1.16, −0.39, 0.39, 1.16.
        let mut img = vec![0u8, 2, 4, 6];
        patch_normalise(&mut img, 2, 2, 2);
        assert_eq!(img, vec![126, 127, 127, 128]);
        // A flat patch is NaN in OpenSeqSLAM, stored as 0 by MATLAB's uint8().
        let mut flat = vec![9u8; 4];
        patch_normalise(&mut flat, 2, 2, 2);
        assert_eq!(flat, vec![0; 4]);
        // Pixels outside whole patches keep their value (3×2 image, 2×2 patches).
        let mut img = vec![0u8, 2, 50, 4, 6, 60];
        patch_normalise(&mut img, 3, 2, 2);
        assert_eq!(img, vec![126, 127, 50, 127, 128, 60]);
    }

    #[test]
    fn grey_of_equal_channels_is_the_channel() {
        for v in [0u8, 1, 127, 128, 254, 255] {
            assert_eq!(rgb2gray(v, v, v), v);
        }
        assert_eq!(rgb2gray(255, 0, 0), 76);
    }

    #[test]
    fn loads_a_folder_in_natural_order() {
        let dir = tempfile::tempdir().unwrap();
        for (i, v) in [(10u32, 200u8), (2, 100), (1, 50)] {
            let img = image::GrayImage::from_fn(16, 8, |x, y| {
                image::Luma([v.wrapping_add((x * 3 + y) as u8)])
            });
            img.save(dir.path().join(format!("f{i}.png"))).unwrap();
        }
        let fe = PixelParams::new().check().unwrap();
        let t = fe.load_folder(dir.path()).unwrap();
        assert_eq!(t.pixels.dim(), (3, 128));
        let names: Vec<_> = t
            .files
            .iter()
            .map(|f| f.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(names, vec!["f1.png", "f2.png", "f10.png"]);
        let r = PixelParams::new()
            .resize(Some((8, 4)))
            .patch(4)
            .check()
            .unwrap();
        assert_eq!(r.load_folder(dir.path()).unwrap().pixels.dim(), (3, 32));
        assert!(PixelParams::new()
            .patch(1)
            .check()
            .unwrap_err()
            .to_string()
            .contains("patch = 1"));
    }
}
