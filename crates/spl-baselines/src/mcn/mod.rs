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

//!
//! # Layout
//!
//! [`McnParams`] and its checks live in `params`; the SplitMix64 streams
//! ([`McnRng`]) in `rng`; the sLSBH codes and projections in `hashing`; the
//! cell logic of the minicolumns in `network`; the column activities and the
//! choice of the active columns in `activity`, whose AVX2 kernels are in the
//! crate's `simd` module; the matcher [`Mcn`] in `matcher`.

mod activity;
mod hashing;
mod matcher;
mod network;
mod params;
mod rng;
#[cfg(test)]
mod tests;

pub use hashing::{
    gaussian_projection, hadamard_project, slsbh, slsbh_hadamard, Codes, HADAMARD_STREAM, MAX_BITS,
};
pub use matcher::{Mcn, McnRun};
pub use params::{McnParams, McnProjection, McnTies, MAX_NETWORK_BYTES};
pub use rng::{McnRng, NETWORK_STREAM};
