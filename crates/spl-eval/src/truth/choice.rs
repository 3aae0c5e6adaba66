//! The ground-truth choice: how `spl-eval evaluate` is told to judge a
//! match, as one value that the `spl-eval` binary (from its flags) and the
//! `spl` driver (to write those flags) share.
//!
//! A [`GroundTruthChoice`] names files and numbers only; the binary reads
//! the files and builds the [`crate::GroundTruth`] of the methods' rows
//! ([`super::build`]).

use crate::ground_truth::{Coordinates, Tolerance};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Frame tolerance when none is given with frame alignment or a query map
/// (stated in the report and on the terminal).
pub const DEFAULT_TOLERANCE: usize = 10;

/// How `spl-eval evaluate` decides whether a match is right: one variant per
/// ground truth its flags can ask for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum GroundTruthChoice {
    /// By frame index: query frame `j` shows reference frame `j +
    /// query_offset` (`--query-offset`; 0 for aligned traversals), and a
    /// match is correct within `tolerance` frames (`--tolerance`; `None`:
    /// [`DEFAULT_TOLERANCE`], a note says so).
    Frames {
        tolerance: Option<usize>,
        query_offset: i64,
    },
    /// By frame index, the true references of each query frame read from a
    /// `query,reference` CSV (`--query-map`), within `tolerance` frames
    /// (`--tolerance`; `None`: [`DEFAULT_TOLERANCE`], a note says so).
    QueryMap {
        path: PathBuf,
        tolerance: Option<usize>,
    },
    /// The correct references of each query listed in a file
    /// (`--ground-truth`: VPR-Bench `.npy` or `query,reference` CSV), widened
    /// by `tolerance` frames when given (`None`: exactly those, a note says so).
    File {
        path: PathBuf,
        tolerance: Option<usize>,
    },
    /// By position (`--ref-positions`, `--query-positions`, `--metres`,
    /// `--lat-lon`): correct within `metres` of the query's position.
    Positions {
        reference_positions: PathBuf,
        query_positions: PathBuf,
        metres: f64,
        coordinates: Coordinates,
    },
}

impl GroundTruthChoice {
    /// Aligned traversals (query frame `j` is reference frame `j`), correct
    /// within `tolerance` frames.
    pub fn frames(tolerance: usize) -> Self {
        GroundTruthChoice::Frames {
            tolerance: Some(tolerance),
            query_offset: 0,
        }
    }

    /// The tolerance the evaluation uses: the one given, else
    /// [`DEFAULT_TOLERANCE`] frames (0 for a ground-truth file, whose listed
    /// references are exactly the correct ones).
    pub fn tolerance(&self) -> Tolerance {
        match self {
            GroundTruthChoice::Frames { tolerance, .. }
            | GroundTruthChoice::QueryMap { tolerance, .. } => {
                Tolerance::Frames(tolerance.unwrap_or(DEFAULT_TOLERANCE))
            }
            GroundTruthChoice::File { tolerance, .. } => Tolerance::Frames(tolerance.unwrap_or(0)),
            GroundTruthChoice::Positions { metres, .. } => Tolerance::Metres(*metres),
        }
    }

    /// The metre tolerance, when judged by position.
    pub fn metres(&self) -> Option<f64> {
        match self {
            GroundTruthChoice::Positions { metres, .. } => Some(*metres),
            _ => None,
        }
    }

    /// One line for a plan or a report: `±2 frames`, `within 20 m
    /// (positions)`, `the references gt.npy lists, ±1 frames`.
    pub fn describe(&self) -> String {
        let frames = |t: &Option<usize>| match t {
            Some(t) => format!("±{t} frames"),
            None => format!("±{DEFAULT_TOLERANCE} frames (the default)"),
        };
        match self {
            GroundTruthChoice::Frames {
                tolerance,
                query_offset: 0,
            } => frames(tolerance),
            GroundTruthChoice::Frames {
                tolerance,
                query_offset,
            } => format!(
                "{}, query frame j at reference frame j{query_offset:+}",
                frames(tolerance)
            ),
            GroundTruthChoice::QueryMap { path, tolerance } => format!(
                "{}, the references {} maps each query to",
                frames(tolerance),
                path.display()
            ),
            GroundTruthChoice::File { path, tolerance } => format!(
                "the references {} lists{}",
                path.display(),
                tolerance.map_or(String::new(), |t| format!(", ±{t} frames"))
            ),
            GroundTruthChoice::Positions {
                metres,
                coordinates: Coordinates::PlanarMetres,
                ..
            } => format!("within {metres} m (positions)"),
            GroundTruthChoice::Positions {
                metres,
                coordinates: Coordinates::LatLonDegrees,
                ..
            } => format!("within {metres} m (latitude/longitude positions)"),
        }
    }

    /// The `spl-eval evaluate` options that ask for this ground truth, in a
    /// fixed order (stage keys hash them): `--tolerance N [--query-offset
    /// K]`, `--query-map F [--tolerance N]`, `--ground-truth F [--tolerance
    /// N]`, `--ref-positions A --query-positions B --metres M [--lat-lon]`.
    pub fn to_args(&self) -> Vec<String> {
        let tolerance = |t: &Option<usize>| match t {
            Some(t) => vec!["--tolerance".to_string(), t.to_string()],
            None => Vec::new(),
        };
        match self {
            GroundTruthChoice::Frames {
                tolerance: t,
                query_offset,
            } => {
                let mut a = tolerance(t);
                if *query_offset != 0 {
                    a.extend(["--query-offset".into(), query_offset.to_string()]);
                }
                a
            }
            GroundTruthChoice::QueryMap { path, tolerance: t } => {
                let mut a = vec!["--query-map".into(), path.display().to_string()];
                a.extend(tolerance(t));
                a
            }
            GroundTruthChoice::File { path, tolerance: t } => {
                let mut a = vec!["--ground-truth".into(), path.display().to_string()];
                a.extend(tolerance(t));
                a
            }
            GroundTruthChoice::Positions {
                reference_positions,
                query_positions,
                metres,
                coordinates,
            } => {
                let mut a = vec![
                    "--ref-positions".into(),
                    reference_positions.display().to_string(),
                    "--query-positions".into(),
                    query_positions.display().to_string(),
                    "--metres".into(),
                    metres.to_string(),
                ];
                if *coordinates == Coordinates::LatLonDegrees {
                    a.push("--lat-lon".into());
                }
                a
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn positions(coordinates: Coordinates) -> GroundTruthChoice {
        GroundTruthChoice::Positions {
            reference_positions: "r.csv".into(),
            query_positions: "q.npy".into(),
            metres: 2.5,
            coordinates,
        }
    }

    /// The strings `spl reproduce` has always written: its stage keys hash them.
    #[test]
    fn options_are_the_ones_the_driver_writes() {
        assert_eq!(
            GroundTruthChoice::frames(2).to_args(),
            args(&["--tolerance", "2"])
        );
        assert_eq!(
            positions(Coordinates::PlanarMetres).to_args(),
            args(&[
                "--ref-positions",
                "r.csv",
                "--query-positions",
                "q.npy",
                "--metres",
                "2.5"
            ])
        );
        let file = |tolerance| GroundTruthChoice::File {
            path: "gt.npy".into(),
            tolerance,
        };
        assert_eq!(file(None).to_args(), args(&["--ground-truth", "gt.npy"]));
        assert_eq!(
            file(Some(1)).to_args(),
            args(&["--ground-truth", "gt.npy", "--tolerance", "1"])
        );
        assert_eq!(GroundTruthChoice::frames(2).describe(), "±2 frames");
        assert_eq!(
            positions(Coordinates::PlanarMetres).describe(),
            "within 2.5 m (positions)"
        );
        assert_eq!(file(None).describe(), "the references gt.npy lists");
        assert_eq!(
            file(Some(1)).describe(),
            "the references gt.npy lists, ±1 frames"
        );
    }

    #[test]
    fn the_other_choices_name_their_flags() {
        let offset = GroundTruthChoice::Frames {
            tolerance: None,
            query_offset: -9,
        };
        assert_eq!(offset.to_args(), args(&["--query-offset", "-9"]));
        assert_eq!(
            offset.describe(),
            "±10 frames (the default), query frame j at reference frame j-9"
        );
        assert_eq!(offset.tolerance(), Tolerance::Frames(DEFAULT_TOLERANCE));
        let map = GroundTruthChoice::QueryMap {
            path: "m.csv".into(),
            tolerance: Some(0),
        };
        assert_eq!(
            map.to_args(),
            args(&["--query-map", "m.csv", "--tolerance", "0"])
        );
        assert_eq!(positions(Coordinates::LatLonDegrees).to_args().len(), 7);
        assert_eq!(positions(Coordinates::LatLonDegrees).metres(), Some(2.5));
        for c in [offset, map, positions(Coordinates::LatLonDegrees)] {
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(serde_json::from_str::<GroundTruthChoice>(&json).unwrap(), c);
        }
    }
}
