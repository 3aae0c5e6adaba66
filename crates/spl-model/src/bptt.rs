//! The fast path's training step with a hand-written backward pass.
//!
//! The forward pass runs without autograd and keeps what the backward pass
//! needs (gate activations, cell states and their tanh, hidden states, all
//! steps of a layer in one time-major `[TW·windows × ·]` buffer); the
//! backward pass then goes cross-entropy → head → SPL LSTM → env LSTM by
//! hand. Against autograd on the same forward pass it saves:
//!
//! - the weight gradients of the recurrent products as **one** product per
//!   weight over all steps (`K = (TW−1)·windows`; autograd does one per step,
//!   `K = windows`, inefficient at Gardens Point's 191 windows);
//! - the per-frame tables' gradients as one accumulation per step into a
//!   `[frames × 4H]` buffer (autograd zero-fills a table-sized gradient per
//!   step and adds them up), then one product per input weight, written into
//!   its column block (no zero-padded descriptor input);
//! - the cell's elementwise backward as one pass per step
//!   ([`crate::kernels::lstm_cell_backward`]) instead of about a dozen ops;
//! - the per-step add after SPL's single `h_env` product: each step's input
//!   part is accumulated into the gate buffer by the product itself.
//!
//! `network::tests` checks every parameter's gradient against autograd for
//! every architecture, input set and kind of window list.

use crate::kernels;
use crate::network::{Frames, Model, Windows};
use tch::{Device, Kind, Tensor};

/// One training step's results: logits `[windows × P]`, the mean
/// cross-entropy, and the gradient of every parameter by its name under the
/// path the model was created on (`env.weight_ih_l0`, …, `head.bias`).
#[derive(Debug)]
pub struct StepGrads {
    /// Logits of the batch.
    pub logits: Tensor,
    /// Mean cross-entropy (a scalar).
    pub loss: Tensor,
    /// `(name, gradient)` for every parameter.
    pub grads: Vec<(String, Tensor)>,
}

/// Buffers kept from one training step to the next: the tapes, scratch
/// tables and weight gradients of a step are hundreds of MB at Nordland
/// size, and freshly allocated ones are paged in (and zeroed by the kernel)
/// on every step. Reused buffers hold no state between steps: each is
/// overwritten or cleared before it is read.
#[derive(Debug, Default)]
pub struct Workspace {
    bufs: Vec<(&'static str, Tensor)>,
}

impl Workspace {
    /// The float32 buffer called `name` of shape `size` (its contents are
    /// left from the last step; a new one when the shape changed).
    fn get(&mut self, name: &'static str, size: &[i64], device: Device) -> Tensor {
        let k = match self.bufs.iter().position(|(n, _)| *n == name) {
            Some(k) => k,
            None => {
                self.bufs.push((name, Tensor::new()));
                self.bufs.len() - 1
            }
        };
        let buf = &mut self.bufs[k].1;
        if !buf.defined() || buf.size() != size || buf.device() != device {
            *buf = Tensor::empty(size, (Kind::Float, device));
        }
        buf.shallow_clone()
    }
}

/// What one layer's forward pass keeps; step `s` is rows `s·B .. (s+1)·B`.
struct Tape {
    /// Gate activations `i, f, g, o` `[T·B × 4H]`; the backward pass
    /// replaces them with the gradients of the pre-activations.
    gates: Tensor,
    /// `tanh` of the cell states `[T·B × H]`.
    tc: Tensor,
    /// Cell states `[T·B × H]`.
    c: Tensor,
    /// Hidden states `[T·B × H]`.
    h: Tensor,
}

/// Runs one layer over `t` steps of `b` windows from the zero state. `pre`
/// `[T·B × 4H]` holds each step's input part of the gates (biases included);
/// the recurrent product is added into it in place and it becomes the tape's
/// activations.
fn layer_forward(
    pre: Tensor,
    w_hh: &Tensor,
    t: i64,
    b: i64,
    ws: &mut Workspace,
    names: [&'static str; 3],
) -> Tape {
    let h = w_hh.size()[1];
    let [c, tc, hs] = names.map(|n| ws.get(n, &[t * b, h], pre.device()));
    let w_t = w_hh.tr();
    let step = |x: &Tensor, s: i64| x.narrow(0, s * b, b);
    for s in 0..t {
        let mut g = step(&pre, s);
        if s > 0 {
            let _ = g.addmm_(&step(&hs, s - 1), &w_t);
        }
        let _ = g.narrow(1, 0, 2 * h).sigmoid_();
        let _ = g.narrow(1, 2 * h, h).tanh_();
        let _ = g.narrow(1, 3 * h, h).sigmoid_();
        let gate = |k: i64| g.narrow(1, k * h, h);
        let mut cs = step(&c, s);
        let _ = gate(0).mul_out(&cs, &gate(2));
        if s > 0 {
            let _ = cs.addcmul_(&gate(1), &step(&c, s - 1));
        }
        let tcs = step(&tc, s);
        let _ = cs.tanh_out(&tcs);
        let _ = gate(3).mul_out(&step(&hs, s), &tcs);
    }
    Tape {
        gates: pre,
        tc,
        c,
        h: hs,
    }
}

/// Back-propagates through one layer. `dh_ext` is the gradient reaching its
/// hidden states from above: `[T·B × H]` for every step (used as scratch
/// space) or `[B × H]` for the last step only. Leaves the gradients of the
/// pre-activations in `tape.gates`.
fn layer_backward(tape: &Tape, dh_ext: Tensor, w_hh: &Tensor, t: i64, b: i64, ws: &mut Workspace) {
    let h = w_hh.size()[1];
    let every_step = dh_ext.size()[0] == t * b;
    let mut dc = ws.get("dc", &[b, h], dh_ext.device());
    let _ = dc.zero_();
    let step = |x: &Tensor, s: i64| x.narrow(0, s * b, b);
    for s in (0..t).rev() {
        let ext = match (every_step, s == t - 1) {
            (true, _) => Some(step(&dh_ext, s)),
            (false, true) => Some(dh_ext.shallow_clone()),
            (false, false) => None,
        };
        let dh = match (ext, s + 1 < t) {
            (Some(mut e), true) => {
                let _ = e.addmm_(&step(&tape.gates, s + 1), w_hh);
                e
            }
            (Some(e), false) => e,
            (None, _) => step(&tape.gates, s + 1).mm(w_hh),
        };
        let c_prev = (s > 0).then(|| step(&tape.c, s - 1));
        let done = kernels::lstm_cell_backward(
            &step(&tape.gates, s),
            &step(&tape.tc, s),
            c_prev.as_ref(),
            &dh,
            &dc,
        );
        assert!(
            done,
            "LSTM cell backward: buffers not contiguous float32 CPU"
        );
    }
}

/// The gradient of a layer's `weight_hh_l0` from its tape: one product over
/// steps 1 … T−1. Undefined for a single step, where the weight is not used
/// (as autograd leaves it; Adam then skips the weight).
fn recurrent_grad(tape: &Tape, t: i64, b: i64, out: Tensor) -> Tensor {
    if t < 2 {
        return Tensor::new();
    }
    let da = tape.gates.narrow(0, b, (t - 1) * b);
    da.tr().mm_out(&out, &tape.h.narrow(0, 0, (t - 1) * b))
}

/// Sums the step gradients `da` `[T·B × 4H]` into the frames they were read
/// from, in `out` `[frames × 4H]`.
fn per_frame(
    da: &Tensor,
    windows: &Windows,
    idx: &Tensor,
    t: i64,
    b: i64,
    mut out: Tensor,
) -> Tensor {
    let _ = out.zero_();
    match windows {
        Windows::Range { first, .. } => {
            for s in 0..t {
                let _ = out
                    .narrow(0, *first as i64 + s, b)
                    .g_add_(&da.narrow(0, s * b, b));
            }
        }
        _ => {
            let _ = out.index_add_(0, idx, da);
        }
    }
    out
}

/// The forward pass of [`Model::loss_and_grads`], with what its backward pass reads.
struct Taped {
    /// The first LSTM's input `[frames × in]`.
    x1: Tensor,
    /// The frame of every (step, window), time-major `[T·B]`.
    idx: Tensor,
    tape1: Tape,
    tape2: Option<Tape>,
    /// The top layer's last hidden states `[B × H]`, the head's input.
    h_last: Tensor,
    /// `[B × P]`.
    logits: Tensor,
}

impl Model {
    /// Logits `[windows × P]` of the fast path without autograd, from the
    /// training step's forward pass (in-place steps over the reused buffers
    /// of `ws` instead of a fresh tensor per op). The same numbers as
    /// [`Model::forward`] up to rounding; `None` off the CPU.
    pub fn forward_inference(
        &self,
        frames: &Frames,
        windows: &Windows,
        tw: usize,
        ws: &mut Workspace,
    ) -> Option<Tensor> {
        if self.device() != Device::Cpu {
            return None;
        }
        let _no_grad = tch::no_grad_guard();
        Some(self.forward_taped(frames, windows, tw, ws).logits)
    }

    fn forward_taped(
        &self,
        frames: &Frames,
        windows: &Windows,
        tw: usize,
        ws: &mut Workspace,
    ) -> Taped {
        let (t, b) = (tw as i64, windows.len() as i64);
        let h = self.config().hidden as i64;
        let dev = self.device();
        let idx = Tensor::from_slice(&windows.step_frames(tw)).to_device(dev);
        let x1 = frames.first_input();
        let gates = self.frame_gates_of(frames, &x1);
        let four_h = [t * b, 4 * h];
        let pre1 = gates
            .first
            .index_select_out(&ws.get("pre1", &four_h, dev), 0, &idx);
        let tape1 = layer_forward(pre1, &self.first.w_hh, t, b, ws, ["c1", "tc1", "h1"]);
        let tape2 = match (&self.spl, &gates.spl) {
            (Some(spl), Some(gs)) => {
                let w_x = spl.w_ih.narrow(1, 0, h).tr();
                let pre = ws.get("pre2", &four_h, dev);
                let pre = if gs.size()[0] == 1 {
                    gs.addmm_out(&pre, &tape1.h, &w_x)
                } else {
                    let mut pre = gs.index_select_out(&pre, 0, &idx);
                    let _ = pre.addmm_(&tape1.h, &w_x);
                    pre
                };
                Some(layer_forward(pre, &spl.w_hh, t, b, ws, ["c2", "tc2", "h2"]))
            }
            _ => None,
        };
        let top = tape2.as_ref().unwrap_or(&tape1);
        let h_last = top.h.narrow(0, (t - 1) * b, b);
        let logits = h_last.linear(&self.head.ws, self.head.bs.as_ref());
        Taped {
            x1,
            idx,
            tape1,
            tape2,
            h_last,
            logits,
        }
    }

    /// Forward pass, cross-entropy against `labels` (mean over the windows)
    /// and the gradient of every parameter, with the backward pass written
    /// out (see the module's documentation); the same numbers as
    /// [`Model::forward`] and autograd, up to rounding. `None` off the CPU
    /// (the cell's backward step is a CPU loop): use autograd there.
    ///
    /// The gradients live in buffers of `ws`, which the next call with the
    /// same workspace overwrites: use them (an optimiser step) before it.
    pub fn loss_and_grads(
        &self,
        frames: &Frames,
        windows: &Windows,
        tw: usize,
        labels: &Tensor,
        ws: &mut Workspace,
    ) -> Option<StepGrads> {
        if self.device() != Device::Cpu {
            return None;
        }
        let _no_grad = tch::no_grad_guard();
        let (t, b) = (tw as i64, windows.len() as i64);
        let h = self.config().hidden as i64;
        let dev = self.device();
        let opts = (Kind::Float, dev);
        let Taped {
            x1,
            idx,
            tape1,
            tape2,
            h_last,
            logits,
        } = self.forward_taped(frames, windows, tw, ws);
        let loss = logits.cross_entropy_for_logits(labels);

        // d loss / d logits = (softmax − one-hot) / B
        let mut dl = logits.softmax(1, Kind::Float);
        let _ = dl.scatter_add_(1, &labels.unsqueeze(1), &Tensor::full([b, 1], -1.0, opts));
        let _ = dl.g_div_scalar_(b as f64);
        let mut grad = |name: &'static str, like: &Tensor| ws.get(name, &like.size(), dev);
        let g_head = grad("g.head.weight", &self.head.ws);
        let (g_ih1, g_hh1) = (
            grad("g.ih1", &self.first.w_ih),
            grad("g.hh1", &self.first.w_hh),
        );
        let g_spl = self
            .spl
            .as_ref()
            .map(|spl| (grad("g.ih2", &spl.w_ih), grad("g.hh2", &spl.w_hh)));
        let mut grads = vec![
            ("head.weight".to_string(), dl.tr().mm_out(&g_head, &h_last)),
            (
                "head.bias".to_string(),
                dl.sum_dim_intlist(0, false, Kind::Float),
            ),
        ];
        let dh_top = dl.mm(&self.head.ws);
        let mut push = |layer: &str, w_ih: Tensor, w_hh: Tensor, bias: Tensor| {
            grads.push((format!("{layer}.weight_ih_l0"), w_ih));
            grads.push((format!("{layer}.weight_hh_l0"), w_hh));
            grads.push((format!("{layer}.bias_ih_l0"), bias.copy()));
            grads.push((format!("{layer}.bias_hh_l0"), bias));
        };

        let table = [frames.n as i64, 4 * h];
        let dh_first = match (&self.spl, tape2, g_spl) {
            (Some(spl), Some(tape2), Some((g_ih2, g_hh2))) => {
                layer_backward(&tape2, dh_top, &spl.w_hh, t, b, ws);
                let da2 = &tape2.gates;
                let w_x = spl.w_ih.narrow(1, 0, h);
                let dh1 = da2.mm_out(&ws.get("dh1", &[t * b, h], dev), &w_x);
                let db = match &frames.descriptors {
                    Some(d) => {
                        let _ = da2.tr().mm_out(&g_ih2.narrow(1, 0, h), &tape1.h);
                        let dg = per_frame(da2, windows, &idx, t, b, ws.get("dg", &table, dev));
                        let _ = dg.tr().mm_out(&g_ih2.narrow(1, h, d.size()[1]), d);
                        dg.sum_dim_intlist(0, false, Kind::Float)
                    }
                    None => {
                        let _ = da2.tr().mm_out(&g_ih2, &tape1.h);
                        da2.sum_dim_intlist(0, false, Kind::Float)
                    }
                };
                push("spl", g_ih2, recurrent_grad(&tape2, t, b, g_hh2), db);
                dh1
            }
            _ => dh_top,
        };
        layer_backward(&tape1, dh_first, &self.first.w_hh, t, b, ws);
        let dg = per_frame(&tape1.gates, windows, &idx, t, b, ws.get("dg", &table, dev));
        let name = if self.spl.is_some() { "env" } else { "lstm" };
        push(
            name,
            dg.tr().mm_out(&g_ih1, &x1),
            recurrent_grad(&tape1, t, b, g_hh1),
            dg.sum_dim_intlist(0, false, Kind::Float),
        );
        Some(StepGrads {
            logits,
            loss,
            grads,
        })
    }
}
