//! Difference matrices `D[reference × query]` (smaller = more alike), computed
//! in bands of query columns so that the full matrix is never held.
//!
//! A [`DifferenceSource`] fills any range of query columns on demand. The
//! sequence methods ask for one band per block of queries (plus the few columns
//! either side that their windows reach), process it, and drop it; blocks run in
//! parallel on rayon's pool. A band is stored column by column
//! (`band[(c − start)·N_ref + i] = D(i, c)`), which is the order in which
//! contrast enhancement and the trajectory searches read it.

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, ArrayViewMut2, Axis, Slice};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;

/// How `D(i, j)` is computed from reference descriptor `r_i` and query descriptor `q_j`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Difference {
    /// OpenSeqSLAM's `sum(abs(q_j − r_i)) / n` (`doDifferenceMatrix.m`), for
    /// patch-normalised pixels. `n` is what OpenSeqSLAM's code divides by: the
    /// number of *reference frames* (`n = size(preprocessing, 2)`), not the pixel
    /// count; it is a constant that contrast enhancement cancels.
    Sad,
    /// Cosine distance `1 − r̂·q̂` (rows L2-normalised; the matchers refuse a row of zero norm).
    Cosine,
    /// Euclidean distance `‖r − q‖`.
    L2,
}

/// Something that fills columns of a difference matrix on demand.
pub trait DifferenceSource: Sync {
    /// Number of reference frames (rows).
    fn n_reference(&self) -> usize;
    /// Number of query frames (columns).
    fn n_query(&self) -> usize;
    /// Writes `D(i, c)` for every reference `i` and query `c` in `cols` into
    /// `out[(c − cols.start)·n_reference + i]`; `out` has exactly that length.
    fn fill_columns(&self, cols: Range<usize>, out: &mut [f32]);
}

/// Progress hook: told the number of query columns at the start, then the
/// number of columns finished as blocks complete (from worker threads).
#[derive(Clone)]
pub struct Progress {
    inc: Arc<dyn Fn(usize) + Send + Sync>,
    total: Arc<dyn Fn(usize) + Send + Sync>,
}

impl Progress {
    /// Wraps a callback for finished columns.
    pub fn new(inc: impl Fn(usize) + Send + Sync + 'static) -> Self {
        Progress {
            inc: Arc::new(inc),
            total: Arc::new(|_| {}),
        }
    }

    /// Adds a callback for the total number of query columns.
    pub fn with_total(mut self, total: impl Fn(usize) + Send + Sync + 'static) -> Self {
        self.total = Arc::new(total);
        self
    }

    /// Announces the total.
    pub fn begin(&self, n: usize) {
        (self.total)(n)
    }

    /// Reports `n` more query columns done.
    pub fn add(&self, n: usize) {
        (self.inc)(n)
    }
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Progress(..)")
    }
}

/// Builds the source for `kind` over two descriptor matrices of equal width.
///
/// For [`Difference::Sad`], descriptors whose values are all integers in
/// 0…255 (what the pixel front-end produces) use an exact 8-bit kernel; any
/// other values use the same formula in `f32`.
pub fn descriptor_source<'c, 'a: 'c, 'b: 'c>(
    kind: Difference,
    reference: ArrayView2<'a, f32>,
    query: ArrayView2<'b, f32>,
) -> Box<dyn DifferenceSource + 'c> {
    let reference: ArrayView2<'c, f32> = reference.reborrow();
    let query: ArrayView2<'c, f32> = query.reborrow();
    match kind {
        Difference::Sad => {
            let (dim, n_ref, n_q) = (reference.ncols(), reference.nrows(), query.nrows());
            let scale = n_ref as f32;
            match (to_u8(reference), to_u8(query)) {
                (Some(r), Some(q)) => Box::new(Sad {
                    r,
                    q,
                    dim,
                    n_ref,
                    n_q,
                    scale,
                }),
                _ => Box::new(Sad {
                    r: reference.iter().copied().collect::<Vec<f32>>(),
                    q: query.iter().copied().collect(),
                    dim,
                    n_ref,
                    n_q,
                    scale,
                }),
            }
        }
        Difference::Cosine => Box::new(Gemm::cosine(reference, query)),
        Difference::L2 => Box::new(Gemm::l2(reference, query)),
    }
}

/// The values as bytes, if every one is an integer in 0…255.
fn to_u8(d: ArrayView2<f32>) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(d.len());
    for &x in d.iter() {
        if !(0.0..=255.0).contains(&x) || x.fract() != 0.0 {
            return None;
        }
        out.push(x as u8);
    }
    Some(out)
}

/// Sum of absolute differences of two byte vectors.
///
/// Sixteen independent `u32` lanes over 16-byte chunks: the shape LLVM turns
/// into `psadbw` on every x86-64 (measured ~2–3× faster than a plain iterator
/// sum here). Lanes cannot overflow below 2²⁴ bytes per vector.
#[inline]
pub fn sad_u8(a: &[u8], b: &[u8]) -> u32 {
    let mut acc = [0u32; 16];
    let mut ca = a.chunks_exact(16);
    let mut cb = b.chunks_exact(16);
    for (xs, ys) in (&mut ca).zip(&mut cb) {
        for k in 0..16 {
            acc[k] += xs[k].abs_diff(ys[k]) as u32;
        }
    }
    let tail: u32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x.abs_diff(*y) as u32)
        .sum();
    acc.iter().sum::<u32>() + tail
}

/// Sum of absolute differences of two `f32` vectors of equal length.
///
/// Sixteen independent partial sums over 16-value chunks, which LLVM keeps in
/// vector registers (a single running sum is a serial chain it may not
/// reorder). The result differs from the plain left-to-right sum only by
/// rounding.
#[inline]
pub fn sad_f32(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 16];
    let mut ca = a.chunks_exact(16);
    let mut cb = b.chunks_exact(16);
    for (xs, ys) in (&mut ca).zip(&mut cb) {
        for k in 0..16 {
            acc[k] += (xs[k] - ys[k]).abs();
        }
    }
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y).abs())
        .sum();
    acc.iter().sum::<f32>() + tail
}

/// The element kernels [`Sad`] runs over bytes and floats.
trait SadElement: Copy + Send + Sync {
    /// Reference rows per tile, which stay in cache while every query of the
    /// band passes (2,048-d: 128 KiB of bytes, 256 KiB of floats).
    const TILE: usize;
    fn sad(a: &[Self], b: &[Self]) -> f32;
}

impl SadElement for u8 {
    const TILE: usize = 64;
    #[inline]
    fn sad(a: &[u8], b: &[u8]) -> f32 {
        sad_u8(a, b) as f32
    }
}

impl SadElement for f32 {
    const TILE: usize = 32;
    #[inline]
    fn sad(a: &[f32], b: &[f32]) -> f32 {
        sad_f32(a, b)
    }
}

/// SAD difference matrix over row-major copies of both traversals.
struct Sad<T> {
    r: Vec<T>,
    q: Vec<T>,
    dim: usize,
    n_ref: usize,
    n_q: usize,
    scale: f32,
}

impl<T: SadElement> DifferenceSource for Sad<T> {
    fn n_reference(&self) -> usize {
        self.n_ref
    }
    fn n_query(&self) -> usize {
        self.n_q
    }
    fn fill_columns(&self, cols: Range<usize>, out: &mut [f32]) {
        let (dim, n_ref) = (self.dim, self.n_ref);
        for i0 in (0..n_ref).step_by(T::TILE) {
            let i1 = (i0 + T::TILE).min(n_ref);
            for (k, c) in cols.clone().enumerate() {
                let qc = &self.q[c * dim..(c + 1) * dim];
                let o = &mut out[k * n_ref..(k + 1) * n_ref];
                for i in i0..i1 {
                    o[i] = T::sad(&self.r[i * dim..(i + 1) * dim], qc) / self.scale;
                }
            }
        }
    }
}

/// Cosine or L2 distances through one matrix product per band.
pub(crate) struct Gemm {
    r: Array2<f32>,
    q: Array2<f32>,
    /// Squared row norms for L2; empty for cosine.
    r2: Vec<f32>,
    q2: Vec<f32>,
}

impl Gemm {
    pub(crate) fn cosine(r: ArrayView2<f32>, q: ArrayView2<f32>) -> Self {
        Gemm {
            r: spl_core::l2_normalize_rows(r),
            q: spl_core::l2_normalize_rows(q),
            r2: Vec::new(),
            q2: Vec::new(),
        }
    }

    pub(crate) fn l2(r: ArrayView2<f32>, q: ArrayView2<f32>) -> Self {
        let norms = |a: ArrayView2<f32>| -> Vec<f32> {
            a.outer_iter()
                .map(|row| row.iter().map(|x| x * x).sum())
                .collect()
        };
        Gemm {
            r2: norms(r),
            q2: norms(q),
            r: r.to_owned(),
            q: q.to_owned(),
        }
    }

    /// Writes `out[k·N_ref + i] = r_i · q_c` for every `c = cols.start + k`: one
    /// matrix product straight into the output block.
    pub(crate) fn dots(&self, cols: Range<usize>, out: &mut [f32]) {
        let qb = self.q.slice_axis(Axis(0), Slice::from(cols.clone()));
        let mut o = ArrayViewMut2::from_shape((cols.len(), self.r.nrows()), out)
            .expect("output block holds cols × n_ref values");
        general_mat_mul(1.0, &qb, &self.r.t(), 0.0, &mut o);
    }

    /// Turns dot products into `‖r_i − q_c‖` (L2 mode) in place.
    fn dots_to_l2(&self, c0: usize, out: &mut [f32]) {
        for (k, row) in out.chunks_exact_mut(self.r2.len()).enumerate() {
            let q2 = self.q2[c0 + k];
            for (v, &r2) in row.iter_mut().zip(&self.r2) {
                *v = (r2 + q2 - 2.0 * *v).max(0.0).sqrt();
            }
        }
    }

    /// Cosine similarity (cosine mode) or negative L2 distance (L2 mode).
    pub(crate) fn fill_similarity(&self, cols: Range<usize>, out: &mut [f32]) {
        let c0 = cols.start;
        self.dots(cols, out);
        if !self.r2.is_empty() {
            self.dots_to_l2(c0, out);
            out.iter_mut().for_each(|v| *v = -*v);
        }
    }
}

impl DifferenceSource for Gemm {
    fn n_reference(&self) -> usize {
        self.r.nrows()
    }
    fn n_query(&self) -> usize {
        self.q.nrows()
    }
    fn fill_columns(&self, cols: Range<usize>, out: &mut [f32]) {
        let c0 = cols.start;
        self.dots(cols, out);
        if self.r2.is_empty() {
            out.iter_mut().for_each(|v| *v = 1.0 - *v);
        } else {
            self.dots_to_l2(c0, out);
        }
    }
}

/// A difference matrix that is already computed (for example read from `.npy`).
pub struct Precomputed<'a> {
    d: ArrayView2<'a, f32>,
    /// `Some(m)`: the matrix holds similarities, and `D = m − S` with `m = max(S)`.
    similarity_max: Option<f32>,
}

impl<'a> Precomputed<'a> {
    /// Wraps a difference matrix `[reference × query]` (smaller = more alike).
    pub fn difference(d: ArrayView2<'a, f32>) -> Self {
        Precomputed {
            d,
            similarity_max: None,
        }
    }

    /// Wraps a similarity matrix `[reference × query]` (higher = more alike) as
    /// the difference `D = max(S) − S`: non-negative, and an affine map, so
    /// contrast enhancement gives exactly what it gives on `−S`.
    pub fn similarity(s: ArrayView2<'a, f32>) -> Self {
        let m = s
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f32::NEG_INFINITY, f32::max);
        Precomputed {
            d: s,
            similarity_max: Some(if m.is_finite() { m } else { 0.0 }),
        }
    }
}

impl DifferenceSource for Precomputed<'_> {
    fn n_reference(&self) -> usize {
        self.d.nrows()
    }
    fn n_query(&self) -> usize {
        self.d.ncols()
    }
    fn fill_columns(&self, cols: Range<usize>, out: &mut [f32]) {
        let n_ref = self.d.nrows();
        for (k, c) in cols.enumerate() {
            let o = &mut out[k * n_ref..(k + 1) * n_ref];
            for (dst, &v) in o.iter_mut().zip(self.d.column(c).iter()) {
                *dst = match self.similarity_max {
                    Some(m) => m - v,
                    None => v,
                };
            }
        }
    }
}

/// One band of difference columns `[start, start + width)`, column by column.
pub(crate) struct Band {
    pub start: usize,
    pub n_ref: usize,
    pub data: Vec<f32>,
}

impl Band {
    /// Column `c` (a global query index inside the band).
    #[inline]
    pub fn col(&self, c: usize) -> &[f32] {
        let k = c - self.start;
        &self.data[k * self.n_ref..(k + 1) * self.n_ref]
    }

    pub fn columns_mut(&mut self) -> std::slice::ChunksExactMut<'_, f32> {
        self.data.chunks_exact_mut(self.n_ref)
    }
}

/// Query columns per block: enough blocks to keep every worker busy, small
/// enough that a band (`N_ref × (block + halo)` floats) stays modest.
pub(crate) fn block_size(n_q: usize) -> usize {
    let workers = rayon::current_num_threads().max(1);
    (n_q / (8 * workers)).clamp(16, 256)
}

/// Runs `per_block` over blocks of query columns in parallel.
///
/// `out` is the output, query-major (`out[c·N_ref + i]`). Each call gets the
/// queries of its block, a band of `D` covering `[q0 − before, q1 + after)`
/// (clipped to the traversal; `None` when `need(q0..q1)` says that no query of the
/// block is scored), owned so that it can be transformed in place, and the
/// block's output columns. Results come back in block order.
pub(crate) fn for_each_block<R, F>(
    src: &dyn DifferenceSource,
    before: usize,
    after: usize,
    out: &mut [f32],
    need: impl Fn(Range<usize>) -> bool + Sync,
    progress: Option<&Progress>,
    per_block: F,
) -> Vec<R>
where
    R: Send,
    F: Fn(Range<usize>, Option<Band>, &mut [f32]) -> R + Sync,
{
    let (n_ref, n_q) = (src.n_reference(), src.n_query());
    let block = block_size(n_q);
    if let Some(p) = progress {
        p.begin(n_q);
    }
    out.par_chunks_mut(block * n_ref)
        .enumerate()
        .map(|(b, out_cols)| {
            let q0 = b * block;
            let q1 = (q0 + block).min(n_q);
            let band = need(q0..q1).then(|| {
                let start = q0.saturating_sub(before);
                let end = (q1 + after).min(n_q);
                let mut data = vec![0f32; (end - start) * n_ref];
                src.fill_columns(start..end, &mut data);
                Band { start, n_ref, data }
            });
            let r = per_block(q0..q1, band, out_cols);
            if let Some(p) = progress {
                p.add(q1 - q0);
            }
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn sad_kernel_matches_plain_sum() {
        let a: Vec<u8> = (0..300u32).map(|i| (i * 37 % 256) as u8).collect();
        let b: Vec<u8> = (0..300u32).map(|i| (i * 91 % 256) as u8).collect();
        let plain: u32 = a.iter().zip(&b).map(|(x, y)| x.abs_diff(*y) as u32).sum();
        assert_eq!(sad_u8(&a, &b), plain);
        assert_eq!(sad_u8(&[255; 256], &[0; 256]), 255 * 256);
    }

    #[test]
    fn sad_f32_kernel_matches_plain_sum_up_to_rounding() {
        for n in [0usize, 5, 16, 300, 2048] {
            let a: Vec<f32> = (0..n)
                .map(|i| ((i * 37 % 101) as f32 / 101.0).sqrt())
                .collect();
            let b: Vec<f32> = (0..n)
                .map(|i| ((i * 91 % 67) as f32 / 67.0) - 0.3)
                .collect();
            let plain: f64 = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (*x as f64 - *y as f64).abs())
                .sum();
            let fast = sad_f32(&a, &b) as f64;
            assert!(
                (fast - plain).abs() <= 1e-6 * plain.max(1.0),
                "n {n}: {fast} vs {plain}"
            );
        }
    }

    #[test]
    fn sad_f32_source_reads_strided_views_in_logical_order() {
        // Column-major (transposed) views: the source must copy rows in their
        // logical order, not the memory order.
        let r = Array2::from_shape_fn((7, 40), |(j, i)| (i * 7 + j) as f32 * 0.01 + 0.5);
        let q = Array2::from_shape_fn((7, 23), |(j, i)| (i * 3 + j * 5) as f32 * 0.02);
        let (r, q) = (r.t(), q.t());
        assert!(!r.is_standard_layout() && !q.is_standard_layout());
        let src = descriptor_source(Difference::Sad, r, q);
        let mut out = vec![0.0; 40 * 23];
        src.fill_columns(0..23, &mut out);
        for c in 0..23 {
            for i in 0..40 {
                let plain: f32 = r
                    .row(i)
                    .iter()
                    .zip(q.row(c))
                    .map(|(a, b)| (a - b).abs())
                    .sum::<f32>()
                    / 40.0;
                let got = out[c * 40 + i];
                assert!(
                    (got - plain).abs() <= 1e-5 * plain.max(1.0),
                    "({i}, {c}): {got} vs {plain}"
                );
            }
        }
    }

    #[test]
    fn sad_divides_by_the_number_of_reference_frames() {
        let r = array![[0.0f32, 10.0], [1.0, 1.0], [5.0, 5.0]];
        let q = array![[2.0f32, 2.0]];
        let src = descriptor_source(Difference::Sad, r.view(), q.view());
        let mut out = vec![0.0; 3];
        src.fill_columns(0..1, &mut out);
        assert_eq!(out, vec![10.0 / 3.0, 2.0 / 3.0, 6.0 / 3.0]);
        // Non-integer values take the f32 path with the same formula.
        let q = array![[2.5f32, 2.0]];
        let src = descriptor_source(Difference::Sad, r.view(), q.view());
        src.fill_columns(0..1, &mut out);
        assert_eq!(out, vec![10.5 / 3.0, 2.5 / 3.0, 5.5 / 3.0]);
    }

    #[test]
    fn cosine_and_l2_distances() {
        let r = array![[1.0f32, 0.0], [0.0, 2.0], [0.0, 0.0]];
        let q = array![[3.0f32, 0.0], [0.0, 0.0]];
        let mut out = vec![0.0; 6];
        // Exact although the products go through a run-time-dispatched sgemm
        // kernel: every product and sum of these small integers is exact in
        // f32 on any kernel. The L2 values (up to √13) keep a 1e-5 tolerance,
        // ~40 ulps at that magnitude, for the square root.
        descriptor_source(Difference::Cosine, r.view(), q.view()).fill_columns(0..2, &mut out);
        assert_eq!(out, vec![0.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        descriptor_source(Difference::L2, r.view(), q.view()).fill_columns(0..2, &mut out);
        let want = [2.0, 13f32.sqrt(), 3.0, 1.0, 2.0, 0.0];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{out:?}");
        }
    }

    #[test]
    fn similarity_matrix_becomes_max_minus_s() {
        let s = array![[0.5f32, 0.9], [0.1, 0.2]];
        let p = Precomputed::similarity(s.view());
        let mut out = vec![0.0; 4];
        p.fill_columns(0..2, &mut out);
        let want = [0.4, 0.8, 0.0, 0.7];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-6);
        }
    }
}
