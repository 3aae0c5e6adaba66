//! Localisation of a query traversal, in batch and streaming.
//!
//! # Score matrix layout
//!
//! [`score_traversal`] returns `[reference frames × query frames]`, higher =
//! better, like every other method of the workspace. **Rows are reference
//! frames** `0 … N−1`: class `k` (the window of reference frames
//! `k … k+TW−1`) is written to row `k + TW − 1`, the frame it reports, and
//! rows `0 … TW−2` are NaN (no class ends there). So the evaluator's frame
//! ground truth (query `j` ↔ reference `j`) needs no shift. Columns are query
//! frames; columns `0 … TW−2` are NaN (no full window ends there).

use crate::error::{Error, Result};
use crate::network::{cell, Frames, Model, Windows};
use crate::windows::class_to_frame;
use ndarray::Array2;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use tch::{Device, Tensor};

/// What a score is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum ScoreKind {
    /// Softmax probability over the reference places (in [0, 1]).
    #[default]
    Softmax,
    /// The head's raw logit.
    Logit,
}

fn finish(logits: Tensor, kind: ScoreKind) -> Tensor {
    match kind {
        ScoreKind::Softmax => logits.softmax(1, tch::Kind::Float),
        ScoreKind::Logit => logits,
    }
}

/// Scores `[windows × P]` for all windows of `frames`, in chunks of `chunk`
/// windows (fast path, no gradients); `f` receives each chunk's first window
/// index and its scores on the CPU.
pub fn for_each_chunk(
    model: &Model,
    frames: &Frames,
    tw: usize,
    kind: ScoreKind,
    chunk: usize,
    mut f: impl FnMut(usize, Tensor),
) {
    let nw = crate::windows::n_windows(frames.n, tw);
    let chunk = chunk.max(1);
    tch::no_grad(|| {
        let mut first = 0;
        while first < nw {
            let count = chunk.min(nw - first);
            let sub = frames.narrow(first, count + tw - 1);
            let logits = model.forward(&sub, &Windows::Range { first: 0, count }, tw);
            f(first, finish(logits, kind).to_device(Device::Cpu));
            first += count;
        }
    });
}

/// The score matrix of a query traversal (see the module doc for the layout).
pub fn score_traversal(
    model: &Model,
    frames: &Frames,
    tw: usize,
    kind: ScoreKind,
    chunk: usize,
) -> Result<Array2<f32>> {
    model.check_frames(frames, "query")?;
    let p = model.config().n_places;
    let n_ref = p + tw - 1;
    let mut out = Array2::from_elem((n_ref, frames.n), f32::NAN);
    for_each_chunk(model, frames, tw, kind, chunk, |first, s| {
        let a = crate::checkpoint::tensor_to_array(&s);
        for (w, row) in a.rows().into_iter().enumerate() {
            let q = class_to_frame(first + w, tw);
            for (c, &v) in row.iter().enumerate() {
                out[[class_to_frame(c, tw), q]] = v;
            }
        }
    });
    Ok(out)
}

/// Best match per query frame without keeping the score matrix (for long
/// routes): `(reference frame, score)`, `None` for frames `< TW − 1`.
pub fn best_matches(
    model: &Model,
    frames: &Frames,
    tw: usize,
    kind: ScoreKind,
    chunk: usize,
) -> Result<Vec<Option<(usize, f32)>>> {
    model.check_frames(frames, "query")?;
    let mut out = vec![None; frames.n];
    for_each_chunk(model, frames, tw, kind, chunk, |first, s| {
        let (v, i) = s.max_dim(1, false);
        let v: Vec<f32> = Vec::try_from(v).expect("float");
        let i: Vec<i64> = Vec::try_from(i).expect("int");
        for w in 0..v.len() {
            out[class_to_frame(first + w, tw)] = Some((class_to_frame(i[w] as usize, tw), v[w]));
        }
    });
    Ok(out)
}

/// Precision of the weights a [`Streamer`] multiplies each frame by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "lowercase")]
pub enum StreamPrecision {
    /// The model's float32 weights (results equal [`score_traversal`]'s).
    #[default]
    Fp32,
    /// The per-frame input weights rounded to bfloat16 (half the bytes read
    /// per frame; float32 inputs, sums and everything else): faster, and the
    /// scores move slightly (see [`crate::bf16`]).
    Bf16,
}

/// The per-frame input products of a [`Streamer`] in bfloat16: the first
/// LSTM's `weight_ih_l0` and, below it, SPL's descriptor block of its
/// `weight_ih_l0` padded with zero columns to the first LSTM's input
/// `[d ; p]` (descriptors come first in both), so one product serves both.
struct Bf16Inputs {
    weights: crate::bf16::Bf16Matrix,
    bias: Vec<f32>,
    /// Rows of the first LSTM (`4H`).
    first_rows: i64,
    threads: usize,
}

fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.contiguous().view(-1)).expect("float32 tensor")
}

impl Bf16Inputs {
    fn new(model: &Model) -> Self {
        let cfg = model.config();
        tch::no_grad(|| {
            let first = &model.first;
            let cols = first.w_ih.size()[1];
            let mut w = vec![first.w_ih.shallow_clone()];
            let mut b = vec![&first.b_ih + &first.b_hh];
            if let Some(spl) = &model.spl {
                if cfg.inputs.descriptors() {
                    let (h, d) = (cfg.hidden as i64, cfg.descriptor_dim as i64);
                    let wd = spl.w_ih.narrow(1, h, d);
                    w.push(wd.constant_pad_nd([0, cols - d]));
                    b.push(&spl.b_ih + &spl.b_hh);
                }
            }
            let w = Tensor::cat(&w, 0).to_device(Device::Cpu);
            let rows = w.size()[0] as usize;
            Bf16Inputs {
                weights: crate::bf16::Bf16Matrix::from_f32(rows, cols as usize, &to_vec(&w)),
                bias: to_vec(&Tensor::cat(&b, 0).to_device(Device::Cpu)),
                first_rows: first.w_ih.size()[0],
                threads: tch::get_num_threads().max(1) as usize,
            }
        })
    }

    /// The frame gates of one frame (as [`Model::frame_gates_frozen`]).
    fn frame_gates(&self, model: &Model, frame: &Frames) -> crate::network::FrameGates {
        let x = match (&frame.descriptors, &frame.positions) {
            (Some(d), Some(p)) => Tensor::cat(&[d, p], 1),
            (Some(d), None) => d.shallow_clone(),
            (None, Some(p)) => p.shallow_clone(),
            (None, None) => unreachable!("Model::check_frames rejects frames without inputs"),
        };
        let mut out = vec![0f32; self.weights.rows()];
        self.weights.gemv(
            &to_vec(&x.to_device(Device::Cpu)),
            Some(&self.bias),
            &mut out,
            self.threads,
        );
        let g = Tensor::from_slice(&out)
            .view([1, -1])
            .to_device(model.device());
        let n = self.first_rows;
        let spl = model.spl.as_ref().map(|spl| match g.size()[1] > n {
            true => g.narrow(1, n, n),
            false => (&spl.b_ih + &spl.b_hh).unsqueeze(0),
        });
        crate::network::FrameGates {
            first: g.narrow(1, 0, n),
            spl,
        }
    }
}

/// One streaming result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamMatch {
    /// Index of the pushed frame (0-based).
    pub frame: usize,
    /// Best reference frame.
    pub reference: usize,
    /// Its score ([`ScoreKind`]).
    pub score: f32,
    /// Time spent in [`Streamer::push`] for this frame.
    pub latency_s: f64,
}

/// Online localisation: push one frame at a time, get the place of the window
/// ending at that frame once TW frames have arrived.
///
/// It keeps the recurrent states of the (up to) TW windows still open — the
/// window started at each of the last TW frames — and advances them all by
/// one step per frame as a batch, so each frame costs one input-to-hidden
/// product and one batched recurrent step; nothing older than TW frames is
/// kept. The results equal [`score_traversal`]'s columns.
pub struct Streamer<'a> {
    model: &'a Model,
    tw: usize,
    kind: ScoreKind,
    w_hh1: Tensor,
    spl_w: Option<(Tensor, Tensor)>,
    inputs: crate::network::FrozenInputs,
    bf16: Option<Bf16Inputs>,
    // Open windows, oldest first: hidden and cell states, and steps done.
    h1: Option<Tensor>,
    c1: Option<Tensor>,
    h2: Option<Tensor>,
    c2: Option<Tensor>,
    pushed: usize,
}

impl<'a> Streamer<'a> {
    /// A streamer over a trained model with window length `tw` (float32).
    pub fn new(model: &'a Model, tw: usize, kind: ScoreKind) -> Result<Self> {
        Self::with_precision(model, tw, kind, StreamPrecision::Fp32)
    }

    /// A streamer whose per-frame input weights have the given precision.
    pub fn with_precision(
        model: &'a Model,
        tw: usize,
        kind: ScoreKind,
        precision: StreamPrecision,
    ) -> Result<Self> {
        if tw == 0 {
            return Err(Error::param("tw", 0, "must be at least 1"));
        }
        let h = model.config().hidden as i64;
        let (w_hh1, spl_w) = tch::no_grad(|| {
            (
                model.first.w_hh.tr().contiguous(),
                model.spl.as_ref().map(|s| {
                    (
                        s.w_ih.narrow(1, 0, h).tr().contiguous(),
                        s.w_hh.tr().contiguous(),
                    )
                }),
            )
        });
        Ok(Streamer {
            model,
            tw,
            kind,
            w_hh1,
            spl_w,
            inputs: model.frozen_input_weights(),
            bf16: match precision {
                StreamPrecision::Fp32 => None,
                StreamPrecision::Bf16 => Some(Bf16Inputs::new(model)),
            },
            h1: None,
            c1: None,
            h2: None,
            c2: None,
            pushed: 0,
        })
    }

    /// Pushes one preprocessed frame (`frame.n == 1`); returns the match of
    /// the window ending at it, or `None` for the first TW − 1 frames.
    pub fn push(&mut self, frame: &Frames) -> Result<Option<StreamMatch>> {
        let t0 = Instant::now();
        if frame.n != 1 {
            return Err(Error::Mismatch {
                what: "streamed frame".into(),
                expected: "exactly one frame".into(),
                got: format!("{} frames", frame.n),
            });
        }
        self.model.check_frames(frame, "streamed frame")?;
        let out = tch::no_grad(|| {
            let g = match &self.bf16 {
                Some(b) => b.frame_gates(self.model, frame),
                None => self.model.frame_gates_frozen(frame, &self.inputs),
            };
            // Open a new window with a zero state: its first step has no
            // recurrent term, which is what the zero rows give.
            let grow = |t: &Option<Tensor>, width: i64| -> Tensor {
                let z = Tensor::zeros([1, width], (tch::Kind::Float, self.model.device()));
                match t {
                    Some(t) => Tensor::cat(&[t, &z], 0),
                    None => z,
                }
            };
            let h = self.model.config().hidden as i64;
            let h1 = grow(&self.h1, h);
            let c1 = grow(&self.c1, h);
            let gates = g.first.addmm(&h1, &self.w_hh1);
            let (h1n, c1n) = cell(&gates, Some(&c1));
            let last = if let (Some(gs), Some((w_x, w_hh2))) = (&g.spl, &self.spl_w) {
                let h2 = grow(&self.h2, h);
                let c2 = grow(&self.c2, h);
                let gates2 = gs.addmm(&h1n, w_x).addmm(&h2, w_hh2);
                let (h2n, c2n) = cell(&gates2, Some(&c2));
                self.h2 = Some(h2n.shallow_clone());
                self.c2 = Some(c2n);
                h2n
            } else {
                h1n.shallow_clone()
            };
            self.h1 = Some(h1n);
            self.c1 = Some(c1n);
            let open = last.size()[0] as usize;
            if open < self.tw {
                return None;
            }
            // The oldest window has now seen TW frames: score it, close it.
            let scores = finish(last.narrow(0, 0, 1).apply(&self.model.head), self.kind);
            let (v, i) = scores.max_dim(1, false);
            for st in [&mut self.h1, &mut self.c1, &mut self.h2, &mut self.c2] {
                if let Some(t) = st.as_ref() {
                    *st = Some(t.narrow(0, 1, open as i64 - 1));
                }
            }
            Some((i.int64_value(&[0]) as usize, v.double_value(&[0]) as f32))
        });
        let frame_idx = self.pushed;
        self.pushed += 1;
        Ok(out.map(|(c, score)| StreamMatch {
            frame: frame_idx,
            reference: class_to_frame(c, self.tw),
            score,
            latency_s: t0.elapsed().as_secs_f64(),
        }))
    }
}

/// Per-frame latency statistics of a stream.
#[derive(Debug, Clone, Default)]
pub struct StreamStats {
    latencies: Vec<f64>,
}

/// Summary of [`StreamStats`], milliseconds.
#[derive(Debug, Clone, Serialize)]
pub struct LatencySummary {
    pub frames: usize,
    pub mean_ms: f64,
    pub median_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
}

impl StreamStats {
    /// Records one latency in seconds.
    pub fn add(&mut self, s: f64) {
        self.latencies.push(s);
    }

    /// Mean, median, 95th percentile and maximum.
    pub fn summary(&self) -> LatencySummary {
        let mut v: Vec<f64> = self.latencies.iter().map(|s| s * 1e3).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        let n = v.len();
        let at = |q: f64| {
            if n == 0 {
                f64::NAN
            } else {
                v[((n - 1) as f64 * q).round() as usize]
            }
        };
        LatencySummary {
            frames: n,
            mean_ms: if n == 0 {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / n as f64
            },
            median_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: at(1.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Arch, Config, Inputs};
    use tch::{nn, Kind};

    /// Streams `n` random frames through a float32 and a bfloat16 streamer.
    fn both_precisions(arch: Arch, inputs: Inputs) -> (Vec<StreamMatch>, Vec<StreamMatch>) {
        let (n, d, tw) = (24usize, 96usize, 4usize);
        tch::manual_seed(11);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = Config {
            arch,
            inputs,
            descriptor_dim: d,
            hidden: 16,
            n_places: 30,
        };
        let model = Model::new(&vs.root(), cfg).unwrap();
        let o = (Kind::Float, Device::Cpu);
        let desc = Tensor::randn([n as i64, d as i64], o);
        let frames = Frames {
            descriptors: inputs
                .descriptors()
                .then(|| &desc / desc.norm_scalaropt_dim(2, [1], true)),
            positions: inputs.positions().then(|| Tensor::randn([n as i64, 2], o)),
            n,
        };
        let run = |p| {
            let mut st = Streamer::with_precision(&model, tw, ScoreKind::Logit, p).unwrap();
            (0..n)
                .filter_map(|i| st.push(&frames.narrow(i, 1)).unwrap())
                .collect::<Vec<_>>()
        };
        (run(StreamPrecision::Fp32), run(StreamPrecision::Bf16))
    }

    #[test]
    fn bf16_stream_stays_close_to_fp32_for_every_variant() {
        for (arch, inputs) in [
            (Arch::Spl, Inputs::Both),
            (Arch::Spl, Inputs::Descriptors),
            (Arch::Spl, Inputs::Positions),
            (Arch::Deepseqslam, Inputs::Both),
            (Arch::Deepseqslam, Inputs::Descriptors),
        ] {
            let (a, b) = both_precisions(arch, inputs);
            assert_eq!(a.len(), 21);
            assert_eq!(a.len(), b.len());
            let mut same = 0;
            let mut moved = 0f32;
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.frame, y.frame);
                // Best logits: bf16 weights move them by rounding only.
                assert!(
                    (x.score - y.score).abs() < 2e-2 * x.score.abs().max(1.0),
                    "{arch:?}/{inputs:?} frame {}: {} vs {}",
                    x.frame,
                    x.score,
                    y.score
                );
                moved = moved.max((x.score - y.score).abs());
                same += (x.reference == y.reference) as usize;
            }
            assert!(
                same * 10 >= a.len() * 9,
                "{arch:?}/{inputs:?}: {same}/{}",
                a.len()
            );
            // Rounding did happen where there are input weights to round.
            if inputs.descriptors() {
                assert!(moved > 0.0, "{arch:?}/{inputs:?}: bf16 changed nothing");
            }
        }
    }
}
