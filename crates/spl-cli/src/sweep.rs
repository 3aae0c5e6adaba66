//! Query-perturbation sweeps (issue 7): how SPL and the other methods fare
//! when the query's positions are as imperfect as real odometry or GPS, and
//! when the query drives at another speed.
//!
//! For each level of each perturbation, `spl-perturb` writes a perturbed
//! query (descriptors, positions and the map back to the original frames),
//! every learned model localises it, and `spl-eval` evaluates them together
//! with the classical methods. Noise, drift and offsets change only the
//! positions, so the classical methods' unperturbed results stand for every
//! level (they do not read positions); a speed change resamples the
//! descriptors too, so the classical methods run again on each resampled
//! query. Ground truth follows the resampling through `query_map.csv`.
//!
//! This file holds what a sweep is (the report reads it);
//! [`crate::experiments`]' `sweeps.rs` plans them.

use crate::graph::MethodKind;
use crate::stage::Stage;
use crate::tools::{NoiseUnit, PerturbArgs, Perturbation};

/// A perturbation swept over levels. A new kind of sweep over
/// `spl-perturb`'s options is one of these (its levels and the options at a
/// level), added to a dataset's list of kinds.
#[derive(Clone, Debug)]
pub struct Kind {
    /// `noise`, `drift`, `speed`, … (the CSV column and file names).
    pub key: &'static str,
    /// Axis label, units included.
    pub x_label: String,
    /// Levels, the unperturbed one included.
    pub levels: Vec<f64>,
    /// The perturbation at a level.
    pub at: fn(f64) -> Perturbation,
    /// Whether it changes which descriptors the query has, or their order
    /// (the classical methods then run again at every level).
    pub resamples: bool,
    /// The level that leaves the query as it is (noise 0, one piece), if
    /// there is one: every such level of an experiment shares one set of
    /// stages.
    pub identity: Option<f64>,
    /// `spl-perturb --seed` of every level.
    pub seed: u64,
    /// Whether the perturbed query jumps (its `perturbation.json` lists
    /// where): its evaluations then count the frames each method needs to
    /// relocalise (`spl-eval evaluate --jumps`).
    pub jumps: bool,
}

impl Kind {
    /// Whether the perturbation resamples the descriptors.
    pub fn resamples(&self) -> bool {
        self.resamples
    }

    /// Whether `level` leaves the query as it is (noise or drift 0, one
    /// piece), so that every such level shares one set of stages.
    pub fn is_identity(&self, level: f64) -> bool {
        self.identity == Some(level)
    }

    /// `spl-perturb` options for one level (none for an identity level).
    pub fn args(&self, level: f64) -> PerturbArgs {
        if self.is_identity(level) {
            return PerturbArgs::NONE;
        }
        PerturbArgs {
            perturbation: Some((self.at)(level)),
            seed: self.seed,
        }
    }

    /// One line: what the sweep does.
    pub fn describe(&self) -> String {
        // The options of any level but the one that names the level.
        let level = self.levels.iter().copied().find(|&l| !self.is_identity(l));
        let mut fixed = level.map_or_else(Vec::new, |l| self.args(l).to_args());
        fixed.truncate(fixed.len().saturating_sub(2));
        format!(
            "{} at {} (spl-perturb {})",
            self.x_label,
            self.levels
                .iter()
                .map(|l| l.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            fixed.join(" ")
        )
    }
}

/// Drift rates swept on Gardens Point.
pub const DRIFT_LEVELS: [f64; 6] = [0.0, 0.1, 0.2, 0.5, 1.0, 2.0];
/// Speed ratios swept on Gardens Point.
pub const SPEED_LEVELS: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];

/// The three sweeps of an experiment; `noise_levels` in `noise_unit`.
pub fn kinds(
    noise_unit: NoiseUnit,
    noise_levels: Vec<f64>,
    drift_levels: Vec<f64>,
    speed_levels: Vec<f64>,
) -> Vec<Kind> {
    let noise: fn(f64) -> Perturbation = match noise_unit {
        NoiseUnit::Steps => |sigma| Perturbation::Noise {
            sigma,
            unit: NoiseUnit::Steps,
        },
        NoiseUnit::Native => |sigma| Perturbation::Noise {
            sigma,
            unit: NoiseUnit::Native,
        },
    };
    vec![
        Kind {
            key: "noise",
            x_label: format!("query position noise σ ({})", noise_unit.label()),
            levels: noise_levels,
            at: noise,
            resamples: false,
            identity: Some(0.0),
            seed: 1,
            jumps: false,
        },
        Kind {
            key: "drift",
            x_label: "query position drift rate (σ of each step's error / step length)".into(),
            levels: drift_levels,
            at: |rate| Perturbation::Drift { rate },
            resamples: false,
            identity: Some(0.0),
            seed: 2,
            jumps: false,
        },
        Kind {
            key: "speed",
            x_label: "query speed / reference speed (±25 % variation, period 50 frames)".into(),
            levels: speed_levels,
            at: |ratio| Perturbation::Speed {
                ratio,
                variation: 0.25,
                period: 50,
            },
            resamples: true,
            identity: None,
            seed: 3,
            jumps: false,
        },
    ]
}

/// One planned sweep: its evaluation stage per level.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Experiment id.
    pub id: String,
    /// Experiment title.
    pub title: String,
    /// The perturbation.
    pub kind: Kind,
    /// `(level, evaluation stage)`.
    pub points: Vec<(f64, Stage)>,
    /// The classical methods (reference lines): label and kind.
    pub classical: Vec<(String, MethodKind)>,
    /// The learned models: label and kind.
    pub learned: Vec<(String, MethodKind)>,
    /// Labels of the methods that read positions besides the learned ones
    /// (the fusion filter).
    pub fusion: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_arguments_name_the_perturbation() {
        let k = kinds(
            NoiseUnit::Native,
            vec![0.0, 50.0],
            vec![0.0, 1.0],
            vec![1.0, 2.0],
        );
        let noise = k[0].args(50.0).to_args();
        assert_eq!(noise[..2], ["--unit".to_string(), "native".into()]);
        assert!(noise.ends_with(&["--noise".to_string(), "50".into()]));
        assert!(k[2]
            .args(1.5)
            .to_args()
            .ends_with(&["--speed".to_string(), "1.5".into()]));
        assert!(k[2].resamples() && !k[0].resamples() && !k[1].resamples());
        assert_eq!(k[0].args(0.0), PerturbArgs::NONE);
        assert!(
            k[0].describe()
                .ends_with("(spl-perturb --unit native --seed 1)"),
            "{}",
            k[0].describe()
        );
    }
}
