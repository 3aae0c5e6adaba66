//! Column activities: how many of each minicolumn's connections land on set
//! bits of each frame, computed for blocks of frames at once, and the choice
//! of the active columns from them. The AVX2 kernels are in [`crate::simd`].

use super::hashing::Codes;
use super::params::McnTies;
use crate::simd::{self, GROUP, LANES};
use rayon::prelude::*;

/// Activities (matching connections) of the columns of `ff` on the frames of
/// `tables.len()` blocks: writes `out[c·lanes + g·LANES + j]` (`lanes =
/// tables.len()·LANES`) for frame `j` of block `g`. Byte-lane version:
/// `table[b·LANES + j]` is bit `b` of the block's frame `j`, as 0 or 1.
#[inline(always)]
fn block_activity_bytes(ff: &[u16], n_con: usize, tables: &[Vec<u8>], out: &mut [u16]) {
    let lanes = tables.len() * LANES;
    for (col, o) in ff.chunks_exact(n_con).zip(out.chunks_exact_mut(lanes)) {
        for (table, o) in tables.iter().zip(o.chunks_exact_mut(LANES)) {
            let lane = |b: u16| -> &[u8; LANES] {
                table[b as usize * LANES..(b as usize + 1) * LANES]
                    .try_into()
                    .expect("LANES entries")
            };
            let mut acc = [0u16; LANES];
            for &b in col {
                let t = lane(b);
                for j in 0..LANES {
                    acc[j] += t[j] as u16;
                }
            }
            o.copy_from_slice(&acc);
        }
    }
}

/// Frames by bit, one table per block of [`LANES`] frames, for
/// [`block_activity`].
pub(super) enum Tables {
    /// Bit masks (AVX2 CPUs).
    Masks(Vec<Vec<u32>>),
    /// 256-frame bit masks for the bit-sliced counters (AVX2 CPUs, at most
    /// 255 connections): `wide[b]` bit `j` is bit `b` of frame `j` of the
    /// group of [`GROUP`] frames.
    Wide(Vec<[u64; 4]>),
    /// Byte lanes.
    Bytes(Vec<Vec<u8>>),
}

impl Tables {
    /// Bit masks where the CPU has AVX2, byte lanes otherwise.
    pub(super) fn new(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
        if simd::has_avx2() {
            return Self::masks(codes, frames);
        }
        Self::bytes(codes, frames)
    }

    /// The frames of each block as bit masks.
    pub(super) fn masks(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
        let end = frames.end;
        Tables::Masks(
            frames
                .step_by(LANES)
                .map(|t0| {
                    let mut masks = vec![0u32; codes.bits];
                    for (j, t) in (t0..(t0 + LANES).min(end)).enumerate() {
                        for b in codes.ones(t) {
                            masks[b as usize] |= 1 << j;
                        }
                    }
                    masks
                })
                .collect(),
        )
    }

    /// The frames of each block as byte lanes.
    pub(super) fn bytes(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
        let end = frames.end;
        Tables::Bytes(
            frames
                .step_by(LANES)
                .map(|t0| {
                    let mut table = vec![0u8; codes.bits * LANES];
                    for (j, t) in (t0..(t0 + LANES).min(end)).enumerate() {
                        for b in codes.ones(t) {
                            table[b as usize * LANES + j] = 1;
                        }
                    }
                    table
                })
                .collect(),
        )
    }

    /// Whether the bit-sliced kernel runs here: an AVX2 CPU and at most 255
    /// connections per column.
    pub(super) fn sliced_ok(n_con: usize) -> bool {
        simd::has_avx2() && n_con <= u8::MAX as usize
    }

    /// The frames of up to [`GROUP`] frames as 256-bit masks.
    pub(super) fn wide(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
        let mut wide = vec![[0u64; 4]; codes.bits];
        for (j, t) in frames.take(GROUP).enumerate() {
            for b in codes.ones(t) {
                wide[b as usize][j / 64] |= 1 << (j % 64);
            }
        }
        Tables::Wide(wide)
    }

    fn blocks(&self) -> usize {
        match self {
            Tables::Masks(m) => m.len(),
            Tables::Wide(_) => GROUP / LANES,
            Tables::Bytes(t) => t.len(),
        }
    }
}

/// Activities on the blocks of `tables`: the AVX2 bit-lane kernels where the
/// CPU has AVX2 (the only CPUs masks are built for: [`Tables::new`],
/// [`Tables::sliced_ok`]), the byte-lane one otherwise (the counts are
/// integers: the same either way).
pub(super) fn block_activity(ff: &[u16], n_con: usize, tables: &Tables, out: &mut [u16]) {
    match tables {
        Tables::Masks(m) => simd::block_activity_masks(ff, n_con, m, out),
        Tables::Wide(w) => simd::group_activity_sliced(ff, n_con, w, out),
        Tables::Bytes(t) => block_activity_bytes(ff, n_con, t, out),
    }
}

/// Column chunks for the parallel passes: at least 512 columns, about four per
/// thread.
fn chunk_columns(columns: usize) -> usize {
    columns
        .div_ceil(4 * rayon::current_num_threads().max(1))
        .max(512)
}

/// Column activities on the frames of one or more blocks of [`LANES`]:
/// `act[c·lanes + j]` is column `c`'s activity on frame `j` of the range
/// (`lanes` a multiple of LANES; lanes past the range's end are 0).
pub(super) struct Block {
    pub(super) act: Vec<u16>,
    pub(super) lanes: usize,
}

/// Activities of all columns of `ff` on frames `frames` of `codes` (one or
/// more blocks of [`LANES`]), in one pass over the columns, in parallel.
pub(super) fn activities(
    ff: &[u16],
    n_con: usize,
    codes: &Codes,
    frames: std::ops::Range<usize>,
) -> Block {
    activities_with(ff, n_con, &Tables::new(codes, frames))
}

/// [`activities`] on given tables.
pub(super) fn activities_with(ff: &[u16], n_con: usize, tables: &Tables) -> Block {
    let columns = ff.len() / n_con;
    let lanes = tables.blocks() * LANES;
    let mut act = vec![0u16; columns * lanes];
    let chunk = chunk_columns(columns);
    act.par_chunks_mut(chunk * lanes)
        .zip(ff.par_chunks(chunk * n_con))
        .for_each(|(o, f)| block_activity(f, n_con, tables, o));
    Block { act, lanes }
}

impl Block {
    /// Per frame `j`, `(activity, column)` of the columns that can be among the
    /// `k` most active of those with activity ≥ `min[j]`: every such column is
    /// there (in no particular order), with others below the k-th activity
    /// ([`choose`] picks exactly). One pass, in parallel over column chunks: each chunk
    /// keeps the columns at or above a floor per frame, which starts at
    /// `min[j]` and, whenever 2k are kept, rises to the k-th highest activity
    /// kept (never above the k-th highest of all columns).
    pub(super) fn candidates(&self, min: &[u32], k: usize) -> Vec<Vec<(u16, u32)>> {
        let lanes = self.lanes;
        assert_eq!(min.len(), lanes, "one floor per lane");
        let k = k.max(1);
        let columns = self.act.len() / lanes;
        let chunk = chunk_columns(columns);
        let found: Vec<Vec<Vec<(u16, u32)>>> = self
            .act
            .par_chunks(chunk * lanes)
            .enumerate()
            .map(|(ci, a)| {
                let mut floor = min.to_vec();
                let mut kept: Vec<Vec<(u16, u32)>> = vec![Vec::new(); lanes];
                for (c, a) in a.chunks_exact(lanes).enumerate() {
                    for (g, (a, floor)) in a
                        .chunks_exact(LANES)
                        .zip(floor.chunks_exact_mut(LANES))
                        .enumerate()
                    {
                        let mut hit = false;
                        for j in 0..LANES {
                            hit |= a[j] as u32 >= floor[j];
                        }
                        if !hit {
                            continue;
                        }
                        for j in 0..LANES {
                            if (a[j] as u32) < floor[j] {
                                continue;
                            }
                            let list = &mut kept[g * LANES + j];
                            list.push((a[j], (ci * chunk + c) as u32));
                            if list.len() >= 2 * k {
                                let (_, kth, _) =
                                    list.select_nth_unstable_by(k - 1, |x, y| y.0.cmp(&x.0));
                                floor[j] = kth.0 as u32;
                                let f = floor[j];
                                list.retain(|x| x.0 as u32 >= f);
                            }
                        }
                    }
                }
                kept
            })
            .collect();
        let mut per = vec![Vec::new(); lanes];
        for chunk in found {
            for (j, list) in chunk.into_iter().enumerate() {
                per[j].extend(list);
            }
        }
        per
    }
}

/// The smallest activity `a` with `a / n_con > threshold`, `n_con + 1` if none.
pub(super) fn min_activity(n_con: usize, threshold: f64) -> u32 {
    (0..=n_con)
        .find(|&a| a as f64 / n_con as f64 > threshold)
        .unwrap_or(n_con + 1) as u32
}

/// Activity of one column on one frame's bit set (the tests' reference).
#[cfg(test)]
pub(super) fn column_activity(ff: &[u16], row: &[u64]) -> u16 {
    ff.iter()
        .map(|&b| ((row[b as usize / 64] >> (b % 64)) & 1) as u16)
        .sum()
}

/// The active columns among `candidates` `(activity, column)` (each column
/// once; every column that can be chosen must be there): the `k` highest
/// activities (ties as `ties`), ordered by increasing activity, then
/// increasing index.
pub(super) fn choose(mut c: Vec<(u16, u32)>, k: usize, ties: McnTies) -> Vec<u32> {
    if c.len() > k {
        // Decreasing activity, ties by increasing index.
        c.sort_unstable_by(|x, y| y.0.cmp(&x.0).then(x.1.cmp(&y.1)));
        let v = c[k - 1].0;
        let above = c.iter().take_while(|x| x.0 > v).count();
        let tied_end = above + c[above..].iter().take_while(|x| x.0 == v).count();
        match ties {
            McnTies::Include => c.truncate(tied_end),
            McnTies::Truncate => {
                // Keep the highest indices among the tied.
                c.drain(above..tied_end - (k - above));
                c.truncate(k);
            }
        }
    }
    c.sort_unstable();
    c.into_iter().map(|(_, col)| col).collect()
}
