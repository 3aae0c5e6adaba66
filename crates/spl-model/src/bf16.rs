//! SPL and DeepSeqSLAM in bfloat16 weights for [`crate::Streamer`]'s
//! optional half-size weights: matrix products with bfloat16 weights,
//! float32 inputs, states and sums, and the streaming network built on them.
//!
//! A streamed frame multiplies one input by SPL's two per-frame input weights
//! (`[2·4H × 4,096]`, 67 MB in float32), advances the TW open windows by one
//! step (three `[4H × H]` weights) and scores the oldest (the head,
//! `[P × H]`): about 87 MB read per frame for a 3,567-place model, so a push
//! is bound by memory bandwidth. Stored as bfloat16 (the upper 16 bits of a
//! float32, rounded to nearest even) the weights take half the bytes. Each
//! weight then carries a relative rounding error of at most 2⁻⁸, so scores
//! move slightly: it is an option, never the default, and its effect on the
//! matches is measured where it is offered (`docs/benchmarks/model.md`).
//!
//! The kernel is plain safe Rust with 32 independent float32 accumulators,
//! which the compiler vectorises for the baseline instruction set (on this
//! project's 2-core machine it ran a 4,096 × 4,096 product in 1.1 ms, against
//! 1.0 ms compiled for AVX-512, so there is no CPU-specific code). Rows are
//! split over threads; results do not depend on the thread count. The
//! network runs without libtorch: handing each small product to libtorch's
//! thread pool and back cost more than the products themselves.

/// Rounds a float32 to bfloat16 (nearest, ties to even); NaN stays NaN.
pub fn to_bf16(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        return ((b >> 16) | 0x40) as u16;
    }
    let lsb = (b >> 16) & 1;
    ((b + 0x7FFF + lsb) >> 16) as u16
}

/// The float32 value of a bfloat16.
pub fn from_bf16(h: u16) -> f32 {
    f32::from_bits((h as u32) << 16)
}

/// Lanes of the accumulation (two AVX-512 or four AVX2 registers).
const LANES: usize = 32;

#[inline(always)]
fn dot(w: &[u16], x: &[f32]) -> f32 {
    let mut acc = [0f32; LANES];
    let n = w.len() / LANES * LANES;
    for (a, b) in w[..n].chunks_exact(LANES).zip(x[..n].chunks_exact(LANES)) {
        for k in 0..LANES {
            acc[k] += from_bf16(a[k]) * b[k];
        }
    }
    let mut s = 0f32;
    for v in acc {
        s += v;
    }
    for (a, b) in w[n..].iter().zip(&x[n..]) {
        s += from_bf16(*a) * b;
    }
    s
}

/// Rows of `w` (`[rows × cols]`) times `k` inputs `xs` (`[k × cols]`):
/// `out[r·k + j] = w_r · x_j (+ bias_r)`.
fn block(w: &[u16], cols: usize, xs: &[f32], k: usize, bias: Option<&[f32]>, out: &mut [f32]) {
    for (r, o) in out.chunks_exact_mut(k).enumerate() {
        let wr = &w[r * cols..(r + 1) * cols];
        let b = bias.map_or(0.0, |b| b[r]);
        for (j, v) in o.iter_mut().enumerate() {
            *v = dot(wr, &xs[j * cols..(j + 1) * cols]) + b;
        }
    }
}

/// A row-major `[rows × cols]` matrix of bfloat16 weights.
#[derive(Debug, Clone)]
pub struct Bf16Matrix {
    rows: usize,
    cols: usize,
    data: Vec<u16>,
}

impl Bf16Matrix {
    /// Rounds a row-major float32 matrix.
    ///
    /// # Panics
    /// When `data.len() != rows · cols`.
    pub fn from_f32(rows: usize, cols: usize, data: &[f32]) -> Self {
        assert_eq!(data.len(), rows * cols, "Bf16Matrix: {rows} × {cols}");
        Bf16Matrix {
            rows,
            cols,
            data: data.iter().map(|&v| to_bf16(v)).collect(),
        }
    }

    /// Number of rows (outputs).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (inputs).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `out = W·x (+ bias)`, rows split over `threads` threads.
    ///
    /// # Panics
    /// When `x`, `bias` or `out` has the wrong length.
    pub fn gemv(&self, x: &[f32], bias: Option<&[f32]>, out: &mut [f32], threads: usize) {
        self.times(x, 1, bias, out, threads)
    }

    /// `k` products at once, each weight read once: `xs` is `[k × cols]`
    /// (row-major) and `out[r·k + j] = (W·x_j)_r (+ bias_r)` (`[rows × k]`),
    /// rows split over `threads` threads (the calling thread takes the last
    /// block).
    ///
    /// # Panics
    /// When `xs`, `bias` or `out` has the wrong length.
    pub fn times(
        &self,
        xs: &[f32],
        k: usize,
        bias: Option<&[f32]>,
        out: &mut [f32],
        threads: usize,
    ) {
        let (rows, cols) = (self.rows, self.cols);
        assert_eq!(xs.len(), k * cols, "Bf16Matrix: input length");
        assert_eq!(out.len(), rows * k, "Bf16Matrix: output length");
        if let Some(b) = bias {
            assert_eq!(b.len(), rows, "Bf16Matrix: bias length");
        }
        if k == 0 || rows == 0 {
            return;
        }
        let per = rows.div_ceil(threads.clamp(1, rows));
        let part = |i: usize, n: usize| {
            let r0 = i * per;
            (
                &self.data[r0 * cols..(r0 + n) * cols],
                bias.map(|b| &b[r0..r0 + n]),
            )
        };
        std::thread::scope(|s| {
            let mut blocks: Vec<&mut [f32]> = out.chunks_mut(per * k).collect();
            let last = blocks.pop().expect("at least one row");
            let n_last = blocks.len();
            for (i, o) in blocks.into_iter().enumerate() {
                let (w, b) = part(i, o.len() / k);
                s.spawn(move || block(w, cols, xs, k, b, o));
            }
            let (w, b) = part(n_last, last.len() / k);
            block(w, cols, xs, k, b, last);
        });
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// One LSTM cell step for `k` windows: `gates` is `[4H × k]` (gate order
/// i, f, g, o, as [`Bf16Matrix::times`] lays it out), `h`, `c` are `[k × H]`
/// and are updated in place.
fn cell(gates: &[f32], k: usize, h: &mut [f32], c: &mut [f32]) {
    let hid = h.len() / k.max(1);
    for j in 0..k {
        for u in 0..hid {
            let at = |gate: usize| gates[(gate * hid + u) * k + j];
            let cn = sigmoid(at(1)) * c[j * hid + u] + sigmoid(at(0)) * at(2).tanh();
            c[j * hid + u] = cn;
            h[j * hid + u] = sigmoid(at(3)) * cn.tanh();
        }
    }
}

/// Float32 weights of one network, row-major, PyTorch layouts, as
/// [`StreamNet::new`] takes them.
#[derive(Debug, Clone)]
pub struct NetWeights {
    /// Hidden units `H`.
    pub hidden: usize,
    /// The per-frame input weights `[R × in]`: the first LSTM's
    /// `weight_ih_l0` (`4H` rows), then, for SPL with descriptors, SPL's
    /// descriptor block of its `weight_ih_l0` padded with zero columns to
    /// `in` (`4H` more rows); and their summed biases `[R]`.
    pub input: (Vec<f32>, usize, Vec<f32>),
    /// The first LSTM's `weight_hh_l0` `[4H × H]`.
    pub w_hh1: Vec<f32>,
    /// SPL's `[h_env ; h]` weights `[4H × 2H]` (its `weight_ih_l0` `h_env`
    /// block beside its `weight_hh_l0`) and, when SPL sees no descriptors,
    /// its summed biases `[4H]` (otherwise they are in `input`).
    pub spl: Option<(Vec<f32>, Option<Vec<f32>>)>,
    /// The head `[P × H]` and its bias `[P]`.
    pub head: (Vec<f32>, Vec<f32>),
}

/// The whole streaming network in bfloat16 weights (float32 states, inputs
/// and sums), in plain Rust: input products, the TW open windows advanced
/// as one batch, the head. No libtorch call per frame, so no hand-over to
/// its thread pool; every weight is read once per frame.
#[derive(Debug, Clone)]
pub struct StreamNet {
    hidden: usize,
    tw: usize,
    threads: usize,
    input: Bf16Matrix,
    input_bias: Vec<f32>,
    w_hh1: Bf16Matrix,
    spl: Option<(Bf16Matrix, Option<Vec<f32>>)>,
    head: Bf16Matrix,
    head_bias: Vec<f32>,
    // Open windows, oldest first: `[k × H]` each.
    h1: Vec<f32>,
    c1: Vec<f32>,
    h2: Vec<f32>,
    c2: Vec<f32>,
}

impl StreamNet {
    /// Rounds the weights; windows of `tw` frames, products on `threads` threads.
    pub fn new(w: NetWeights, tw: usize, threads: usize) -> Self {
        let h = w.hidden;
        let (wi, cols, bi) = w.input;
        StreamNet {
            hidden: h,
            tw,
            threads: threads.max(1),
            input: Bf16Matrix::from_f32(bi.len(), cols, &wi),
            input_bias: bi,
            w_hh1: Bf16Matrix::from_f32(4 * h, h, &w.w_hh1),
            spl: w
                .spl
                .map(|(m, b)| (Bf16Matrix::from_f32(4 * h, 2 * h, &m), b)),
            head: Bf16Matrix::from_f32(w.head.1.len(), h, &w.head.0),
            head_bias: w.head.1,
            h1: Vec::new(),
            c1: Vec::new(),
            h2: Vec::new(),
            c2: Vec::new(),
        }
    }

    /// Input width (the first LSTM's input `[d ; p]`).
    pub fn input_dim(&self) -> usize {
        self.input.cols()
    }

    /// Pushes one frame's first-LSTM input; returns the head's logits `[P]`
    /// for the window ending at it once TW frames have arrived.
    ///
    /// # Panics
    /// When `x` does not have [`StreamNet::input_dim`] values.
    pub fn push(&mut self, x: &[f32]) -> Option<Vec<f32>> {
        let h = self.hidden;
        let g = 4 * h;
        let mut inp = vec![0f32; self.input.rows()];
        self.input
            .gemv(x, Some(&self.input_bias), &mut inp, self.threads);
        // A new window opens with a zero state.
        for st in [&mut self.h1, &mut self.c1, &mut self.h2, &mut self.c2] {
            st.resize(st.len() + h, 0.0);
        }
        let k = self.h1.len() / h;
        let mut gates = vec![0f32; g * k];
        self.w_hh1
            .times(&self.h1, k, None, &mut gates, self.threads);
        for r in 0..g {
            for v in &mut gates[r * k..(r + 1) * k] {
                *v += inp[r];
            }
        }
        cell(&gates, k, &mut self.h1, &mut self.c1);
        let last = match &self.spl {
            None => &self.h1,
            Some((w2, bias)) => {
                let mut x2 = Vec::with_capacity(k * 2 * h);
                for j in 0..k {
                    x2.extend_from_slice(&self.h1[j * h..(j + 1) * h]);
                    x2.extend_from_slice(&self.h2[j * h..(j + 1) * h]);
                }
                w2.times(&x2, k, None, &mut gates, self.threads);
                let add = bias.as_deref().unwrap_or(&inp[g..]);
                for r in 0..g {
                    for v in &mut gates[r * k..(r + 1) * k] {
                        *v += add[r];
                    }
                }
                cell(&gates, k, &mut self.h2, &mut self.c2);
                &self.h2
            }
        };
        if k < self.tw {
            return None;
        }
        // The oldest window has seen TW frames: score it, close it.
        let mut logits = vec![0f32; self.head.rows()];
        self.head
            .gemv(&last[..h], Some(&self.head_bias), &mut logits, self.threads);
        for st in [&mut self.h1, &mut self.c1, &mut self.h2, &mut self.c2] {
            st.drain(..h.min(st.len()));
        }
        Some(logits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    }

    #[test]
    fn rounding_is_to_nearest_even() {
        assert_eq!(to_bf16(1.0), 0x3F80);
        assert_eq!(from_bf16(0x3F80), 1.0);
        // 1 + 2⁻⁸ lies halfway between 1 and 1 + 2⁻⁷: ties to the even 1.
        assert_eq!(to_bf16(1.0 + 1.0 / 256.0), 0x3F80);
        // Just above halfway rounds up.
        assert_eq!(to_bf16(1.0 + 1.0 / 256.0 + 1.0 / 65536.0), 0x3F81);
        // 1 + 3·2⁻⁸ is halfway between 0x3F81 and 0x3F82: ties to even 0x3F82.
        assert_eq!(to_bf16(1.0 + 3.0 / 256.0), 0x3F82);
        assert_eq!(to_bf16(-2.0), 0xC000);
        assert!(from_bf16(to_bf16(f32::NAN)).is_nan());
        assert_eq!(from_bf16(to_bf16(f32::INFINITY)), f32::INFINITY);
    }

    #[test]
    fn gemv_matches_a_float64_product_of_the_rounded_weights() {
        let (rows, cols) = (37, 1000); // not multiples of the lanes or threads
        let mut s = 7;
        let w: Vec<f32> = (0..rows * cols).map(|_| lcg(&mut s)).collect();
        let x: Vec<f32> = (0..cols).map(|_| lcg(&mut s)).collect();
        let b: Vec<f32> = (0..rows).map(|_| lcg(&mut s)).collect();
        let m = Bf16Matrix::from_f32(rows, cols, &w);
        let mut out = vec![0f32; rows];
        m.gemv(&x, Some(&b), &mut out, 3);
        for r in 0..rows {
            let want: f64 = (0..cols)
                .map(|c| from_bf16(to_bf16(w[r * cols + c])) as f64 * x[c] as f64)
                .sum::<f64>()
                + b[r] as f64;
            assert!(
                (out[r] as f64 - want).abs() < 1e-4,
                "row {r}: {} vs {want}",
                out[r]
            );
            // And close to the float32 weights' product (bf16 rounding only).
            let exact: f64 = (0..cols)
                .map(|c| w[r * cols + c] as f64 * x[c] as f64)
                .sum::<f64>()
                + b[r] as f64;
            assert!((out[r] as f64 - exact).abs() < 0.05, "row {r}");
        }
    }

    #[test]
    fn thread_counts_agree_bit_for_bit() {
        let (rows, cols) = (64, 4098);
        let mut s = 3;
        let w: Vec<f32> = (0..rows * cols).map(|_| lcg(&mut s)).collect();
        let x: Vec<f32> = (0..cols).map(|_| lcg(&mut s)).collect();
        let m = Bf16Matrix::from_f32(rows, cols, &w);
        let mut one = vec![0f32; rows];
        let mut two = vec![0f32; rows];
        let mut three = vec![0f32; rows];
        m.gemv(&x, None, &mut one, 1);
        m.gemv(&x, None, &mut two, 2);
        m.gemv(&x, None, &mut three, 3);
        assert_eq!(one, two);
        assert_eq!(one, three);
    }
}
