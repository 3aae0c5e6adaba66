//! The trainer: the network, its optimiser and scheduler, and the epochs
//! that train it (batches, augmentation, the hand-written or autograd
//! step, the divergence check) and the fit measured after training.

use super::log::EpochLog;
use super::params::{Engine, TrainParams};
use crate::augment::{self, Augment, Stream};
use crate::bptt::Workspace;
use crate::checkpoint::{self, Fit};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::network::{Frames, Model, Windows};
use crate::optim::{Adam, Plateau};
use crate::positions::PositionTransform;
use crate::windows::n_windows;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

/// Held while a trainer seeds libtorch and draws its initial weights.
static WEIGHT_INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A network being trained on one reference traversal.
pub struct Trainer {
    /// Owns the parameters.
    pub vs: nn::VarStore,
    /// The network.
    pub model: Model,
    /// Settings.
    pub params: TrainParams,
    pub(super) frames: Frames,
    /// Raw reference positions and their fitted transform, for augmentation
    /// that perturbs positions.
    raw_positions: Option<(ndarray::Array2<f64>, PositionTransform)>,
    pub(super) labels: Tensor,
    pub(super) opt: Adam,
    pub(super) sched: Plateau,
    /// Buffers of the hand-written backward pass, reused between steps.
    ws: Workspace,
    /// Epochs done.
    pub epoch: u64,
}

impl Trainer {
    /// Seeds libtorch, creates the network for `frames` and the optimiser.
    /// `frames` must already be preprocessed (see [`Preprocess::frames`](crate::checkpoint::Preprocess::frames)).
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

    pub(super) fn fit_in_chunks(&mut self, chunk: usize) -> Fit {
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
}

/// The window starts `0 .. places` cut into runs of `run` consecutive
/// windows, the first run shortened by a random offset so that the cuts move
/// from epoch to epoch (`run` = 1: one window per run, and `rng` untouched,
/// so the order is the single-window shuffle's).
pub(super) fn window_runs(places: usize, run: usize, rng: &mut impl rand::Rng) -> Vec<Vec<i64>> {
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
