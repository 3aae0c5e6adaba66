//! The tools `spl reproduce` runs and the typed options of each. A stage
//! carries its tool's options as values; the one builder per tool here
//! (`to_args`) writes them as that tool's command-line options, and nothing
//! reads them back. A field that is `None` leaves the option out, so the
//! tool's own default applies.
//!
//! The stage keys hash `to_args()`, so a change to a builder's output
//! re-runs the stages it feeds (on purpose: the command changed).
//! [`localize_cmd`] and [`match_cmd`] make the commands that the stages and
//! the Table VI timing share.

use crate::stage::{Output, StageCache};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where extraction, training and localisation run (`--device` of the
/// libtorch tools).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Device {
    /// CUDA when the libtorch in use has it and a GPU is visible, else CPU.
    Auto,
    /// Always the CPU.
    Cpu,
    /// The first CUDA GPU.
    Cuda,
}

impl Device {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Device::Auto => "auto",
            Device::Cpu => "cpu",
            Device::Cuda => "cuda",
        }
    }
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_arg())
    }
}

/// The encoder's precision (`spl-extract --precision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// float32 (default here, so the report's numbers are the same on every machine).
    Fp32,
    /// bfloat16 convolutions in the encoder trunk (fast only with AMX, AVX512-BF16 or CUDA;
    /// spl-extract warns where it is slow).
    Bf16,
    /// spl-extract's choice: bf16 on CUDA or a CPU with AMX or AVX512-BF16, fp32 elsewhere. The
    /// descriptors, and so every number, then depend on the machine; each sidecar records what ran.
    Auto,
}

impl Precision {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Precision::Fp32 => "fp32",
            Precision::Bf16 => "bf16",
            Precision::Auto => "auto",
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_arg())
    }
}

/// The learned architecture (`spl-train --arch`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arch {
    /// Sequential Place Learning.
    Spl,
    /// The DeepSeqSLAM baseline (BL).
    DeepSeqSlam,
}

impl Arch {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Arch::Spl => "spl",
            Arch::DeepSeqSlam => "deepseqslam",
        }
    }
}

/// What a learned model reads (`spl-train --inputs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LearnedInputs {
    /// Descriptors and positions (the paper's SPL and BL).
    Both,
    /// Descriptors alone (ablation).
    Descriptors,
    /// Positions alone (ablation).
    Positions,
}

impl LearnedInputs {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            LearnedInputs::Both => "both",
            LearnedInputs::Descriptors => "descriptors",
            LearnedInputs::Positions => "positions",
        }
    }
}

/// A robustness option of `spl-train` (off in the paper's settings).
#[derive(Clone, Debug, PartialEq)]
pub enum Augment {
    /// Gaussian noise on the training positions, σ in `unit`.
    Noise { sigma: f64, unit: NoiseUnit },
    /// Training windows resampled at speeds drawn from `[min, max]`.
    Speed { min: f64, max: f64 },
}

impl Augment {
    /// The options, as written on a command line.
    pub fn to_args(&self) -> Vec<String> {
        match self {
            Augment::Noise { sigma, unit } => vec![
                "--augment-noise".into(),
                sigma.to_string(),
                "--augment-unit".into(),
                unit.as_arg().into(),
            ],
            Augment::Speed { min, max } => vec!["--augment-speed".into(), format!("{min},{max}")],
        }
    }
}

/// The Bayer pattern of raw mosaic images (`spl-extract --bayer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bayer {
    /// Oxford RobotCar's.
    Gbrg,
}

impl Bayer {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Bayer::Gbrg => "gbrg",
        }
    }
}

/// `spl-extract` options besides the run's weights and device (the image
/// list and output are the stage's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExtractArgs {
    /// `--precision`.
    pub precision: Precision,
    /// `--bayer` (None: images as stored).
    pub bayer: Option<Bayer>,
}

/// How `spl-perturb --unit` reads a noise σ and an offset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoiseUnit {
    /// Mean inter-frame steps (synthetic positions, whose units mean nothing).
    Steps,
    /// The positions' own units (metres).
    Native,
}

impl NoiseUnit {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            NoiseUnit::Steps => "steps",
            NoiseUnit::Native => "native",
        }
    }

    /// The unit as an axis label says it.
    pub fn label(self) -> &'static str {
        match self {
            NoiseUnit::Steps => "mean inter-frame steps",
            NoiseUnit::Native => "m",
        }
    }
}

/// One model of `spl-perturb`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Perturbation {
    /// `--noise SIGMA --unit UNIT`: independent Gaussian error.
    Noise { sigma: f64, unit: NoiseUnit },
    /// `--drift RATE`: an odometry-like random walk.
    Drift { rate: f64 },
    /// `--speed RATIO --speed-variation V --speed-period FRAMES`: the
    /// query resampled at another, varying speed.
    Speed {
        ratio: f64,
        variation: f64,
        period: usize,
    },
}

/// `spl-perturb` options (the query and output are the stage's); no
/// perturbation: the query as it is, its query map the identity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerturbArgs {
    pub perturbation: Option<Perturbation>,
    /// `--seed`.
    pub seed: u64,
}

impl PerturbArgs {
    /// The query as it is.
    pub const NONE: PerturbArgs = PerturbArgs {
        perturbation: None,
        seed: 0,
    };

    /// The options, in the order `spl reproduce` has always written them
    /// (none for the query as it is).
    pub fn to_args(&self) -> Vec<String> {
        let seed = || ["--seed".to_string(), self.seed.to_string()];
        match self.perturbation {
            None => Vec::new(),
            Some(Perturbation::Noise { sigma, unit }) => {
                let mut a = vec!["--unit".to_string(), unit.as_arg().into()];
                a.extend(seed());
                a.extend(["--noise".into(), sigma.to_string()]);
                a
            }
            Some(Perturbation::Drift { rate }) => {
                let mut a = seed().to_vec();
                a.extend(["--drift".into(), rate.to_string()]);
                a
            }
            Some(Perturbation::Speed {
                ratio,
                variation,
                period,
            }) => {
                let mut a = vec![
                    "--speed-variation".to_string(),
                    variation.to_string(),
                    "--speed-period".into(),
                    period.to_string(),
                ];
                a.extend(seed());
                a.extend(["--speed".into(), ratio.to_string()]);
                a
            }
        }
    }
}

/// `spl-train` options (the reference, positions and output are the stage's).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainArgs {
    /// `--arch` (None: the tool's default, SPL).
    pub arch: Option<Arch>,
    /// `--inputs` (None: the tool's default, both).
    pub inputs: Option<LearnedInputs>,
    /// `--tw`.
    pub tw: usize,
    /// `--epochs`.
    pub epochs: usize,
    /// `--seed`.
    pub seed: u64,
    /// Batch, learning rate, position weight and early stop.
    pub schedule: Schedule,
    /// Robustness options.
    pub augment: Vec<Augment>,
}

/// How a learned model is trained besides its epochs; each `None` leaves
/// spl-train's default, the paper's setting, and writes no option.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Schedule {
    /// `--batch-size` (None: all windows, the paper's full batch).
    pub batch: Option<usize>,
    /// `--batch-block`: mini-batches shuffled as runs of this many
    /// consecutive windows (None: single windows; written only with `batch`).
    pub batch_block: Option<usize>,
    /// `--lr` (None: Adam lr 1e-3).
    pub lr: Option<f64>,
    /// `--position-weight` (None: w = 500). Written only for the models that
    /// read positions.
    pub position_weight: Option<f64>,
    /// `--stop-at-top1` (None: every epoch is trained).
    pub stop_at_top1: Option<f64>,
}

impl Schedule {
    /// The paper's: full batch, lr 1e-3, w = 500, a fixed number of epochs.
    pub const PAPER: Schedule = Schedule {
        batch: None,
        batch_block: None,
        lr: None,
        position_weight: None,
        stop_at_top1: None,
    };

    /// For a report's training line: what differs from the paper's schedule
    /// after `epochs` epochs, e.g. "up to 30 epochs, stopping once training
    /// top-1 reaches 0.99, mini-batches of 64 windows, Adam lr 1e-3".
    pub fn describe(&self, epochs: &str) -> String {
        let mut out = match self.stop_at_top1 {
            Some(t) => format!("up to {epochs}, stopping once training top-1 reaches {t}"),
            None => epochs.to_string(),
        };
        out.push_str(&match (self.batch, self.batch_block.filter(|&r| r > 1)) {
            (Some(b), Some(r)) => {
                format!(", mini-batches of {b} windows (shuffled in runs of {r} consecutive)")
            }
            (Some(b), None) => format!(", mini-batches of {b} windows"),
            (None, _) => ", full batch (all windows)".into(),
        });
        out.push_str(&format!(", Adam lr {:e}", self.lr.unwrap_or(1e-3)));
        out
    }

    /// Whether batch, learning rate or position weight differ from the
    /// paper's (an early stop alone does not).
    pub fn differs_from_paper(&self) -> bool {
        self.batch.is_some()
            || self.lr.is_some_and(|lr| lr != 1e-3)
            || self.position_weight.is_some_and(|w| w != 500.0)
    }

    /// The position weight as the report states it ("× 500").
    pub fn weight(&self) -> String {
        format!("× {}", self.position_weight.unwrap_or(500.0))
    }
}

impl TrainArgs {
    /// A model of `arch` on `inputs`, seed 0, no augmentation.
    pub fn model(arch: Arch, inputs: LearnedInputs, tw: usize, epochs: usize) -> Self {
        TrainArgs {
            arch: Some(arch),
            inputs: Some(inputs),
            tw,
            epochs,
            seed: 0,
            schedule: Schedule::PAPER,
            augment: Vec::new(),
        }
    }

    /// The options, in the order `spl reproduce` has always written them.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(arch) = self.arch {
            a.extend(["--arch".into(), arch.as_arg().into()]);
        }
        if let Some(i) = self.inputs {
            a.extend(["--inputs".into(), i.as_arg().into()]);
        }
        a.extend([
            "--tw".into(),
            self.tw.to_string(),
            "--epochs".into(),
            self.epochs.to_string(),
            "--seed".into(),
            self.seed.to_string(),
        ]);
        let sc = &self.schedule;
        if let Some(b) = sc.batch {
            a.extend(["--batch-size".into(), b.to_string()]);
            if let Some(r) = sc.batch_block.filter(|&r| r > 1) {
                a.extend(["--batch-block".into(), r.to_string()]);
            }
        }
        if let Some(lr) = sc.lr {
            a.extend(["--lr".into(), lr.to_string()]);
        }
        let reads_positions = self.inputs != Some(LearnedInputs::Descriptors);
        if let Some(w) = sc.position_weight.filter(|_| reads_positions) {
            a.extend(["--position-weight".into(), w.to_string()]);
        }
        if let Some(t) = sc.stop_at_top1 {
            a.extend(["--stop-at-top1".into(), t.to_string()]);
        }
        for x in &self.augment {
            a.extend(x.to_args());
        }
        a
    }
}

/// A difference or similarity measure of `spl-match` (`--metric`, `--difference`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Distance {
    /// Cosine.
    Cosine,
    /// Sum of absolute differences.
    Sad,
}

impl Distance {
    /// The option value.
    pub fn as_arg(self) -> &'static str {
        match self {
            Distance::Cosine => "cosine",
            Distance::Sad => "sad",
        }
    }
}

/// `spl-match METHOD` and its options (inputs and output are the stage's).
#[derive(Clone, Debug, PartialEq)]
pub enum MatchArgs {
    /// Single-image matching.
    Pairwise { metric: Distance },
    /// OpenSeqSLAM; `resize` makes it read image folders at that size.
    SeqSlam {
        difference: Option<Distance>,
        resize: Option<(u32, u32)>,
        ds: Option<usize>,
    },
    /// Delta Descriptors.
    Delta { l: usize },
    /// HMM / Viterbi.
    Hmm {
        difference: Option<Distance>,
        length: usize,
    },
    /// ABLE.
    Able { length: usize },
    /// OPR lazy graph search, its defaults.
    Opr,
    /// ISM shortest path through the data-association graph, its defaults.
    Ism,
    /// MCN (sLSBH codes into a minicolumn network), its defaults.
    Mcn,
    /// VPR (OPR's search, relocalising by hashing when lost), its defaults.
    Vpr,
    /// The fusion filter, its defaults (with the traversals' positions
    /// when the stage has them as inputs: [`Matcher::reads_positions`]).
    Fusion,
}

/// A method of `spl-match` (its subcommand).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Matcher {
    Pairwise,
    SeqSlam,
    Delta,
    Hmm,
    Able,
    Opr,
    Ism,
    Mcn,
    Vpr,
    Fusion,
}

impl Matcher {
    /// The subcommand.
    pub fn as_arg(self) -> &'static str {
        match self {
            Matcher::Pairwise => "pairwise",
            Matcher::SeqSlam => "seqslam",
            Matcher::Delta => "delta",
            Matcher::Hmm => "hmm",
            Matcher::Able => "able",
            Matcher::Opr => "opr",
            Matcher::Ism => "ism",
            Matcher::Mcn => "mcn",
            Matcher::Vpr => "vpr",
            Matcher::Fusion => "fusion",
        }
    }

    /// Whether the subcommand takes the traversals' positions
    /// (`--reference-positions`, `--query-positions`): a stage of a method
    /// that reads positions gives them, and the planner refuses to give
    /// them to one that does not.
    pub fn reads_positions(self) -> bool {
        matches!(self, Matcher::Fusion)
    }
}

impl MatchArgs {
    /// The `spl-match` method.
    pub fn method(&self) -> Matcher {
        match self {
            MatchArgs::Pairwise { .. } => Matcher::Pairwise,
            MatchArgs::SeqSlam { .. } => Matcher::SeqSlam,
            MatchArgs::Delta { .. } => Matcher::Delta,
            MatchArgs::Hmm { .. } => Matcher::Hmm,
            MatchArgs::Able { .. } => Matcher::Able,
            MatchArgs::Opr => Matcher::Opr,
            MatchArgs::Ism => Matcher::Ism,
            MatchArgs::Mcn => Matcher::Mcn,
            MatchArgs::Vpr => Matcher::Vpr,
            MatchArgs::Fusion => Matcher::Fusion,
        }
    }

    /// Whether `spl-match` can run these options on traversals of
    /// `n_reference` and `n_query` frames: the matcher's own parameter check
    /// and the same checks of the traversals' lengths that it makes before
    /// matching (`check_lengths`, [`spl_baselines::MinFrames`], MCN's memory
    /// bound), so a plan learns before any work what a short route or an odd
    /// `--tw` leaves out. `Err` is the matcher's reason, naming its parameter.
    pub fn runs_on(&self, n_reference: usize, n_query: usize) -> Result<(), String> {
        use spl_baselines::{AbleParams, DeltaParams, HmmParams, McnParams, SeqSlamParams};
        let (nr, nq) = (n_reference, n_query);
        let verdict = match self {
            MatchArgs::SeqSlam { ds, .. } => {
                let p = ds.map_or_else(SeqSlamParams::default, |d| SeqSlamParams::default().ds(d));
                p.check().and_then(|m| m.check_lengths(nr, nq))
            }
            MatchArgs::Hmm { length, .. } => HmmParams::default()
                .length(*length)
                .check()
                .and_then(|m| m.check_lengths(nr, nq)),
            MatchArgs::Delta { l } => {
                let p = DeltaParams::default().l(*l);
                p.check().and_then(|_| p.min_frames().check(nr, nq))
            }
            MatchArgs::Able { length } => {
                let p = AbleParams::default().length(*length);
                p.check().and_then(|_| p.min_frames().check(nr, nq))
            }
            MatchArgs::Mcn => McnParams::default().check_memory(nr, nq),
            // One frame on each side is enough for the others.
            MatchArgs::Pairwise { .. }
            | MatchArgs::Opr
            | MatchArgs::Ism
            | MatchArgs::Vpr
            | MatchArgs::Fusion => Ok(()),
        };
        verdict.map_err(|e| e.to_string())
    }

    /// The subcommand's options.
    pub fn to_args(&self) -> Vec<String> {
        let opt = |name: &str, v: String| vec![name.to_string(), v];
        match self {
            MatchArgs::Pairwise { metric } => opt("--metric", metric.as_arg().into()),
            MatchArgs::SeqSlam {
                difference,
                resize,
                ds,
            } => {
                let mut a = Vec::new();
                if let Some(d) = difference {
                    a.extend(opt("--difference", d.as_arg().into()));
                }
                if let Some((w, h)) = resize {
                    a.extend(opt("--resize", format!("{w}x{h}")));
                }
                if let Some(ds) = ds {
                    a.extend(opt("--ds", ds.to_string()));
                }
                a
            }
            MatchArgs::Delta { l } => opt("--l", l.to_string()),
            MatchArgs::Hmm { difference, length } => {
                let mut a = Vec::new();
                if let Some(d) = difference {
                    a.extend(opt("--difference", d.as_arg().into()));
                }
                a.extend(opt("--length", length.to_string()));
                a
            }
            MatchArgs::Able { length } => opt("--length", length.to_string()),
            MatchArgs::Opr
            | MatchArgs::Ism
            | MatchArgs::Mcn
            | MatchArgs::Vpr
            | MatchArgs::Fusion => Vec::new(),
        }
    }
}

/// How `spl-eval` decides whether a match is right.
#[derive(Clone, Debug, PartialEq)]
pub enum GroundTruth {
    /// By frame index, within this many frames (aligned traversals).
    Frames(usize),
    /// By position, within `metres` of the query's position.
    Metres {
        metres: f64,
        reference_positions: PathBuf,
        query_positions: PathBuf,
    },
    /// The correct references of each query listed in a file (`spl-eval
    /// --ground-truth`: VPR-Bench `.npy` or `query,reference` CSV), widened
    /// by `tolerance` frames when given; `sha`: the file's, for stage keys.
    File {
        path: PathBuf,
        sha: String,
        tolerance: Option<usize>,
    },
}

impl GroundTruth {
    /// One line for the plan and the report: `±2 frames` or `within 20 m (positions)`.
    pub fn describe(&self) -> String {
        match self {
            GroundTruth::Frames(t) => format!("±{t} frames"),
            GroundTruth::Metres { metres, .. } => format!("within {metres} m (positions)"),
            GroundTruth::File {
                path, tolerance, ..
            } => format!(
                "the references {} lists{}",
                path.display(),
                tolerance.map_or(String::new(), |t| format!(", ±{t} frames"))
            ),
        }
    }

    /// The sha256 of a ground-truth file, when the ground truth is one.
    pub fn file_sha(&self) -> Option<&str> {
        match self {
            GroundTruth::File { sha, .. } => Some(sha),
            _ => None,
        }
    }

    /// The metre tolerance, when judged by position.
    pub fn metres(&self) -> Option<f64> {
        match self {
            GroundTruth::Frames(_) | GroundTruth::File { .. } => None,
            GroundTruth::Metres { metres, .. } => Some(*metres),
        }
    }

    fn to_args(&self) -> Vec<String> {
        match self {
            GroundTruth::Frames(t) => vec!["--tolerance".into(), t.to_string()],
            GroundTruth::Metres {
                metres,
                reference_positions,
                query_positions,
            } => vec![
                "--ref-positions".into(),
                reference_positions.display().to_string(),
                "--query-positions".into(),
                query_positions.display().to_string(),
                "--metres".into(),
                metres.to_string(),
            ],
            GroundTruth::File {
                path, tolerance, ..
            } => {
                let mut a = vec!["--ground-truth".into(), path.display().to_string()];
                if let Some(t) = tolerance {
                    a.extend(["--tolerance".into(), t.to_string()]);
                }
                a
            }
        }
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
}

impl EvalArgs {
    /// The options as a stage key holds them: [`EvalArgs::to_args`] with
    /// the query map (a file in the cache) named by its stage's key, so
    /// that the key does not depend on where the cache is.
    pub fn key_args(&self) -> Vec<String> {
        let mut a = EvalArgs {
            query_map: None,
            ..self.clone()
        }
        .to_args();
        if let Some(m) = &self.query_map {
            a.extend(["--query-map".into(), m.key.clone()]);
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
        a
    }
}

/// SHA-256 of each tool binary, part of the keys of the stages that run it.
#[derive(Clone, Debug, Default)]
pub struct ToolHashes {
    pub extract: String,
    pub train: String,
    pub localize: String,
    pub matcher: String,
    pub eval: String,
    /// Empty when the sweeps are off (spl-perturb is not needed then).
    pub perturb: String,
}

/// `spl-localize` of `model` on a query's descriptors and positions (when
/// it has them), into `out`.
pub fn localize_cmd(
    cache: &StageCache,
    (model, query, positions): (&Path, &Path, Option<&Path>),
    out: &Path,
    device: Device,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-localize")?);
    c.arg("--model").arg(model).arg("--query").arg(query);
    if let Some(p) = positions {
        c.arg("--positions").arg(p);
    }
    c.arg("--out")
        .arg(out)
        .args(["--device", device.as_arg(), "--threads", threads, "--force"]);
    Ok(c)
}

/// `spl-match METHOD OPTIONS` on a reference and a query (and their
/// positions, for a method that reads them), into `out`.
pub fn match_cmd(
    cache: &StageCache,
    args: &MatchArgs,
    (reference, query, positions): (&Path, &Path, Option<(&Path, &Path)>),
    out: &Path,
    threads: &str,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-match")?);
    c.arg(args.method().as_arg()).args(args.to_args());
    if let Some((r, q)) = positions {
        c.arg("--reference-positions")
            .arg(r)
            .arg("--query-positions")
            .arg(q);
    }
    c.arg("--reference")
        .arg(reference)
        .arg("--query")
        .arg(query)
        .arg("--out")
        .arg(out)
        .args(["--threads", threads, "--force", "--quiet"]);
    Ok(c)
}

/// Where the libtorch tools run: the encoder weights, the encoder
/// precision and the device of the run's settings.
pub struct Torch<'a> {
    pub weights: &'a Path,
    pub device: Device,
}

/// `spl-extract` of the stage folder's `images.txt` with the run's weights,
/// precision and device, into `dir/descriptors.npy` (`--force` over a
/// partial file: spl-extract resumes what it can and checks the rest).
pub fn extract_cmd(
    cache: &StageCache,
    on: &Torch,
    args: &ExtractArgs,
    dir: &Path,
    threads: &str,
) -> Result<Command> {
    let out = dir.join("descriptors.npy");
    let mut c = Command::new(cache.tool("spl-extract")?);
    c.arg("--weights")
        .arg(on.weights)
        .arg("--list")
        .arg(dir.join("images.txt"))
        .arg("--out")
        .arg(&out)
        .args(["--precision", args.precision.as_arg()])
        .args(["--device", on.device.as_arg()])
        .args(["--threads", threads, "--quiet"]);
    if let Some(b) = args.bayer {
        c.args(["--bayer", b.as_arg()]);
    }
    if out.exists() {
        c.arg("--force");
    }
    Ok(c)
}

/// `spl-train` on a reference's descriptors (and positions, when it has
/// them) into `dir/run`: resumed from its last checkpoint when a run was
/// interrupted, started afresh over anything else in the way.
pub fn train_cmd(
    cache: &StageCache,
    on: &Torch,
    (descriptors, positions): (&Path, Option<&Path>),
    args: &TrainArgs,
    dir: &Path,
    threads: &str,
) -> Result<Command> {
    let out = dir.join("run");
    let mut c = Command::new(cache.tool("spl-train")?);
    c.arg("--reference").arg(descriptors);
    if let Some(p) = positions {
        c.arg("--positions").arg(p);
    }
    c.arg("--out")
        .arg(&out)
        .args(args.to_args())
        .args([
            "--device",
            on.device.as_arg(),
            "--threads",
            threads,
            "--quiet",
        ])
        // Checkpoints often enough that an interrupted run loses little.
        .args(["--checkpoint-every", "10"]);
    if out.join("checkpoint").is_dir() {
        c.arg("--resume");
    } else if out.exists() {
        c.arg("--force");
    }
    Ok(c)
}

/// `spl-perturb` of a query's descriptors and positions into `dir`.
pub fn perturb_cmd(
    cache: &StageCache,
    (descriptors, positions): (&Path, &Path),
    args: &PerturbArgs,
    dir: &Path,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-perturb")?);
    c.arg("--descriptors")
        .arg(descriptors)
        .arg("--positions")
        .arg(positions)
        .arg("--out")
        .arg(dir)
        .args(args.to_args())
        .arg("--force");
    Ok(c)
}

/// `spl-eval evaluate` of labelled method folders into `dir`.
pub fn eval_cmd(
    cache: &StageCache,
    methods: &[(String, PathBuf)],
    args: &EvalArgs,
    dir: &Path,
) -> Result<Command> {
    let mut c = Command::new(cache.tool("spl-eval")?);
    c.arg("evaluate");
    for (label, d) in methods {
        c.arg("--method").arg(format!("{label}={}", d.display()));
    }
    c.args(args.to_args()).arg("--out").arg(dir).arg("--force");
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_schedule_writes_its_options_and_the_weight_only_where_positions_are_read() {
        let schedule = Schedule {
            batch: Some(64),
            batch_block: Some(8),
            lr: Some(0.003),
            position_weight: Some(5.0),
            stop_at_top1: Some(0.99),
        };
        let tail = |inputs| {
            let mut t = TrainArgs::model(Arch::Spl, inputs, 10, 30);
            t.schedule = schedule;
            t.to_args()[8..].to_vec()
        };
        let words = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let common = "--seed 0 --batch-size 64 --batch-block 8 --lr 0.003";
        assert_eq!(
            tail(LearnedInputs::Both),
            words(&format!("{common} --position-weight 5 --stop-at-top1 0.99"))
        );
        assert_eq!(
            tail(LearnedInputs::Descriptors),
            words(&format!("{common} --stop-at-top1 0.99"))
        );
        assert_eq!(
            schedule.describe("30 epochs"),
            "up to 30 epochs, stopping once training top-1 reaches 0.99, mini-batches of 64 windows \
             (shuffled in runs of 8 consecutive), Adam lr 3e-3"
        );
        let single = Schedule {
            batch_block: Some(1),
            ..schedule
        };
        let mut t = TrainArgs::model(Arch::Spl, LearnedInputs::Both, 10, 30);
        t.schedule = single;
        assert!(!t.to_args().contains(&"--batch-block".to_string()));
        assert!(single
            .describe("1 epoch")
            .ends_with("mini-batches of 64 windows, Adam lr 3e-3"));
        assert_eq!(
            Schedule::PAPER.describe("50 epochs"),
            "50 epochs, full batch (all windows), Adam lr 1e-3"
        );
        assert_eq!(Schedule::PAPER.weight(), "× 500");
        assert!(schedule.differs_from_paper());
        assert!(!Schedule::PAPER.differs_from_paper());
        let paper_values = Schedule {
            lr: Some(1e-3),
            position_weight: Some(500.0),
            stop_at_top1: Some(0.99),
            ..Schedule::PAPER
        };
        assert!(!paper_values.differs_from_paper());
    }

    #[test]
    fn train_options_leave_out_what_is_unset() {
        let mut t = TrainArgs::model(Arch::DeepSeqSlam, LearnedInputs::Both, 10, 200);
        t.schedule.batch = Some(64);
        assert_eq!(
            t.to_args(),
            strings(&[
                "--arch",
                "deepseqslam",
                "--inputs",
                "both",
                "--tw",
                "10",
                "--epochs",
                "200",
                "--seed",
                "0",
                "--batch-size",
                "64"
            ])
        );
        let robust = TrainArgs {
            arch: None,
            inputs: None,
            augment: vec![Augment::Speed { min: 0.5, max: 2.0 }],
            ..TrainArgs::model(Arch::Spl, LearnedInputs::Both, 4, 3)
        };
        assert_eq!(
            robust.to_args(),
            strings(&[
                "--tw",
                "4",
                "--epochs",
                "3",
                "--seed",
                "0",
                "--augment-speed",
                "0.5,2"
            ])
        );
    }

    #[test]
    fn match_options_name_the_method_and_its_settings() {
        let s = MatchArgs::SeqSlam {
            difference: None,
            resize: Some((64, 32)),
            ds: Some(10),
        };
        assert_eq!(s.method().as_arg(), "seqslam");
        assert_eq!(s.to_args(), strings(&["--resize", "64x32", "--ds", "10"]));
        let h = MatchArgs::Hmm {
            difference: Some(Distance::Cosine),
            length: 5,
        };
        assert_eq!(
            h.to_args(),
            strings(&["--difference", "cosine", "--length", "5"])
        );
        assert!(MatchArgs::Opr.to_args().is_empty());
        assert!(MatchArgs::Ism.to_args().is_empty());
        assert_eq!(MatchArgs::Ism.method().as_arg(), "ism");
        assert!(MatchArgs::Mcn.to_args().is_empty());
        assert_eq!(MatchArgs::Mcn.method().as_arg(), "mcn");
        assert!(MatchArgs::Vpr.to_args().is_empty());
        assert_eq!(MatchArgs::Vpr.method().as_arg(), "vpr");
    }

    #[test]
    fn eval_options_put_ground_truth_first_and_figures_last() {
        let e = EvalArgs {
            ground_truth: GroundTruth::Metres {
                metres: 20.0,
                reference_positions: "r.csv".into(),
                query_positions: "q.csv".into(),
            },
            dataset: "st_lucia".into(),
            reference: "a".into(),
            query: "b".into(),
            tw: 10,
            weights: "w".into(),
            images: Some(("ri".into(), "qi".into())),
            query_map: Some(Output::outside("m.csv".into(), "k")),
            note: Some("n".into()),
        };
        let a = e.to_args();
        assert_eq!(
            a[..6],
            strings(&[
                "--ref-positions",
                "r.csv",
                "--query-positions",
                "q.csv",
                "--metres",
                "20"
            ])
        );
        assert_eq!(
            a[a.len() - 8..],
            strings(&[
                "--reference-images",
                "ri",
                "--query-images",
                "qi",
                "--query-map",
                "m.csv",
                "--note",
                "n"
            ])
        );
        assert_eq!(e.ground_truth.describe(), "within 20 m (positions)");
        assert_eq!(GroundTruth::Frames(2).describe(), "±2 frames");
    }
}
