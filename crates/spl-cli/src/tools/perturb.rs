//! `spl-extract`'s and `spl-perturb`'s options.

use super::Precision;
use std::path::PathBuf;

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

/// A TorchScript descriptor network to extract with instead of the run's
/// VGG16-NetVLAD weights (`spl-extract --model`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TorchModel {
    /// The `.pt` file.
    pub path: PathBuf,
    /// Its sha256 (for stage keys and the report).
    pub sha: String,
    /// `--normalise` (`imagenet`, `caffe-bgr`, `none`, or means and stds).
    pub normalise: String,
    /// `--l2-normalise`.
    pub l2_normalise: bool,
}

/// `spl-extract` options besides the run's weights and device (the image
/// list and output are the stage's).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExtractArgs {
    /// `--precision`.
    pub precision: Precision,
    /// `--bayer` (None: images as stored).
    pub bayer: Option<Bayer>,
    /// `--model` (None: the run's weights).
    pub model: Option<TorchModel>,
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
    /// `--pieces N`: the query cut into `count` pieces played out of order
    /// (it starts mid-route and jumps `count − 1` times).
    Pieces { count: usize },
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
            Some(Perturbation::Pieces { count }) => {
                let mut a = seed().to_vec();
                a.extend(["--pieces".into(), count.to_string()]);
                a
            }
        }
    }
}
