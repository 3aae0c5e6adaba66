//! `spl-train`'s options: the architecture, what a model reads, its schedule
//! and robustness options.

use super::NoiseUnit;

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
