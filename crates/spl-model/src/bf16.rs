//! Matrix–vector products with bfloat16 weights, float32 inputs and float32
//! accumulation, for [`crate::Streamer`]'s optional half-size weights.
//!
//! A streamed frame multiplies one input vector by SPL's two per-frame input
//! weights (`[2·4H × 4,096]`, 67 MB in float32): a matrix–vector product that
//! reads every weight once and is bound by memory bandwidth. Storing those
//! weights as bfloat16 (the upper 16 bits of a float32, rounded to nearest
//! even) halves the bytes read; products and sums stay in float32. Each
//! weight then carries a relative rounding error of at most 2⁻⁹, so scores
//! move slightly: it is an option, never the default, and its effect on the
//! matches is measured where it is offered (`docs/benchmarks/model.md`).
//!
//! The kernel is plain safe Rust with 32 independent float32 accumulators,
//! which the compiler vectorises for the baseline instruction set (on this
//! project's 2-core machine it ran a 4,096 × 4,096 product in 1.1 ms, against
//! 1.0 ms compiled for AVX-512, so there is no CPU-specific code). Rows are
//! split over threads; the result does not depend on the thread count.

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

fn gemv_rows(w: &[u16], cols: usize, x: &[f32], bias: Option<&[f32]>, out: &mut [f32]) {
    for (r, o) in out.iter_mut().enumerate() {
        *o = dot(&w[r * cols..(r + 1) * cols], x) + bias.map_or(0.0, |b| b[r]);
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
        assert_eq!(x.len(), self.cols, "Bf16Matrix::gemv input length");
        assert_eq!(out.len(), self.rows, "Bf16Matrix::gemv output length");
        if let Some(b) = bias {
            assert_eq!(b.len(), self.rows, "Bf16Matrix::gemv bias length");
        }
        let threads = threads.clamp(1, self.rows.max(1));
        let cols = self.cols;
        if threads == 1 {
            return gemv_rows(&self.data, cols, x, bias, out);
        }
        // The calling thread takes the last block: one spawn fewer.
        let per = self.rows.div_ceil(threads);
        std::thread::scope(|s| {
            let mut blocks: Vec<(usize, &mut [f32])> = out
                .chunks_mut(per)
                .enumerate()
                .map(|(i, c)| (i * per, c))
                .collect();
            let (last_r0, last) = blocks.pop().expect("at least one row");
            let part = |r0: usize, n: usize| {
                (
                    &self.data[r0 * cols..(r0 + n) * cols],
                    bias.map(|b| &b[r0..r0 + n]),
                )
            };
            for (r0, chunk) in blocks {
                let (w, b) = part(r0, chunk.len());
                s.spawn(move || gemv_rows(w, cols, x, b, chunk));
            }
            let (w, b) = part(last_r0, last.len());
            gemv_rows(w, cols, x, b, last);
        });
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
