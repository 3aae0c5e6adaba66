//! SeqSLAM exactly as OpenSeqSLAM (Sünderhauf, Neubert & Protzel 2013,
//! `matlab/defaultParameters.m`, `doDifferenceMatrix.m`,
//! `doContrastEnhancement.m`, `doFindMatches.m`), after Milford & Wyeth,
//! "SeqSLAM: Visual route-based navigation for sunny summer days and stormy
//! winter nights", ICRA 2012.
//!
//! Steps (SPEC §4):
//! 1. Difference matrix `D[reference × query]` ([`Difference`]; on raw images the
//!    pixel front-end of [`crate::pixel`] and OpenSeqSLAM's `Σ|q − r| / n`).
//! 2. Local contrast enhancement: each `D(i, j)` is z-scored against the rows
//!    `max(0, i − R/2) … min(n−1, i + R/2)` of its column (standard deviation with
//!    N − 1), then the global minimum is subtracted ([`enhance_column`]).
//! 3. Trajectory search: for query `N`, velocities `v = move/ds` for the integer
//!    moves `vmin·ds … vmax·ds`, offsets `floor(k·v)` for `k = 0…ds` over query
//!    columns `N − ds/2 … N + ds/2`; a row of +inf below `D` makes a trajectory that
//!    runs off the reference traversal impossible; the score of reference start `s`
//!    is the minimum over `v` of the summed differences; the match is `s* + ds/2`
//!    ([`trajectory_offsets`]).
//! 4. Ratio score: best / (best outside `s* ± Rwindow/2`) — smaller is more
//!    confident ([`ratio_score`]).
//!
//! # Conventions of this implementation
//!
//! - **Confidence** in [`Matches`] is `1 − ratio` (higher =
//!   more confident, in `[0, 1]` when the enhanced matrix is non-negative).
//!   OpenSeqSLAM's demo threshold `ratio ≤ 0.9` is `confidence ≥ 0.1`.
//! - **Score matrix**: row `s + ds/2` of query `N` holds the negative trajectory
//!   score of start `s` (higher = better). Reference rows that no trajectory can
//!   reach (`< ds/2`, or whose trajectories all run off the end) hold `−inf`;
//!   queries at the borders (`N < ds/2` or `N ≥ n − ds/2`), which OpenSeqSLAM
//!   does not match, are NaN columns with no match.
//! - **NaN** (SPEC §9): a window whose differences are all equal has standard
//!   deviation 0, and OpenSeqSLAM's `(x − mean)/std` gives NaN there; MATLAB's
//!   `min` then skips every trajectory through that cell. Here such cells become
//!   `+inf`, which excludes the same trajectories, so results agree with
//!   OpenSeqSLAM wherever it returns a finite match, and no NaN leaves the
//!   method. The global minimum is taken over finite cells, as MATLAB's `min`
//!   skips NaN. A query whose every trajectory is impossible gets no match. (Flat
//!   8×8 patches are handled in the front-end: see [`crate::pixel`].)
//! - **Odd `ds`**: OpenSeqSLAM silently rounds it up (`ds + mod(ds, 2)`); here it
//!   is an error, so the recorded parameters are the ones used.
//! - **`vskip`**: OpenSeqSLAM's `params.matching.vskip` is unused by its code (the
//!   velocities are the integer moves); it is not a parameter here.
//! - The global-minimum shift is applied after the search, as `Σ(D − m) = ΣD −
//!   (ds + 1)·m` along every finite trajectory; this lets the matrix be processed
//!   in bands. Values agree with OpenSeqSLAM up to `f32` rounding.
//! - With `vmin < 0.5`, OpenSeqSLAM can report a match beyond the end of the
//!   reference traversal (`s + ds/2 ≥ n`); such starts are not considered here.
//!   With `vmin ≥ 0.5` (the default 0.8) this never arises.
//!
//! # Backward (causal) window
//!
//! [`SearchWindow::Causal`] searches the columns `N − ds … N`, as the original
//! SeqSLAM paper did (it uses no future frames, so it runs online): trajectories
//! are anchored at the current reference place `e`, at row `e − floor(j·v)` in
//! column `N − j`, a row of +inf *above* the matrix making trajectories that run
//! off the start impossible; the match is `e` itself. Queries `N < ds` are not
//! matched.
//!
//! # Cost
//!
//! Time `O(N_q · N_r · (dim + R + |v|·ds))`, parallel over blocks of query
//! columns. Memory: the output (`4·N_r·N_q` bytes) plus one band of
//! `N_r × (block + ds)` floats per worker (block ≤ 256); the difference matrix is
//! never held whole.

use crate::difference::{
    descriptor_source, for_each_block, Band, Difference, DifferenceSource, Progress,
};
use crate::validate;
use ndarray::{Array2, ArrayView2, ShapeBuilder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};

/// Which query columns a trajectory spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SearchWindow {
    /// `N − ds/2 … N + ds/2`, match at the trajectory's centre (OpenSeqSLAM's `doFindMatches.m`).
    Centred,
    /// `N − ds … N`, match at the trajectory's end (the original SeqSLAM paper; online).
    Causal,
}

/// SeqSLAM's parameters, with OpenSeqSLAM's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeqSlamParams {
    pub(crate) ds: usize,
    pub(crate) vmin: f64,
    pub(crate) vmax: f64,
    pub(crate) r_window: usize,
    pub(crate) contrast_enhancement: bool,
    pub(crate) contrast_r: usize,
    pub(crate) window: SearchWindow,
    pub(crate) difference: Difference,
}

impl Default for SeqSlamParams {
    fn default() -> Self {
        SeqSlamParams {
            ds: 10,
            vmin: 0.8,
            vmax: 1.2,
            r_window: 10,
            contrast_enhancement: true,
            contrast_r: 10,
            window: SearchWindow::Centred,
            difference: Difference::Sad,
        }
    }
}

impl SeqSlamParams {
    /// The frames each traversal needs: a full sequence of `ds` frames and
    /// one more (OpenSeqSLAM's trajectories span `ds + 1` frames).
    pub fn min_frames(&self) -> crate::MinFrames {
        crate::MinFrames::both("ds", self.ds, self.ds + 1)
    }

    /// OpenSeqSLAM's defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sequence length in frames; must be even and positive. Default 10
    /// (`params.matching.ds = 10`, `defaultParameters.m`). A trajectory spans
    /// `ds + 1` query frames.
    pub fn ds(mut self, ds: usize) -> Self {
        self.ds = ds;
        self
    }

    /// Slowest velocity (reference frames per query frame). Default 0.8
    /// (`params.matching.vmin = 0.8`, `defaultParameters.m`).
    pub fn vmin(mut self, v: f64) -> Self {
        self.vmin = v;
        self
    }

    /// Fastest velocity. Default 1.2 (`params.matching.vmax = 1.2`, `defaultParameters.m`).
    pub fn vmax(mut self, v: f64) -> Self {
        self.vmax = v;
        self
    }

    /// Width of the window around the best start excluded when looking for the
    /// second best (the ratio score); must be even. Default 10
    /// (`params.matching.Rwindow = 10`, `defaultParameters.m`), i.e. ±5.
    pub fn r_window(mut self, r: usize) -> Self {
        self.r_window = r;
        self
    }

    /// Whether to apply local contrast enhancement. Default on
    /// (`params.DO_CONTRAST_ENHANCEMENT = 1`, `defaultParameters.m`).
    pub fn contrast_enhancement(mut self, on: bool) -> Self {
        self.contrast_enhancement = on;
        self
    }

    /// Contrast-enhancement window `R` in reference frames (the window is
    /// `i − R/2 … i + R/2`, so `R + 1` rows); must be even and positive. Default 10
    /// (`params.contrastEnhancement.R = 10`, `defaultParameters.m`).
    pub fn contrast_r(mut self, r: usize) -> Self {
        self.contrast_r = r;
        self
    }

    /// Centred (default, OpenSeqSLAM's `doFindMatches.m`) or causal search window.
    pub fn window(mut self, w: SearchWindow) -> Self {
        self.window = w;
        self
    }

    /// How the difference matrix is computed from descriptors. Default
    /// [`Difference::Sad`] (OpenSeqSLAM's `doDifferenceMatrix.m`, for the pixel
    /// front-end); use cosine or L2 on CNN descriptors (SPEC §4).
    pub fn difference(mut self, d: Difference) -> Self {
        self.difference = d;
        self
    }

    /// Validates the parameters; the error names the offending value.
    pub fn check(&self) -> Result<SeqSlam> {
        validate::even_positive("ds", self.ds)?;
        validate::finite("vmin", self.vmin)?;
        validate::finite("vmax", self.vmax)?;
        if self.vmin < 0.0 {
            return Err(validate::param("vmin", self.vmin, "must not be negative"));
        }
        if self.vmin > self.vmax {
            return Err(validate::param(
                "vmin",
                self.vmin,
                format!("is greater than vmax = {}", self.vmax),
            ));
        }
        if self.r_window % 2 == 1 {
            return Err(validate::param(
                "r_window",
                self.r_window,
                "must be even (the window is ±r_window/2)",
            ));
        }
        if self.contrast_enhancement {
            validate::even_positive("contrast_r", self.contrast_r)?;
        }
        // The search holds `ds + 1` offsets per velocity and follows each of
        // them for every query and place: bound the table before building it.
        let count = (((self.vmax - self.vmin) * self.ds as f64) + 1e-10).floor() + 1.0;
        let offsets = count * (self.ds as f64 + 1.0);
        if offsets > MAX_TRAJECTORY_OFFSETS as f64 {
            let (name, value) = if count <= self.ds as f64 + 1.0 {
                ("ds", self.ds.to_string())
            } else {
                ("vmax", validate::num(self.vmax))
            };
            return Err(validate::param(
                name,
                value,
                format!(
                    "with ds = {}, vmin = {} and vmax = {} the search would follow {} \
                     velocities (the integer moves from vmin·ds to vmax·ds) of ds + 1 frames \
                     each, {} trajectory offsets, more than the {MAX_TRAJECTORY_OFFSETS} \
                     this implementation allows (OpenSeqSLAM's defaults: 5 velocities of 11)",
                    self.ds,
                    validate::num(self.vmin),
                    validate::num(self.vmax),
                    validate::num(count),
                    validate::num(offsets)
                ),
            ));
        }
        let velocities = trajectory_offsets(self.ds, self.vmin, self.vmax);
        if velocities.is_empty() {
            return Err(validate::param(
                "vmax",
                self.vmax,
                format!(
                    "no integer move lies between vmin·ds = {} and vmax·ds = {}",
                    self.vmin * self.ds as f64,
                    self.vmax * self.ds as f64
                ),
            ));
        }
        let h = self.ds / 2;
        let trajs = velocities
            .iter()
            .map(|(_, off)| match self.window {
                SearchWindow::Centred => Trajectory {
                    off: off.clone(),
                    base: h,
                    reach: off[self.ds],
                },
                SearchWindow::Causal => {
                    let p = off[self.ds];
                    Trajectory {
                        off: (0..=self.ds).map(|k| p - off[self.ds - k]).collect(),
                        base: p,
                        reach: p,
                    }
                }
            })
            .collect();
        Ok(SeqSlam {
            params: self.clone(),
            velocities: velocities.into_iter().map(|(v, _)| v).collect(),
            trajs,
            progress: None,
        })
    }
}

/// Most trajectory offsets (velocities × `ds + 1`) [`SeqSlamParams::check`]
/// accepts: 8 MiB of offsets, and as many additions per query and place.
pub const MAX_TRAJECTORY_OFFSETS: usize = 1 << 20;

/// The velocities and trajectory offsets OpenSeqSLAM searches (`findSingleMatch`):
/// `move = vmin·ds : vmax·ds` (MATLAB's colon, step 1), `v = move/ds`, and
/// `floor(k·v)` for `k = 0…ds`, in double precision as MATLAB computes them.
///
/// For `ds = 10`, `v = 0.8 … 1.2` this gives five trajectories, from
/// `[0,0,1,2,3,4,4,5,6,7,8]` to `[0,1,2,3,4,6,7,8,9,10,12]`.
pub fn trajectory_offsets(ds: usize, vmin: f64, vmax: f64) -> Vec<(f64, Vec<usize>)> {
    let (lo, hi) = (vmin * ds as f64, vmax * ds as f64);
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Vec::new();
    }
    // MATLAB's colon a:b has floor((b − a)/1 + tol) + 1 elements.
    let count = ((hi - lo) + 1e-10).floor() as usize + 1;
    (0..count)
        .map(|i| {
            let v = (lo + i as f64) / ds as f64;
            let off = (0..=ds).map(|k| (k as f64 * v).floor() as usize).collect();
            (v, off)
        })
        .collect()
}

/// One velocity's trajectory: `acc[u] = Σ_k col_k[u + off[k]]` scores place `base + u`.
#[derive(Debug, Clone)]
struct Trajectory {
    off: Vec<usize>,
    base: usize,
    /// Largest offset: places with `u ≥ N_ref − reach` would leave the matrix.
    reach: usize,
}

/// Validated SeqSLAM, ready to match.
#[derive(Debug, Clone)]
pub struct SeqSlam {
    params: SeqSlamParams,
    velocities: Vec<f64>,
    trajs: Vec<Trajectory>,
    progress: Option<Progress>,
}

/// Local contrast enhancement of one difference column (OpenSeqSLAM's
/// `doContrastEnhancement.m`, before the global-minimum shift): `out[i] = (x[i] −
/// mean(w)) / std(w)` over `w = x[max(0, i−half) ..= min(n−1, i+half)]`, standard
/// deviation with N − 1, computed in `f64`. A window with standard deviation 0
/// (where OpenSeqSLAM gets NaN) gives `+inf`. Returns the smallest finite value
/// (`+inf` if none).
pub fn enhance_column(x: &[f32], half: usize, out: &mut [f32]) -> f32 {
    let n = x.len();
    let z_of = |xi: f64, mean: f64, ss: f64, m: f64| -> f32 {
        let var = ss / (m - 1.0);
        if var > 0.0 {
            ((xi - mean) / var.sqrt()) as f32
        } else {
            f32::INFINITY
        }
    };
    // Border rows, whose windows are cut by the ends of the traversal.
    let border = |i: usize| -> f32 {
        let w = &x[i.saturating_sub(half)..=(i + half).min(n - 1)];
        let m = w.len() as f64;
        let mean = w.iter().map(|&v| v as f64).sum::<f64>() / m;
        let ss = w.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>();
        z_of(x[i] as f64, mean, ss, m)
    };
    if n <= 2 * half {
        (0..n).for_each(|i| out[i] = border(i));
    } else {
        // Interior rows: the same sums in the same order, as whole-column
        // stencils that the compiler vectorises.
        let len = n - 2 * half;
        let m = (2 * half + 1) as f64;
        let xd: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let mut mean = vec![0f64; len];
        for k in 0..=2 * half {
            for (s, &v) in mean.iter_mut().zip(&xd[k..k + len]) {
                *s += v;
            }
        }
        mean.iter_mut().for_each(|s| *s /= m);
        let mut ss = vec![0f64; len];
        for k in 0..=2 * half {
            for ((s, &v), &mu) in ss.iter_mut().zip(&xd[k..k + len]).zip(&mean) {
                let d = v - mu;
                *s += d * d;
            }
        }
        for u in 0..len {
            out[half + u] = z_of(xd[half + u], mean[u], ss[u], m);
        }
        for i in (0..half).chain(n - half..n) {
            out[i] = border(i);
        }
    }
    out.iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f32::INFINITY, f32::min)
}

/// Enhances every column of a band in place; returns the smallest finite value.
pub(crate) fn enhance_band(band: &mut Band, half: usize) -> f32 {
    let mut scratch = vec![0f32; band.n_ref];
    let mut min = f32::INFINITY;
    for col in band.columns_mut() {
        min = min.min(enhance_column(col, half, &mut scratch));
        col.copy_from_slice(&scratch);
    }
    min
}

/// OpenSeqSLAM's ratio test on one query's scores (smaller = better, `+inf` =
/// impossible): the first minimum `best` at index `i*`, and the smallest score
/// outside `i* − r_window/2 ..= i* + r_window/2` (`+inf` when there is none).
/// `None` when no score is finite.
pub fn ratio_score(scores: &[f32], r_window: usize) -> Option<(usize, f32, f32)> {
    let mut best = (0usize, f32::INFINITY);
    for (i, &v) in scores.iter().enumerate() {
        if v < best.1 {
            best = (i, v);
        }
    }
    if !best.1.is_finite() {
        return None;
    }
    let half = r_window / 2;
    let lo = best.0.saturating_sub(half);
    let hi = (best.0 + half).min(scores.len() - 1);
    let second = scores[..lo]
        .iter()
        .chain(&scores[hi + 1..])
        .fold(f32::INFINITY, |m, &v| m.min(v));
    Some((best.0, best.1, second))
}

/// `best / second`, OpenSeqSLAM's confidence (smaller = better), with its edge
/// cases defined: no second candidate (`+inf`) gives 0, and `0/0` gives 1.
pub fn ratio(best: f32, second: f32) -> f32 {
    if second.is_infinite() {
        0.0
    } else if second == 0.0 {
        1.0
    } else {
        best / second
    }
}

/// What one block of a cost-based sequence search returns: the smallest finite
/// enhanced difference it saw, and per scored query its [`ratio_score`].
pub(crate) type BlockResult = (f32, Vec<(usize, Option<(usize, f32, f32)>)>);

/// Turns raw path costs (`out`, query-major, `+inf` = impossible, NaN = not
/// scored) into the output of SeqSLAM and the HMM: applies the global-minimum
/// shift of contrast enhancement to paths of `steps` cells (`Σ(D − m) = ΣD −
/// steps·m`), negates (higher = better, `−inf` = impossible) and turns each
/// query's ratio test into a confidence `1 − ratio`.
pub(crate) fn finish_costs(
    mut out: Vec<f32>,
    n_ref: usize,
    n_q: usize,
    blocks: Vec<BlockResult>,
    steps: usize,
    enhanced: bool,
) -> MatchOutput {
    let global_min = blocks.iter().map(|b| b.0).fold(f32::INFINITY, f32::min);
    let shift = if enhanced && global_min.is_finite() {
        steps as f32 * global_min
    } else {
        0.0
    };
    out.par_iter_mut().for_each(|v| {
        if v.is_finite() {
            *v = shift - *v;
        } else if *v == f32::INFINITY {
            *v = f32::NEG_INFINITY;
        }
    });
    let mut best = vec![None; n_q];
    for (nq, r) in blocks.into_iter().flat_map(|b| b.1) {
        best[nq] = r.map(|(place, b, s)| Match {
            reference: place,
            score: 1.0 - ratio(b - shift, s - shift),
        });
    }
    let scores =
        Array2::from_shape_vec((n_ref, n_q).f(), out).expect("output holds n_ref × n_q values");
    MatchOutput {
        scores: ScoreMatrix::new(scores),
        matches: Matches { best },
    }
    .mark_unscored()
}

impl SeqSlam {
    /// The validated parameters.
    pub fn params(&self) -> &SeqSlamParams {
        &self.params
    }

    /// The velocities searched (`move/ds`).
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }

    /// Reports progress (query columns done) to `p` while matching.
    pub fn with_progress(mut self, p: Progress) -> Self {
        self.progress = Some(p);
        self
    }

    fn lead(&self) -> usize {
        match self.params.window {
            SearchWindow::Centred => self.params.ds / 2,
            SearchWindow::Causal => self.params.ds,
        }
    }

    /// The query frames this method scores in a traversal of `n_q` frames.
    pub fn scored_queries(&self, n_q: usize) -> std::ops::Range<usize> {
        let ds = self.params.ds;
        match self.params.window {
            SearchWindow::Centred => ds / 2..n_q.saturating_sub(ds / 2).max(ds / 2),
            SearchWindow::Causal => ds..n_q.max(ds),
        }
    }

    /// Refuses a search none of whose trajectories fits in a reference of
    /// Every check of the traversals' lengths that matching makes before any
    /// work, for a caller that knows the lengths before the traversals exist
    /// (a planner listing what a short route cannot run).
    pub fn check_lengths(&self, n_ref: usize, n_q: usize) -> Result<()> {
        self.params.min_frames().check(n_ref, n_q)?;
        self.check_reference_fits(n_ref)?;
        validate::ratio_window(self.params.r_window, n_ref)
    }

    /// `n_ref` places (every query would be unscored).
    fn check_reference_fits(&self, n_ref: usize) -> Result<()> {
        let shortest = self.trajs.iter().map(|t| t.reach).min().unwrap_or(0);
        if shortest >= n_ref {
            return Err(validate::param(
                "vmin",
                self.params.vmin,
                format!(
                    "the slowest trajectory (ds = {}) spans {} reference frames, more than the \
                     reference traversal ({n_ref} frames), so no query could be scored",
                    self.params.ds,
                    shortest + 1
                ),
            ));
        }
        Ok(())
    }

    /// Trajectory scores of one query (`out[place]`, smaller = better, `+inf` =
    /// impossible), from its `ds + 1` difference columns.
    fn search(&self, cols: &[&[f32]], acc: &mut [f32], out: &mut [f32]) {
        let n = out.len();
        out.fill(f32::INFINITY);
        for t in &self.trajs {
            if t.reach >= n || t.base >= n {
                continue;
            }
            let len = (n - t.reach).min(n - t.base);
            let acc = &mut acc[..len];
            acc.copy_from_slice(&cols[0][t.off[0]..t.off[0] + len]);
            for (col, &o) in cols.iter().zip(&t.off).skip(1) {
                for (a, &x) in acc.iter_mut().zip(&col[o..o + len]) {
                    *a += x;
                }
            }
            for (o, &a) in out[t.base..t.base + len].iter_mut().zip(acc.iter()) {
                if a < *o {
                    *o = a;
                }
            }
        }
    }

    /// Runs SeqSLAM on a difference source (descriptors, pixels or a
    /// precomputed matrix). Checks that both traversals hold a full sequence.
    pub fn match_source(&self, src: &dyn DifferenceSource) -> Result<MatchOutput> {
        let p = &self.params;
        let (n_ref, n_q) = (src.n_reference(), src.n_query());
        self.check_lengths(n_ref, n_q)?;
        let scored = self.scored_queries(n_q);
        let lead = self.lead();
        let (before, after) = match p.window {
            SearchWindow::Centred => (p.ds / 2, p.ds / 2),
            SearchWindow::Causal => (p.ds, 0),
        };
        let mut out = vec![f32::NAN; n_ref * n_q];
        let blocks = for_each_block(
            src,
            before,
            after,
            &mut out,
            |qs| qs.start < scored.end && scored.start < qs.end,
            self.progress.as_ref(),
            |qs, band, out_cols| {
                let Some(mut band) = band else {
                    return (f32::INFINITY, Vec::new());
                };
                let min = if p.contrast_enhancement {
                    enhance_band(&mut band, p.contrast_r / 2)
                } else {
                    f32::INFINITY
                };
                let mut acc = vec![0f32; n_ref];
                let mut found = Vec::new();
                for nq in qs.clone() {
                    if !scored.contains(&nq) {
                        continue;
                    }
                    let cols: Vec<&[f32]> = (0..=p.ds).map(|k| band.col(nq - lead + k)).collect();
                    let o = &mut out_cols[(nq - qs.start) * n_ref..(nq - qs.start + 1) * n_ref];
                    self.search(&cols, &mut acc, o);
                    found.push((nq, ratio_score(o, p.r_window)));
                }
                (min, found)
            },
        );
        Ok(finish_costs(
            out,
            n_ref,
            n_q,
            blocks,
            p.ds + 1,
            p.contrast_enhancement,
        ))
    }

    /// Runs SeqSLAM on a precomputed difference matrix `[reference × query]`
    /// (smaller = more alike; NaN is rejected, `+inf` means impossible).
    pub fn match_difference(&self, d: ArrayView2<f32>) -> Result<MatchOutput> {
        validate::no_nan("difference matrix", d)?;
        self.match_source(&crate::difference::Precomputed::difference(d))
    }
}

impl Matcher for SeqSlam {
    fn name(&self) -> String {
        "seqslam".into()
    }

    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.params).expect("params serialise");
        v["velocities"] = serde_json::json!(self.velocities);
        v
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        validate::pair_for(self.params.difference, reference, query)?;
        let src = descriptor_source(self.params.difference, reference, query);
        self.match_source(src.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn trajectory_offsets_for_ds_10() {
        let t = trajectory_offsets(10, 0.8, 1.2);
        let want: [(f64, [usize; 11]); 5] = [
            (0.8, [0, 0, 1, 2, 3, 4, 4, 5, 6, 7, 8]),
            (0.9, [0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9]),
            (1.0, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]),
            (1.1, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11]),
            (1.2, [0, 1, 2, 3, 4, 6, 7, 8, 9, 10, 12]),
        ];
        assert_eq!(t.len(), 5);
        for ((v, off), (wv, woff)) in t.iter().zip(want) {
            assert!((v - wv).abs() < 1e-12);
            assert_eq!(off.as_slice(), woff.as_slice(), "v = {v}");
        }
    }

    #[test]
    fn non_integer_moves_follow_matlab_colon() {
        // 8.5:12 → 8.5, 9.5, 10.5, 11.5
        let v: Vec<f64> = trajectory_offsets(10, 0.85, 1.2)
            .into_iter()
            .map(|(v, _)| v)
            .collect();
        assert_eq!(v.len(), 4);
        assert!((v[0] - 0.85).abs() < 1e-12 && (v[3] - 1.15).abs() < 1e-12);
    }

    #[test]
    fn contrast_enhancement_on_a_small_column() {
        // R = 2: windows [0,1], [0,1,2], [1,2,3], [2,3].
        let x = [1.0f32, 3.0, 5.0, 11.0];
        let mut out = [0f32; 4];
        let min = enhance_column(&x, 1, &mut out);
        let std3 = |a: f64, b: f64, c: f64| {
            let m = (a + b + c) / 3.0;
            (((a - m).powi(2) + (b - m).powi(2) + (c - m).powi(2)) / 2.0).sqrt()
        };
        let want = [
            (1.0 - 2.0) / 2f64.sqrt(),                 // [1,3]: mean 2, std √2
            0.0,                                       // [1,3,5]: mean 3
            (5.0 - 19.0 / 3.0) / std3(3.0, 5.0, 11.0), // [3,5,11]: mean 19/3
            (11.0 - 8.0) / 18f64.sqrt(),               // [5,11]: mean 8, std √18
        ];
        for (a, b) in out.iter().zip(want) {
            assert!((*a as f64 - b).abs() < 1e-6, "{out:?} vs {want:?}");
        }
        assert_eq!(min, out[0]);
    }
    #[test]
    fn flat_contrast_window_is_impassable_not_nan() {
        let x = [2.0f32; 5];
        let mut out = [0f32; 5];
        let min = enhance_column(&x, 1, &mut out);
        assert!(out.iter().all(|v| *v == f32::INFINITY));
        assert_eq!(min, f32::INFINITY);
    }

    #[test]
    fn ratio_score_excludes_plus_minus_half_window() {
        //            0    1    2    3    4    5    6    7    8    9   10   11   12
        let s = [
            9.0f32, 3.0, 0.5, 0.6, 0.7, 0.8, 1.0, 2.0, 0.9, 4.0, 5.0, 6.0, 1.5,
        ];
        // best at 2; window ±5 = 0..=7 → second is min(0.9, 4, 5, 6, 1.5) = 0.9
        let (i, b, second) = ratio_score(&s, 10).unwrap();
        assert_eq!((i, b, second), (2, 0.5, 0.9));
        // ±2 → 0..=4 excluded → second = 0.8
        assert_eq!(ratio_score(&s, 4).unwrap().2, 0.8);
        // window 0 excludes only the best itself
        assert_eq!(ratio_score(&s, 0).unwrap().2, 0.6);
        // nothing outside the window
        assert_eq!(ratio_score(&s[..5], 10).unwrap().2, f32::INFINITY);
        assert_eq!(ratio_score(&[f32::INFINITY; 3], 2), None);
        assert_eq!(ratio(0.5, f32::INFINITY), 0.0);
        assert_eq!(ratio(0.0, 0.0), 1.0);
    }

    #[test]
    fn rejects_bad_parameters_naming_them() {
        let e = |p: SeqSlamParams| p.check().unwrap_err().to_string();
        assert!(e(SeqSlamParams::new().vmin(1.5)).contains("vmin = 1.5"));
        assert!(e(SeqSlamParams::new().ds(9)).contains("ds = 9"));
        assert!(e(SeqSlamParams::new().ds(0)).contains("ds = 0"));
        assert!(e(SeqSlamParams::new().vmin(f64::NAN)).contains("vmin = NaN"));
        assert!(e(SeqSlamParams::new().r_window(3)).contains("r_window = 3"));
        assert!(e(SeqSlamParams::new().contrast_r(5)).contains("contrast_r = 5"));
        // MATLAB's colon 8.1:8.9 is [8.1]: one velocity, valid.
        assert_eq!(
            SeqSlamParams::new()
                .vmin(0.81)
                .vmax(0.89)
                .check()
                .unwrap()
                .velocities()
                .len(),
            1
        );
        assert!(SeqSlamParams::new()
            .contrast_r(5)
            .contrast_enhancement(false)
            .check()
            .is_ok());
    }

    #[test]
    fn rejects_unbounded_or_meaningless_searches_before_work() {
        let e = |p: SeqSlamParams| p.check().unwrap_err().to_string();
        // A trillion velocities (the table alone would be 88 TB) or a sequence of
        // a billion frames: refused before anything is allocated.
        let err = e(SeqSlamParams::new().vmax(1e12));
        assert!(
            err.contains("vmax = 1000000000000") && err.contains("more than the 1048576"),
            "{err}"
        );
        let err = e(SeqSlamParams::new().vmax(1e300));
        assert!(err.contains("vmax = 1e300"), "{err}");
        let err = e(SeqSlamParams::new().ds(1_000_000_000));
        assert!(err.contains("ds = 1000000000"), "{err}");
        let err = e(SeqSlamParams::new().ds(2_000_000).vmin(1.0).vmax(1.0));
        assert!(err.contains("ds = 2000000"), "{err}");
        assert!(SeqSlamParams::new().ds(1000).check().is_ok());
        // The slowest trajectory longer than the reference: nothing could be scored.
        let d = Array2::<f32>::from_elem((30, 40), 1.0);
        let s = SeqSlamParams::new().vmin(3.0).vmax(4.0).check().unwrap();
        let err = s.match_difference(d.view()).unwrap_err().to_string();
        assert!(
            err.contains("vmin = 3") && err.contains("spans 31 reference frames"),
            "{err}"
        );
        // A ratio window wider than the reference: every confidence would be 1.
        let s = SeqSlamParams::new().r_window(60).check().unwrap();
        let err = s.match_difference(d.view()).unwrap_err().to_string();
        assert!(
            err.contains("r_window = 60") && err.contains("(30 places)"),
            "{err}"
        );
        assert!(SeqSlamParams::new()
            .r_window(56)
            .check()
            .unwrap()
            .match_difference(d.view())
            .is_ok());
    }

    #[test]
    fn rejects_sequence_longer_than_traversal_before_work() {
        let s = SeqSlamParams::new().check().unwrap();
        let r = Array2::<f32>::zeros((20, 4));
        let q = Array2::<f32>::zeros((10, 4));
        let err = s
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("ds = 10") && err.contains("query traversal (10 frames)"),
            "{err}"
        );
        let q = Array2::<f32>::zeros((20, 3));
        let err = s
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("query descriptors") && err.contains("[frames, 4]"),
            "{err}"
        );
        let mut q = Array2::<f32>::zeros((20, 4));
        q[[3, 2]] = f32::NAN;
        let err = s
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(err.contains("row 3, column 2"), "{err}");
    }

    /// A difference matrix with a clear diagonal at velocity `v`, noise elsewhere.
    fn diagonal(n_ref: usize, n_q: usize, v: f64, start: usize) -> Array2<f32> {
        let mut d = Array2::from_shape_fn((n_ref, n_q), |(i, j)| {
            1.0 + ((i * 7919 + j * 104729) % 97) as f32 / 97.0
        });
        for j in 0..n_q {
            let i = start + (j as f64 * v).floor() as usize;
            if i < n_ref {
                d[[i, j]] = 0.0;
            }
        }
        d
    }

    #[test]
    fn finds_the_diagonal_and_marks_borders() {
        let d = diagonal(60, 40, 1.0, 7);
        let s = SeqSlamParams::new().check().unwrap();
        let out = s.match_difference(d.view()).unwrap();
        for j in 0..40 {
            let m = out.matches.best[j];
            if (5..35).contains(&j) {
                assert_eq!(m.unwrap().reference, 7 + j, "query {j}");
                assert!(m.unwrap().score > 0.0 && m.unwrap().score <= 1.0);
                assert!(out.scores.scores.column(j).iter().all(|v| !v.is_nan()));
                assert_eq!(out.scores.scores[[2, j]], f32::NEG_INFINITY);
            } else {
                assert!(m.is_none(), "border query {j}");
                assert!(out.scores.scores.column(j).iter().all(|v| v.is_nan()));
            }
        }
    }

    #[test]
    fn causal_window_matches_the_current_place() {
        let d = diagonal(60, 40, 1.0, 3);
        let s = SeqSlamParams::new()
            .window(SearchWindow::Causal)
            .check()
            .unwrap();
        let out = s.match_difference(d.view()).unwrap();
        for j in 0..40 {
            match out.matches.best[j] {
                Some(m) => {
                    assert!(j >= 10);
                    assert_eq!(m.reference, 3 + j, "query {j}");
                }
                None => assert!(j < 10, "query {j}"),
            }
        }
    }

    #[test]
    fn fast_search_agrees_with_the_matlab_transcription() {
        for v in [0.8, 1.0, 1.2] {
            let mut d = diagonal(80, 70, v, 2);
            d[[30, 31]] = 5.0;
            let s = SeqSlamParams::new().check().unwrap();
            let fast = s.match_difference(d.view()).unwrap();
            let slow = crate::naive::seqslam(d.view(), s.params());
            for j in 0..70 {
                match (fast.matches.best[j], slow.matches[j]) {
                    (None, None) => {}
                    (Some(a), Some((r, ratio))) => {
                        assert_eq!(a.reference, r, "query {j}");
                        assert!((1.0 - a.score - ratio).abs() < 1e-4, "query {j}");
                    }
                    (a, b) => panic!("query {j}: {a:?} vs {b:?}"),
                }
                for i in 0..80 {
                    let (a, b) = (fast.scores.scores[[i, j]], slow.scores[[i, j]]);
                    assert!(
                        (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() < 1e-3,
                        "({i}, {j}): {a} vs {b}"
                    );
                }
            }
        }
    }
}
