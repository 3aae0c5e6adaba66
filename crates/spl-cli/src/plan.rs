//! The plan of a run: every stage in phase order, and the experiments,
//! sweeps, timings and skipped lines the report is made of. Built by
//! [`crate::experiments::build`]; run by [`crate::run`]; read by the report.

use crate::graph::{MethodRef, Planned};
use crate::stage::{Stage, StageCache};
use crate::tools::GroundTruth;
use anyhow::{Context, Result};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The datasets of the paper (its tables' columns; `spl-eval --dataset`),
/// and a user's own route (`spl run`), which the paper has no number for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperDataset {
    GardensPoint,
    Nordland,
    OxfordRobotCar,
    StLucia,
    /// Two image folders given to `spl run`.
    Route,
}

impl PaperDataset {
    /// The key of `spl-eval --dataset` and of the paper's numbers.
    pub fn key(self) -> &'static str {
        match self {
            PaperDataset::GardensPoint => "gardens_point",
            PaperDataset::Nordland => "nordland",
            PaperDataset::OxfordRobotCar => "oxford_robotcar",
            PaperDataset::StLucia => "st_lucia",
            PaperDataset::Route => "route",
        }
    }

    /// The dataset's name in the report.
    pub fn name(self) -> &'static str {
        match self {
            PaperDataset::GardensPoint => "Gardens Point",
            PaperDataset::Nordland => "Nordland",
            PaperDataset::OxfordRobotCar => "Oxford RobotCar",
            PaperDataset::StLucia => "St Lucia",
            PaperDataset::Route => "your route",
        }
    }
}

/// A table of the paper (an experiment lists the ones it has a column in,
/// III and IV; Table V and the ablations hold every experiment judged by
/// frames, the St Lucia table its own dataset). The paper's numbers are
/// looked up by it.
pub use spl_eval::paper::Table as PaperTable;

/// What produced an experiment's descriptors.
#[derive(Clone, Debug)]
pub struct FrontEnd {
    /// One line for the report.
    pub line: String,
    /// The CNN (VGG16-NetVLAD) with the run's weights; false: pixels.
    pub cnn: bool,
}

/// One reference → query comparison.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// Short id (`gp-dl-nr`), the prefix of its stage names.
    pub id: String,
    /// The paper's dataset.
    pub dataset: PaperDataset,
    /// Reference traversal.
    pub reference: String,
    /// Query traversal.
    pub query: String,
    /// Title (`Gardens Point D-L→N-R`).
    pub title: String,
    /// Methods evaluated together (same query set).
    pub methods: Vec<MethodRef>,
    /// The evaluation stage.
    pub eval: Stage,
    /// What produced the descriptors.
    pub front_end: FrontEnd,
    /// Training settings line.
    pub training: String,
    /// How matches are judged.
    pub ground_truth: GroundTruth,
    /// The paper's tables it has a column in.
    pub tables: Vec<PaperTable>,
}

impl Experiment {
    /// The method labelled `label`.
    pub fn method(&self, label: &str) -> Option<&MethodRef> {
        self.methods.iter().find(|m| m.label == label)
    }
}

/// An experiment of the paper that this run cannot do.
#[derive(Clone, Debug)]
pub struct Skipped {
    /// What (table and experiment).
    pub what: String,
    /// Why and how to get it.
    pub why: String,
}

/// A Table VI timing stage.
#[derive(Clone, Debug)]
pub struct TimingRun {
    /// The stage (`timing.json`).
    pub stage: Stage,
    /// The experiment whose AUCs go with these times (the latency figure),
    /// and the label there of each timed method (`SeqSLAM` → its label).
    pub experiment: Option<(String, Vec<(crate::timing::TimedMethod, String)>)>,
}

/// The whole plan.
#[derive(Debug, Default)]
pub struct Plan {
    /// Stages in phase order.
    pub stages: Vec<Planned>,
    /// Experiments for the report.
    pub experiments: Vec<Experiment>,
    /// Table VI timing stages.
    pub timing: Vec<TimingRun>,
    /// Skipped experiments.
    pub skipped: Vec<Skipped>,
    /// Query-perturbation sweeps.
    pub sweeps: Vec<crate::sweep::Sweep>,
    /// The AUC-against-TW figure: (label, TW, evaluation stage).
    pub tw_points: Vec<(String, usize, Stage)>,
    /// Weights id, sha256 and whether they are the paper's.
    pub weights: WeightsInfo,
    /// Data provenance lines.
    pub data: Vec<String>,
}

/// What the encoder weights are.
#[derive(Clone, Debug, Default)]
pub struct WeightsInfo {
    /// Manifest path.
    pub manifest: PathBuf,
    /// Manifest `id`.
    pub id: String,
    /// sha256 of the safetensors file.
    pub sha256: String,
    /// Manifest `description`.
    pub description: String,
    /// Whether the manifest says these are the paper's weights.
    pub paper: bool,
    /// What NetVLAD (and any whitening) was fitted on, when the manifest
    /// says (`spl-weights fit` writes it; converted checkpoints have none).
    pub fitted_on: Option<FittedOn>,
    /// The query traversals of this run whose images are the fitting images
    /// (by [`spl_core::images::digest`]): their numbers are not held out.
    pub fitted_on_queries: Vec<String>,
}

/// The images the weights' NetVLAD layer was fitted on.
#[derive(Clone, Debug)]
pub struct FittedOn {
    /// The folder, as the manifest records it.
    pub folder: String,
    /// How many images.
    pub images: u64,
    /// Their digest; absent in manifests made before it was recorded.
    pub digest: Option<String>,
}

impl WeightsInfo {
    /// One line naming the weights, for every number they produced.
    pub fn line(&self) -> String {
        format!(
            "{} (sha256 {}…){}",
            self.id,
            &self.sha256[..self.sha256.len().min(12)],
            if self.paper {
                ""
            } else {
                ", NOT the paper's weights"
            }
        )
    }
}

impl WeightsInfo {
    /// When the weights were fitted on a query traversal of this run: one
    /// sentence saying which, for the terminal and the report.
    pub fn not_held_out(&self) -> Option<String> {
        let q = &self.fitted_on_queries;
        (!q.is_empty()).then(|| {
            format!(
                "the weights' NetVLAD layer was fitted on the images of the query traversal{} {}, so {} numbers are optimistic (not held out)",
                if q.len() > 1 { "s" } else { "" },
                q.join(", "),
                if q.len() > 1 { "their" } else { "its" }
            )
        })
    }
}

/// Reads the weights manifest (NAME.json beside NAME.safetensors).
pub fn read_weights(cache: &StageCache, manifest: &Path) -> Result<WeightsInfo> {
    let text = std::fs::read_to_string(manifest).with_context(|| {
        format!(
            "reading the weights manifest {} (build the offline default with `make weights`)",
            manifest.display()
        )
    })?;
    let v: Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", manifest.display()))?;
    let tensors = manifest.with_extension("safetensors");
    let sha = cache.file_sha(&tensors).with_context(|| {
        format!(
            "the weights manifest {} needs {} beside it",
            manifest.display(),
            tensors.display()
        )
    })?;
    Ok(WeightsInfo {
        manifest: manifest.to_path_buf(),
        id: v["id"].as_str().unwrap_or("?").to_string(),
        sha256: sha,
        description: v["description"].as_str().unwrap_or("").to_string(),
        paper: v["paper_weights"].as_bool().unwrap_or(false),
        fitted_on: v["provenance"]["fitted_on"]["folder"]
            .as_str()
            .map(|folder| FittedOn {
                folder: folder.to_string(),
                images: v["provenance"]["fitted_on"]["images"].as_u64().unwrap_or(0),
                digest: v["provenance"]["fitted_on"]["images_sha256"]
                    .as_str()
                    .map(str::to_string),
            }),
        fitted_on_queries: Vec::new(),
    })
}
