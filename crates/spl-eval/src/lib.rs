//! Evaluation of place-recognition outputs, free of libtorch.
//!
//! This crate owns the evaluation protocol of SPEC §5, so that every method
//! is scored by one implementation: ground truth from frame alignment or
//! positions ([`GroundTruth`], asked for as a [`GroundTruthChoice`]), the
//! evaluated query set ([`QuerySet`]), the exact precision-recall curve of
//! single best matches with AUC and recall at 100 % precision
//! ([`pr_curve`]), recall@K from a score matrix ([`recall_at_k`]), the
//! Delta-style recall@1 against tolerance and AUC against tolerance, plus
//! reports (JSON, CSV, Markdown tables beside the paper's numbers) and
//! figures. Other published conventions are available
//! only by name ([`Convention`]).
//!
//! It reads method outputs through `spl-core` ([`spl_core::ScoreMatrix`],
//! [`spl_core::Matches`]) and must not depend on libtorch or on any method.

pub mod error;
pub mod evaluate;
pub mod ground_truth;
pub mod pr;
pub mod queries;
pub mod recall;
pub mod relocalisation;
pub mod truth;

#[cfg(test)]
mod crosscheck;

pub use error::{Error, Result};
pub use evaluate::{common_frames, evaluate, EvalSettings, Evaluation, MethodInput, MethodResult};
pub use ground_truth::{
    Coordinates, GroundTruth, GroundTruthInfo, QueryToReference, SkippedFrames, Tolerance,
};
pub use pr::{
    check_matches, pr_curve, recall_at_1, Convention, PrCurve, PrPoint, RecallDenominator,
    Thresholds,
};
pub use queries::{QuerySelection, QuerySet};
pub use recall::{
    auc_vs_tolerance, check_scores, recall_at_1_vs_tolerance, recall_at_k, SweepPoint,
};
pub use truth::GroundTruthChoice;
mod markdown;
pub mod paper;
pub mod report;
pub mod tables;
pub use report::{Experiment, InputFile, Outputs, Provenance, Report};
pub mod io;
pub mod method_dir;
pub mod pickle;
pub mod plot;
pub mod strip;
