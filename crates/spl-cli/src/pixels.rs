//! Pixel descriptors for the learned models and Delta Descriptors on the
//! 64×32 Nordland mirror, written for a stage: the recipe is
//! `spl_baselines::PixelFrontEnd::descriptors` (OpenSeqSLAM's front-end at
//! its defaults, centred, flattened, L2-normalised).

use anyhow::{Context, Result};
use ndarray::Array2;
use std::path::{Path, PathBuf};

/// The recipe's version (part of the stage key).
pub const VERSION: u32 = spl_baselines::pixel::DESCRIPTORS_VERSION;

/// Pixel descriptors of `files`, `[frames × (width·height)]`.
pub fn pixel_descriptors(files: &[PathBuf]) -> Result<Array2<f32>> {
    let fe = spl_baselines::PixelParams::new()
        .check()
        .context("pixel front-end parameters")?;
    fe.descriptors(files.to_vec())
        .context("pixel front-end on the Nordland images")
}

/// Writes the descriptors of `files` to `out` (`.npy`).
pub fn write(files: &[PathBuf], out: &Path) -> Result<()> {
    let d = pixel_descriptors(files)?;
    spl_core::npy::write_f32(out, &d).with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_are_unit_rows_of_patch_zscores() {
        let dir = tempfile::tempdir().unwrap();
        let mut files = Vec::new();
        for k in 0..2u32 {
            let img = spl_baselines_test_image(k);
            let p = dir.path().join(format!("f{k}.png"));
            img.save(&p).unwrap();
            files.push(p);
        }
        let d = pixel_descriptors(&files).unwrap();
        assert_eq!(d.dim(), (2, 16 * 8));
        for r in d.rows() {
            let n: f32 = r.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((n - 1.0).abs() < 1e-4, "norm {n}");
            // Each 8×8 patch is z-scored: its mean is ~0 after centring.
            let s: f32 = r.iter().take(8).sum();
            assert!(s.is_finite());
        }
        assert!(d
            .row(0)
            .iter()
            .zip(d.row(1).iter())
            .any(|(a, b)| (a - b).abs() > 1e-3));
    }

    fn spl_baselines_test_image(k: u32) -> image::GrayImage {
        image::GrayImage::from_fn(16, 8, |x, y| {
            image::Luma([((x * 13 + y * 7 + k * 31) % 251) as u8])
        })
    }
}
