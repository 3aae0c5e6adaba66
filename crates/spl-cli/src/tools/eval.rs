//! `spl-eval evaluate`'s options: the ground truth and what names the
//! experiment.

use crate::stage::Output;
use spl_eval::GroundTruthChoice;
use std::path::PathBuf;

/// How `spl-eval` decides whether a match is right: the library's choice
/// ([`GroundTruthChoice`], which writes the options), with the sha256 of
/// the ground-truth file it names, when it names one (for stage keys).
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruth {
    pub choice: GroundTruthChoice,
    file_sha: Option<String>,
}

impl GroundTruth {
    /// By frame index, within `tolerance` frames (aligned traversals).
    pub fn frames(tolerance: usize) -> Self {
        GroundTruth {
            choice: GroundTruthChoice::frames(tolerance),
            file_sha: None,
        }
    }

    /// By position, within `metres` of the query's position (planar metres).
    pub fn by_position(
        metres: f64,
        reference_positions: PathBuf,
        query_positions: PathBuf,
    ) -> Self {
        GroundTruth {
            choice: GroundTruthChoice::Positions {
                reference_positions,
                query_positions,
                metres,
                coordinates: spl_eval::Coordinates::PlanarMetres,
            },
            file_sha: None,
        }
    }

    /// The correct references of each query listed in a file (`spl-eval
    /// --ground-truth`: VPR-Bench `.npy` or `query,reference` CSV) of
    /// digest `sha`, widened by `tolerance` frames when given.
    pub fn file(path: PathBuf, sha: String, tolerance: Option<usize>) -> Self {
        GroundTruth {
            choice: GroundTruthChoice::File { path, tolerance },
            file_sha: Some(sha),
        }
    }

    /// One line for the plan and the report: `±2 frames` or `within 20 m (positions)`.
    pub fn describe(&self) -> String {
        self.choice.describe()
    }

    /// The sha256 of a ground-truth file, when the ground truth is one.
    pub fn file_sha(&self) -> Option<&str> {
        self.file_sha.as_deref()
    }

    /// The metre tolerance, when judged by position.
    pub fn metres(&self) -> Option<f64> {
        self.choice.metres()
    }

    pub(super) fn to_args(&self) -> Vec<String> {
        self.choice.to_args()
    }
}

/// `spl-eval evaluate` options (the methods and output are the stage's).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalArgs {
    /// Ground truth.
    pub ground_truth: GroundTruth,
    /// `--dataset`, `--reference`, `--query`: names the experiment (and the paper's numbers).
    pub dataset: String,
    pub reference: String,
    pub query: String,
    /// `--tw`.
    pub tw: usize,
    /// `--weights`: the front-end line of the report.
    pub weights: String,
    /// Image folders of the strip figure (reference, query); None: no figure.
    pub images: Option<(PathBuf, PathBuf)>,
    /// `--query-map` of a resampled query (the `query_map.csv` of a
    /// perturbation stage, with that stage's key).
    pub query_map: Option<Output>,
    /// `--note`.
    pub note: Option<String>,
    /// `--jumps`: where a cut query jumps (the `perturbation.json` of its
    /// perturbation stage, with that stage's key).
    pub jumps: Option<Output>,
}

impl EvalArgs {
    /// The options as a stage key holds them: [`EvalArgs::to_args`] with
    /// the query map (a file in the cache) named by its stage's key, so
    /// that the key does not depend on where the cache is.
    pub fn key_args(&self) -> Vec<String> {
        let mut a = EvalArgs {
            query_map: None,
            jumps: None,
            ..self.clone()
        }
        .to_args();
        if let Some(m) = &self.query_map {
            a.extend(["--query-map".into(), m.key.clone()]);
        }
        if let Some(j) = &self.jumps {
            a.extend(["--jumps".into(), j.key.clone()]);
        }
        a
    }

    /// The options, in the order `spl reproduce` has always written them.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = self.ground_truth.to_args();
        a.extend([
            "--dataset".into(),
            self.dataset.clone(),
            "--reference".into(),
            self.reference.clone(),
            "--query".into(),
            self.query.clone(),
            "--tw".into(),
            self.tw.to_string(),
            "--weights".into(),
            self.weights.clone(),
        ]);
        if let Some((r, q)) = &self.images {
            a.extend([
                "--reference-images".into(),
                r.display().to_string(),
                "--query-images".into(),
                q.display().to_string(),
            ]);
        }
        if let Some(m) = &self.query_map {
            a.extend(["--query-map".into(), m.file.display().to_string()]);
        }
        if let Some(n) = &self.note {
            a.extend(["--note".into(), n.clone()]);
        }
        if let Some(j) = &self.jumps {
            a.extend(["--jumps".into(), j.file.display().to_string()]);
        }
        a
    }
}
