//! Training settings: the engine that runs the network and the
//! hyper-parameters, with their checks against a reference.

use crate::augment::Augment;
use crate::error::{Error, Result};
#[cfg(doc)]
use crate::network::Model;
use crate::optim::{AdamParams, PlateauParams};
use crate::windows::check_tw;
use serde::{Deserialize, Serialize};

/// Which implementation runs the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// Input-to-hidden products once per frame ([`Model::forward`]), the
    /// backward pass written out on the CPU ([`Model::loss_and_grads`];
    /// autograd elsewhere).
    #[default]
    Fast,
    /// The fast path's forward pass with libtorch's autograd for the
    /// gradients on every device (what `Fast` was before its hand-written
    /// backward pass; kept to compare against).
    FastAutograd,
    /// libtorch's fused LSTM on gathered windows ([`Model::forward_reference`]).
    Reference,
}

/// Training hyper-parameters (defaults: the paper and DeepSeqSLAM).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainParams {
    /// Window length TW (paper: 10).
    pub tw: usize,
    /// Epochs to train in total (paper: 200 for ~200 frames).
    pub epochs: u64,
    /// Adam.
    pub adam: AdamParams,
    /// Reduce-on-plateau.
    pub plateau: PlateauParams,
    /// Windows per batch; `None` = all windows in one batch (the paper's setting).
    pub batch_size: Option<usize>,
    /// With mini-batches: shuffle runs of this many consecutive windows
    /// instead of single windows (`None` or 1: single windows). Consecutive
    /// windows share all but one frame, so a batch of runs reads far fewer
    /// frames and the per-frame input products cost that much less; the run
    /// boundaries move by a random offset every epoch. Left out of the JSON
    /// records when off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_block: Option<usize>,
    /// Seed for initial weights and batch order.
    pub seed: u64,
    /// Write `checkpoint/` every this many epochs (0 = only at the end).
    pub checkpoint_every: u64,
    /// Implementation.
    pub engine: Engine,
    /// Training-time augmentation (off by default; left out of the JSON
    /// records when off, so they read as before it existed).
    #[serde(default, skip_serializing_if = "Augment::is_off")]
    pub augment: Augment,
    /// Stop before `epochs` once an epoch's training top-1 reaches this
    /// fraction (off by default, the paper's fixed epoch count; left out of
    /// the JSON records when off). Like `epochs` it may change on resume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_at_top1: Option<f64>,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            tw: 10,
            epochs: 200,
            adam: AdamParams::default(),
            plateau: PlateauParams::default(),
            batch_size: None,
            batch_block: None,
            seed: 0,
            checkpoint_every: 50,
            engine: Engine::Fast,
            augment: Augment::default(),
            stop_at_top1: None,
        }
    }
}

impl TrainParams {
    /// Checks the parameters against a reference of `n` frames.
    pub fn check(&self, n: usize) -> Result<()> {
        check_tw(self.tw, n, "the reference traversal")?;
        if self.epochs == 0 {
            return Err(Error::param("epochs", 0, "must be at least 1"));
        }
        let a = self.adam;
        if !(a.lr.is_finite() && a.lr > 0.0) {
            return Err(Error::param("lr", a.lr, "must be > 0"));
        }
        if !(0.0..1.0).contains(&a.beta1) || !(0.0..1.0).contains(&a.beta2) {
            return Err(Error::param(
                "betas",
                format!("{},{}", a.beta1, a.beta2),
                "must be in [0, 1)",
            ));
        }
        if a.weight_decay.is_nan() || a.weight_decay < 0.0 {
            return Err(Error::param("weight_decay", a.weight_decay, "must be ≥ 0"));
        }
        let p = self.plateau;
        if !(p.factor > 0.0 && p.factor < 1.0) {
            return Err(Error::param("lr_factor", p.factor, "must be in (0, 1)"));
        }
        if p.min_lr.is_nan() || p.min_lr < 0.0 || p.min_lr > a.lr {
            return Err(Error::param(
                "min_lr",
                p.min_lr,
                format!("must be in [0, lr = {}]", a.lr),
            ));
        }
        if let Some(t) = self.stop_at_top1.filter(|t| !(*t > 0.0 && *t <= 1.0)) {
            return Err(Error::param("stop_at_top1", t, "must be in (0, 1]"));
        }
        if self.batch_size == Some(0) {
            return Err(Error::param(
                "batch_size",
                0,
                "must be at least 1 (omit it for full batch)",
            ));
        }
        if let Some(r) = self.batch_block {
            if r == 0 {
                return Err(Error::param("batch_block", 0, "must be at least 1"));
            }
            if r > 1 && self.batch_size.is_none() {
                return Err(Error::param(
                    "batch_block",
                    r,
                    "needs mini-batches (--batch-size): a full batch already reads every frame once",
                ));
            }
            if r > 1 && self.augment.speed.is_some() {
                return Err(Error::param(
                    "batch_block",
                    r,
                    "cannot be combined with --augment-speed (its resampled windows are not runs of frames)",
                ));
            }
        }
        self.augment.check()
    }
}
