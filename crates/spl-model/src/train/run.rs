//! A whole training run into a folder, as `spl-train` makes it: the folder
//! claimed, checked and staged, the trainer built, resumed from its
//! checkpoint when asked, trained with checkpoints on the way, and the
//! model, log and `run.json` written.

use super::log::{read_log, write_log, EpochLog};
use super::params::TrainParams;
use super::trainer::Trainer;
use crate::checkpoint::{self, CheckpointMeta, Fit, Preprocess, Versions};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::windows::n_windows;
use spl_core::staging::{self, Claim, Staging};
use std::path::PathBuf;
use std::time::Instant;
use tch::Device;

/// A whole training run into a folder: what `spl-train` does.
pub struct TrainRun {
    /// Network shape (`n_places` is filled from the reference).
    pub config: Config,
    /// Hyper-parameters.
    pub params: TrainParams,
    /// Preprocessing (transform already fitted on the reference).
    pub preprocess: Preprocess,
    /// Output folder.
    pub out: PathBuf,
    /// Replace an existing run (trained beside it, swapped in when complete).
    pub force: bool,
    /// Continue from `out/checkpoint/`.
    pub resume: bool,
    /// `run.json`'s `"record"`: the run record (`spl_core::record`) with
    /// `"inputs"` (input files and hashes, part of the resume fingerprint).
    pub record: serde_json::Value,
    /// Original frame of each reference row (`spl-extract --skip-bad`);
    /// `None` when row `r` is frame `r`. Stored in the checkpoint and part of
    /// the resume fingerprint when given.
    pub reference_row_frames: Option<Vec<usize>>,
}

/// Files of a run folder that `--force` replaces.
const RUN_FILES: [&str; 5] = [
    "model.safetensors",
    "model.json",
    "train_log.csv",
    "run.json",
    "checkpoint",
];

impl TrainRun {
    /// Checks the output folder against `force`/`resume` (before any work).
    pub fn check_out(&self) -> Result<()> {
        if self.force && self.resume {
            return Err(Error::param("--force/--resume", "both", "choose one"));
        }
        let existing: Vec<PathBuf> = RUN_FILES
            .iter()
            .map(|f| self.out.join(f))
            .filter(|p| p.exists())
            .collect();
        if self.resume {
            let st = self.out.join("checkpoint").join("state.json");
            if !st.exists() {
                return Err(Error::Checkpoint {
                    path: st,
                    reason: "nothing to resume (no checkpoint state)".into(),
                });
            }
        } else if let Some(p) = existing.first() {
            if !self.force {
                return Err(Error::Exists { path: p.clone() });
            }
        }
        Ok(())
    }

    /// Runs training; `on_epoch` sees every epoch (progress display).
    pub fn run(
        &self,
        reference: ndarray::ArrayView2<f32>,
        positions: Option<ndarray::ArrayView2<f32>>,
        runtime: &spl_torch::Runtime,
        device: Device,
        mut on_epoch: impl FnMut(&EpochLog, u64),
    ) -> Result<CheckpointMeta> {
        // One run at a time in a folder; then what a killed `force` run
        // left beside it.
        let _claim = Claim::take(&self.out)?;
        staging::recover(&self.out, &RUN_FILES)?;
        self.check_out()?;
        let frames = self
            .preprocess
            .frames(&self.config, reference, positions, "reference")?;
        self.params.check(frames.n)?;
        let mut cfg = self.config.clone();
        cfg.n_places = n_windows(frames.n, self.params.tw);
        let n = frames.n;
        let raw = positions.map(|p| (p, &self.preprocess.positions));
        if let Some(f) = &self.reference_row_frames {
            spl_core::frames::check_frames(f, n).map_err(|reason| {
                Error::param(
                    "reference_row_frames",
                    format!("{} indices", f.len()),
                    reason,
                )
            })?;
        }
        let mut trainer =
            Trainer::with_positions(cfg.clone(), self.params.clone(), frames, raw, device)?;
        // An existing run stays in place, complete, until the new one is:
        // this run is written beside it and swapped in at the end.
        let replacing = self.force && RUN_FILES.iter().any(|f| self.out.join(f).exists());
        // A folder this run creates is removed again if the run fails before
        // writing anything into it (a diverged first epoch, say).
        let _created = (!self.out.exists()).then(|| RemoveIfEmpty(self.out.clone()));
        let staging = if replacing {
            Some(Staging::begin(&self.out)?)
        } else {
            std::fs::create_dir_all(&self.out).map_err(|e| Error::io(&self.out, e))?;
            None
        };
        let dir = staging
            .as_ref()
            .map_or(self.out.clone(), |s| s.dir().to_path_buf());
        let (mut training, fingerprint) = self.training_and_fingerprint(&cfg, positions);
        let ckdir = dir.join("checkpoint");
        let log_path = dir.join("train_log.csv");
        let mut log: Vec<EpochLog> = Vec::new();
        if self.resume {
            trainer.load_state(&ckdir, &fingerprint)?;
            log = read_log(&log_path)?
                .into_iter()
                .filter(|e| e.epoch <= trainer.epoch)
                .collect();
        }
        training["resumed_from_epoch"] = serde_json::json!(self.resume.then_some(trainer.epoch));
        let meta_at = |t: &Trainer, last: Option<&EpochLog>, fit: Option<Fit>| CheckpointMeta {
            format: checkpoint::FORMAT.into(),
            config: cfg.clone(),
            tw: self.params.tw,
            reference_frames: n,
            preprocess: self.preprocess.clone(),
            reference_row_frames: self.reference_row_frames.clone(),
            epochs_done: t.epoch,
            training: training.clone(),
            last_epoch: last.map(|e| serde_json::to_value(e).expect("serialisable")),
            fit,
            versions: Versions::current(runtime),
            runtime: serde_json::to_value(runtime).expect("serialisable"),
        };
        let t0 = Instant::now();
        let reached = |e: Option<&EpochLog>| {
            e.zip(self.params.stop_at_top1)
                .is_some_and(|(e, t)| e.top1 >= t)
        };
        // A resumed run that had already stopped early trains no further.
        while trainer.epoch < self.params.epochs && !reached(log.last()) {
            let e = trainer.try_epoch()?;
            on_epoch(&e, self.params.epochs);
            log.push(e);
            let every = self.params.checkpoint_every;
            if every > 0 && trainer.epoch % every == 0 && trainer.epoch < self.params.epochs {
                write_log(&log_path, &log)?;
                trainer.save_state(
                    &ckdir,
                    &meta_at(&trainer, log.last(), None),
                    fingerprint.clone(),
                )?;
            }
        }
        let fit = trainer.fit();
        let meta = meta_at(&trainer, log.last(), Some(fit));
        write_log(&log_path, &log)?;
        trainer.save_state(&ckdir, &meta, fingerprint)?;
        checkpoint::save(&dir.join("model"), &trainer.vs, &meta)?;
        let run = serde_json::json!({
            "tool": "spl-train",
            "record": self.record,
            "checkpoint": meta,
            "stopped_early": reached(log.last()) && trainer.epoch < self.params.epochs,
            "seconds_this_session": t0.elapsed().as_secs_f64(),
            "seconds_per_epoch_mean": log.iter().map(|e| e.seconds).sum::<f64>() / log.len().max(1) as f64,
        });
        checkpoint::write_json_atomic(&dir.join("run.json"), &run)?;
        if let Some(s) = staging {
            s.commit(&RUN_FILES)?;
        }
        Ok(meta)
    }

    /// `model.json`'s `"training"` record (the parameters, and what
    /// position augmentation resolved to) and the resume fingerprint: what
    /// must not change between a checkpoint and the run resuming from it.
    fn training_and_fingerprint(
        &self,
        cfg: &Config,
        positions: Option<ndarray::ArrayView2<f32>>,
    ) -> (serde_json::Value, serde_json::Value) {
        let mut training = serde_json::to_value(&self.params).expect("serialisable");
        // Settings that may change on resume are left out of the fingerprint.
        let mut fp_params = training.clone();
        for k in ["epochs", "checkpoint_every", "stop_at_top1"] {
            fp_params.as_object_mut().map(|o| o.remove(k));
        }
        if self.params.augment.perturbs_positions() {
            // What one unit of σ came to (the reference's mean step for
            // `steps`), for the record.
            let step = positions.map(|p| spl_core::perturb::mean_step(p.mapv(f64::from).view()));
            let scale = match self.params.augment.unit {
                crate::augment::Unit::Native => Some(1.0),
                crate::augment::Unit::Steps => step,
            };
            training["augment_resolved"] = serde_json::json!({
                "reference_mean_step": step,
                "noise_native_units": scale.map(|s| s * self.params.augment.noise),
            });
        }
        let mut fingerprint = serde_json::json!({
            "config": cfg,
            "preprocess": self.preprocess,
            "params": fp_params,
            "inputs": self.record.get("inputs"),
        });
        if let Some(f) = &self.reference_row_frames {
            // Only when given, so checkpoints of rows that are frames keep
            // the fingerprint they had before frame indices existed.
            fingerprint["reference_row_frames"] = serde_json::json!(f);
        }
        // Compare as the sidecar will read back (JSON float parsing may
        // differ from the in-memory value in the last bit).
        let fingerprint: serde_json::Value =
            serde_json::from_str(&fingerprint.to_string()).expect("valid JSON");
        (training, fingerprint)
    }
}

/// Removes a folder when dropped, if it is still empty (`remove_dir` refuses
/// any other), so a failed run leaves no empty output folder behind.
struct RemoveIfEmpty(PathBuf);

impl Drop for RemoveIfEmpty {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir(&self.0);
    }
}
