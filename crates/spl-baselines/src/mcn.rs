//! MCN: the minicolumn network of Neubert, Schubert & Protzel, "A Neurologically
//! Inspired Sequence Processing Model for Mobile Robot Place Recognition",
//! RA-L 2019 (building on Neubert, Ahmad & Protzel, KI 2018), on the shared
//! descriptors.
//!
//! # What it computes
//!
//! 1. **sLSBH** (sparsified locality-sensitive binary hashing, [`slsbh`]): each
//!    descriptor `x` is projected, `y = P·x` with `P` a `[m × dim]` random
//!    matrix whose rows have unit length ([`McnProjection`]: by default seeded
//!    Hadamard rotations, or a dense Gaussian matrix), and encoded as `2m`
//!    bits: bit `i` of
//!    the first half is set for the `n = round(s·m)` largest `y_i`, bit `i` of
//!    the second half for the `n` smallest (ties in `y` go to the lower `i`).
//! 2. **Learning** on the reference traversal, one frame after another. The
//!    network starts empty. A minicolumn has `connections_per_column` feed-forward
//!    connections to input bits and `cells_per_column` cells; its activity on a
//!    code is the fraction of its connections that land on set bits. Per frame:
//!    the active columns are the up to `max_active_columns` most active ones whose
//!    activity exceeds `min_column_activity`; when fewer than
//!    `columns_per_pattern` qualify, new columns are created until there are that
//!    many, each connected to `connections_per_column` bits drawn (with
//!    replacement) from the frame's set bits. In each active column the cells
//!    predicted by the previous frame become winner cells and predict their
//!    successors; a column without a predicted cell *bursts*: every cell predicts,
//!    and one winner cell is chosen among the cells with the fewest outgoing
//!    connections (cells that won in the previous frame count `cells_per_column`
//!    more; ties drawn at random). Then every previous winner cell learns a
//!    connection to every current winner cell of another column, unless a cell
//!    of its column already predicts that cell (then only with probability
//!    `prob_additional_connection`), and the cells of bursting columns predict
//!    again with what was just learned.
//! 3. **Inference** on the query with learning off, starting from no
//!    predictions: the active columns are the `max_active_columns` most active
//!    (no threshold, no new columns); predicted cells win as above; a bursting
//!    column's winners are all its cells that have outgoing connections (one
//!    random cell if none has).
//! 4. **Similarity** of reference `i` and query `j`: the Jaccard index of their
//!    sets of winner cells, `|W_i ∩ W_j| / |W_i ∪ W_j|` ∈ [0, 1].
//!
//! Output: `scores` `[reference × query]`, higher = better, every query scored;
//! matches are the best reference per query with that similarity as
//! confidence (ties to the lowest reference).
//!
//! # Sources, and where they differ
//!
//! The authors' MATLAB release (`getLSBH.m`, the MCN class and demo) is not in
//! the stored index this crate was written from; what it does is known here
//! through two Python ports, which disagree in places:
//!
//! - `cappizzino/MCN-in-Python` (snapshot `bbf4712`), the KI 2018 model: its
//!   `sLSBH.py` gives the code layout followed here (largest half first, then
//!   smallest; as `get_lsbh` in the same author's `neoslam_ws`), and the
//!   fixture checks the codes against it bit for bit. Its network
//!   (`miniColumn.py`) has no inference mode, no `max_active_columns` and an
//!   absolute activity threshold: it is the earlier model, not the one of the
//!   RA-L paper, and is not followed.
//! - `Rick0514/VPR_SMCN` (`main/MCN.py`, a re-implementation of the RA-L model
//!   that its author checked against the MATLAB code, `main/check_MCN.py`): the
//!   network, learning and inference above, and the Jaccard similarity
//!   (`getSim`), are this port's. The fixture checks the winner cells and the
//!   similarity matrix against it exactly. Where it departs from what the
//!   MATLAB evidently does, this module follows the MATLAB:
//!   - its `resetPredP` sets `prevP`, which the next `compute` overwrites with
//!     `P` at once, so the query starts with the last reference frame's
//!     predictions; here the query starts with none (the reset's intent);
//!   - it keeps exactly `k` columns, ties at the k-th activity decided by
//!     numpy's unstable `argsort`; the MATLAB (its comments survive in a later
//!     version of cappizzino's port: "take the k most active columns plus
//!     columns with same activity like kth-best column") keeps every column
//!     tied with the k-th. That is the default here ([`McnTies::Include`]);
//!     [`McnTies::Truncate`] keeps exactly `k`, ties to the higher column index,
//!     which is the port under a stable sort (the fixture's setting).
//!   - its projection matrix is uniform `rand`, not centred; here it is a
//!     random rotation or a Gaussian matrix with unit rows, as
//!     locality-sensitive hashing needs. The rotation (`H·S₃·H·S₂·H·S₁`, fast
//!     Walsh–Hadamard transforms with random signs) is the default for speed:
//!     its projections are as random for hashing as Gaussian ones (the
//!     pseudo-random rotation of Andoni et al., NeurIPS 2015) and its codes
//!     score alike (see [`McnParams::random_projection`]).
//!
//! Active columns are processed in order of increasing activity (ties by
//! increasing index), new columns last, as in the port; the order decides the
//! random draws and which of two connections is learned first.
//!
//! Randomness: the projection (unless given, [`Mcn::with_projection`]) and the
//! network (connections, tie draws, additional connections) come from
//! SplitMix64 streams derived from `seed` ([`McnRng`], documented so that a
//! fixture can replay them), so a run is reproducible bit for bit.
//!
//! Cost: the Gaussian projection is one `f32` matrix product (`2·N·dim·m`
//! flops per traversal); the Hadamard one ([`McnProjection::Hadamard`]) three
//! fast transforms per frame. The network's column activities dominate: every
//! frame is compared with every column (`N_columns · connections_per_column`
//! look-ups per frame), with up to `columns_per_pattern` new columns per
//! reference frame. They are computed for blocks of frames at once, in
//! parallel over columns: on AVX2 CPUs (and at most 255 connections) 256
//! frames a block in bit-sliced counters, each connection adding a 256-frame
//! mask; otherwise 32 frames a block. A column made within a learning block is
//! scored on the whole block when it is made. A single pass per block then
//! keeps, per frame, only the columns that can be among the most active. The cell logic is sequential
//! and cheap once the learned `(column, target)` pairs are kept per column.

use crate::difference::Progress;
use crate::validate;
use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, Axis, ShapeBuilder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{Error, MatchOutput, Matcher, Result, ScoreMatrix};
use std::collections::HashSet;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::Arc;

/// How the `max_active_columns` most active columns are chosen when several tie
/// at the k-th activity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum McnTies {
    /// Keep every column tied with the k-th (the authors' MATLAB, default).
    Include,
    /// Keep exactly k; among equal activities the higher column index wins
    /// (`Rick0514/VPR_SMCN` with a stable sort).
    Truncate,
}

/// The random projection of the sLSBH codes when none is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum McnProjection {
    /// A dense `[m × dim]` Gaussian matrix with unit rows ([`gaussian_projection`]):
    /// the authors' kind of projection, `2·N·dim·m` flops per traversal.
    Gaussian,
    /// Seeded random rotations `H·S₃·H·S₂·H·S₁` by fast Walsh–Hadamard
    /// transforms ([`hadamard_project`]): unit, mutually orthogonal projections
    /// in `O(N·m·log dim)`, the pseudo-random rotation of Andoni et al.'s
    /// cross-polytope LSH (NeurIPS 2015).
    Hadamard,
}

/// MCN's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct McnParams {
    pub(crate) projection_dim: usize,
    pub(crate) sparsity: f64,
    pub(crate) cells_per_column: usize,
    pub(crate) connections_per_column: usize,
    pub(crate) min_column_activity: f64,
    pub(crate) columns_per_pattern: usize,
    pub(crate) max_active_columns: usize,
    pub(crate) prob_additional_connection: f64,
    pub(crate) ties: McnTies,
    pub(crate) random_projection: McnProjection,
    pub(crate) seed: u64,
}

impl Default for McnParams {
    fn default() -> Self {
        McnParams {
            projection_dim: 4096,
            sparsity: 0.25,
            cells_per_column: 32,
            connections_per_column: 200,
            min_column_activity: 0.75,
            columns_per_pattern: 50,
            max_active_columns: 100,
            prob_additional_connection: 0.05,
            ties: McnTies::Include,
            random_projection: McnProjection::Hadamard,
            seed: 0,
        }
    }
}

impl McnParams {
    /// The defaults below.
    pub fn new() -> Self {
        Self::default()
    }

    /// Projections `m` (≥ 1); the code has `2m` bits. Default 4,096 (8,192
    /// bits): `runMCN` of `Rick0514/VPR_SMCN` (`new_dims = 8192` bits, a
    /// projection of `8192 // 2`).
    pub fn projection_dim(mut self, m: usize) -> Self {
        self.projection_dim = m;
        self
    }

    /// Fraction `s` of each half of the code that is set, `n = round(s·m)`
    /// (0 < s ≤ 1, n ≥ 1). Default 0.25: `getLSBH(·, P, 0.25)` in both
    /// `Rick0514/VPR_SMCN` and cappizzino's `neoslam_ws` (the MCN-in-Python demo
    /// passes `s = 2` percent for its 1,024-bit AlexNet codes).
    pub fn sparsity(mut self, s: f64) -> Self {
        self.sparsity = s;
        self
    }

    /// Cells per minicolumn (≥ 1). Default 32 (`nCellPerCol = 32` in both ports).
    pub fn cells_per_column(mut self, n: usize) -> Self {
        self.cells_per_column = n;
        self
    }

    /// Feed-forward connections per minicolumn (1…65,535). Default 200
    /// (`nConPerCol = 200`, `Rick0514/VPR_SMCN`).
    pub fn connections_per_column(mut self, n: usize) -> Self {
        self.connections_per_column = n;
        self
    }

    /// Activity (fraction of connections on set bits) a column must exceed to be
    /// active while learning, in [0, 1]. Default 0.75 (`minColActivity = 0.75`
    /// in `Rick0514/VPR_SMCN`'s `main/check_MCN.py`; its
    /// `experiments/cp3_4/ex_3_4.py` notes 0.65 as the paper's value for
    /// NetVLAD and 0.75 for AlexNet).
    pub fn min_column_activity(mut self, a: f64) -> Self {
        self.min_column_activity = a;
        self
    }

    /// Columns active per reference frame at least, `k_min` (≥ 1): fewer
    /// qualifying columns are topped up with new ones. Default 50
    /// (`nColPerPattern = 50`, `Rick0514/VPR_SMCN`).
    pub fn columns_per_pattern(mut self, n: usize) -> Self {
        self.columns_per_pattern = n;
        self
    }

    /// Most active columns kept per frame, `k_max` (≥ 1). Default 100
    /// (`kActiveCol = 100`, `Rick0514/VPR_SMCN`; `kActiveColumn = 100`, "maximum
    /// number of active minicolumns k_max", in cappizzino's ports).
    pub fn max_active_columns(mut self, k: usize) -> Self {
        self.max_active_columns = k;
        self
    }

    /// Probability of learning a connection to a cell that another cell of the
    /// same column already predicts, in [0, 1]. Default 0.05 (`probAddCon =
    /// 0.05`, `probAdditionalCon = 0.05` in both ports).
    pub fn prob_additional_connection(mut self, p: f64) -> Self {
        self.prob_additional_connection = p;
        self
    }

    /// Ties at the k-th activity. Default [`McnTies::Include`] (the MATLAB).
    pub fn ties(mut self, t: McnTies) -> Self {
        self.ties = t;
        self
    }

    /// The projection used when none is given ([`Mcn::with_projection`]).
    /// Default [`McnProjection::Hadamard`]: on Gardens Point (the offline
    /// default descriptors) its AUC@2 is within 2.2 points of the Gaussian
    /// one's on all three pairs (91.8 / 40.3 / 69.7 against 90.7 / 38.1 /
    /// 70.4, D-R→D-L / D-L→N-R / D-R→N-R), at a twentieth of the projection's
    /// cost (BENCHMARKS.md).
    pub fn random_projection(mut self, kind: McnProjection) -> Self {
        self.random_projection = kind;
        self
    }

    /// Seed of the projection and of the network's random draws. Default 0.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Mcn> {
        let positive = |name: &str, v: usize| {
            if v == 0 {
                Err(validate::param(name, v, "must be at least 1"))
            } else {
                Ok(())
            }
        };
        positive("projection_dim", self.projection_dim)?;
        positive("cells_per_column", self.cells_per_column)?;
        positive("connections_per_column", self.connections_per_column)?;
        positive("columns_per_pattern", self.columns_per_pattern)?;
        positive("max_active_columns", self.max_active_columns)?;
        if self.connections_per_column > u16::MAX as usize {
            return Err(validate::param(
                "connections_per_column",
                self.connections_per_column,
                "must be at most 65535",
            ));
        }
        if self.projection_dim > MAX_BITS / 2 {
            return Err(validate::param(
                "projection_dim",
                self.projection_dim,
                format!(
                    "must be at most {} (codes of at most {MAX_BITS} bits)",
                    MAX_BITS / 2
                ),
            ));
        }
        validate::finite("sparsity", self.sparsity)?;
        if !(self.sparsity > 0.0 && self.sparsity <= 1.0) {
            return Err(validate::param(
                "sparsity",
                self.sparsity,
                "must be in (0, 1]",
            ));
        }
        if set_bits(self.projection_dim, self.sparsity) == 0 {
            return Err(validate::param(
                "sparsity",
                self.sparsity,
                format!(
                    "sets round({} · {}) = 0 bits per half; raise it or projection_dim",
                    self.sparsity, self.projection_dim
                ),
            ));
        }
        if set_bits(self.projection_dim, self.sparsity) == self.projection_dim {
            return Err(validate::param(
                "sparsity",
                self.sparsity,
                format!(
                    "sets round({} · {}) = every one of the {} bits of each half, so every \
                     code is the same and no frame can be told from another; it must set \
                     fewer (sLSBH codes are sparse: 0.25 by default)",
                    self.sparsity, self.projection_dim, self.projection_dim
                ),
            ));
        }
        if self.columns_per_pattern > self.max_active_columns {
            return Err(validate::param(
                "columns_per_pattern",
                self.columns_per_pattern,
                format!(
                    "is larger than max_active_columns = {}: a reference frame would get more \
                     new columns than may be active in a frame (k_min ≤ k_max)",
                    self.max_active_columns
                ),
            ));
        }
        self.check_memory(1, 1)?;
        for (name, v) in [
            ("min_column_activity", self.min_column_activity),
            (
                "prob_additional_connection",
                self.prob_additional_connection,
            ),
        ] {
            validate::finite(name, v)?;
            if !(0.0..=1.0).contains(&v) {
                return Err(validate::param(name, v, "must be in [0, 1]"));
            }
        }
        Ok(Mcn {
            params: self.clone(),
            projection: None,
            progress: None,
        })
    }
}

/// The most memory (bytes) the network may need, by [`McnParams::check_memory`]'s
/// estimate, before MCN refuses to run: 8 GiB.
pub const MAX_NETWORK_BYTES: f64 = 8.0 * (1u64 << 30) as f64;

/// Bytes per cell in the estimate: its list of outgoing connections (24), its
/// two prediction flags (2) and its slot in the Jaccard index (4).
const CELL_BYTES: f64 = 30.0;

/// Bytes per minicolumn besides its cells and connections: its set of
/// predicted targets and bookkeeping.
const COLUMN_BYTES: f64 = 64.0;

impl McnParams {
    /// Refuses parameters whose network could need more than
    /// [`MAX_NETWORK_BYTES`] on traversals of `n_reference` and `n_query`
    /// frames, or more cells than 32-bit cell indices can number; the error
    /// names the parameter that weighs most, with the estimate.
    ///
    /// The estimate is the worst case the parameters allow: up to
    /// `columns_per_pattern` new columns per reference frame, each with
    /// `connections_per_column` 2-byte inputs and `cells_per_column` cells, and
    /// per frame the winner cells (4 bytes each) of up to `max_active_columns`
    /// active columns, every cell of a column winning when it bursts at
    /// inference. [`McnParams::check`] applies it to one frame of each;
    /// matching, to the traversals' lengths before any work.
    pub fn check_memory(&self, n_reference: usize, n_query: usize) -> Result<()> {
        let columns = n_reference as f64 * self.columns_per_pattern as f64;
        let cells = columns * self.cells_per_column as f64;
        let column_bytes = columns * (2.0 * self.connections_per_column as f64 + COLUMN_BYTES);
        let cell_bytes = cells * CELL_BYTES;
        let active = columns.min(self.max_active_columns as f64);
        let winner_bytes =
            (n_reference + n_query) as f64 * active * self.cells_per_column as f64 * 4.0;
        let total = column_bytes + cell_bytes + winner_bytes;
        let gib = |b: f64| b / (1u64 << 30) as f64;
        let (name, value) = if winner_bytes >= column_bytes.max(cell_bytes) {
            ("max_active_columns", self.max_active_columns)
        } else if cell_bytes >= column_bytes {
            ("cells_per_column", self.cells_per_column)
        } else {
            ("columns_per_pattern", self.columns_per_pattern)
        };
        let setting = format!(
            "with columns_per_pattern = {}, cells_per_column = {}, connections_per_column = {} \
             and max_active_columns = {}, on {n_reference} reference and {n_query} query \
             frame(s)",
            self.columns_per_pattern,
            self.cells_per_column,
            self.connections_per_column,
            self.max_active_columns
        );
        if cells > u32::MAX as f64 {
            return Err(validate::param(
                name,
                value,
                format!(
                    "{setting} the network could have {cells:.0} cells, more than the {} that \
                     its 32-bit cell indices can number",
                    u32::MAX
                ),
            ));
        }
        if total > MAX_NETWORK_BYTES {
            return Err(validate::param(
                name,
                value,
                format!(
                    "{setting} the network could need {:.1} GiB ({:.1} GiB of columns, {:.1} GiB \
                     of cells, {:.1} GiB of winner cells), more than the {:.0} GiB this \
                     implementation allows",
                    gib(total),
                    gib(column_bytes),
                    gib(cell_bytes),
                    gib(winner_bytes),
                    gib(MAX_NETWORK_BYTES)
                ),
            ));
        }
        Ok(())
    }
}

/// Most bits per code: connections store bit indices as `u16`.
pub const MAX_BITS: usize = 1 << 16;

/// `n = round(s·m)`, clamped to `m`.
fn set_bits(m: usize, s: f64) -> usize {
    ((m as f64 * s).round() as usize).min(m)
}

/// SplitMix64 (Steele, Lea & Flood 2014): `state += 0x9E3779B97F4A7C15`, then
/// the output mix. The projection uses output `k` (counted from 1) of the
/// stream seeded with `seed` for the `k`-th uniform; the network uses the
/// stream seeded with `seed ^ NETWORK_STREAM`. `below(n)` is
/// `(x · n) >> 64`; `unit()` is `(x >> 11) · 2⁻⁵³`.
#[derive(Debug, Clone)]
pub struct McnRng {
    state: u64,
}

/// The network stream's seed offset (`"mcn_netw"` in ASCII).
pub const NETWORK_STREAM: u64 = 0x6D63_6E5F_6E65_7477;

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

fn splitmix_mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl McnRng {
    /// The stream seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        McnRng { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        splitmix_mix(self.state)
    }

    /// Uniform in `0..n` (`n ≥ 1`).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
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
    bits: usize,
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

    fn row(&self, t: usize) -> &[u64] {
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

/// In-place fast Walsh–Hadamard transform of `x` (length a power of two),
/// unnormalised; 8-wide where the CPU has AVX2 (the same sums either way).
#[allow(unsafe_code)]
fn fwht(x: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { fwht_avx2(x) };
    }
    fwht_body(x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fwht_avx2(x: &mut [f32]) {
    fwht_body(x)
}

#[inline(always)]
fn fwht_body(x: &mut [f32]) {
    let n = x.len();
    let mut h = 1;
    while h < n {
        for block in x.chunks_exact_mut(2 * h) {
            let (a, b) = block.split_at_mut(h);
            for (a, b) in a.iter_mut().zip(b.iter_mut()) {
                let (u, v) = (*a, *b);
                *a = u + v;
                *b = u - v;
            }
        }
        h *= 2;
    }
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
                fwht(&mut buf);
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

/// Validated MCN matcher.
#[derive(Debug, Clone)]
pub struct Mcn {
    params: McnParams,
    projection: Option<Arc<Array2<f32>>>,
    progress: Option<Progress>,
}

/// The network's outputs for both traversals.
#[derive(Debug, Clone)]
pub struct McnRun {
    /// Winner cells (`column · cells_per_column + cell`) of each reference frame,
    /// in the order they won.
    pub reference_winners: Vec<Vec<u32>>,
    /// Winner cells of each query frame.
    pub query_winners: Vec<Vec<u32>>,
    /// Minicolumns created while learning.
    pub columns: usize,
    /// `[reference × query]` Jaccard similarities of the winner sets.
    pub similarity: Array2<f32>,
}

/// Frames per block of the activity kernel.
const LANES: usize = 32;

/// The network while it runs.
struct Network<'p> {
    p: &'p McnParams,
    /// `columns × connections_per_column` input bits.
    ff: Vec<u16>,
    columns: usize,
    /// Outgoing prediction connections of each cell.
    conn: Vec<Vec<u32>>,
    /// Per column, the target cells some cell of the column predicts (one small
    /// set per column keeps the look-ups of a frame in a few cache lines; one
    /// table of all pairs missed the cache on nearly every look-up).
    col_targets: Vec<HashSet<u32, BuildHasherDefault<MixHasher>>>,
    pred: Vec<bool>,
    pred_set: Vec<u32>,
    prev_pred: Vec<bool>,
    prev_pred_set: Vec<u32>,
    winners: Vec<u32>,
    prev_winners: Vec<u32>,
    bursted: Vec<u32>,
    rng: McnRng,
}

impl<'p> Network<'p> {
    fn new(p: &'p McnParams) -> Self {
        Network {
            p,
            ff: Vec::new(),
            columns: 0,
            conn: Vec::new(),
            col_targets: Vec::new(),
            pred: Vec::new(),
            pred_set: Vec::new(),
            prev_pred: Vec::new(),
            prev_pred_set: Vec::new(),
            winners: Vec::new(),
            prev_winners: Vec::new(),
            bursted: Vec::new(),
            rng: McnRng::new(p.seed ^ NETWORK_STREAM),
        }
    }

    fn begin_frame(&mut self) {
        std::mem::swap(&mut self.prev_winners, &mut self.winners);
        self.winners.clear();
        std::mem::swap(&mut self.prev_pred, &mut self.pred);
        std::mem::swap(&mut self.prev_pred_set, &mut self.pred_set);
        for &c in &self.pred_set {
            self.pred[c as usize] = false;
        }
        self.pred_set.clear();
        self.bursted.clear();
    }

    /// Forgets all predictions and winners (before the query).
    fn reset_state(&mut self) {
        for &c in &self.pred_set {
            self.pred[c as usize] = false;
        }
        for &c in &self.prev_pred_set {
            self.prev_pred[c as usize] = false;
        }
        self.pred_set.clear();
        self.prev_pred_set.clear();
        self.winners.clear();
        self.prev_winners.clear();
    }

    fn new_column(&mut self, ones: &[u32]) -> u32 {
        for _ in 0..self.p.connections_per_column {
            let k = self.rng.below(ones.len());
            self.ff.push(ones[k] as u16);
        }
        let cells = self.p.cells_per_column;
        self.conn.extend((0..cells).map(|_| Vec::new()));
        self.col_targets.push(HashSet::default());
        self.pred.extend(std::iter::repeat_n(false, cells));
        self.prev_pred.extend(std::iter::repeat_n(false, cells));
        self.columns += 1;
        (self.columns - 1) as u32
    }

    fn predict_from(&mut self, cell: usize) {
        for &t in &self.conn[cell] {
            if !self.pred[t as usize] {
                self.pred[t as usize] = true;
                self.pred_set.push(t);
            }
        }
    }

    fn predict_from_column(&mut self, col: usize) {
        let cells = self.p.cells_per_column;
        for cell in col * cells..(col + 1) * cells {
            self.predict_from(cell);
        }
    }

    /// The cell logic of one frame over `active` columns (in processing order).
    fn step(&mut self, active: &[u32], learning: bool) {
        let cells = self.p.cells_per_column;
        for &col in active {
            let col = col as usize;
            let base = col * cells;
            let mut any = false;
            for cell in base..base + cells {
                if self.prev_pred[cell] {
                    any = true;
                    self.predict_from(cell);
                    self.winners.push(cell as u32);
                }
            }
            if any {
                continue;
            }
            // Burst.
            self.bursted.push(col as u32);
            self.predict_from_column(col);
            if learning {
                let mut n_con: Vec<usize> =
                    (base..base + cells).map(|c| self.conn[c].len()).collect();
                for &w in &self.prev_winners {
                    if w as usize / cells == col {
                        n_con[w as usize % cells] += cells;
                    }
                }
                let min = *n_con.iter().min().expect("cells ≥ 1");
                let candidates: Vec<usize> = (0..cells).filter(|&i| n_con[i] == min).collect();
                let pick = if candidates.len() == 1 {
                    candidates[0]
                } else {
                    candidates[self.rng.below(candidates.len())]
                };
                self.winners.push((base + pick) as u32);
            } else {
                let before = self.winners.len();
                for cell in base..base + cells {
                    if !self.conn[cell].is_empty() {
                        self.winners.push(cell as u32);
                    }
                }
                if self.winners.len() == before {
                    let pick = self.rng.below(cells);
                    self.winners.push((base + pick) as u32);
                }
            }
        }
        if learning {
            self.learn();
            for i in 0..self.bursted.len() {
                let col = self.bursted[i] as usize;
                self.predict_from_column(col);
            }
        }
    }

    fn learn(&mut self) {
        let cells = self.p.cells_per_column;
        for i in 0..self.prev_winners.len() {
            let prev = self.prev_winners[i];
            let prev_col = prev as usize / cells;
            for j in 0..self.winners.len() {
                let cur = self.winners[j];
                if cur as usize / cells == prev_col {
                    continue;
                }
                let existing = self.col_targets[prev_col].contains(&cur);
                if !existing || self.rng.unit() <= self.p.prob_additional_connection {
                    let list = &mut self.conn[prev as usize];
                    if !list.contains(&cur) {
                        list.push(cur);
                        self.col_targets[prev_col].insert(cur);
                    }
                }
            }
        }
    }
}

/// Hashes the target cells of a column's learned connections with SplitMix64's
/// output mix: a few multiplies, against SipHash's rounds, and every output bit
/// depends on every key bit.
#[derive(Default)]
struct MixHasher(u64);

impl Hasher for MixHasher {
    fn finish(&self) -> u64 {
        splitmix_mix(self.0)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ b as u64;
        }
    }

    fn write_u32(&mut self, x: u32) {
        self.0 ^= x as u64;
    }
}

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

/// [`block_activity_bytes`] with bit lanes: bit `j` of `masks[g][b]` is bit
/// `b` of frame `j` of block `g`. Each connection spreads its 4-byte frame mask
/// over 32 byte counters (broadcast, byte shuffle, bit test, subtract).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
fn block_activity_masks_avx2(ff: &[u16], n_con: usize, masks: &[Vec<u32>], out: &mut [u16]) {
    use std::arch::x86_64::*;
    // Byte j of a 128-bit half takes byte j / 8 of the mask (the upper half:
    // bytes 2 and 3); it tests bit j % 8.
    let spread = _mm256_setr_epi8(
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3,
        3, 3,
    );
    let bit = _mm256_set1_epi64x(0x8040_2010_0804_0201u64 as i64);
    let lanes = masks.len() * LANES;
    for (col, o) in ff.chunks_exact(n_con).zip(out.chunks_exact_mut(lanes)) {
        for (m, o) in masks.iter().zip(o.chunks_exact_mut(LANES)) {
            let mut total = [0u16; LANES];
            // Byte counters hold up to 255 connections.
            for part in col.chunks(255) {
                let mut acc = _mm256_setzero_si256();
                for &b in part {
                    let v = _mm256_set1_epi32(m[b as usize] as i32);
                    let bytes = _mm256_shuffle_epi8(v, spread);
                    let set = _mm256_cmpeq_epi8(_mm256_and_si256(bytes, bit), bit);
                    acc = _mm256_sub_epi8(acc, set);
                }
                let mut c = [0u8; LANES];
                // SAFETY: `c` holds 32 bytes.
                unsafe { _mm256_storeu_si256(c.as_mut_ptr() as *mut __m256i, acc) };
                for (t, v) in total.iter_mut().zip(c) {
                    *t += v as u16;
                }
            }
            o.copy_from_slice(&total);
        }
    }
}

/// [`block_activity_bytes`] for a group of [`GROUP`] frames with bit-sliced
/// counters: each column's counts are 8 bit planes of 256 frames, and each
/// connection adds its 256-frame mask by a ripple-carry over the planes (16
/// vector operations for 256 frames, against 5 per 32 frames spreading masks
/// to bytes); the planes are spread to byte counts once per column.
/// Needs `n_con ≤ 255` (8 planes).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unsafe_code)]
fn group_activity_sliced_avx2(ff: &[u16], n_con: usize, wide: &[[u64; 4]], out: &mut [u16]) {
    use std::arch::x86_64::*;
    assert!(
        n_con <= u8::MAX as usize,
        "8 bit planes hold 255 connections"
    );
    let spread = _mm256_setr_epi8(
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3,
        3, 3,
    );
    let bit = _mm256_set1_epi64x(0x8040_2010_0804_0201u64 as i64);
    for (col, o) in ff.chunks_exact(n_con).zip(out.chunks_exact_mut(GROUP)) {
        let mut planes = [_mm256_setzero_si256(); 8];
        for &b in col {
            let m = &wide[b as usize];
            // SAFETY: `m` holds 4 u64 = 32 bytes.
            let mut carry = unsafe { _mm256_loadu_si256(m.as_ptr() as *const __m256i) };
            for p in planes.iter_mut() {
                let next = _mm256_and_si256(*p, carry);
                *p = _mm256_xor_si256(*p, carry);
                carry = next;
            }
        }
        let mut words = [[0u32; 8]; 8];
        for (w, p) in words.iter_mut().zip(&planes) {
            // SAFETY: `w` holds 8 u32 = 32 bytes.
            unsafe { _mm256_storeu_si256(w.as_mut_ptr() as *mut __m256i, *p) };
        }
        for (k, o) in o.chunks_exact_mut(LANES).enumerate() {
            let mut acc = _mm256_setzero_si256();
            for (i, w) in words.iter().enumerate() {
                let v = _mm256_set1_epi32(w[k] as i32);
                let set =
                    _mm256_cmpeq_epi8(_mm256_and_si256(_mm256_shuffle_epi8(v, spread), bit), bit);
                acc = _mm256_or_si256(acc, _mm256_and_si256(set, _mm256_set1_epi8(1 << i)));
            }
            let lo = _mm256_cvtepu8_epi16(_mm256_castsi256_si128(acc));
            let hi = _mm256_cvtepu8_epi16(_mm256_extracti128_si256(acc, 1));
            // SAFETY: `o` holds LANES = 32 u16 = 64 bytes.
            unsafe {
                _mm256_storeu_si256(o.as_mut_ptr() as *mut __m256i, lo);
                _mm256_storeu_si256(o.as_mut_ptr().add(16) as *mut __m256i, hi);
            }
        }
    }
}

/// Frames by bit, one table per block of [`LANES`] frames, for
/// [`block_activity`].
enum Tables {
    /// Bit masks (AVX2 CPUs).
    Masks(Vec<Vec<u32>>),
    /// 256-frame bit masks for the bit-sliced counters (AVX2 CPUs, at most
    /// 255 connections): `wide[b]` bit `j` is bit `b` of frame `j` of the
    /// group of [`GROUP`] frames.
    Wide(Vec<[u64; 4]>),
    /// Byte lanes.
    Bytes(Vec<Vec<u8>>),
}

/// Frames of a query group for [`Tables::Wide`].
const GROUP: usize = 8 * LANES;

const _: () = assert!(LANES == 32, "the bit-lane kernel holds a block in a u32");

impl Tables {
    /// Bit masks where the CPU has AVX2, byte lanes otherwise.
    fn new(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Self::masks(codes, frames);
        }
        Self::bytes(codes, frames)
    }

    /// The frames of each block as bit masks.
    fn masks(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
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
    fn bytes(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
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
    fn sliced_ok(n_con: usize) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return n_con <= u8::MAX as usize;
        }
        false
    }

    /// The frames of up to [`GROUP`] frames as 256-bit masks.
    fn wide(codes: &Codes, frames: std::ops::Range<usize>) -> Self {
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

/// Activities on the blocks of `tables`: the AVX2 bit-lane kernel where the
/// CPU has AVX2, the byte-lane one otherwise (the counts are integers: the
/// same either way).
#[allow(unsafe_code)]
fn block_activity(ff: &[u16], n_con: usize, tables: &Tables, out: &mut [u16]) {
    match tables {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: masks are only built when the CPU has AVX2 (`Tables::new`).
        Tables::Masks(m) => unsafe { block_activity_masks_avx2(ff, n_con, m, out) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as for the masks (`Mcn::run_codes` builds them on AVX2 CPUs only).
        Tables::Wide(w) => unsafe { group_activity_sliced_avx2(ff, n_con, w, out) },
        #[cfg(not(target_arch = "x86_64"))]
        Tables::Masks(_) | Tables::Wide(_) => unreachable!("masks are built on x86_64 only"),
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
struct Block {
    act: Vec<u16>,
    lanes: usize,
}

/// Activities of all columns of `ff` on frames `frames` of `codes` (one or
/// more blocks of [`LANES`]), in one pass over the columns, in parallel.
fn activities(ff: &[u16], n_con: usize, codes: &Codes, frames: std::ops::Range<usize>) -> Block {
    activities_with(ff, n_con, &Tables::new(codes, frames))
}

/// [`activities`] on given tables.
fn activities_with(ff: &[u16], n_con: usize, tables: &Tables) -> Block {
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
    fn candidates(&self, min: &[u32], k: usize) -> Vec<Vec<(u16, u32)>> {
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
fn min_activity(n_con: usize, threshold: f64) -> u32 {
    (0..=n_con)
        .find(|&a| a as f64 / n_con as f64 > threshold)
        .unwrap_or(n_con + 1) as u32
}

/// Activity of one column on one frame's bit set (the tests' reference).
#[cfg(test)]
fn column_activity(ff: &[u16], row: &[u64]) -> u16 {
    ff.iter()
        .map(|&b| ((row[b as usize / 64] >> (b % 64)) & 1) as u16)
        .sum()
}

/// The active columns among `candidates` `(activity, column)` (each column
/// once; every column that can be chosen must be there): the `k` highest
/// activities (ties as `ties`), ordered by increasing activity, then
/// increasing index.
fn choose(mut c: Vec<(u16, u32)>, k: usize, ties: McnTies) -> Vec<u32> {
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

impl Mcn {
    /// Uses `p` `[m × dim]` as the sLSBH projection instead of the seeded
    /// random one (its `m` replaces `projection_dim`); checked against the
    /// descriptors when matching.
    pub fn with_projection(mut self, p: Array2<f32>) -> Result<Self> {
        if p.nrows() == 0 || p.ncols() == 0 {
            return Err(Error::Shape {
                what: "sLSBH projection".into(),
                expected: "[m ≥ 1, dim ≥ 1]".into(),
                got: format!("{:?}", p.shape()),
            });
        }
        if let Some((row, col, &value)) = p
            .indexed_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|((r, c), v)| (r, c, v))
        {
            return Err(Error::NonFinite {
                what: "sLSBH projection".into(),
                row,
                col,
                value,
            });
        }
        if set_bits(p.nrows(), self.params.sparsity) == 0 {
            return Err(validate::param(
                "sparsity",
                self.params.sparsity,
                format!("sets 0 bits per half of a {}-row projection", p.nrows()),
            ));
        }
        if p.nrows() > MAX_BITS / 2 {
            return Err(validate::param(
                "projection_dim",
                p.nrows(),
                format!(
                    "(rows of the given projection) must be at most {}",
                    MAX_BITS / 2
                ),
            ));
        }
        self.params.projection_dim = p.nrows();
        self.projection = Some(Arc::new(p));
        Ok(self)
    }

    /// Reports progress (frames done, reference then query) to `p`.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    /// The sLSBH codes of `descriptors` under this matcher's projection.
    pub fn codes(&self, descriptors: ArrayView2<f32>) -> Result<Codes> {
        let p = &self.params;
        match (&self.projection, p.random_projection) {
            (Some(given), _) => slsbh(descriptors, given.view(), p.sparsity),
            (None, McnProjection::Gaussian) => {
                let g = gaussian_projection(p.projection_dim, descriptors.ncols(), p.seed);
                slsbh(descriptors, g.view(), p.sparsity)
            }
            (None, McnProjection::Hadamard) => Ok(slsbh_hadamard(
                descriptors,
                p.projection_dim,
                p.sparsity,
                p.seed,
            )),
        }
    }

    /// Runs the network on binary codes (learning on `reference`, inference on
    /// `query`) and returns its winner cells and similarities.
    pub fn run_codes(&self, reference: &Codes, query: &Codes) -> Result<McnRun> {
        if reference.frames() == 0 || query.frames() == 0 {
            return Err(Error::Shape {
                what: "MCN codes".into(),
                expected: "at least one reference and one query frame".into(),
                got: format!("{} and {} frames", reference.frames(), query.frames()),
            });
        }
        if reference.bits > MAX_BITS {
            return Err(Error::Shape {
                what: "MCN codes".into(),
                expected: format!("at most {MAX_BITS} bits"),
                got: format!("{} bits", reference.bits),
            });
        }
        if reference.bits != query.bits {
            return Err(Error::Shape {
                what: "MCN query codes".into(),
                expected: format!("{} bits like the reference", reference.bits),
                got: format!("{} bits", query.bits),
            });
        }
        for (what, c) in [("reference", reference), ("query", query)] {
            if let Some(t) = (0..c.frames()).find(|&t| c.row(t).iter().all(|&w| w == 0)) {
                return Err(Error::Shape {
                    what: format!("MCN {what} codes"),
                    expected: "at least one set bit per frame".into(),
                    got: format!("frame {t} is all zeros"),
                });
            }
        }
        let p = &self.params;
        p.check_memory(reference.frames(), query.frames())?;
        let n_con = p.connections_per_column;
        if let Some(pr) = &self.progress {
            pr.begin(reference.frames() + query.frames());
        }
        let mut net = Network::new(p);
        let mut reference_winners = Vec::with_capacity(reference.frames());
        let k = p.max_active_columns;
        let min_learning = min_activity(n_con, p.min_column_activity);
        // Blocks of 256 frames through the bit-sliced kernel on AVX2 CPUs, of
        // 32 otherwise.
        let sliced = Tables::sliced_ok(n_con);
        let step = if sliced { GROUP } else { LANES };
        for t0 in (0..reference.frames()).step_by(step) {
            let t1 = (t0 + step).min(reference.frames());
            // The older columns over the threshold, for every frame of the
            // block (few: the threshold is high). A column made within the
            // block is scored on all the block's frames when it is made.
            let known = net.columns;
            let tables = if sliced {
                Tables::wide(reference, t0..t1)
            } else {
                Tables::new(reference, t0..t1)
            };
            let block = activities_with(&net.ff, n_con, &tables);
            let lanes = block.lanes;
            let mut min = vec![u32::MAX; lanes];
            min[..t1 - t0].fill(min_learning);
            let mut candidates = block.candidates(&min, k);
            drop(block);
            let mut fresh: Vec<u16> = Vec::new();
            for t in t0..t1 {
                let j = t - t0;
                let mut c = std::mem::take(&mut candidates[j]);
                for col in known..net.columns {
                    let a = fresh[(col - known) * lanes + j];
                    if a as u32 >= min_learning {
                        c.push((a, col as u32));
                    }
                }
                net.begin_frame();
                let mut active = choose(c, k, p.ties);
                let missing = p.columns_per_pattern.saturating_sub(active.len());
                if missing > 0 {
                    let ones = reference.ones(t);
                    let first = net.columns;
                    for _ in 0..missing {
                        let c = net.new_column(&ones);
                        active.push(c);
                    }
                    let at = fresh.len();
                    fresh.resize(at + missing * lanes, 0);
                    block_activity(&net.ff[first * n_con..], n_con, &tables, &mut fresh[at..]);
                }
                net.step(&active, true);
                reference_winners.push(net.winners.clone());
            }
            if let Some(pr) = &self.progress {
                pr.add(t1 - t0);
            }
        }
        // Inference: the active columns of every query frame (independent of
        // the state), then the cell logic in order.
        // On AVX2 CPUs the query goes in groups of 256 frames through the
        // bit-sliced kernel (one group at a time, parallel over columns).
        let groups: Vec<usize> = (0..query.frames()).step_by(step).collect();
        let one_group = |&t0: &usize| -> Vec<Vec<u32>> {
            let t1 = (t0 + step).min(query.frames());
            let block = if sliced {
                activities_with(&net.ff, n_con, &Tables::wide(query, t0..t1))
            } else {
                activities(&net.ff, n_con, query, t0..t1)
            };
            let mut min = vec![u32::MAX; block.lanes];
            min[..t1 - t0].fill(0);
            let out = block
                .candidates(&min, k)
                .into_iter()
                .take(t1 - t0)
                .map(|c| choose(c, k, p.ties))
                .collect();
            if let Some(pr) = &self.progress {
                pr.add(t1 - t0);
            }
            out
        };
        let actives: Vec<Vec<Vec<u32>>> = if sliced {
            groups.iter().map(one_group).collect()
        } else {
            groups.par_iter().map(one_group).collect()
        };
        net.reset_state();
        let mut query_winners = Vec::with_capacity(query.frames());
        for active in actives.iter().flatten() {
            net.begin_frame();
            net.step(active, false);
            query_winners.push(net.winners.clone());
        }
        let similarity = jaccard(
            &reference_winners,
            &query_winners,
            net.columns * p.cells_per_column,
        );
        Ok(McnRun {
            reference_winners,
            query_winners,
            columns: net.columns,
            similarity,
        })
    }
}

/// `[reference × query]` Jaccard indices of winner sets (column-major), through
/// an inverted index from cells to the reference frames they won in.
fn jaccard(reference: &[Vec<u32>], query: &[Vec<u32>], cells: usize) -> Array2<f32> {
    let dedup = |w: &Vec<u32>| {
        let mut w = w.clone();
        w.sort_unstable();
        w.dedup();
        w
    };
    let reference: Vec<Vec<u32>> = reference.iter().map(dedup).collect();
    let mut start = vec![0u32; cells + 1];
    for w in &reference {
        for &c in w {
            start[c as usize + 1] += 1;
        }
    }
    for i in 0..cells {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut frames = vec![0u32; start[cells] as usize];
    for (r, w) in reference.iter().enumerate() {
        for &c in w {
            frames[fill[c as usize] as usize] = r as u32;
            fill[c as usize] += 1;
        }
    }
    let n_ref = reference.len();
    let mut out = vec![0f32; n_ref * query.len()];
    out.par_chunks_mut(n_ref)
        .zip(query.par_iter())
        .for_each_init(
            || vec![0u32; n_ref],
            |inter, (o, q)| {
                let q = dedup(q);
                for &c in &q {
                    if (c as usize) < cells {
                        let c = c as usize;
                        for &r in &frames[start[c] as usize..start[c + 1] as usize] {
                            inter[r as usize] += 1;
                        }
                    }
                }
                for (r, (o, i)) in o.iter_mut().zip(inter.iter_mut()).enumerate() {
                    let union = reference[r].len() + q.len() - *i as usize;
                    *o = if union == 0 {
                        0.0
                    } else {
                        (*i as f64 / union as f64) as f32
                    };
                    *i = 0;
                }
            },
        );
    Array2::from_shape_vec((n_ref, query.len()).f(), out).expect("n_ref × n_q values")
}

impl Matcher for Mcn {
    fn name(&self) -> String {
        "mcn".into()
    }

    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.params).expect("params serialise");
        v["projection"] =
            serde_json::Value::from(match (&self.projection, self.params.random_projection) {
                (Some(_), _) => "given",
                (None, McnProjection::Gaussian) => "gaussian (seeded)",
                (None, McnProjection::Hadamard) => "hadamard rotations (seeded)",
            });
        v
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::cosine_pair(reference, query)?;
        let (r, q) = match (&self.projection, self.params.random_projection) {
            (None, McnProjection::Gaussian) => {
                // One projection for both traversals.
                let p = &self.params;
                let g = gaussian_projection(p.projection_dim, reference.ncols(), p.seed);
                (
                    slsbh(reference, g.view(), p.sparsity)?,
                    slsbh(query, g.view(), p.sparsity)?,
                )
            }
            _ => (self.codes(reference)?, self.codes(query)?),
        };
        let run = self.run_codes(&r, &q)?;
        Ok(MatchOutput::from_scores(ScoreMatrix::new(run.similarity)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn slsbh_sets_the_largest_then_the_smallest_projections() {
        // Identity projection: y = x. m = 4, s = 0.5 → n = 2.
        let p = Array2::from_shape_fn((4, 4), |(i, j)| (i == j) as u8 as f32);
        let x = array![[0.3f32, -1.0, 2.0, 0.1], [5.0, 4.0, 3.0, 2.0]];
        let c = slsbh(x.view(), p.view(), 0.5).unwrap().to_dense();
        assert_eq!(c.row(0).to_vec(), vec![1, 0, 1, 0, 0, 1, 0, 1]);
        assert_eq!(c.row(1).to_vec(), vec![1, 1, 0, 0, 0, 0, 1, 1]);
    }

    #[test]
    fn slsbh_breaks_ties_towards_the_lower_index() {
        let p = Array2::from_shape_fn((4, 4), |(i, j)| (i == j) as u8 as f32);
        let x = array![[1.0f32, 1.0, 1.0, 1.0]];
        let c = slsbh(x.view(), p.view(), 0.25).unwrap().to_dense();
        assert_eq!(c.row(0).to_vec(), vec![1, 0, 0, 0, 1, 0, 0, 0]);
    }

    /// The active columns by brute force over all activities `act` (the
    /// definition [`Block::candidates`] and [`choose`] must reproduce).
    fn select_all(act: &[u16], k: usize, ties: McnTies, min: u32) -> Vec<u32> {
        let mut kept: Vec<(u16, u32)> = act
            .iter()
            .enumerate()
            .filter(|(_, &a)| a as u32 >= min)
            .map(|(c, &a)| (a, c as u32))
            .collect();
        if kept.len() > k {
            let mut by = kept.clone();
            by.sort_by_key(|x| std::cmp::Reverse(x.0));
            let kth = by[k - 1].0;
            let above = by.iter().filter(|x| x.0 > kth).count();
            let mut tied: Vec<u32> = by.iter().filter(|x| x.0 == kth).map(|x| x.1).collect();
            tied.sort();
            let take = match ties {
                McnTies::Include => tied.len(),
                McnTies::Truncate => k - above,
            };
            let keep_tied: Vec<u32> = tied[tied.len() - take..].to_vec();
            kept.retain(|x| x.0 > kth || (x.0 == kth && keep_tied.contains(&x.1)));
        }
        kept.sort();
        kept.into_iter().map(|x| x.1).collect()
    }

    #[test]
    fn choose_keeps_ties_or_truncates_to_the_higher_index() {
        let c = |act: &[u16]| -> Vec<(u16, u32)> {
            act.iter()
                .enumerate()
                .map(|(i, &a)| (a, i as u32))
                .collect()
        };
        let act = [3u16, 5, 5, 1, 5, 4];
        assert_eq!(choose(c(&act), 2, McnTies::Include), vec![1, 2, 4]);
        assert_eq!(choose(c(&act), 2, McnTies::Truncate), vec![2, 4]);
        // Increasing activity, then index.
        assert_eq!(choose(c(&act), 4, McnTies::Truncate), vec![5, 1, 2, 4]);
        assert_eq!(
            choose(c(&act), 10, McnTies::Include),
            vec![3, 0, 5, 1, 2, 4]
        );
        assert!(choose(Vec::new(), 3, McnTies::Include).is_empty());
        for ties in [McnTies::Include, McnTies::Truncate] {
            for k in 1..8 {
                assert_eq!(
                    choose(c(&act), k, ties),
                    select_all(&act, k, ties, 0),
                    "{ties:?} k {k}"
                );
            }
        }
    }

    #[test]
    fn candidates_then_choose_equal_the_selection_over_all_columns() {
        // Many columns with few distinct activities (many ties), over chunk
        // boundaries, with and without a floor.
        let columns = 3000;
        let lanes = 2 * LANES;
        let mut rng = McnRng::new(11);
        let act: Vec<u16> = (0..columns * lanes).map(|_| rng.below(40) as u16).collect();
        let block = Block {
            act: act.clone(),
            lanes,
        };
        for (k, floor) in [
            (1usize, 0u32),
            (7, 0),
            (100, 0),
            (100, 37),
            (5000, 0),
            (3, 41),
        ] {
            let min = vec![floor; lanes];
            let cands = block.candidates(&min, k);
            for ties in [McnTies::Include, McnTies::Truncate] {
                for j in [0, 5, LANES + 3, lanes - 1] {
                    let column: Vec<u16> = (0..columns).map(|c| act[c * lanes + j]).collect();
                    assert_eq!(
                        choose(cands[j].clone(), k, ties),
                        select_all(&column, k, ties, floor),
                        "k {k}, floor {floor}, {ties:?}, frame {j}"
                    );
                }
            }
        }
    }

    #[test]
    fn block_activities_equal_per_frame_counts_in_both_kernels() {
        let x = Array2::from_shape_fn((80, 16), |(i, j)| {
            (splitmix_mix((i * 16 + j) as u64) >> 40) as f32 - 8.0e6
        });
        let p = gaussian_projection(128, 16, 1);
        let codes = slsbh(x.view(), p.view(), 0.25).unwrap();
        let mut rng = McnRng::new(5);
        // Two blocks, the second partial; 300 connections overflow a byte.
        let frames = 3..3 + LANES + 20;
        let mut kernels = vec![("bytes", Tables::bytes as fn(&Codes, _) -> Tables)];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            kernels.push(("masks", Tables::masks));
        }
        for n_con in [200usize, 300] {
            let ff: Vec<u16> = (0..7 * n_con).map(|_| rng.below(256) as u16).collect();
            for (name, make) in &kernels {
                let block = activities_with(&ff, n_con, &make(&codes, frames.clone()));
                assert_eq!(block.lanes, 2 * LANES);
                for c in 0..7 {
                    for j in 0..block.lanes {
                        let want = if j < frames.len() {
                            column_activity(&ff[c * n_con..(c + 1) * n_con], codes.row(3 + j))
                        } else {
                            0
                        };
                        assert_eq!(
                            block.act[c * block.lanes + j],
                            want,
                            "{name}, n_con {n_con}, column {c}, frame {j}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bit_sliced_group_activities_equal_per_frame_counts() {
        if !Tables::sliced_ok(255) {
            eprintln!("no AVX2: the bit-sliced kernel does not run on this CPU");
            return;
        }
        let x = Array2::from_shape_fn((300, 16), |(i, j)| {
            (splitmix_mix((i * 16 + j) as u64 + 99) >> 40) as f32 - 8.0e6
        });
        let p = gaussian_projection(128, 16, 2);
        let codes = slsbh(x.view(), p.view(), 0.25).unwrap();
        let mut rng = McnRng::new(8);
        // A full group and a partial one; 255 connections fill all 8 planes.
        // Columns 0 and 1 connect only to bit 0 and 1 (counts of 0 or n_con: the
        // top planes), the others at random.
        for (frames, n_con) in [(3..3 + GROUP, 200usize), (250..300, 255), (0..GROUP, 1)] {
            let ff: Vec<u16> = (0..9 * n_con)
                .map(|i| match i / n_con {
                    c @ (0 | 1) => c as u16,
                    _ => rng.below(256) as u16,
                })
                .collect();
            let block = activities_with(&ff, n_con, &Tables::wide(&codes, frames.clone()));
            assert_eq!(block.lanes, GROUP);
            for c in 0..9 {
                for j in 0..GROUP {
                    let want = if j < frames.len() {
                        column_activity(
                            &ff[c * n_con..(c + 1) * n_con],
                            codes.row(frames.start + j),
                        )
                    } else {
                        0
                    };
                    assert_eq!(
                        block.act[c * GROUP + j],
                        want,
                        "n_con {n_con}, column {c}, frame {j}"
                    );
                }
            }
        }
    }

    #[test]
    fn hadamard_projections_are_unit_orthogonal_and_seeded() {
        // Rows of the identity give the projection matrix's columns; with
        // dim 24 (padded to 32) and m 40 (two rotations, the second cut).
        let dim = 24;
        let eye = Array2::from_shape_fn((dim, dim), |(i, j)| (i == j) as u8 as f32);
        let y = hadamard_project(eye.view(), 40, 3);
        // A full rotation (dim 32) is orthonormal.
        let full = Array2::from_shape_fn((32, 32), |(i, j)| (i == j) as u8 as f32);
        let r = hadamard_project(full.view(), 32, 3);
        let gram = r.t().dot(&r);
        for i in 0..32 {
            for j in 0..32 {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!(
                    (gram[[i, j]] - want).abs() < 1e-5,
                    "gram[{i},{j}] = {}",
                    gram[[i, j]]
                );
            }
        }
        assert_eq!(y, hadamard_project(eye.view(), 40, 3));
        assert_ne!(y, hadamard_project(eye.view(), 40, 4));
        // The codes are those of the projections (inputs without ties).
        let x = Array2::from_shape_fn((5, dim), |(i, j)| {
            (splitmix_mix((i * dim + j) as u64) >> 11) as f32 / (1u64 << 53) as f32 - 0.5
        });
        let codes = slsbh_hadamard(x.view(), 40, 0.25, 3);
        let by_matrix = slsbh(x.view(), hadamard_matrix(40, dim, 3).view(), 0.25).unwrap();
        assert_eq!(codes, by_matrix);
        assert_eq!(codes.frames(), 5);
    }

    /// The `[m × dim]` matrix of the Hadamard projection (its rows: the
    /// projections of the unit vectors, transposed).
    fn hadamard_matrix(m: usize, dim: usize, seed: u64) -> Array2<f32> {
        let eye = Array2::from_shape_fn((dim, dim), |(i, j)| (i == j) as u8 as f32);
        hadamard_project(eye.view(), m, seed).t().to_owned()
    }

    #[test]
    fn rng_is_splitmix64() {
        // The first outputs of SplitMix64 seeded with 0 (reference values of the algorithm).
        let mut r = McnRng::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert!((0..1000).all(|_| r.below(7) < 7));
    }

    #[test]
    fn gaussian_projection_has_unit_rows_and_depends_on_the_seed() {
        let p = gaussian_projection(8, 50, 3);
        for row in p.outer_iter() {
            let n: f32 = row.iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-5);
        }
        assert_eq!(p, gaussian_projection(8, 50, 3));
        assert_ne!(p, gaussian_projection(8, 50, 4));
    }

    /// A hand-followed run: two reference frames with disjoint codes, one
    /// column per pattern, one connection, two cells.
    #[test]
    fn learns_a_transition_and_replays_it() {
        let params = McnParams::new()
            .cells_per_column(2)
            .connections_per_column(1)
            .columns_per_pattern(1)
            .max_active_columns(1)
            .min_column_activity(0.5)
            .prob_additional_connection(0.0);
        let m = params.check().unwrap();
        // Frame 0 sets bit 0 only, frame 1 bit 1 only.
        let r = Codes::from_dense(array![[1u8, 0], [0, 1]].view());
        let run = m.run_codes(&r, &r).unwrap();
        // Learning: frame 0 creates column 0 (its one connection must be bit 0),
        // which bursts with one of its two cells; frame 1 creates column 1.
        assert_eq!(run.columns, 2);
        let w0 = run.reference_winners[0][0];
        let w1 = run.reference_winners[1][0];
        assert_eq!((w0 / 2, w1 / 2), (0, 1));
        // Inference, frame 0: column 0 bursts; its winners are the cells with
        // outgoing connections, i.e. w0 (which learned w0 → w1).
        assert_eq!(run.query_winners[0], vec![w0]);
        // Frame 1: column 1 was predicted through w0 → w1, so w1 wins.
        assert_eq!(run.query_winners[1], vec![w1]);
        assert_eq!(run.similarity, array![[1.0f32, 0.0], [0.0, 1.0]]);
    }

    #[test]
    fn matches_a_traversal_against_itself() {
        let x = Array2::from_shape_fn((30, 24), |(i, j)| {
            (splitmix_mix((i * 24 + j) as u64) >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        });
        let m = McnParams::new()
            .projection_dim(64)
            .columns_per_pattern(8)
            .max_active_columns(16)
            .connections_per_column(20)
            .check()
            .unwrap();
        let out = m.match_traversals(x.view(), x.view()).unwrap();
        for j in 0..30 {
            assert_eq!(out.matches.best[j].unwrap().reference, j, "query {j}");
        }
        assert!(out.scores.scores.iter().all(|&v| (0.0..=1.0).contains(&v)));
    }

    #[test]
    fn rejects_bad_parameters_naming_them() {
        for (p, needle) in [
            (McnParams::new().sparsity(0.0), "sparsity = 0"),
            (McnParams::new().sparsity(1.5), "sparsity = 1.5"),
            (
                McnParams::new().projection_dim(2).sparsity(0.2),
                "sparsity = 0.2",
            ),
            (McnParams::new().cells_per_column(0), "cells_per_column = 0"),
            (
                McnParams::new().connections_per_column(0),
                "connections_per_column = 0",
            ),
            (
                McnParams::new().connections_per_column(70000),
                "connections_per_column = 70000",
            ),
            (
                McnParams::new().min_column_activity(1.2),
                "min_column_activity = 1.2",
            ),
            (
                McnParams::new().prob_additional_connection(-0.1),
                "prob_additional_connection = -0.1",
            ),
            (
                McnParams::new().max_active_columns(0),
                "max_active_columns = 0",
            ),
            (
                McnParams::new().columns_per_pattern(0),
                "columns_per_pattern = 0",
            ),
            (
                McnParams::new().min_column_activity(f64::NAN),
                "min_column_activity = NaN",
            ),
        ] {
            let err = p.check().unwrap_err().to_string();
            assert!(err.contains(needle), "{needle}: {err}");
        }
    }

    #[test]
    fn rejects_meaningless_and_unbounded_settings_naming_them() {
        let e = |p: McnParams| p.check().unwrap_err().to_string();
        // Every bit set: every code identical (also when s·m rounds up to m).
        let err = e(McnParams::new().sparsity(1.0));
        assert!(
            err.contains("sparsity = 1:") && err.contains("every code is the same"),
            "{err}"
        );
        let err = e(McnParams::new().projection_dim(3).sparsity(0.9));
        assert!(
            err.contains("sparsity = 0.9") && err.contains("3 bits"),
            "{err}"
        );
        // k_min above k_max.
        let err = e(McnParams::new().columns_per_pattern(101));
        assert!(
            err.contains("columns_per_pattern = 101") && err.contains("max_active_columns = 100"),
            "{err}"
        );
        // A billion cells per column: 50 new columns of one frame alone are 1.4 TiB.
        let err = e(McnParams::new().cells_per_column(1_000_000_000));
        assert!(
            err.contains("cells_per_column = 1000000000") && err.contains("32-bit cell indices"),
            "{err}"
        );
        let err = e(McnParams::new().cells_per_column(50_000_000));
        assert!(
            err.contains("cells_per_column = 50000000") && err.contains("more than the 8 GiB"),
            "{err}"
        );
        // Allowed for one frame, too much for the traversals: refused when
        // matching, before any work.
        let p = McnParams::new().cells_per_column(20_000);
        let m = p.check().unwrap();
        let err = p.check_memory(3576, 3576).unwrap_err().to_string();
        assert!(
            err.contains("cells_per_column = 20000")
                && err.contains("on 3576 reference and 3576 query frame(s)"),
            "{err}"
        );
        let x = Array2::from_shape_fn((3000, 4), |(t, k)| ((t * 4 + k) as f32).sin() + 2.0);
        let t = std::time::Instant::now();
        let err = m
            .match_traversals(x.view(), x.view())
            .unwrap_err()
            .to_string();
        assert!(err.contains("cells_per_column = 20000"), "{err}");
        assert!(t.elapsed().as_secs_f64() < 5.0, "refused before the work");
        // Winner cells of many active columns dominate: named as max_active_columns.
        let err = McnParams::new()
            .max_active_columns(1_000_000)
            .check_memory(100_000, 100_000)
            .unwrap_err()
            .to_string();
        assert!(err.contains("max_active_columns = 1000000"), "{err}");
        McnParams::new().check_memory(3576, 3576).unwrap();
    }

    #[test]
    fn rejects_a_projection_of_the_wrong_width() {
        let m = McnParams::new()
            .check()
            .unwrap()
            .with_projection(Array2::ones((8, 3)))
            .unwrap();
        let x = Array2::<f32>::ones((4, 5));
        let err = m
            .match_traversals(x.view(), x.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("projection") && err.contains("[8, 3]"),
            "{err}"
        );
    }
}
