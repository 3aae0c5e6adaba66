//! The experiment graph: stages, what each runs (with its tool's typed
//! options), and the phases they run in. Every stage is planned before
//! anything runs: its key depends on its inputs and on its upstream stages'
//! keys, not on their outputs.

pub use crate::stage::Output;
use crate::stage::Stage;
use crate::tools::{
    Arch, EvalArgs, ExtractArgs, LearnedInputs, MatchArgs, Matcher, PerturbArgs, TrainArgs,
};
use std::path::PathBuf;

/// The phases of a run, in order; the stages of one phase are independent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Phase {
    /// Descriptors of every traversal.
    Descriptors = 1,
    /// Training, the classical methods and the query perturbations.
    TrainingAndClassical = 2,
    /// Localisation with the trained models.
    Localisation = 3,
    /// Evaluation.
    Evaluation = 4,
    /// Table VI timing (alone, with every core).
    Timing = 5,
}

impl Phase {
    /// The phase's number, as the plan prints it.
    pub fn number(self) -> u8 {
        self as u8
    }

    /// What the phase does.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Descriptors => "descriptors",
            Phase::TrainingAndClassical => "training and classical methods",
            Phase::Localisation => "localisation",
            Phase::Evaluation => "evaluation",
            Phase::Timing => "Table VI timing",
        }
    }
}

/// What a stage does.
#[derive(Clone, Debug)]
pub enum Action {
    /// `spl-extract` on a list of images.
    Extract {
        images: Vec<PathBuf>,
        args: ExtractArgs,
    },
    /// Pixel descriptors of image lists, in-process: each list to the
    /// stage-folder file named beside it.
    Pixels { lists: Vec<(Vec<PathBuf>, String)> },
    /// `spl-train`; `positions`: none for a route without them.
    Train {
        descriptors: PathBuf,
        positions: Option<PathBuf>,
        args: TrainArgs,
    },
    /// `spl-perturb` on a query traversal (descriptors and positions).
    Perturb {
        descriptors: PathBuf,
        positions: PathBuf,
        args: PerturbArgs,
    },
    /// `spl-localize`; `positions`: none for a route without them.
    Localize {
        model: PathBuf,
        query: PathBuf,
        positions: Option<PathBuf>,
    },
    /// `spl-match`; `positions`: the reference's and the query's, for a
    /// method that reads them.
    Match {
        args: MatchArgs,
        reference: PathBuf,
        query: PathBuf,
        positions: Option<(PathBuf, PathBuf)>,
    },
    /// `spl-eval evaluate` of labelled method folders.
    Evaluate {
        methods: Vec<(String, PathBuf)>,
        args: EvalArgs,
    },
    /// Table VI timing on a real pair: SPL on its descriptors, SeqSLAM on
    /// the image folders, Delta Descriptors and the fusion filter on the
    /// descriptors.
    Timing(Box<TimingInputs>),
    /// Table VI timing on a synthetic route (`--full`).
    TimingSynthetic { frames: usize, dim: usize },
}

impl Action {
    /// What an in-process stage does, in a few words (for `--dry-run`).
    pub fn what(&self) -> &'static str {
        match self {
            Action::Pixels { .. } => "pixel descriptors",
            Action::Timing(_) => "Table VI timing on a real pair",
            Action::TimingSynthetic { .. } => "Table VI timing on a synthetic route",
            _ => "one tool",
        }
    }
}

/// The inputs of a Table VI timing on a real pair.
#[derive(Clone, Debug)]
pub struct TimingInputs {
    /// The SPL model folder.
    pub model: PathBuf,
    pub query_descriptors: PathBuf,
    pub query_positions: PathBuf,
    /// The reference's positions (the fusion filter's row; none: no row).
    pub reference_positions: Option<PathBuf>,
    pub reference_descriptors: PathBuf,
    pub reference_images: PathBuf,
    pub query_images: PathBuf,
    /// Frames of each traversal.
    pub frames: usize,
    /// What the data is, for `timing.json`.
    pub data: String,
}

/// A planned stage.
#[derive(Clone, Debug)]
pub struct Planned {
    /// Folder, key, fingerprint.
    pub stage: Stage,
    /// What to run.
    pub action: Action,
    /// When.
    pub phase: Phase,
    /// Rough cost, for ordering the pool (largest first).
    pub cost: f64,
}

/// What a method of an experiment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodKind {
    /// A model trained with `spl-train`; `augmented`: with a robustness option.
    Learned {
        arch: Arch,
        inputs: LearnedInputs,
        augmented: bool,
    },
    /// A classical method of `spl-match`.
    Classical(Matcher),
}

impl MethodKind {
    /// An ablation (a learned model on descriptors alone or positions alone):
    /// the paper has no number for it.
    pub fn is_ablation(self) -> bool {
        matches!(
            self,
            MethodKind::Learned {
                inputs: LearnedInputs::Descriptors | LearnedInputs::Positions,
                ..
            }
        )
    }

    /// The positions-only ablation (left out of the main tables).
    pub fn is_positions_only(self) -> bool {
        matches!(
            self,
            MethodKind::Learned {
                inputs: LearnedInputs::Positions,
                ..
            }
        )
    }

    /// The paper's SPL: on descriptors and positions, no robustness option.
    pub fn is_paper_spl(self) -> bool {
        self.is_spl()
            && matches!(
                self,
                MethodKind::Learned {
                    augmented: false,
                    ..
                }
            )
    }

    /// SPL on descriptors and positions (the paper's, or a robustness-trained one).
    pub fn is_spl(self) -> bool {
        matches!(
            self,
            MethodKind::Learned {
                arch: Arch::Spl,
                inputs: LearnedInputs::Both,
                ..
            }
        )
    }
}

/// One method of an experiment: label → stage whose folder holds
/// `scores.npy` / `matches.csv`.
#[derive(Clone, Debug)]
pub struct MethodRef {
    /// Label in tables and figures.
    pub label: String,
    /// The stage folder.
    pub dir: PathBuf,
    /// What the method is (front-end, parameters).
    pub description: String,
    /// Learned or classical.
    pub kind: MethodKind,
}
