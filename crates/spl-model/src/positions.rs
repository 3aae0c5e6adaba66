//! Positions of a traversal and the transforms fitted on the reference.
//!
//! A traversal's positions are `[frames × 2]` (`x,y`: synthetic, odometry or
//! projected GPS), read with [`spl_core::positions::read_f32`]. The network
//! sees `w·p̂_t` where `p̂_t` is the position standardised per axis with the
//! *reference* traversal's mean and standard deviation (SPEC §2; `w` = 500,
//! the paper's cross-validated weight). The same fitted transform is stored
//! in the checkpoint and applied to queries.

use crate::error::{Error, Result};
use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

/// How positions are turned into network inputs (chosen before fitting).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum PositionMode {
    /// Per-axis standardisation fitted on the reference, times the weight
    /// (SPEC §2, the paper's setting).
    #[default]
    Standardize,
    /// DeepSeqSLAM's mapping for Gardens Point's [0,1] positions:
    /// `1000·(2p − 1)`, no fitting.
    Deepseqslam,
    /// No positions at all (a dataset without them; descriptors only).
    None,
}

/// A fitted position transform, as stored in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum PositionTransform {
    /// `weight · (p − mean) / std`, per axis.
    Standardize {
        mean: [f64; 2],
        std: [f64; 2],
        weight: f64,
    },
    /// `1000 · (2p − 1)`.
    Deepseqslam,
    /// Positions are not used.
    None,
}

impl PositionTransform {
    /// Fits the transform of `mode` on the reference positions `p` `[N × 2]`.
    /// A constant axis (std 0) is an error: standardising it would divide by zero.
    pub fn fit(mode: PositionMode, weight: f64, p: Option<ArrayView2<f32>>) -> Result<Self> {
        match mode {
            PositionMode::None => Ok(PositionTransform::None),
            PositionMode::Deepseqslam => Ok(PositionTransform::Deepseqslam),
            PositionMode::Standardize => {
                if !(weight.is_finite() && weight > 0.0) {
                    return Err(Error::param("position weight", weight, "must be > 0"));
                }
                let p = p.ok_or_else(|| {
                    Error::param(
                        "positions",
                        "none",
                        "standardisation needs reference positions",
                    )
                })?;
                let n = p.nrows() as f64;
                let mut mean = [0.0; 2];
                let mut std = [0.0; 2];
                for a in 0..2 {
                    let col = p.column(a);
                    let m = col.iter().map(|&x| x as f64).sum::<f64>() / n;
                    // Population standard deviation (numpy's default, ddof = 0).
                    let v = col.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n;
                    if v.sqrt() <= 1e-12 {
                        return Err(Error::param(
                            "positions",
                            format!("axis {a} constant at {m}"),
                            "cannot standardise a constant axis",
                        ));
                    }
                    mean[a] = m;
                    std[a] = v.sqrt();
                }
                Ok(PositionTransform::Standardize { mean, std, weight })
            }
        }
    }

    /// Whether positions are used.
    pub fn uses_positions(&self) -> bool {
        !matches!(self, PositionTransform::None)
    }

    /// Applies the transform to one position.
    pub fn apply_one(&self, p: [f32; 2]) -> [f32; 2] {
        match self {
            PositionTransform::Standardize { mean, std, weight } => [
                (weight * (p[0] as f64 - mean[0]) / std[0]) as f32,
                (weight * (p[1] as f64 - mean[1]) / std[1]) as f32,
            ],
            PositionTransform::Deepseqslam => {
                [1000.0 * (2.0 * p[0] - 1.0), 1000.0 * (2.0 * p[1] - 1.0)]
            }
            PositionTransform::None => p,
        }
    }

    /// Applies the transform to `[N × 2]` positions.
    pub fn apply(&self, p: ArrayView2<f32>) -> Array2<f32> {
        let mut out = p.to_owned();
        for mut row in out.rows_mut() {
            let q = self.apply_one([row[0], row[1]]);
            row[0] = q[0];
            row[1] = q[1];
        }
        out
    }
}

/// The positions of the descriptor rows of `descriptors` (named in errors).
///
/// `positions` has one row per original frame of the traversal. `frames`
/// ([`spl_core::read_row_frames`]) gives each descriptor row's original
/// frame when `spl-extract --skip-bad` left images out; the rows of those
/// frames are picked. `None` (row `r` is frame `r`) returns `positions`
/// unchanged, its row count checked later against the descriptors.
///
/// With frames given, the positions must reach the last row's frame. A file
/// with exactly one row per *kept* descriptor row is refused rather than
/// taken as already filtered: nothing in it says which frames it covers, and
/// the two readings put every row after the first skip one frame apart.
pub fn positions_of_rows(
    positions: Array2<f32>,
    frames: Option<&[usize]>,
    positions_name: &str,
    descriptors_name: &str,
) -> Result<Array2<f32>> {
    let Some(f) = frames else {
        return Ok(positions);
    };
    let (rows, have) = (f.len(), positions.nrows());
    let need = f.last().map_or(0, |&l| l + 1);
    if have < need {
        let got = if have == rows {
            format!(
                "{have} rows, one per descriptor row: positions must have a row for every \
                 original frame, skipped ones included, not only for the kept rows"
            )
        } else {
            format!("{have} rows")
        };
        return Err(Error::Mismatch {
            what: format!("positions {positions_name}"),
            expected: format!(
                "at least {need} rows, one per original frame ({descriptors_name} has {rows} \
                 rows, frames up to {}, after spl-extract --skip-bad left {} out)",
                need - 1,
                need - rows
            ),
            got,
        });
    }
    Ok(positions.select(ndarray::Axis(0), f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn standardisation_gives_zero_mean_and_weighted_unit_std() {
        let p = array![[0.0f32, 10.0], [1.0, 20.0], [2.0, 30.0], [3.0, 40.0]];
        let t = PositionTransform::fit(PositionMode::Standardize, 500.0, Some(p.view())).unwrap();
        let q = t.apply(p.view());
        for a in 0..2 {
            let c = q.column(a);
            let m: f32 = c.sum() / 4.0;
            let s = (c.iter().map(|x| (x - m).powi(2)).sum::<f32>() / 4.0).sqrt();
            assert!(
                m.abs() < 1e-3 && (s - 500.0).abs() < 1e-2,
                "axis {a}: {m} {s}"
            );
        }
    }

    #[test]
    fn deepseqslam_maps_unit_interval_to_plus_minus_1000() {
        let t = PositionTransform::Deepseqslam;
        assert_eq!(t.apply_one([0.0, 1.0]), [-1000.0, 1000.0]);
        assert_eq!(t.apply_one([0.5, 0.25]), [0.0, -500.0]);
    }

    #[test]
    fn rejects_constant_axis() {
        let p = array![[1.0f32, 0.0], [1.0, 1.0]];
        let err = PositionTransform::fit(PositionMode::Standardize, 500.0, Some(p.view()))
            .unwrap_err()
            .to_string();
        assert!(err.contains("axis 0"), "{err}");
    }

    #[test]
    fn positions_of_skipped_frames_are_left_out() {
        let p = array![
            [0.0f32, 0.0],
            [1.0, 1.0],
            [2.0, 2.0],
            [3.0, 3.0],
            [4.0, 4.0]
        ];
        let frames = [0usize, 1, 3];
        let got = positions_of_rows(p.clone(), Some(&frames), "p.csv", "d.npy").unwrap();
        assert_eq!(got, array![[0.0f32, 0.0], [1.0, 1.0], [3.0, 3.0]]);
        assert_eq!(positions_of_rows(p.clone(), None, "p", "d").unwrap(), p);
        // One row per kept row: refused, saying so.
        let per_row = array![[0.0f32, 0.0], [1.0, 1.0], [3.0, 3.0]];
        let err = positions_of_rows(per_row, Some(&frames), "p.csv", "d.npy")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("at least 4 rows") && err.contains("3 rows, one per descriptor row"),
            "{err}"
        );
        let err = positions_of_rows(
            p.slice(ndarray::s![..2, ..]).to_owned(),
            Some(&frames),
            "p.csv",
            "d.npy",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("at least 4 rows") && err.contains("got 2 rows"),
            "{err}"
        );
    }
}
