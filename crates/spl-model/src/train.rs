//! BPTT training on a reference traversal, with checkpoints and resume.
//!
//! Cross-entropy over the `N − TW + 1` windows (class `k` = window of frames
//! `k … k+TW−1`, see [`crate::windows`]), Adam (lr 1e-3, weight decay 0),
//! reduce-on-plateau on top-1 accuracy (factor 0.1, patience 100, min lr
//! 1e-6, stepped once per epoch), the whole traversal as one batch (paper
//! §III-B and DeepSeqSLAM). The top-1 of an epoch is measured on that epoch's
//! forward pass, before its update (as DeepSeqSLAM reports it).
//!
//! Optional augmentation ([`crate::augment`]: windows resampled at other
//! speeds, noise and drift on the reference positions), off by default,
//! changes what an epoch trains on and what its loss and top-1 mean.
//!
//! A run folder holds `model.{safetensors,json}` (final), `checkpoint/`
//! (weights, Adam moments and trainer state, written every
//! `checkpoint_every` epochs and at the end), `train_log.csv` and `run.json`.
//! A run resumes from `checkpoint/` and continues bit-for-bit as the
//! uninterrupted run would on the same machine and thread count; settings
//! that differ from the checkpoint's are refused, each named with both values.
//! A run claims its folder first ([`spl_core::staging::Claim`]): a second
//! training into the same folder fails at once, naming the first one's pid.
//! `force` over an existing run trains beside it and swaps the finished run
//! in ([`spl_core::staging`]), so a kill never leaves the folder without a
//! complete run. Training whose loss or weights stop being finite stops with
//! [`Error::Diverged`] before anything of the diverged epoch is written.
//!
//! When `spl-extract --skip-bad` left images out, reference row `r` is frame
//! `reference_row_frames[r]` of the traversal; the caller pairs rows with
//! their positions ([`crate::positions::positions_of_rows`]). Windows are
//! runs of `TW` consecutive *rows*: a window across a skipped image simply
//! steps over it, as the robot's sequence of usable images does.

use crate::augment::{self, Augment, Stream};
use crate::bptt::Workspace;
use crate::checkpoint::{self, CheckpointMeta, Fit, Preprocess, Versions};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::network::{Frames, Model, Windows};
use crate::optim::{Adam, AdamParams, Plateau, PlateauParams};
use crate::positions::PositionTransform;
use crate::windows::{check_tw, n_windows};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use spl_core::staging::{self, Claim, Staging};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

/// Held while a trainer seeds libtorch and draws its initial weights.
static WEIGHT_INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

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

/// One epoch's record (a row of `train_log.csv`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// 1-based epoch number.
    pub epoch: u64,
    /// Mean cross-entropy over the windows.
    pub loss: f64,
    /// Fraction of windows whose arg-max is their own class.
    pub top1: f64,
    /// Learning rate used in this epoch.
    pub lr: f64,
    /// Wall time of the epoch.
    pub seconds: f64,
}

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

/// A network being trained on one reference traversal.
pub struct Trainer {
    /// Owns the parameters.
    pub vs: nn::VarStore,
    /// The network.
    pub model: Model,
    /// Settings.
    pub params: TrainParams,
    frames: Frames,
    /// Raw reference positions and their fitted transform, for augmentation
    /// that perturbs positions.
    raw_positions: Option<(ndarray::Array2<f64>, PositionTransform)>,
    labels: Tensor,
    opt: Adam,
    sched: Plateau,
    /// Buffers of the hand-written backward pass, reused between steps.
    ws: Workspace,
    /// Epochs done.
    pub epoch: u64,
}

impl Trainer {
    /// Seeds libtorch, creates the network for `frames` and the optimiser.
    /// `frames` must already be preprocessed (see [`Preprocess::frames`]).
    /// Augmentation that perturbs positions needs [`Trainer::with_positions`].
    pub fn new(cfg: Config, params: TrainParams, frames: Frames, device: Device) -> Result<Self> {
        Self::with_positions(cfg, params, frames, None, device)
    }

    /// [`Trainer::new`] with the reference's raw positions `[N × 2]` and the
    /// transform fitted on them (the one that made `frames.positions`), which
    /// `--augment-noise` / `--augment-drift` perturb before transforming.
    pub fn with_positions(
        cfg: Config,
        params: TrainParams,
        frames: Frames,
        raw_positions: Option<(ndarray::ArrayView2<f32>, &PositionTransform)>,
        device: Device,
    ) -> Result<Self> {
        params.check(frames.n)?;
        let raw_positions = match (params.augment.perturbs_positions(), raw_positions) {
            (false, _) => None,
            (true, _) if !cfg.inputs.positions() => {
                return Err(Error::param(
                    augment_position_flag(&params.augment),
                    augment_position_value(&params.augment),
                    format!(
                        "perturbs positions, but this model sees none (inputs {:?})",
                        cfg.inputs
                    ),
                ))
            }
            (true, None) => {
                return Err(Error::param(
                    augment_position_flag(&params.augment),
                    augment_position_value(&params.augment),
                    "needs the reference's raw positions (Trainer::with_positions)",
                ))
            }
            (true, Some((p, t))) => {
                if p.nrows() != frames.n || p.ncols() != 2 {
                    return Err(Error::Mismatch {
                        what: "raw reference positions".into(),
                        expected: format!("[{}, 2]", frames.n),
                        got: format!("{:?}", p.shape()),
                    });
                }
                let p = p.mapv(f64::from);
                let a = &params.augment;
                if a.unit == augment::Unit::Steps && a.noise != 0.0 {
                    let s = spl_core::perturb::mean_step(p.view());
                    if !(s.is_finite() && s > 0.0) {
                        return Err(Error::param(
                            "--augment-unit",
                            "steps",
                            format!("the reference positions' mean step is {s}, so σ in steps has no size"),
                        ));
                    }
                }
                Some((p, t.clone()))
            }
        };
        let places = n_windows(frames.n, params.tw);
        if cfg.n_places != places {
            return Err(Error::Mismatch {
                what: "n_places".into(),
                expected: format!("{places} (= {} frames − TW {} + 1)", frames.n, params.tw),
                got: cfg.n_places.to_string(),
            });
        }
        // Denormals make the backward pass ~20× slower on real descriptors
        // (SPEC §9); binaries flush them in `spl_torch::init`, this covers
        // library users on this thread.
        spl_torch::flush_denormals();
        // libtorch's generator is process-wide: seeding and drawing the
        // initial weights under one lock keeps trainers built on several
        // threads at once (tests, a job pool) from drawing each other's numbers.
        let (vs, model) = {
            let _init = WEIGHT_INIT.lock().unwrap_or_else(|e| e.into_inner());
            tch::manual_seed(params.seed as i64);
            let vs = nn::VarStore::new(device);
            let model = Model::new(&vs.root(), cfg)?;
            (vs, model)
        };
        model.check_frames(&frames, "reference")?;
        let frames = frames.to_device(device);
        let labels = Tensor::arange(places as i64, (Kind::Int64, device));
        let vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        let opt = Adam::new(vars, params.adam);
        let sched = Plateau::new(params.plateau);
        Ok(Trainer {
            vs,
            model,
            params,
            frames,
            raw_positions,
            labels,
            opt,
            sched,
            ws: Workspace::default(),
            epoch: 0,
        })
    }

    /// Current learning rate.
    pub fn lr(&self) -> f64 {
        self.opt.params.lr
    }

    /// This epoch's batches: windows and their labels (classes).
    fn batches(&self) -> Vec<(Windows, Tensor)> {
        let places = self.labels.size()[0] as usize;
        let labels_of = |w: &Windows| {
            let starts = Tensor::from_slice(&w.starts()).to_device(self.model.device());
            self.labels.index_select(0, &starts)
        };
        let batch_rng = || {
            rand::rngs::StdRng::seed_from_u64(
                self.params.seed ^ (self.epoch + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            )
        };
        if let Some(speed) = self.params.augment.speed {
            return self.augmented_batches(places, speed, batch_rng());
        }
        let windows = match self.params.batch_size {
            None => vec![Windows::Range {
                first: 0,
                count: places,
            }],
            Some(bs) if bs >= places => vec![Windows::Range {
                first: 0,
                count: places,
            }],
            Some(bs) => {
                let mut rng = batch_rng();
                let run = self.params.batch_block.unwrap_or(1).clamp(1, bs);
                let mut runs = window_runs(places, run, &mut rng);
                runs.shuffle(&mut rng);
                let order: Vec<i64> = runs.into_iter().flatten().collect();
                order
                    .chunks(bs)
                    .map(|c| Windows::Starts(c.to_vec()))
                    .collect()
            }
        };
        windows
            .into_iter()
            .map(|w| {
                let l = labels_of(&w);
                (w, l)
            })
            .collect()
    }

    /// The plain windows of every class followed by one window per class
    /// resampled at a random speed (see [`crate::augment`]): `2P` windows,
    /// in one batch or shuffled into mini-batches.
    fn augmented_batches(
        &self,
        places: usize,
        speed: [f64; 2],
        mut order_rng: rand::rngs::StdRng,
    ) -> Vec<(Windows, Tensor)> {
        let tw = self.params.tw;
        let mut rng = augment::epoch_rng(self.params.seed, self.epoch + 1, Stream::Speed);
        let mut idx: Vec<i64> = (0..places as i64).flat_map(|k| k..k + tw as i64).collect();
        idx.extend(augment::resampled_windows(places, tw, speed, &mut rng));
        let labels: Vec<i64> = (0..2 * places as i64).map(|i| i % places as i64).collect();
        let total = 2 * places;
        let order: Vec<usize> = match self.params.batch_size {
            Some(bs) if bs < total => {
                let mut o: Vec<usize> = (0..total).collect();
                o.shuffle(&mut order_rng);
                o
            }
            _ => (0..total).collect(),
        };
        let bs = self.params.batch_size.unwrap_or(total).min(total);
        order
            .chunks(bs)
            .map(|c| {
                let wi: Vec<i64> = c
                    .iter()
                    .flat_map(|&w| idx[w * tw..(w + 1) * tw].iter().copied())
                    .collect();
                let li: Vec<i64> = c.iter().map(|&w| labels[w]).collect();
                (
                    Windows::Frames { idx: wi, tw },
                    Tensor::from_slice(&li).to_device(self.model.device()),
                )
            })
            .collect()
    }

    /// This epoch's frames when positions are perturbed: the raw positions
    /// with a fresh realisation of drift and noise, transformed as usual.
    fn perturbed_frames(&self) -> Option<Frames> {
        let (raw, transform) = self.raw_positions.as_ref()?;
        let mut rng = augment::epoch_rng(self.params.seed, self.epoch + 1, Stream::Positions);
        let p = self
            .params
            .augment
            .perturbation()
            .perturb_positions(raw.view(), &mut rng)
            .mapv(|x| x as f32);
        let t = checkpoint::array_to_tensor(transform.apply(p.view()).view());
        Some(Frames {
            descriptors: self.frames.descriptors.as_ref().map(|d| d.shallow_clone()),
            positions: Some(t.to_device(self.model.device())),
            n: self.frames.n,
        })
    }

    /// Logits for a batch of windows with the configured path (autograd).
    fn logits(&self, frames: &Frames, w: &Windows) -> Tensor {
        let tw = self.params.tw;
        if self.params.engine == Engine::Reference {
            return self.model.forward_reference(frames, w, tw);
        }
        match self.compacted(frames, w, tw) {
            Some((sub, local)) => self.model.forward(&sub, &local, tw),
            None => self.model.forward(frames, w, tw),
        }
    }

    /// For the fast path on a subset of windows: only the frames those
    /// windows touch, and the windows renumbered into them (`None`: every
    /// frame is used, run on `frames` and `w` as they are).
    fn compacted(&self, frames: &Frames, w: &Windows, tw: usize) -> Option<(Frames, Windows)> {
        let mut used = vec![false; frames.n];
        match w {
            Windows::Range { .. } => return None,
            Windows::Starts(starts) => {
                for &k in starts {
                    for s in 0..tw {
                        used[k as usize + s] = true;
                    }
                }
            }
            Windows::Frames { idx, .. } => {
                for &f in idx {
                    used[f as usize] = true;
                }
            }
        }
        let mut pos = vec![0i64; frames.n];
        let mut frames_used = Vec::new();
        for (f, &u) in used.iter().enumerate() {
            if u {
                pos[f] = frames_used.len() as i64;
                frames_used.push(f as i64);
            }
        }
        if frames_used.len() == frames.n {
            return None;
        }
        let sel = Tensor::from_slice(&frames_used).to_device(self.model.device());
        let local = match w {
            // Windows are runs of consecutive frames, so their frames stay
            // consecutive in the compacted table.
            Windows::Starts(starts) => {
                Windows::Starts(starts.iter().map(|&k| pos[k as usize]).collect())
            }
            Windows::Frames { idx, tw: t } => Windows::Frames {
                idx: idx.iter().map(|&f| pos[f as usize]).collect(),
                tw: *t,
            },
            Windows::Range { .. } => unreachable!("returned above"),
        };
        Some((frames.select(&sel), local))
    }

    /// The network on its own reference windows as they are (no update, no
    /// augmentation), in chunks of consecutive windows: see [`Fit`].
    pub fn fit(&mut self) -> Fit {
        self.fit_in_chunks(256)
    }

    fn fit_in_chunks(&mut self, chunk: usize) -> Fit {
        let _no_grad = tch::no_grad_guard();
        let tw = self.params.tw;
        let places = self.labels.size()[0] as usize;
        let mut own = Vec::with_capacity(places);
        let mut first = 0;
        while first < places {
            let count = chunk.min(places - first);
            let sub = self.frames.narrow(first, count + tw - 1);
            let w = Windows::Range { first: 0, count };
            let logits = self.logits(&sub, &w);
            let hit = logits
                .argmax(1, false)
                .eq_tensor(&self.labels.narrow(0, first as i64, count as i64))
                .to_device(Device::Cpu);
            own.extend(Vec::<bool>::try_from(&hit).expect("a bool vector"));
            first += count;
        }
        let top1 = own.iter().filter(|&&h| h).count() as f64 / places.max(1) as f64;
        let still = self.frames.positions.as_ref().map(|p| {
            let p = p.to_device(Device::Cpu).to_kind(Kind::Float).contiguous();
            let v = Vec::<f32>::try_from(p.view(-1)).expect("a float vector");
            let d = v.len() / self.frames.n.max(1);
            let row = |f: usize| &v[f * d..(f + 1) * d];
            (0..places)
                .map(|k| (k + 1..k + tw).all(|f| row(f) == row(k)))
                .collect::<Vec<bool>>()
        });
        let (still_windows, top1_moving) = match still {
            Some(s) => {
                let (mut moving, mut hits) = (0, 0);
                for (&h, _) in own.iter().zip(&s).filter(|(_, &st)| !st) {
                    moving += 1;
                    hits += usize::from(h);
                }
                let rate = (moving > 0).then(|| hits as f64 / moving as f64);
                (Some(places - moving), rate)
            }
            None => (None, None),
        };
        Fit {
            windows: places,
            top1,
            still_windows,
            top1_moving,
        }
    }

    /// Trains one epoch and steps the scheduler.
    pub fn epoch(&mut self) -> EpochLog {
        let t0 = Instant::now();
        let lr = self.opt.params.lr;
        let mut loss_sum = 0.0;
        let mut correct = 0.0;
        let mut count = 0.0;
        let perturbed = self.perturbed_frames();
        let frames = perturbed.as_ref().unwrap_or(&self.frames);
        let tw = self.params.tw;
        for (w, labels) in self.batches() {
            let by_hand = match self.params.engine {
                Engine::Fast => match self.compacted(frames, &w, tw) {
                    Some((sub, local)) => {
                        self.model
                            .loss_and_grads(&sub, &local, tw, &labels, &mut self.ws)
                    }
                    None => self
                        .model
                        .loss_and_grads(frames, &w, tw, &labels, &mut self.ws),
                },
                _ => None,
            };
            let (logits, loss) = match by_hand {
                Some(step) => {
                    self.opt.step_with(step.grads);
                    (step.logits, step.loss)
                }
                None => {
                    let logits = self.logits(frames, &w);
                    let loss = logits.cross_entropy_for_logits(&labels);
                    self.opt.backward_step(&loss);
                    (logits, loss)
                }
            };
            let b = w.len() as f64;
            loss_sum += loss.double_value(&[]) * b;
            correct += logits
                .argmax(1, false)
                .eq_tensor(&labels)
                .to_kind(Kind::Float)
                .sum(Kind::Float)
                .double_value(&[]);
            count += b;
        }
        self.epoch += 1;
        let top1 = correct / count;
        let loss = loss_sum / count;
        let monitored = if self.sched.params.maximize {
            top1
        } else {
            loss
        };
        self.opt.params.lr = self.sched.step(monitored, lr);
        EpochLog {
            epoch: self.epoch,
            loss,
            top1,
            lr,
            seconds: t0.elapsed().as_secs_f64(),
        }
    }

    /// [`Trainer::epoch`], then checks that its loss and the updated
    /// weights are finite: [`Error::Diverged`] names the epoch otherwise.
    pub fn try_epoch(&mut self) -> Result<EpochLog> {
        let e = self.epoch();
        let diverged = |what: String| Error::Diverged {
            epoch: e.epoch,
            what,
            lr: e.lr,
        };
        if !e.loss.is_finite() {
            return Err(diverged(format!("the loss is {}", e.loss)));
        }
        if let Some((k, n)) = self.first_non_finite_weight() {
            return Err(diverged(format!(
                "its update left {n} non-finite value(s) in {k:?}"
            )));
        }
        Ok(e)
    }

    /// The first parameter (by name) holding NaN or infinite values, with
    /// their count.
    pub fn first_non_finite_weight(&self) -> Option<(String, i64)> {
        let mut vars: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        tch::no_grad(|| {
            vars.into_iter().find_map(|(k, v)| {
                let n = checkpoint::non_finite_count(&v);
                (n > 0).then_some((k, n))
            })
        })
    }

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
    /// must equal `fingerprint` (same inputs and settings).
    pub fn load_state(&mut self, dir: &Path, fingerprint: &serde_json::Value) -> Result<()> {
        let sp = dir.join("state.json");
        let text = std::fs::read_to_string(&sp).map_err(|e| Error::io(&sp, e))?;
        let st: TrainState = serde_json::from_str(&text).map_err(|e| Error::Checkpoint {
            path: sp.clone(),
            reason: e.to_string(),
        })?;
        if &st.fingerprint != fingerprint {
            let lines = fingerprint_differences(&st.fingerprint, fingerprint);
            return Err(Error::Checkpoint {
                path: sp,
                reason: format!(
                    "was written for other inputs or settings, so this run cannot resume from \
                     it (pass --force to train anew):\n  --resume: {}",
                    lines.join("\n  --resume: ")
                ),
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
}

/// Writes `train_log.csv` (`epoch,loss,top1,lr,seconds`) atomically.
pub fn write_log(path: &Path, log: &[EpochLog]) -> Result<()> {
    spl_core::write_atomic(path, |w| {
        writeln!(w, "epoch,loss,top1,lr,seconds")?;
        for e in log {
            writeln!(
                w,
                "{},{},{},{},{}",
                e.epoch, e.loss, e.top1, e.lr, e.seconds
            )?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Reads `train_log.csv`.
pub fn read_log(path: &Path) -> Result<Vec<EpochLog>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || Error::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("line {}: not epoch,loss,top1,lr,seconds", i + 1),
        };
        if f.len() != 5 {
            return Err(bad());
        }
        let p = |s: &str| s.parse::<f64>().map_err(|_| bad());
        out.push(EpochLog {
            epoch: f[0].parse().map_err(|_| bad())?,
            loss: p(f[1])?,
            top1: p(f[2])?,
            lr: p(f[3])?,
            seconds: p(f[4])?,
        });
    }
    Ok(out)
}

/// What differs between a checkpoint's resume fingerprint (`old`) and this
/// run's (`new`), one line per differing setting or input: `NAME differs:
/// OLD in the checkpoint, NEW now`, NAME being the `spl-train` option where
/// there is one, else the fingerprint's dotted path.
pub fn fingerprint_differences(old: &serde_json::Value, new: &serde_json::Value) -> Vec<String> {
    let mut out = Vec::new();
    diff_into("", Some(old), Some(new), &mut out);
    if out.is_empty() {
        // Equal leaves, unequal values: only a type change can do this.
        out.push(format!(
            "fingerprint differs: {old} in the checkpoint, {new} now"
        ));
    }
    out
}

fn diff_into(
    path: &str,
    old: Option<&serde_json::Value>,
    new: Option<&serde_json::Value>,
    out: &mut Vec<String>,
) {
    use serde_json::Value;
    if let (Some(Value::Object(a)), Some(Value::Object(b))) = (old, new) {
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for k in keys {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            diff_into(&p, a.get(k), b.get(k), out);
        }
        return;
    }
    if old != new {
        let show = |v: Option<&Value>| match v {
            None | Some(Value::Null) => "none".to_string(),
            Some(Value::String(s)) => s.clone(),
            Some(v) => v.to_string(),
        };
        out.push(format!(
            "{} differs: {} in the checkpoint, {} now",
            fingerprint_label(path),
            show(old),
            show(new)
        ));
    }
}

/// The window starts `0 .. places` cut into runs of `run` consecutive
/// windows, the first run shortened by a random offset so that the cuts move
/// from epoch to epoch (`run` = 1: one window per run, and `rng` untouched,
/// so the order is the single-window shuffle's).
fn window_runs(places: usize, run: usize, rng: &mut impl rand::Rng) -> Vec<Vec<i64>> {
    let offset = if run > 1 { rng.gen_range(0..run) } else { 0 };
    let mut runs = Vec::with_capacity(places / run + 2);
    let mut start = 0;
    let mut end = if offset == 0 { run } else { offset };
    while start < places {
        let e = end.min(places);
        runs.push((start as i64..e as i64).collect());
        start = e;
        end = e + run;
    }
    runs
}

/// The `spl-train` option behind a fingerprint path.
fn fingerprint_label(path: &str) -> String {
    let flag = match path {
        "config.arch" => "--arch",
        "config.inputs" => "--inputs",
        "config.hidden" => "--hidden",
        "config.descriptor_dim" => "descriptor dimension of --reference",
        "config.n_places" => "places (--reference frames − TW + 1)",
        "preprocess.l2_normalize" => "L2 normalisation (--no-l2-normalize)",
        "preprocess.positions" | "preprocess.positions.kind" => "--position-mode",
        "preprocess.positions.weight" => "--position-weight",
        "preprocess.positions.mean" => "mean of the --positions (standardisation)",
        "preprocess.positions.std" => "std of the --positions (standardisation)",
        "params.tw" => "--tw",
        "params.adam.lr" => "--lr",
        "params.adam.weight_decay" => "--weight-decay",
        "params.plateau.factor" => "--lr-factor",
        "params.plateau.patience" => "--lr-patience",
        "params.plateau.min_lr" => "--min-lr",
        "params.plateau.maximize" => "--monitor (true: top1, false: loss)",
        "params.batch_size" => "--batch-size",
        "params.batch_block" => "--batch-block",
        "params.seed" => "--seed",
        "params.engine" => "--engine",
        "params.stop_at_top1" => "--stop-at-top1",
        "params.augment" => "augmentation (--augment-*)",
        "params.augment.speed" => "--augment-speed",
        "params.augment.noise" => "--augment-noise",
        "params.augment.drift" => "--augment-drift",
        "params.augment.unit" => "--augment-unit",
        "inputs.reference" => "--reference",
        "inputs.reference_sha256" => "sha256 of the --reference file",
        "inputs.positions" => "--positions",
        "inputs.positions_sha256" => "sha256 of the --positions file",
        "reference_row_frames" => "reference frame indices (the --reference sidecar)",
        _ => return path.to_string(),
    };
    flag.to_string()
}

/// The flag named in an error about position augmentation.
fn augment_position_flag(a: &Augment) -> &'static str {
    if a.noise != 0.0 {
        "--augment-noise"
    } else {
        "--augment-drift"
    }
}

/// Its value.
fn augment_position_value(a: &Augment) -> f64 {
    if a.noise != 0.0 {
        a.noise
    } else {
        a.drift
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Arch, Inputs};
    use serde_json::json;

    #[test]
    fn window_runs_cover_every_window_once_with_moving_cuts() {
        let mut firsts = std::collections::BTreeSet::new();
        for seed in 0..20 {
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let runs = window_runs(53, 8, &mut rng);
            let flat: Vec<i64> = runs.iter().flatten().copied().collect();
            assert_eq!(flat, (0..53).collect::<Vec<_>>(), "seed {seed}");
            for r in &runs {
                assert!(!r.is_empty() && r.len() <= 8, "seed {seed}: {r:?}");
                assert!(r.windows(2).all(|p| p[1] == p[0] + 1), "seed {seed}: {r:?}");
            }
            // every run but the first and the last is a full one
            assert!(runs[1..runs.len() - 1].iter().all(|r| r.len() == 8));
            firsts.insert(runs[0].len());
        }
        assert!(firsts.len() > 3, "the cut did not move: {firsts:?}");
    }

    #[test]
    fn single_window_runs_keep_the_plain_shuffle() {
        let shuffled = |run: usize| {
            let mut rng = rand::rngs::StdRng::seed_from_u64(7);
            let mut runs = window_runs(40, run, &mut rng);
            runs.shuffle(&mut rng);
            runs.into_iter().flatten().collect::<Vec<i64>>()
        };
        let mut plain: Vec<i64> = (0..40).collect();
        plain.shuffle(&mut rand::rngs::StdRng::seed_from_u64(7));
        assert_eq!(shuffled(1), plain);
        let runs = shuffled(4);
        assert_ne!(runs, plain);
        let mut sorted = runs.clone();
        sorted.sort();
        assert_eq!(sorted, (0..40).collect::<Vec<_>>());
    }

    #[test]
    fn batch_runs_need_mini_batches_and_plain_windows() {
        let mut p = TrainParams {
            batch_block: Some(8),
            ..Default::default()
        };
        let e = p.check(100).unwrap_err().to_string();
        assert!(
            e.contains("batch_block") && e.contains("--batch-size"),
            "{e}"
        );
        p.batch_size = Some(16);
        p.check(100).unwrap();
        p.batch_block = Some(0);
        assert!(p
            .check(100)
            .unwrap_err()
            .to_string()
            .contains("batch_block"));
        p.batch_block = Some(4);
        p.augment.speed = Some([0.5, 2.0]);
        let e = p.check(100).unwrap_err().to_string();
        assert!(e.contains("--augment-speed"), "{e}");
    }

    #[test]
    fn fingerprint_differences_name_each_field_with_both_values() {
        let old = json!({
            "params": {"adam": {"lr": 0.001, "eps": 1e-8}, "seed": 0, "batch_size": null},
            "inputs": {"reference": "a.npy"},
            "config": {"hidden": 512}
        });
        let new = json!({
            "params": {"adam": {"lr": 0.01, "eps": 1e-8}, "seed": 0, "batch_size": 64,
                       "augment": {"noise": 1.0}},
            "inputs": {"reference": "b.npy"},
            "config": {"hidden": 512}
        });
        assert_eq!(
            fingerprint_differences(&old, &new),
            [
                "--reference differs: a.npy in the checkpoint, b.npy now",
                "--lr differs: 0.001 in the checkpoint, 0.01 now",
                "augmentation (--augment-*) differs: none in the checkpoint, {\"noise\":1.0} now",
                "--batch-size differs: none in the checkpoint, 64 now",
            ]
        );
        assert!(fingerprint_differences(&old, &old.clone())
            .first()
            .is_some_and(|l| l.starts_with("fingerprint differs")));
    }

    #[test]
    fn a_diverging_training_stops_naming_the_epoch() {
        let (n, d) = (12usize, 6i64);
        let o = (Kind::Float, Device::Cpu);
        tch::manual_seed(1);
        let frames = Frames {
            descriptors: Some(Tensor::randn([n as i64, d], o)),
            positions: Some(Tensor::randn([n as i64, 2], o) * 500.0),
            n,
        };
        let cfg = Config {
            arch: Arch::Spl,
            inputs: Inputs::Both,
            descriptor_dim: d as usize,
            hidden: 4,
            n_places: n - 2,
        };
        let train = |lr: f64| {
            let params = TrainParams {
                tw: 3,
                adam: AdamParams {
                    lr,
                    ..Default::default()
                },
                plateau: PlateauParams {
                    min_lr: 0.0,
                    ..Default::default()
                },
                ..Default::default()
            };
            let f = Frames {
                descriptors: frames.descriptors.as_ref().map(|t| t.copy()),
                positions: frames.positions.as_ref().map(|t| t.copy()),
                n,
            };
            let mut t = Trainer::new(cfg.clone(), params, f, Device::Cpu).unwrap();
            (1..=5).map(|_| t.try_epoch()).collect::<Vec<_>>()
        };
        let bad = train(1e30);
        // Adam's first step at lr 1e30 overflows some weights (here the
        // biases) at once, or leaves them huge and the next loss NaN.
        let k = bad.iter().position(|r| r.is_err()).expect("diverged");
        assert!(k < 2, "diverged only at epoch {}", k + 1);
        let e = bad[k].as_ref().unwrap_err().to_string();
        assert!(
            e.contains(&format!("diverged at epoch {}", k + 1))
                && e.contains("lower --lr")
                && e.contains("1e30"),
            "{e}"
        );
        assert!(train(1e-3).iter().all(|r| r.is_ok()));
    }

    #[test]
    fn the_fit_counts_still_windows_and_scores_the_others_apart() {
        let (n, d, tw) = (20usize, 6i64, 3usize);
        let o = (Kind::Float, Device::Cpu);
        tch::manual_seed(2);
        let pos = Tensor::randn([n as i64, 2], o) * 10.0;
        // frames 5..=9 at one position: windows 5, 6 and 7 never move
        let stop = pos.get(5).copy();
        for f in 6..=9 {
            pos.get(f).copy_(&stop);
        }
        let cfg = Config {
            arch: Arch::Spl,
            inputs: Inputs::Both,
            descriptor_dim: d as usize,
            hidden: 8,
            n_places: n - tw + 1,
        };
        let frames = Frames {
            descriptors: Some(Tensor::randn([n as i64, d], o)),
            positions: Some(pos),
            n,
        };
        let params = TrainParams {
            tw,
            adam: AdamParams {
                lr: 1e-2,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut t = Trainer::new(cfg, params, frames, Device::Cpu).unwrap();
        for _ in 0..15 {
            t.epoch();
        }
        let fit = t.fit_in_chunks(4);
        assert_eq!(t.fit_in_chunks(1000), fit, "chunking changed the fit");
        assert_eq!((fit.windows, fit.still_windows), (18, Some(3)));
        // the same from one plain forward pass over every window
        let logits = t.model.forward(
            &t.frames,
            &Windows::Range {
                first: 0,
                count: 18,
            },
            tw,
        );
        let hits: Vec<bool> = Vec::try_from(logits.argmax(1, false).eq_tensor(&t.labels)).unwrap();
        let rate = |ks: &mut dyn Iterator<Item = usize>| {
            let v: Vec<bool> = ks.map(|k| hits[k]).collect();
            v.iter().filter(|&&h| h).count() as f64 / v.len() as f64
        };
        assert_eq!(fit.top1, rate(&mut (0..18)));
        assert_eq!(
            fit.top1_moving,
            Some(rate(&mut (0..18).filter(|k| !(5..=7).contains(k))))
        );
        assert!(fit.top1 > 0.0, "{fit:?}");
    }
}
