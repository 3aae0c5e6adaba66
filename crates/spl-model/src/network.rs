//! The SPL and DeepSeqSLAM networks, with a fast path and an `nn::lstm` reference path.
//!
//! Parameters follow PyTorch's names and layouts, each layer under its own
//! path, so a checkpoint loads into the equivalent PyTorch module with no
//! mapping table:
//!
//! | arch | keys |
//! |---|---|
//! | SPL | `env.{weight_ih_l0, weight_hh_l0, bias_ih_l0, bias_hh_l0}`, `spl.{…}`, `head.{weight, bias}` |
//! | DeepSeqSLAM | `lstm.{…}`, `head.{weight, bias}` |
//!
//! LSTM gates are stacked `i, f, g, o` along the first axis of each weight
//! (`[4H × in]`); the columns of `env.weight_ih_l0` follow the input
//! `[d_t ; w·p̂_t]` and those of `spl.weight_ih_l0` follow `[h_env_t ; d_t]`.
//!
//! # The fast path
//!
//! Every frame of a traversal appears in up to TW windows, and each window
//! starts from a zero state, so a direct implementation (the reference path,
//! libtorch's fused `lstm` op on `[TW × windows × in]` inputs) multiplies each
//! frame's 4,096-d input by the input-to-hidden weights TW times. The fast
//! path computes those products **once per frame** (`[frames × 4H]`, biases
//! folded in), then runs the recurrence over windows by taking each step's
//! rows from that table; only the hidden-to-hidden products (and SPL's
//! `h_env → spl` product, which depends on the window) are computed per
//! (window, step). The env LSTM does not depend on the SPL LSTM, so it runs
//! first over all steps and SPL's `h_env` product is one `[TW·windows × H]`
//! product. Autograd carries the gradients back through the shared table, so
//! training uses the same path; where a form that is cheap forward has a slow
//! backward pass (a column slice of a weight), training uses another (see
//! `Lstm::input_product`). Both paths read the same parameter tensors. On the
//! CPU the trainer takes the gradients from a hand-written backward pass of
//! the same computation instead ([`Model::loss_and_grads`]), tested against
//! autograd.

use crate::config::{Arch, Config};
use crate::error::{Error, Result};
use tch::nn::{self, RNN};
use tch::{Device, Kind, Tensor};

/// One PyTorch-layout LSTM layer (one direction, one layer, with biases).
#[derive(Debug)]
pub struct Lstm {
    /// libtorch's LSTM module over the same variables (reference path).
    module: nn::LSTM,
    /// `weight_ih_l0` `[4H × in]`.
    pub w_ih: Tensor,
    /// `weight_hh_l0` `[4H × H]`.
    pub w_hh: Tensor,
    /// `bias_ih_l0` `[4H]`.
    pub b_ih: Tensor,
    /// `bias_hh_l0` `[4H]`.
    pub b_hh: Tensor,
}

impl Lstm {
    /// Creates the layer under `path` with PyTorch's initialisation
    /// (every parameter uniform in ±1/√H).
    pub fn new(path: nn::Path, in_dim: usize, hidden: usize) -> Self {
        let k = 1.0 / (hidden as f64).sqrt();
        let u = nn::Init::Uniform { lo: -k, up: k };
        let cfg = nn::RNNConfig {
            batch_first: false,
            w_ih_init: u,
            w_hh_init: u,
            b_ih_init: Some(u),
            b_hh_init: Some(u),
            ..Default::default()
        };
        let module = nn::lstm(&path, in_dim as i64, hidden as i64, cfg);
        let get = |n: &str| path.get(n).expect("variable created by nn::lstm");
        Lstm {
            w_ih: get("weight_ih_l0"),
            w_hh: get("weight_hh_l0"),
            b_ih: get("bias_ih_l0"),
            b_hh: get("bias_hh_l0"),
            module,
        }
    }

    /// Reference path: libtorch's fused LSTM over a time-major sequence
    /// `[T × B × in]` from a zero state; returns all hidden states `[T × B × H]`.
    pub fn seq_reference(&self, x: &Tensor) -> Tensor {
        let b = x.size()[1];
        let st = self.module.zero_state(b);
        self.module.seq_init(x, &st).0
    }

    /// The gates' input part for the columns `col0 .. col0+ncols` of
    /// `weight_ih_l0` applied to `x` `[rows × ncols]`, with both biases
    /// folded in: `[rows × 4H]`.
    ///
    /// While gradients are recorded, a column block is multiplied as the full
    /// weight times `x` padded with zero columns: the backward pass of a
    /// column slice of the weight (zero-filling and copying a full-size
    /// gradient in a transposed layout) cost ~3× the product itself, the
    /// padding ~10 % more multiply-adds.
    fn input_product(&self, x: &Tensor, col0: i64, ncols: i64) -> Tensor {
        let width = self.w_ih.size()[1];
        let bias = self.bias();
        if col0 == 0 && ncols == width {
            return x.linear(&self.w_ih, Some(&bias));
        }
        // (The summed bias requires grad exactly when the weights are
        // trained and gradients are being recorded.)
        if bias.requires_grad() {
            let rows = x.size()[0];
            let zeros = |n: i64| Tensor::zeros([rows, n], (x.kind(), x.device()));
            let mut parts = Vec::with_capacity(3);
            if col0 > 0 {
                parts.push(zeros(col0));
            }
            parts.push(x.shallow_clone());
            if col0 + ncols < width {
                parts.push(zeros(width - col0 - ncols));
            }
            return Tensor::cat(&parts, 1).linear(&self.w_ih, Some(&bias));
        }
        x.linear(&self.w_ih.narrow(1, col0, ncols), Some(&bias))
    }

    /// The sum of both biases `[4H]` (the input part of a layer without
    /// per-frame inputs).
    fn bias(&self) -> Tensor {
        &self.b_ih + &self.b_hh
    }
}

/// One LSTM cell update from pre-activation gates `[B × 4H]` (order i,f,g,o).
/// `c` is `None` for the zero initial state.
pub(crate) fn cell(gates: &Tensor, c: Option<&Tensor>) -> (Tensor, Tensor) {
    let g = gates.chunk(4, 1);
    let i = g[0].sigmoid();
    let f = g[1].sigmoid();
    let gg = g[2].tanh();
    let o = g[3].sigmoid();
    let c_new = match c {
        Some(c) => f * c + i * gg,
        None => i * gg,
    };
    let h = o * c_new.tanh();
    (h, c_new)
}

/// Per-frame network inputs of a traversal, already transformed: descriptors
/// `[N × D]` (L2-normalised when the model asks for it) and positions `[N × 2]`
/// (`w·p̂`), each present only when the model uses it.
#[derive(Debug)]
pub struct Frames {
    /// `[N × D]` float32, or `None`.
    pub descriptors: Option<Tensor>,
    /// `[N × 2]` float32, or `None`.
    pub positions: Option<Tensor>,
    /// Number of frames `N`.
    pub n: usize,
}

impl Frames {
    /// Moves both tensors to `device`.
    pub fn to_device(&self, device: Device) -> Frames {
        Frames {
            descriptors: self.descriptors.as_ref().map(|t| t.to_device(device)),
            positions: self.positions.as_ref().map(|t| t.to_device(device)),
            n: self.n,
        }
    }

    /// Frames `start .. start+len` (views, no copy).
    pub fn narrow(&self, start: usize, len: usize) -> Frames {
        Frames {
            descriptors: self
                .descriptors
                .as_ref()
                .map(|t| t.narrow(0, start as i64, len as i64)),
            positions: self
                .positions
                .as_ref()
                .map(|t| t.narrow(0, start as i64, len as i64)),
            n: len,
        }
    }

    /// Frames at the given indices (copies).
    pub fn select(&self, idx: &Tensor) -> Frames {
        Frames {
            descriptors: self.descriptors.as_ref().map(|t| t.index_select(0, idx)),
            positions: self.positions.as_ref().map(|t| t.index_select(0, idx)),
            n: idx.size()[0] as usize,
        }
    }

    /// The first LSTM's input `[N × in]`: `[d ; p]`, `d` or `p`.
    pub(crate) fn first_input(&self) -> Tensor {
        match (&self.descriptors, &self.positions) {
            (Some(d), Some(p)) => Tensor::cat(&[d, p], 1),
            (Some(d), None) => d.shallow_clone(),
            (None, Some(p)) => p.shallow_clone(),
            (None, None) => unreachable!("Model::check_frames rejects frames without inputs"),
        }
    }
}

/// The per-frame input-to-hidden products of a traversal (fast path), `[N × 4H]` each.
#[derive(Debug)]
pub struct FrameGates {
    /// First LSTM (env or baseline), biases included.
    pub first: Tensor,
    /// SPL LSTM's descriptor part, biases included (`[1 × 4H]` biases only
    /// when the model sees no descriptors); `None` for the baseline.
    pub spl: Option<Tensor>,
}

/// Contiguous input weights and summed biases (see [`Model::frozen_input_weights`]).
#[derive(Debug)]
pub struct FrozenInputs {
    first: (Tensor, Tensor),
    spl: Option<(Option<Tensor>, Tensor)>,
}

/// Which windows of a traversal to run: window `k` covers frames `k … k+TW−1`.
#[derive(Debug, Clone, PartialEq)]
pub enum Windows {
    /// Windows `first .. first+count`, in order (zero-copy slicing).
    Range { first: usize, count: usize },
    /// Windows with the given starts, in the given order.
    Starts(Vec<i64>),
    /// Windows given frame by frame: `idx` is row-major `[windows × tw]`, so
    /// step `s` of window `b` reads frame `idx[b·tw + s]`. Frames may repeat
    /// or be skipped (windows resampled at other speeds); `tw` must equal the
    /// window length the windows are run with.
    Frames { idx: Vec<i64>, tw: usize },
}

impl Windows {
    /// Number of windows.
    pub fn len(&self) -> usize {
        match self {
            Windows::Range { count, .. } => *count,
            Windows::Starts(s) => s.len(),
            Windows::Frames { idx, tw } => idx.len() / (*tw).max(1),
        }
    }

    /// True when there is no window.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The first frame of each window.
    pub fn starts(&self) -> Vec<i64> {
        match self {
            Windows::Range { first, count } => (*first as i64..(*first + *count) as i64).collect(),
            Windows::Starts(s) => s.clone(),
            Windows::Frames { idx, tw } => idx.iter().step_by((*tw).max(1)).copied().collect(),
        }
    }

    /// The frame every (step, window) reads, time-major `[tw × windows]`.
    ///
    /// # Panics
    /// For [`Windows::Frames`] whose `tw` differs from `tw`, or whose `idx`
    /// is not a whole number of windows.
    pub fn step_frames(&self, tw: usize) -> Vec<i64> {
        let b = self.len();
        let mut out = Vec::with_capacity(b * tw);
        match self {
            Windows::Frames { idx, tw: t } => {
                assert!(
                    *t == tw && idx.len() == b * tw,
                    "Windows::Frames of length {t} ({} indices) run with TW {tw}",
                    idx.len()
                );
                for s in 0..tw {
                    out.extend((0..b).map(|w| idx[w * tw + s]));
                }
            }
            _ => {
                let starts = self.starts();
                for s in 0..tw as i64 {
                    out.extend(starts.iter().map(|k| k + s));
                }
            }
        }
        out
    }
}

/// The SPL network or the DeepSeqSLAM baseline.
#[derive(Debug)]
pub struct Model {
    cfg: Config,
    /// Env LSTM (SPL) or the single LSTM (baseline).
    pub first: Lstm,
    /// SPL LSTM; `None` for the baseline.
    pub spl: Option<Lstm>,
    /// Linear head `[P × H]`.
    pub head: nn::Linear,
    device: Device,
}

impl Model {
    /// Creates the network's variables under `path` (PyTorch initialisation;
    /// seed with `tch::manual_seed` first for reproducible weights).
    pub fn new(path: &nn::Path, cfg: Config) -> Result<Self> {
        cfg.check()?;
        let h = cfg.hidden;
        let (first, spl) = match cfg.arch {
            Arch::Spl => (
                Lstm::new(path / "env", cfg.first_input_dim(), h),
                Some(Lstm::new(path / "spl", cfg.spl_input_dim(), h)),
            ),
            Arch::Deepseqslam => (Lstm::new(path / "lstm", cfg.first_input_dim(), h), None),
        };
        let k = 1.0 / (h as f64).sqrt();
        let lin = nn::LinearConfig {
            ws_init: nn::Init::Uniform { lo: -k, up: k },
            bs_init: Some(nn::Init::Uniform { lo: -k, up: k }),
            bias: true,
        };
        let head = nn::linear(path / "head", h as i64, cfg.n_places as i64, lin);
        Ok(Model {
            cfg,
            first,
            spl,
            head,
            device: path.device(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The device the parameters live on.
    pub fn device(&self) -> Device {
        self.device
    }

    /// Checks that `frames` carries exactly the inputs this model uses, with
    /// the right descriptor dimension.
    pub fn check_frames(&self, frames: &Frames, what: &str) -> Result<()> {
        let want_d = self.cfg.inputs.descriptors();
        let want_p = self.cfg.inputs.positions();
        if want_d != frames.descriptors.is_some() || want_p != frames.positions.is_some() {
            return Err(Error::Mismatch {
                what: what.into(),
                expected: format!("inputs {:?} for this model", self.cfg.inputs),
                got: format!(
                    "descriptors {}, positions {}",
                    frames.descriptors.is_some(),
                    frames.positions.is_some()
                ),
            });
        }
        if let Some(d) = &frames.descriptors {
            let s = d.size();
            if s.len() != 2 || s[1] as usize != self.cfg.descriptor_dim || s[0] as usize != frames.n
            {
                return Err(Error::Mismatch {
                    what: what.into(),
                    expected: format!("descriptors [{}, {}]", frames.n, self.cfg.descriptor_dim),
                    got: format!("{s:?}"),
                });
            }
        }
        Ok(())
    }

    /// The input weights and folded biases of the per-frame products, as
    /// contiguous copies (no gradient): for repeated single-frame calls
    /// ([`crate::Streamer`]), where slicing `weight_ih_l0` on every call would
    /// copy it each time.
    pub fn frozen_input_weights(&self) -> FrozenInputs {
        tch::no_grad(|| FrozenInputs {
            first: (self.first.w_ih.contiguous(), self.first.bias()),
            spl: self
                .spl
                .as_ref()
                .map(|spl| match self.cfg.inputs.descriptors() {
                    true => (
                        Some(
                            spl.w_ih
                                .narrow(1, self.cfg.hidden as i64, self.cfg.descriptor_dim as i64)
                                .contiguous(),
                        ),
                        spl.bias(),
                    ),
                    false => (None, spl.bias()),
                }),
        })
    }

    /// [`Model::frame_gates`] with weights from [`Model::frozen_input_weights`].
    pub fn frame_gates_frozen(&self, frames: &Frames, w: &FrozenInputs) -> FrameGates {
        let first = frames.first_input().linear(&w.first.0, Some(&w.first.1));
        let spl = w
            .spl
            .as_ref()
            .map(|(wd, b)| match (wd, &frames.descriptors) {
                (Some(wd), Some(d)) => d.linear(wd, Some(b)),
                _ => b.unsqueeze(0),
            });
        FrameGates { first, spl }
    }

    /// Fast path, step 1: the input-to-hidden products of every frame, once.
    pub fn frame_gates(&self, frames: &Frames) -> FrameGates {
        self.frame_gates_of(frames, &frames.first_input())
    }

    /// [`Model::frame_gates`] with the first LSTM's input `x1`
    /// (`frames.first_input()`) already built.
    pub(crate) fn frame_gates_of(&self, frames: &Frames, x1: &Tensor) -> FrameGates {
        let first = self
            .first
            .input_product(x1, 0, self.cfg.first_input_dim() as i64);
        let spl = self.spl.as_ref().map(|spl| match &frames.descriptors {
            Some(d) => spl.input_product(d, self.cfg.hidden as i64, self.cfg.descriptor_dim as i64),
            None => spl.bias().unsqueeze(0),
        });
        FrameGates { first, spl }
    }

    /// Fast path, step 2: runs windows of length `tw` over precomputed frame
    /// gates and returns the head's logits.
    ///
    /// # Shapes
    /// `gates.first`, `gates.spl`: `[N × 4H]`; windows must fit in `N`
    /// (`start + tw ≤ N`, every index of [`Windows::Frames`] `< N`); output
    /// `[windows × P]`. Each step gathers its rows from the per-frame tables
    /// (a slice for [`Windows::Range`], an index for the others), so the
    /// input products are never recomputed per window.
    pub fn windows_forward(&self, gates: &FrameGates, windows: &Windows, tw: usize) -> Tensor {
        let b = windows.len() as i64;
        let h = self.cfg.hidden as i64;
        // The frame of every (step, window), time-major `[tw·b]`.
        let idx = match windows {
            Windows::Range { .. } => None,
            _ => Some(Tensor::from_slice(&windows.step_frames(tw)).to_device(self.device)),
        };
        let w_hh1 = self.first.w_hh.tr();
        // First (env or baseline) LSTM over all steps.
        let rows1 = self.step_rows(&gates.first, windows, idx.as_ref(), tw);
        let mut hs = Vec::with_capacity(tw);
        let mut c1: Option<Tensor> = None;
        for (s, g_in) in rows1.into_iter().enumerate() {
            let g = match s {
                0 => g_in,
                _ => g_in.addmm(&hs[s - 1], &w_hh1),
            };
            let (hn, cn) = cell(&g, c1.as_ref());
            hs.push(hn);
            c1 = Some(cn);
        }
        let (Some(spl), Some(gs)) = (&self.spl, &gates.spl) else {
            return hs[tw - 1].apply(&self.head);
        };
        // SPL LSTM: the env LSTM does not depend on it, so its `h_env` part
        // is one product over all steps `[tw·b × H]·[H × 4H]`; only the
        // recurrent product stays per step.
        let h_env = Tensor::cat(&hs, 0);
        let w_x = spl.w_ih.narrow(1, 0, h).tr();
        let x2: Vec<Tensor> = if gs.size()[0] != 1 {
            let prod = h_env.mm(&w_x).split(b, 0);
            let rows = self.step_rows(gs, windows, idx.as_ref(), tw);
            prod.into_iter().zip(rows).map(|(p, r)| p + r).collect()
        } else {
            // Biases only (no descriptors): one `[1 × 4H]` row for every window.
            gs.addmm(&h_env, &w_x).split(b, 0)
        };
        let w_hh2 = spl.w_hh.tr();
        let mut h2: Option<Tensor> = None;
        let mut c2: Option<Tensor> = None;
        for g_in in x2 {
            let g = match &h2 {
                Some(hp) => g_in.addmm(hp, &w_hh2),
                None => g_in,
            };
            let (hn, cn) = cell(&g, c2.as_ref());
            h2 = Some(hn);
            c2 = Some(cn);
        }
        h2.expect("tw >= 1").apply(&self.head)
    }

    /// A per-frame table's rows for each step, `tw × [b × 4H]` (a `[1 × 4H]`
    /// table is broadcast as is): slices for [`Windows::Range`] (no copy),
    /// per-step gathers for the others. (Gathering all steps at once and
    /// splitting, whose backward is one scatter instead of a table-sized
    /// zero-fill per step, measured no faster at Gardens Point or Nordland
    /// size.)
    fn step_rows(
        &self,
        table: &Tensor,
        windows: &Windows,
        idx: Option<&Tensor>,
        tw: usize,
    ) -> Vec<Tensor> {
        let b = windows.len() as i64;
        if table.size()[0] == 1 {
            return (0..tw).map(|_| table.shallow_clone()).collect();
        }
        match (idx, windows) {
            (None, Windows::Range { first, .. }) => (0..tw)
                .map(|s| table.narrow(0, (*first + s) as i64, b))
                .collect(),
            (Some(i), _) => (0..tw)
                .map(|s| table.index_select(0, &i.narrow(0, s as i64 * b, b)))
                .collect(),
            _ => unreachable!("only Range windows come without indices"),
        }
    }

    /// Fast path over one traversal: logits `[windows × P]`.
    pub fn forward(&self, frames: &Frames, windows: &Windows, tw: usize) -> Tensor {
        let g = self.frame_gates(frames);
        self.windows_forward(&g, windows, tw)
    }

    /// Reference path: gathers each window's frames into a time-major
    /// `[TW × windows × in]` tensor and runs libtorch's fused LSTM op
    /// (`nn::lstm`) on it; same output as [`Model::forward`].
    pub fn forward_reference(&self, frames: &Frames, windows: &Windows, tw: usize) -> Tensor {
        let b = windows.len() as i64;
        let idx = Tensor::from_slice(&windows.step_frames(tw)).to_device(self.device);
        let x = frames
            .first_input()
            .index_select(0, &idx)
            .view([tw as i64, b, -1]);
        let h1 = self.first.seq_reference(&x);
        let out = match &self.spl {
            Some(spl) => {
                let x2 = match &frames.descriptors {
                    Some(d) => {
                        let dw = d.index_select(0, &idx).view([tw as i64, b, -1]);
                        Tensor::cat(&[&h1, &dw], 2)
                    }
                    None => h1,
                };
                spl.seq_reference(&x2)
            }
            None => h1,
        };
        out.get(tw as i64 - 1).apply(&self.head)
    }
}

/// Float32 tensor from a row-major `[rows × cols]` slice.
pub fn tensor_2d(data: &[f32], rows: usize, cols: usize) -> Tensor {
    Tensor::from_slice(data)
        .view([rows as i64, cols as i64])
        .to_kind(Kind::Float)
}

#[cfg(test)]
mod tests;
