//! From an image file to a normalised `[3, H, W]` float tensor.
//!
//! The paper feeds 224×224 RGB images (SPEC §3). Resizing uses the `image`
//! crate's triangle (bilinear) filter, which low-pass filters when shrinking
//! as PIL's bilinear resize does. The normalisation comes from the weights'
//! manifest: PyTorch-trained weights expect RGB in [0, 1] with ImageNet mean
//! and std; Caffe-style weights (such as HED) expect BGR in 0…255 minus a
//! per-channel mean. Raw Bayer images are demosaiced at full resolution
//! first when the caller names their pattern ([`load_image`]).

use crate::bayer::{self, Bayer};
use crate::error::{Error, Result};
use image::imageops::FilterType;
use image::{DynamicImage, RgbImage};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// ImageNet channel means (RGB, [0, 1] scale), as used by torchvision.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet channel standard deviations (RGB, [0, 1] scale).
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

pub use crate::manifest::InputNorm;

/// How an image is brought to the network's input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Resize {
    /// Resize to exactly `width × height`, ignoring the aspect ratio (the paper: 224×224).
    Exact { width: u32, height: u32 },
    /// Resize so the shorter side is `size`, keeping the aspect ratio (no crop).
    ShorterSide { size: u32 },
    /// Feed the image at its own size.
    Native,
}

impl Default for Resize {
    fn default() -> Self {
        Resize::Exact {
            width: 224,
            height: 224,
        }
    }
}

impl Resize {
    /// How much this resize stretches an image of `width × height`: the ratio
    /// of the output's aspect ratio to the input's, minus one (0 when kept;
    /// 0.33 when a 4:3 image is squashed to a square). Only `Exact` changes it.
    pub fn aspect_change(&self, width: u32, height: u32) -> f64 {
        match *self {
            Resize::Exact {
                width: w,
                height: h,
            } if width > 0 && height > 0 => {
                let out = f64::from(w) / f64::from(h);
                let inp = f64::from(width) / f64::from(height);
                (out / inp).max(inp / out) - 1.0
            }
            _ => 0.0,
        }
    }

    /// Checks the sizes are usable: VGG16 halves the input four times, so
    /// each side must be at least 16 pixels.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &str, v: u32| Error::Param {
            name: name.into(),
            value: v.to_string(),
            reason: "must be at least 16 pixels (VGG16 pools four times)".into(),
        };
        match *self {
            Resize::Exact { width, height } => {
                if width < 16 {
                    return Err(bad("width", width));
                }
                if height < 16 {
                    return Err(bad("height", height));
                }
            }
            Resize::ShorterSide { size } if size < 16 => return Err(bad("size", size)),
            _ => {}
        }
        Ok(())
    }

    /// The output size for an input of `w × h`.
    pub fn target(&self, w: u32, h: u32) -> (u32, u32) {
        match *self {
            Resize::Exact { width, height } => (width, height),
            Resize::ShorterSide { size } => {
                if w <= h {
                    (size, ((h as f64) * size as f64 / w as f64).round() as u32)
                } else {
                    (((w as f64) * size as f64 / h as f64).round() as u32, size)
                }
            }
            Resize::Native => (w, h),
        }
    }
}

/// Opens and decodes an image as 8-bit RGB; the error names the file.
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    load_image(path, None)
}

/// Opens and decodes an image as 8-bit RGB; with `bayer`, the image must be
/// a raw single-channel (8- or 16-bit grey) mosaic with that pattern, and is
/// demosaiced bilinearly at full resolution ([`crate::bayer`]) before any
/// resize. Errors name the file: undecodable, or (with `bayer`) a colour or
/// grey-with-alpha image, or one under 2×2 pixels.
pub fn load_image(path: &Path, bayer: Option<Bayer>) -> Result<RgbImage> {
    let fail = |reason: String| Error::Image {
        path: path.to_path_buf(),
        reason,
    };
    let img = image::ImageReader::open(path)
        .map_err(|e| fail(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| fail(e.to_string()))?
        .decode()
        .map_err(|e| fail(e.to_string()))?;
    let Some(pattern) = bayer else {
        return Ok(img.to_rgb8());
    };
    let (w, h) = (img.width(), img.height());
    if w < 2 || h < 2 {
        return Err(fail(format!(
            "is {w}x{h}; a {pattern} Bayer mosaic needs at least 2x2 pixels"
        )));
    }
    match img {
        DynamicImage::ImageLuma8(g) => Ok(bayer::demosaic(g.as_raw(), w, h, pattern, 1)),
        DynamicImage::ImageLuma16(g) => Ok(bayer::demosaic(g.as_raw(), w, h, pattern, 257)),
        other => Err(fail(format!(
            "has {:?} pixels, but a {pattern} Bayer demosaic needs a raw single-channel \
             (8- or 16-bit grey) image; leave out the Bayer option for colour images",
            other.color()
        ))),
    }
}

/// Resizes and normalises an RGB image into CHW floats (channel order as the
/// normalisation asks).
pub fn to_chw(img: &RgbImage, resize: Resize, norm: &InputNorm) -> (Vec<f32>, u32, u32) {
    to_chw_with(img, resize, &Normalise::from(norm))
}

/// The input normalisation of any front-end: a weights manifest's
/// ([`InputNorm`], the first two kinds) or, for a TorchScript network
/// (`spl-extract --model --normalise`), RGB in [0, 1] minus `mean`, divided
/// by `std` (`none`: mean 0, std 1). Serialises as [`InputNorm`] does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Normalise {
    /// RGB scaled to [0, 1], minus [`IMAGENET_MEAN`], divided by [`IMAGENET_STD`].
    ImagenetRgb,
    /// Channels in BGR order, 0…255, minus `mean` (given in BGR order).
    CaffeBgr { mean: [f32; 3] },
    /// RGB scaled to [0, 1], minus `mean`, divided by `std` (RGB order).
    Rgb { mean: [f32; 3], std: [f32; 3] },
}

/// The Caffe VGG16 ImageNet mean (BGR, 0…255) that `--normalise caffe-bgr` subtracts.
pub const CAFFE_VGG_MEAN_BGR: [f32; 3] = [103.939, 116.779, 123.68];

impl From<&InputNorm> for Normalise {
    fn from(n: &InputNorm) -> Self {
        match n {
            InputNorm::ImagenetRgb => Normalise::ImagenetRgb,
            InputNorm::CaffeBgr { mean } => Normalise::CaffeBgr { mean: *mean },
        }
    }
}

impl std::str::FromStr for Normalise {
    type Err = String;

    /// `imagenet`, `caffe-bgr` (BGR 0…255 minus [`CAFFE_VGG_MEAN_BGR`]),
    /// `none` (RGB in [0, 1]), `MEAN,STD` (the same for the three channels)
    /// or `R,G,B,R,G,B` (three means, then three standard deviations, on RGB
    /// in [0, 1]).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "imagenet" => return Ok(Normalise::ImagenetRgb),
            "caffe-bgr" => {
                return Ok(Normalise::CaffeBgr {
                    mean: CAFFE_VGG_MEAN_BGR,
                })
            }
            "none" => {
                return Ok(Normalise::Rgb {
                    mean: [0.0; 3],
                    std: [1.0; 3],
                })
            }
            _ => {}
        }
        let want = "imagenet, caffe-bgr, none, MEAN,STD or three means and three standard \
                    deviations R,G,B,R,G,B (RGB in [0, 1])";
        let v: Vec<f32> = s
            .split(',')
            .map(|t| t.trim().parse::<f32>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| format!("{s:?}: {e}; expected {want}"))?;
        let (mean, std) = match v.as_slice() {
            [m, d] => ([*m; 3], [*d; 3]),
            [m0, m1, m2, d0, d1, d2] => ([*m0, *m1, *m2], [*d0, *d1, *d2]),
            _ => return Err(format!("{s:?} has {} numbers; expected {want}", v.len())),
        };
        if mean.iter().chain(&std).any(|x| !x.is_finite()) || std.iter().any(|&d| d <= 0.0) {
            return Err(format!(
                "{s:?}: the means must be finite and the standard deviations positive"
            ));
        }
        Ok(Normalise::Rgb { mean, std })
    }
}

/// [`to_chw`] for any [`Normalise`].
pub fn to_chw_with(img: &RgbImage, resize: Resize, norm: &Normalise) -> (Vec<f32>, u32, u32) {
    let (tw, th) = resize.target(img.width(), img.height());
    let resized;
    let img = if (tw, th) == (img.width(), img.height()) {
        img
    } else {
        resized = image::imageops::resize(img, tw, th, FilterType::Triangle);
        &resized
    };
    let plane = (tw * th) as usize;
    let mut out = vec![0f32; 3 * plane];
    for (i, p) in img.pixels().enumerate() {
        let [r, g, b] = p.0;
        match norm {
            Normalise::ImagenetRgb => {
                for (c, v) in [r, g, b].into_iter().enumerate() {
                    out[c * plane + i] = (v as f32 / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
                }
            }
            Normalise::CaffeBgr { mean } => {
                for (c, v) in [b, g, r].into_iter().enumerate() {
                    out[c * plane + i] = v as f32 - mean[c];
                }
            }
            Normalise::Rgb { mean, std } => {
                for (c, v) in [r, g, b].into_iter().enumerate() {
                    out[c * plane + i] = (v as f32 / 255.0 - mean[c]) / std[c];
                }
            }
        }
    }
    (out, tw, th)
}

/// Decodes (demosaicing with `bayer`, see [`load_image`]) and preprocesses
/// several images in parallel into one `[B, 3, H, W]` float32 tensor. All
/// images must come out at the same size (always true for
/// [`Resize::Exact`]); the error names the first bad file.
pub fn load_batch(
    paths: &[std::path::PathBuf],
    resize: Resize,
    norm: &InputNorm,
    bayer: Option<Bayer>,
) -> Result<tch::Tensor> {
    use rayon::prelude::*;
    let items: Vec<(Vec<f32>, u32, u32)> = paths
        .par_iter()
        .map(|p| load_image(p, bayer).map(|img| to_chw(&img, resize, norm)))
        .collect::<Result<_>>()?;
    let (w, h) = (items[0].1, items[0].2);
    if let Some((i, _)) = items
        .iter()
        .enumerate()
        .find(|(_, it)| (it.1, it.2) != (w, h))
    {
        return Err(Error::Image {
            path: paths[i].clone(),
            reason: format!(
                "resized to {}x{} but the batch's first image gave {w}x{h}; use --batch-size 1 \
                 or an exact --size with images of different aspect ratios",
                items[i].1, items[i].2
            ),
        });
    }
    let mut flat = Vec::with_capacity(items.len() * items[0].0.len());
    for it in &items {
        flat.extend_from_slice(&it.0);
    }
    Ok(tch::Tensor::from_slice(&flat).view([items.len() as i64, 3, h as i64, w as i64]))
}

#[cfg(test)]
mod tests {

    #[test]
    fn aspect_change_of_a_4_by_3_image_squashed_to_a_square() {
        let square = Resize::Exact {
            width: 224,
            height: 224,
        };
        assert!((square.aspect_change(640, 480) - 1.0 / 3.0).abs() < 1e-12);
        assert!((square.aspect_change(480, 640) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(square.aspect_change(300, 300), 0.0);
        assert_eq!(
            Resize::ShorterSide { size: 224 }.aspect_change(640, 480),
            0.0
        );
        assert_eq!(Resize::Native.aspect_change(640, 480), 0.0);
    }

    use super::*;

    #[test]
    fn caffe_norm_swaps_to_bgr_and_subtracts_mean() {
        let img = RgbImage::from_pixel(2, 1, image::Rgb([10, 20, 30]));
        let (v, w, h) = to_chw(
            &img,
            Resize::Native,
            &InputNorm::CaffeBgr {
                mean: [1.0, 2.0, 3.0],
            },
        );
        assert_eq!((w, h), (2, 1));
        assert_eq!(v, vec![29.0, 29.0, 18.0, 18.0, 7.0, 7.0]);
    }

    #[test]
    fn normalise_options_parse_and_rgb_divides_by_std() {
        let p = |t: &str| t.parse::<Normalise>();
        assert_eq!(p("imagenet").unwrap(), Normalise::ImagenetRgb);
        assert_eq!(
            p("caffe-bgr").unwrap(),
            Normalise::CaffeBgr {
                mean: CAFFE_VGG_MEAN_BGR
            }
        );
        let half = p("0.5,0.25").unwrap();
        assert_eq!(
            half,
            Normalise::Rgb {
                mean: [0.5; 3],
                std: [0.25; 3]
            }
        );
        assert!(p("1,2,3,4,5,6").is_ok());
        for bad in ["1,2,3", "0.5,0", "x", "imagenet-rgb"] {
            assert!(p(bad).is_err(), "{bad}");
        }
        let img = RgbImage::from_pixel(1, 1, image::Rgb([255, 0, 51]));
        let (v, _, _) = to_chw_with(&img, Resize::Native, &half);
        for (a, b) in v.iter().zip([2.0, -2.0, -1.2]) {
            assert!((a - b).abs() < 1e-6, "{v:?}");
        }
        let (v, _, _) = to_chw_with(&img, Resize::Native, &p("none").unwrap());
        assert_eq!(v, vec![1.0, 0.0, 0.2]);
    }

    #[test]
    fn imagenet_norm_is_rgb_over_std() {
        let img = RgbImage::from_pixel(1, 1, image::Rgb([255, 0, 0]));
        let (v, _, _) = to_chw(&img, Resize::Native, &InputNorm::ImagenetRgb);
        assert!((v[0] - (1.0 - 0.485) / 0.229).abs() < 1e-5);
        assert!((v[1] - (-0.456 / 0.224)).abs() < 1e-5);
    }

    #[test]
    fn shorter_side_keeps_aspect() {
        assert_eq!(
            Resize::ShorterSide { size: 224 }.target(960, 540),
            (398, 224)
        );
        assert_eq!(Resize::default().target(960, 540), (224, 224));
    }

    #[test]
    fn rejects_tiny_sizes() {
        assert!(Resize::Exact {
            width: 8,
            height: 224
        }
        .check()
        .is_err());
        assert!(Resize::ShorterSide { size: 15 }.check().is_err());
    }

    #[test]
    fn corrupt_image_error_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("broken.jpg");
        std::fs::write(&p, b"\xff\xd8\xff\xe0 not really a jpeg").unwrap();
        let err = load_rgb(&p).unwrap_err().to_string();
        assert!(err.contains("broken.jpg"), "{err}");
    }

    /// A flat-colour image as a `pattern` sensor records it, saved as an
    /// 8-bit grey PNG.
    fn mosaic_png(dir: &Path, name: &str, rgb: [u8; 3], pattern: Bayer) -> std::path::PathBuf {
        let p = dir.join(name);
        image::GrayImage::from_fn(6, 4, |x, y| image::Luma([rgb[pattern.channel_at(x, y)]]))
            .save(&p)
            .unwrap();
        p
    }

    #[test]
    fn grey_mosaic_files_are_demosaiced_only_when_asked() {
        let dir = tempfile::tempdir().unwrap();
        let p = mosaic_png(dir.path(), "raw.png", [200, 100, 30], Bayer::Gbrg);
        let colour = load_image(&p, Some(Bayer::Gbrg)).unwrap();
        assert_eq!(colour.dimensions(), (6, 4));
        assert!(colour.pixels().all(|q| q.0 == [200, 100, 30]));
        // Without the option the mosaic is read as grey, as before.
        let grey = load_rgb(&p).unwrap();
        assert_eq!(grey.get_pixel(0, 0).0, [100, 100, 100]);
        assert_eq!(grey.get_pixel(1, 0).0, [30, 30, 30]);
        // A 16-bit mosaic.
        let p16 = dir.path().join("raw16.png");
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(4, 4, |x, y| {
            image::Luma([[200u16, 100, 30][Bayer::Rggb.channel_at(x, y)] * 257])
        })
        .save(&p16)
        .unwrap();
        let c16 = load_image(&p16, Some(Bayer::Rggb)).unwrap();
        assert!(c16.pixels().all(|q| q.0 == [200, 100, 30]));
    }

    #[test]
    fn bayer_on_a_colour_or_tiny_image_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = dir.path().join("colour.png");
        RgbImage::from_pixel(4, 4, image::Rgb([1, 2, 3]))
            .save(&rgb)
            .unwrap();
        let err = load_image(&rgb, Some(Bayer::Gbrg)).unwrap_err().to_string();
        assert!(
            err.contains("colour.png") && err.contains("Rgb8") && err.contains("gbrg"),
            "{err}"
        );
        let thin = dir.path().join("thin.png");
        image::GrayImage::new(1, 8).save(&thin).unwrap();
        let err = load_image(&thin, Some(Bayer::Rggb))
            .unwrap_err()
            .to_string();
        assert!(err.contains("thin.png") && err.contains("1x8"), "{err}");
    }
}
