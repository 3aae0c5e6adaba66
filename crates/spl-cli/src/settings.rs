//! The settings of a reproduction run: the `spl reproduce` options, resolved.

use serde::Serialize;
use std::path::PathBuf;

/// Settings of a reproduction run (the CLI's options, resolved).
#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    /// Encoder weights manifest.
    pub weights: PathBuf,
    /// TW of SPL / BL and of the sequence methods' length where they have one.
    pub tw: usize,
    /// Epochs on Gardens Point (paper: 200).
    pub gp_epochs: usize,
    /// Epochs on Nordland.
    pub nordland_epochs: usize,
    /// Batch, learning rate, position weight and early stop on Nordland,
    /// 64×32 and full frames.
    pub nordland_schedule: crate::tools::Schedule,
    /// Epochs on the datasets beyond the mirror: Nordland full frames,
    /// Oxford RobotCar, St Lucia.
    pub large_epochs: usize,
    /// Frame tolerance of the single-tolerance metrics (Tables IV, V).
    pub tolerance: usize,
    /// Parallel jobs.
    pub jobs: usize,
    /// libtorch / rayon threads per job.
    pub threads_per_job: usize,
    /// Device for extraction, training and localisation.
    pub device: crate::tools::Device,
    /// Encoder precision, passed to spl-extract as given.
    pub precision: crate::tools::Precision,
    /// Also time a synthetic 35,768-frame route.
    pub full: bool,
    /// Gardens Point.
    pub gardens_point: bool,
    /// Nordland 64×32 summer→winter (and full-frame summer→fall when present).
    pub nordland: bool,
    /// Oxford RobotCar overcast→sunlight and overcast→night, when present.
    pub oxford: bool,
    /// St Lucia 190809_0845 → the paper's query traversals, when present.
    pub st_lucia: bool,
    /// Table VI timing.
    pub timing: bool,
    /// Query-perturbation sweeps (noise, drift, speed) and the robustness-trained SPL models.
    pub sweeps: bool,
    /// TWs of the AUC-against-TW figure (empty: not run).
    pub tw_sweep: Vec<usize>,
}

#[cfg(test)]
impl Settings {
    /// Settings of a one-epoch run at TW 10, ±2 frames, on the CPU.
    pub(crate) fn example() -> Self {
        Settings {
            weights: "w.json".into(),
            tw: 10,
            gp_epochs: 1,
            nordland_epochs: 1,
            nordland_schedule: crate::tools::Schedule::PAPER,
            large_epochs: 1,
            tolerance: 2,
            jobs: 1,
            threads_per_job: 1,
            device: crate::tools::Device::Cpu,
            precision: crate::tools::Precision::Fp32,
            full: false,
            gardens_point: false,
            nordland: false,
            oxford: false,
            st_lucia: true,
            timing: false,
            sweeps: false,
            tw_sweep: Vec::new(),
        }
    }
}
