//! sLSBH binary codes: the seeded random projections (Gaussian, or Hadamard
//! rotations) and the encoding of their largest and smallest values as bits.

use super::rng::{splitmix_mix, McnRng, GOLDEN};
use crate::simd;
use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, Axis};
use rayon::prelude::*;
use spl_core::{Error, Result};

/// Most bits per code: connections store bit indices as `u16`.
pub const MAX_BITS: usize = 1 << 16;

/// `n = round(s·m)`, clamped to `m`.
pub(super) fn set_bits(m: usize, s: f64) -> usize {
    ((m as f64 * s).round() as usize).min(m)
}

/// The default projection: `[m × dim]`, entry `(i, k)` a standard normal from
/// the Box–Muller transform of the uniforms `2t + 1` and `2t + 2` of the seed's
/// stream (`t = i·dim + k`; `u₁ = 1 − unit`, `z = √(−2 ln u₁)·cos(2π u₂)`),
/// then every row scaled to unit length.
pub fn gaussian_projection(m: usize, dim: usize, seed: u64) -> Array2<f32> {
    let mut p = Array2::<f32>::zeros((m, dim));
    p.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(i, mut row)| {
            let unit = |k: u64| {
                let x = splitmix_mix(seed.wrapping_add(k.wrapping_mul(GOLDEN)));
                (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
            };
            let mut norm = 0.0f64;
            let mut vals = vec![0f64; dim];
            for (k, v) in vals.iter_mut().enumerate() {
                let t = (i * dim + k) as u64;
                let u1 = 1.0 - unit(2 * t + 1);
                let u2 = unit(2 * t + 2);
                *v = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                norm += *v * *v;
            }
            let norm = norm.sqrt().max(f64::MIN_POSITIVE);
            for (o, v) in row.iter_mut().zip(&vals) {
                *o = (v / norm) as f32;
            }
        });
    p
}

/// Binary codes of a traversal: `frames × bits`, as bit sets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Codes {
    pub(super) bits: usize,
    words: usize,
    data: Vec<u64>,
}

impl Codes {
    /// Codes from a 0/1 matrix `[frames × bits]` (any non-zero is a set bit).
    pub fn from_dense(d: ArrayView2<u8>) -> Self {
        let bits = d.ncols();
        let words = bits.div_ceil(64);
        let mut data = vec![0u64; d.nrows() * words];
        for (t, row) in d.outer_iter().enumerate() {
            for (b, &v) in row.iter().enumerate() {
                if v != 0 {
                    data[t * words + b / 64] |= 1 << (b % 64);
                }
            }
        }
        Codes { bits, words, data }
    }

    /// The codes as a 0/1 matrix `[frames × bits]`.
    pub fn to_dense(&self) -> Array2<u8> {
        Array2::from_shape_fn((self.frames(), self.bits), |(t, b)| self.get(t, b) as u8)
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len().checked_div(self.words).unwrap_or(0)
    }

    /// Bits per code.
    pub fn bits(&self) -> usize {
        self.bits
    }

    /// Whether bit `b` of frame `t` is set.
    pub fn get(&self, t: usize, b: usize) -> bool {
        (self.data[t * self.words + b / 64] >> (b % 64)) & 1 == 1
    }

    pub(super) fn row(&self, t: usize) -> &[u64] {
        &self.data[t * self.words..(t + 1) * self.words]
    }

    /// The set bits of frame `t`, ascending.
    pub fn ones(&self, t: usize) -> Vec<u32> {
        let mut out = Vec::new();
        for (w, &word) in self.row(t).iter().enumerate() {
            let mut x = word;
            while x != 0 {
                out.push((w * 64 + x.trailing_zeros() as usize) as u32);
                x &= x - 1;
            }
        }
        out
    }
}

/// sLSBH codes of `descriptors` `[frames × dim]` under `projection` `[m × dim]`
/// with sparsity `s` (see the module docs): `2m` bits per frame.
pub fn slsbh(descriptors: ArrayView2<f32>, projection: ArrayView2<f32>, s: f64) -> Result<Codes> {
    if projection.ncols() != descriptors.ncols() || projection.nrows() == 0 {
        return Err(Error::Shape {
            what: "sLSBH projection".into(),
            expected: format!(
                "[m ≥ 1, {}] (the descriptors' dimension)",
                descriptors.ncols()
            ),
            got: format!("{:?}", projection.shape()),
        });
    }
    Ok(encode(descriptors, projection.nrows(), s, |x, y| {
        general_mat_mul(1.0, &x, &projection.t(), 0.0, y)
    }))
}

/// sLSBH codes of `descriptors` under the seeded Hadamard rotations of
/// [`hadamard_project`] (`m` projections, sparsity `s`): `2m` bits per frame.
pub fn slsbh_hadamard(descriptors: ArrayView2<f32>, m: usize, s: f64, seed: u64) -> Codes {
    let signs = hadamard_signs(m, descriptors.ncols(), seed);
    encode(descriptors, m, s, |x, y| {
        hadamard_project_into(x, &signs, y)
    })
}

/// Encodes blocks of rows: `project(x, y)` writes the `m` projections of the
/// block's rows `x` into `y` `[rows × m]`; the `n = round(s·m)` largest set the
/// first half of the code, the `n` smallest the second.
fn encode(
    descriptors: ArrayView2<f32>,
    m: usize,
    s: f64,
    project: impl Fn(ArrayView2<f32>, &mut Array2<f32>) + Sync,
) -> Codes {
    let n_frames = descriptors.nrows();
    let n = set_bits(m, s).max(1);
    let bits = 2 * m;
    let words = bits.div_ceil(64);
    let mut data = vec![0u64; n_frames * words];
    const BLOCK: usize = 256;
    data.par_chunks_mut(BLOCK * words)
        .enumerate()
        .for_each(|(b, out)| {
            let rows = b * BLOCK..(b * BLOCK + BLOCK).min(n_frames);
            let x = descriptors.slice_axis(Axis(0), rows.clone().into());
            let mut y = Array2::<f32>::zeros((rows.len(), m));
            project(x, &mut y);
            let mut idx: Vec<u32> = Vec::with_capacity(m);
            for (r, yr) in y.outer_iter().enumerate() {
                let yr = yr.as_slice().expect("row-major product");
                let code = &mut out[r * words..(r + 1) * words];
                // Largest n: descending value, ties to the lower index.
                idx.clear();
                idx.extend(0..m as u32);
                let desc =
                    |a: &u32, b: &u32| yr[*b as usize].total_cmp(&yr[*a as usize]).then(a.cmp(b));
                if n < m {
                    idx.select_nth_unstable_by(n - 1, desc);
                }
                for &i in &idx[..n] {
                    code[i as usize / 64] |= 1 << (i % 64);
                }
                // Smallest n: ascending value, ties to the lower index.
                let asc =
                    |a: &u32, b: &u32| yr[*a as usize].total_cmp(&yr[*b as usize]).then(a.cmp(b));
                if n < m {
                    idx.select_nth_unstable_by(n - 1, asc);
                }
                for &i in &idx[..n] {
                    let bit = m + i as usize;
                    code[bit / 64] |= 1 << (bit % 64);
                }
            }
        });
    Codes { bits, words, data }
}

/// The Hadamard projection's stream seed offset (`"mcn_hada"` in ASCII).
pub const HADAMARD_STREAM: u64 = 0x6D63_6E5F_6861_6461;

/// Random signs of [`hadamard_project`]: `blocks × 3` vectors of `D` entries,
/// `D` the power of two ≥ `dim`, `blocks = ⌈m / D⌉`; sign `t` (counted over all
/// vectors in order) is bit 63 of output `t + 1` of the stream seeded with
/// `seed ^ HADAMARD_STREAM`.
fn hadamard_signs(m: usize, dim: usize, seed: u64) -> Vec<Vec<f32>> {
    let d = dim.max(1).next_power_of_two();
    let mut rng = McnRng::new(seed ^ HADAMARD_STREAM);
    (0..3 * m.div_ceil(d))
        .map(|_| {
            (0..d)
                .map(|_| if rng.next_u64() >> 63 == 1 { -1.0 } else { 1.0 })
                .collect()
        })
        .collect()
}

/// Projections of the rows of `x` `[rows × dim]` into `y` `[rows × m]` by
/// seeded random rotations: each row is zero-padded to `D` (the power of two
/// ≥ dim) and rotated by `H·S₃·H·S₂·H·S₁` per block (`H` the orthonormal
/// Walsh–Hadamard matrix, `S` random ±1 diagonals); the blocks' outputs,
/// concatenated, give the first `m` projections. Every projection is a unit
/// vector, those of a block orthogonal.
fn hadamard_project_into(x: ArrayView2<f32>, signs: &[Vec<f32>], y: &mut Array2<f32>) {
    let m = y.ncols();
    let d = signs.first().map_or(1, |s| s.len());
    let scale = (d as f32).powf(-1.5);
    let mut buf = vec![0f32; d];
    for (xr, mut yr) in x.outer_iter().zip(y.outer_iter_mut()) {
        for (b, s) in signs.chunks_exact(3).enumerate() {
            buf.fill(0.0);
            for (o, &v) in buf.iter_mut().zip(xr.iter()) {
                *o = v;
            }
            for stage in s {
                for (o, &sg) in buf.iter_mut().zip(stage) {
                    *o *= sg;
                }
                simd::fwht(&mut buf);
            }
            let lo = b * d;
            let hi = (lo + d).min(m);
            for (o, &v) in yr.slice_mut(ndarray::s![lo..hi]).iter_mut().zip(&buf) {
                *o = v * scale;
            }
        }
    }
}

/// The projections of [`slsbh_hadamard`] of `descriptors` `[frames × dim]`,
/// `[frames × m]`.
pub fn hadamard_project(descriptors: ArrayView2<f32>, m: usize, seed: u64) -> Array2<f32> {
    let signs = hadamard_signs(m, descriptors.ncols(), seed);
    let mut y = Array2::<f32>::zeros((descriptors.nrows(), m));
    hadamard_project_into(descriptors, &signs, &mut y);
    y
}
