//! The trainer's resumable state: `checkpoint/` (weights, Adam moments and
//! `state.json`) written and restored, refused when the fingerprint of the
//! inputs and settings differs.

use super::fingerprint::fingerprint_differences;
use super::trainer::Trainer;
use crate::checkpoint::{self, CheckpointMeta};
use crate::error::{Error, Result};
use crate::optim::Plateau;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use tch::Tensor;

/// The trainer's resumable state (`checkpoint/state.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs done.
    pub epoch: u64,
    /// Adam steps taken.
    pub adam_step: u64,
    /// Current learning rate.
    pub lr: f64,
    /// Scheduler state.
    pub plateau: Plateau,
    /// Fingerprint of the inputs and settings that must not change on resume.
    pub fingerprint: serde_json::Value,
}

impl Trainer {
    /// Trainer state for a checkpoint.
    pub fn state(&self, fingerprint: serde_json::Value) -> TrainState {
        TrainState {
            epoch: self.epoch,
            adam_step: self.opt.step,
            lr: self.opt.params.lr,
            plateau: self.sched,
            fingerprint,
        }
    }

    /// Writes weights, Adam moments and state into `dir` (each file atomically;
    /// `state.json` last, so a torn write leaves the previous state pointing
    /// at files of a consistent epoch only when all three landed).
    pub fn save_state(
        &self,
        dir: &Path,
        meta: &CheckpointMeta,
        fingerprint: serde_json::Value,
    ) -> Result<()> {
        let e = self.epoch;
        checkpoint::save(&dir.join(format!("model-{e}")), &self.vs, meta)?;
        checkpoint::write_safetensors_atomic(
            &dir.join(format!("optimizer-{e}.safetensors")),
            &self.opt.state_tensors(),
        )?;
        checkpoint::write_json_atomic(&dir.join("state.json"), &self.state(fingerprint))?;
        // Drop older epochs' files now that state.json points at this one.
        if let Ok(rd) = std::fs::read_dir(dir) {
            for ent in rd.flatten() {
                let name = ent.file_name().to_string_lossy().into_owned();
                let keep = name == "state.json" || name.contains(&format!("-{e}."));
                if !keep && (name.starts_with("model-") || name.starts_with("optimizer-")) {
                    let _ = std::fs::remove_file(ent.path());
                }
            }
        }
        Ok(())
    }

    /// Restores weights, moments and state from `dir`; the stored fingerprint
    /// must equal `fingerprint` (same inputs and settings), else
    /// [`Error::OtherSettings`] lists what differs.
    pub fn load_state(&mut self, dir: &Path, fingerprint: &serde_json::Value) -> Result<()> {
        let sp = dir.join("state.json");
        let text = std::fs::read_to_string(&sp).map_err(|e| Error::io(&sp, e))?;
        let st: TrainState = serde_json::from_str(&text).map_err(|e| Error::Checkpoint {
            path: sp.clone(),
            reason: e.to_string(),
        })?;
        if &st.fingerprint != fingerprint {
            return Err(Error::OtherSettings {
                path: sp,
                differences: fingerprint_differences(&st.fingerprint, fingerprint),
            });
        }
        let e = st.epoch;
        checkpoint::load_weights_strict(&self.vs, &dir.join(format!("model-{e}.safetensors")))?;
        let op = dir.join(format!("optimizer-{e}.safetensors"));
        let named: HashMap<String, Tensor> = Tensor::read_safetensors(&op)?.into_iter().collect();
        self.opt
            .load_state(&named, st.adam_step)
            .map_err(|key| Error::MissingKey {
                path: op.clone(),
                key,
            })?;
        self.opt.params.lr = st.lr;
        self.sched = st.plateau;
        self.epoch = e;
        Ok(())
    }
}
