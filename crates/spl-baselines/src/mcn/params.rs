//! MCN's parameters: the builder with the defaults of the authors' ports, its
//! checks, and the network's memory estimate.

use super::hashing::{set_bits, MAX_BITS};
// The projections the docs of `McnProjection` link to (those docs are also
// `spl-match mcn --help`, which shows them as written).
#[cfg(doc)]
use super::hashing::{gaussian_projection, hadamard_project};
use crate::validate;
use serde::{Deserialize, Serialize};
use spl_core::Result;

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

    /// The projection used when none is given ([`Mcn::with_projection`](super::Mcn::with_projection)).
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

    /// The checks of [`McnParams::check`]: the error names the offending value.
    pub(super) fn validate(&self) -> Result<()> {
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
        Ok(())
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
