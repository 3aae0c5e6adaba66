//! Query position models: noise, drift, a constant offset and speed changes.
//!
//! SPL feeds a position with every descriptor (SPEC §2), so how well it
//! localises depends on how good the query's positions are. A real query's
//! positions come from GPS or odometry, not from the reference's ground truth,
//! and a real query is not driven at the reference's speed. This module turns a
//! clean query traversal into an honest one, reproducibly from a seed:
//!
//! - **speed** ([`speed_frames`]): the traversal is resampled at a varying
//!   rate, skipping frames (faster than the reference) or repeating them
//!   (slower); descriptors and positions are selected by the same frame list,
//!   so they stay paired, and the list maps every new frame to the original one
//!   (the ground truth for evaluation);
//! - **drift** ([`add_drift`]): a random walk whose steps scale with the
//!   distance travelled, like dead-reckoning odometry;
//! - **noise** ([`add_noise`]): independent Gaussian error on every frame and
//!   axis, like GPS;
//! - **offset** ([`add_offset`]): one constant shift of every position, like a
//!   map misalignment.
//!
//! [`Perturbation`] bundles the four with a seed and a unit and applies them in
//! that order; [`Perturbation::perturb_positions`] applies drift, noise and
//! offset alone (no resampling) for training-time augmentation.
//!
//! Units: σ and the offset are in the positions' own units ([`Unit::Native`],
//! metres for GPS) or in mean inter-frame steps ([`Unit::Steps`], for synthetic
//! positions such as Gardens Point's, whose units mean nothing). The drift rate
//! is dimensionless in both cases: it is the standard deviation of each step's
//! error as a fraction of the step's length.

use crate::error::{Error, Result};
use ndarray::{Array2, ArrayView2, Axis};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// The most frames [`speed_frames`] will produce (a guard against a tiny ratio).
pub const MAX_SPEED_FRAMES: usize = 100_000_000;

/// Mean Euclidean distance between consecutive rows of `positions` (`[N × 2]`;
/// any number of columns works). Zero when there are fewer than two rows.
pub fn mean_step(positions: ArrayView2<f64>) -> f64 {
    let n = positions.nrows();
    if n < 2 {
        return 0.0;
    }
    let total: f64 = (1..n).map(|t| step_length(positions, t)).sum();
    total / (n - 1) as f64
}

/// Length of the step from row `t − 1` to row `t`.
fn step_length(positions: ArrayView2<f64>, t: usize) -> f64 {
    positions
        .row(t)
        .iter()
        .zip(positions.row(t - 1).iter())
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt()
}

/// Adds independent `N(0, σ²)` noise to every coordinate of `positions`.
///
/// `sigma` is in the positions' units and must be ≥ 0 ([`Perturbation::validate`]
/// checks it); with `sigma == 0` nothing is drawn from `rng`.
pub fn add_noise(positions: &mut Array2<f64>, sigma: f64, rng: &mut impl Rng) {
    if sigma == 0.0 {
        return;
    }
    for x in positions.iter_mut() {
        let z: f64 = rng.sample(StandardNormal);
        *x += sigma * z;
    }
}

/// Adds odometry-like random-walk drift to `positions`.
///
/// The error starts at zero on the first frame, `e_0 = 0`, and on every later
/// frame takes one Gaussian step per axis whose standard deviation is `rate`
/// times the length of the frame's step along the route:
///
/// ```text
/// e_t = e_{t−1} + N(0, (rate · ‖p_t − p_{t−1}‖)²)      (each axis independently)
/// p_t ← p_t + e_t
/// ```
///
/// Step lengths come from the positions as given (before any error is added),
/// so a frame that does not move (a repeated frame) adds no error. After steps
/// of lengths `s_1 … s_t` each axis's error has variance `rate² · Σ s_i²`; for
/// equal steps `s` and distance travelled `D = t·s` its standard deviation is
/// **`rate · sqrt(s · D)`**, growing with the square root of the distance.
///
/// `rate` is dimensionless and must be ≥ 0; with `rate == 0` nothing is drawn.
pub fn add_drift(positions: &mut Array2<f64>, rate: f64, rng: &mut impl Rng) {
    let n = positions.nrows();
    if rate == 0.0 || n < 2 {
        return;
    }
    let steps: Vec<f64> = (1..n).map(|t| step_length(positions.view(), t)).collect();
    let mut err = vec![0.0f64; positions.ncols()];
    for t in 1..n {
        let sd = rate * steps[t - 1];
        for (c, e) in err.iter_mut().enumerate() {
            let z: f64 = rng.sample(StandardNormal);
            *e += sd * z;
            positions[[t, c]] += *e;
        }
    }
}

/// Adds the constant `offset` (`[dx, dy]`) to every position.
pub fn add_offset(positions: &mut Array2<f64>, offset: [f64; 2]) {
    for mut row in positions.axis_iter_mut(Axis(0)) {
        for (x, d) in row.iter_mut().zip(offset) {
            *x += d;
        }
    }
}

/// The original frame index of each frame of a traversal of `n` frames
/// resampled at a varying speed.
///
/// A cursor `t` starts at 0 and, after each output frame `k`, advances by
///
/// ```text
/// ratio · (1 + variation · u_k),   u_k = sin(2π·k / period + φ),   φ ~ U[0, 2π)
/// ```
///
/// so the speed swings smoothly between `ratio·(1 − variation)` and
/// `ratio·(1 + variation)` original frames per output frame, with one full
/// swing every `period` output frames and a seeded phase `φ` (the only draw
/// from `rng`). Output frame `k` shows original frame `round(t)` (clamped to
/// `n − 1`); the list ends when `t > n − 1`. `ratio > 1` skips frames (a faster
/// query), `ratio < 1` repeats them (a slower one); `ratio = 1` with
/// `variation = 0` gives `0, 1, …, n − 1`.
///
/// Errors (naming the value) unless `n ≥ 1`, `ratio` is finite and > 0,
/// `0 ≤ variation < 1`, `period` is finite and > 0, and the list would hold at
/// most [`MAX_SPEED_FRAMES`] frames.
pub fn speed_frames(
    n: usize,
    ratio: f64,
    variation: f64,
    period: f64,
    rng: &mut impl Rng,
) -> Result<Vec<usize>> {
    if n == 0 {
        return Err(param(
            "frames",
            n,
            "the traversal is empty, so the resampled query would have no frame",
        ));
    }
    check_speed(ratio, variation, period, "ratio", "variation", "period")?;
    let slowest = ratio * (1.0 - variation);
    let bound = (n - 1) as f64 / slowest + 1.0;
    if bound > MAX_SPEED_FRAMES as f64 {
        return Err(param(
            "ratio",
            ratio,
            format!(
                "with variation {variation} it could resample {n} frames into up to {bound:.0}, \
                 more than the limit of {MAX_SPEED_FRAMES}"
            ),
        ));
    }
    let phase = rng.gen::<f64>() * std::f64::consts::TAU;
    let last = (n - 1) as f64;
    let mut frames = Vec::with_capacity(bound.ceil() as usize);
    let mut t = 0.0f64;
    let mut k = 0usize;
    while t <= last {
        frames.push((t.round() as usize).min(n - 1));
        let u = (std::f64::consts::TAU * k as f64 / period + phase).sin();
        t += ratio * (1.0 + variation * u);
        k += 1;
    }
    Ok(frames)
}

/// The rows of a traversal of `n` frames cut into `pieces` and played out
/// of order: `pieces − 1` distinct cut points drawn uniformly from `1..n`,
/// the pieces shuffled so that neither the first piece comes first nor any
/// piece is followed by the next, so that the traversal starts mid-route and
/// jumps `pieces − 1` times (a robot put down elsewhere, or carried). Returns the rows and the
/// output rows where a piece other than the first starts. `pieces = 1`
/// gives `0, 1, …, n − 1` and no jump, without a draw.
///
/// Errors (naming the value) unless `1 ≤ pieces ≤ n`.
pub fn piece_rows(n: usize, pieces: usize, rng: &mut impl Rng) -> Result<(Vec<usize>, Vec<usize>)> {
    if pieces == 0 || pieces > n {
        return Err(param(
            "pieces",
            pieces,
            format!("must be between 1 and the query's {n} frames (1 = in order)"),
        ));
    }
    if pieces == 1 {
        return Ok(((0..n).collect(), Vec::new()));
    }
    let mut cuts = rand::seq::index::sample(rng, n - 1, pieces - 1).into_vec();
    for c in &mut cuts {
        *c += 1;
    }
    cuts.sort_unstable();
    let bounds: Vec<usize> = std::iter::once(0).chain(cuts).chain([n]).collect();
    // A piece followed by the next one would be no jump: shuffle until no
    // piece is, and the first is not (100 tries; then in reverse, which is
    // such an order).
    let jumps_everywhere = |o: &[usize]| o[0] != 0 && o.windows(2).all(|w| w[1] != w[0] + 1);
    let mut order: Vec<usize> = (0..pieces).collect();
    let mut tries = 0;
    loop {
        rand::seq::SliceRandom::shuffle(order.as_mut_slice(), rng);
        tries += 1;
        if jumps_everywhere(&order) {
            break;
        }
        if tries == 100 {
            order = (0..pieces).rev().collect();
            break;
        }
    }
    let mut rows = Vec::with_capacity(n);
    let mut jumps = Vec::with_capacity(pieces - 1);
    for (i, &k) in order.iter().enumerate() {
        if i > 0 {
            jumps.push(rows.len());
        }
        rows.extend(bounds[k]..bounds[k + 1]);
    }
    Ok((rows, jumps))
}

/// Checks the speed parameters, naming them as `names` in errors.
fn check_speed(
    ratio: f64,
    variation: f64,
    period: f64,
    ratio_name: &str,
    variation_name: &str,
    period_name: &str,
) -> Result<()> {
    if !(ratio.is_finite() && ratio > 0.0) {
        return Err(param(
            ratio_name,
            ratio,
            "must be a finite number > 0 (1 = the original speed, 2 = twice as fast, 0.5 = half)",
        ));
    }
    if !(variation.is_finite() && (0.0..1.0).contains(&variation)) {
        return Err(param(
            variation_name,
            variation,
            "must be in [0, 1) (the relative swing of the speed around its mean)",
        ));
    }
    if !(period.is_finite() && period > 0.0) {
        return Err(param(
            period_name,
            period,
            "must be a finite number of frames > 0",
        ));
    }
    Ok(())
}

fn param(name: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Error {
    Error::Param {
        name: name.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// The unit of [`Perturbation::noise`] and [`Perturbation::offset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// The positions' own units (metres for GPS positions).
    #[default]
    Native,
    /// Mean inter-frame steps of the original positions ([`mean_step`]): for
    /// synthetic positions, whose units carry no meaning.
    Steps,
}

impl std::fmt::Display for Unit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Unit::Native => "native",
            Unit::Steps => "steps",
        })
    }
}

impl std::str::FromStr for Unit {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "native" => Ok(Unit::Native),
            "steps" => Ok(Unit::Steps),
            _ => Err(param("unit", s, "must be `native` or `steps`")),
        }
    }
}

/// A query position model: what [`Perturbation::apply`] does to a traversal.
///
/// [`Default`] changes nothing. Every field is recorded with the outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Perturbation {
    /// σ of the independent Gaussian noise per axis, in `unit`s (≥ 0).
    pub noise: f64,
    /// Drift rate (dimensionless, ≥ 0): σ of each step's error as a fraction of
    /// the step's length; see [`add_drift`].
    pub drift: f64,
    /// Constant offset `[dx, dy]`, in `unit`s.
    pub offset: [f64; 2],
    /// Mean speed ratio (> 0): original frames per output frame; see [`speed_frames`].
    pub speed: f64,
    /// Relative swing of the speed around its mean, in [0, 1).
    pub speed_variation: f64,
    /// Output frames per full swing of the speed (> 0).
    pub speed_period: f64,
    /// Pieces the query is cut into and played out of order, last (1: in
    /// order); see [`piece_rows`].
    pub pieces: usize,
    /// Unit of `noise` and `offset`.
    pub unit: Unit,
    /// Seed of every random draw.
    pub seed: u64,
}

impl Default for Perturbation {
    fn default() -> Self {
        Perturbation {
            noise: 0.0,
            drift: 0.0,
            offset: [0.0, 0.0],
            speed: 1.0,
            speed_variation: 0.0,
            speed_period: 100.0,
            pieces: 1,
            unit: Unit::Native,
            seed: 0,
        }
    }
}

/// A traversal after [`Perturbation::apply`].
#[derive(Debug, Clone)]
pub struct Perturbed {
    /// `[M × D]`: row `i` is original row `frames[i]`.
    pub descriptors: Array2<f32>,
    /// `[M × 2]`: the perturbed positions of the resampled frames.
    pub positions: Array2<f64>,
    /// `[M × 2]`: row `i` is original position `frames[i]`, unperturbed (the
    /// ground truth of the resampled query).
    pub true_positions: Array2<f64>,
    /// Original frame index of each output frame.
    pub frames: Vec<usize>,
    /// Output frames where a piece other than the first starts (`pieces`).
    pub jumps: Vec<usize>,
    /// What one `unit` of `noise` and `offset` came to in the positions' units:
    /// 1 for [`Unit::Native`], the original positions' [`mean_step`] for [`Unit::Steps`].
    pub scale: f64,
}

/// Sub-stream tags: each component draws from its own generator.
const STREAM_SPEED: u64 = 1;
const STREAM_DRIFT: u64 = 2;
const STREAM_NOISE: u64 = 3;
const STREAM_PIECES: u64 = 4;

/// Seed of sub-stream `stream` of `seed` (SplitMix64's finaliser over both).
fn substream_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Perturbation {
    /// True when applying `self` changes nothing.
    pub fn is_identity(&self) -> bool {
        self.noise == 0.0
            && self.drift == 0.0
            && self.offset == [0.0, 0.0]
            && self.speed == 1.0
            && self.speed_variation == 0.0
            && self.pieces == 1
    }

    /// Checks every field; an error names the field and its value.
    pub fn validate(&self) -> Result<()> {
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(param("noise", self.noise, "σ must be a finite number ≥ 0"));
        }
        if !(self.drift.is_finite() && self.drift >= 0.0) {
            return Err(param(
                "drift",
                self.drift,
                "the rate must be a finite number ≥ 0",
            ));
        }
        if !self.offset.iter().all(|x| x.is_finite()) {
            return Err(param(
                "offset",
                format!("[{}, {}]", self.offset[0], self.offset[1]),
                "both components must be finite",
            ));
        }
        check_speed(
            self.speed,
            self.speed_variation,
            self.speed_period,
            "speed",
            "speed_variation",
            "speed_period",
        )
    }

    /// The positions' units per `unit` for these original positions, checked.
    fn resolve_scale(&self, positions: ArrayView2<f64>) -> Result<f64> {
        match self.unit {
            Unit::Native => Ok(1.0),
            Unit::Steps => {
                let s = mean_step(positions);
                let needed = self.noise != 0.0 || self.offset != [0.0, 0.0];
                if needed && !(s.is_finite() && s > 0.0) {
                    return Err(param(
                        "unit",
                        "steps",
                        format!(
                            "the positions' mean step is {s} ({} frames), so a σ or offset in \
                             steps has no size; give them in native units",
                            positions.nrows()
                        ),
                    ));
                }
                Ok(s)
            }
        }
    }

    /// Resamples a query traversal and perturbs its positions.
    ///
    /// In order: the speed model picks the frames ([`speed_frames`]) and
    /// descriptors and positions are both selected by that one list, so row `i`
    /// of each is original frame `frames[i]`; then drift, noise and offset are
    /// added to the positions; last, `pieces` cuts the frames into pieces
    /// played out of order ([`piece_rows`]), positions and descriptors
    /// together (the positions jump with their frames, as GPS would). With [`Unit::Steps`], σ and the offset are
    /// multiplied by the original positions' [`mean_step`] (recorded as
    /// `scale`). Speed, drift and noise draw from separate generators derived
    /// from `seed`, so changing one component's value leaves the others'
    /// realisations unchanged.
    ///
    /// Errors when a field is invalid ([`Perturbation::validate`]), when
    /// `positions` is not `[N × 2]` with `N ≥ 1` finite rows, when the row
    /// counts differ, or when steps are asked for positions that do not move.
    pub fn apply(
        &self,
        descriptors: ArrayView2<f32>,
        positions: ArrayView2<f64>,
    ) -> Result<Perturbed> {
        self.validate()?;
        check_positions("positions", positions)?;
        if descriptors.nrows() != positions.nrows() {
            return Err(Error::Shape {
                what: "descriptors and positions".into(),
                expected: format!(
                    "one descriptor row per position ({} rows)",
                    positions.nrows()
                ),
                got: format!("{} descriptor rows", descriptors.nrows()),
            });
        }
        let scale = self.resolve_scale(positions)?;
        let mut speed_rng = StdRng::seed_from_u64(substream_seed(self.seed, STREAM_SPEED));
        let frames = speed_frames(
            positions.nrows(),
            self.speed,
            self.speed_variation,
            self.speed_period,
            &mut speed_rng,
        )
        // `speed_frames` names its own argument; here it is the speed.
        .map_err(|e| match e {
            Error::Param {
                name,
                value,
                reason,
            } if name == "ratio" => Error::Param {
                name: "speed".into(),
                value,
                reason,
            },
            e => e,
        })?;
        let descriptors = descriptors.select(Axis(0), &frames);
        let true_positions = positions.select(Axis(0), &frames);
        let mut out = true_positions.clone();
        let mut drift_rng = StdRng::seed_from_u64(substream_seed(self.seed, STREAM_DRIFT));
        add_drift(&mut out, self.drift, &mut drift_rng);
        let mut noise_rng = StdRng::seed_from_u64(substream_seed(self.seed, STREAM_NOISE));
        add_noise(&mut out, self.noise * scale, &mut noise_rng);
        add_offset(&mut out, [self.offset[0] * scale, self.offset[1] * scale]);
        let mut pieces_rng = StdRng::seed_from_u64(substream_seed(self.seed, STREAM_PIECES));
        let (rows, jumps) = piece_rows(frames.len(), self.pieces, &mut pieces_rng)?;
        Ok(Perturbed {
            descriptors: descriptors.select(Axis(0), &rows),
            positions: out.select(Axis(0), &rows),
            true_positions: true_positions.select(Axis(0), &rows),
            frames: rows.iter().map(|&r| frames[r]).collect(),
            jumps,
            scale,
        })
    }

    /// Drift, noise and offset on `positions`, without resampling and without
    /// `seed`: every draw comes from `rng` (drift first, then noise), so a
    /// training loop can draw a fresh realisation per batch.
    ///
    /// With [`Unit::Steps`] σ and the offset are scaled by `positions`'
    /// [`mean_step`] (zero for fewer than two rows, which then leaves only the
    /// drift). The speed fields are ignored. Call [`Perturbation::validate`]
    /// once beforehand: invalid values are not checked here (a NaN σ gives NaN
    /// positions).
    pub fn perturb_positions(&self, positions: ArrayView2<f64>, rng: &mut impl Rng) -> Array2<f64> {
        let scale = match self.unit {
            Unit::Native => 1.0,
            Unit::Steps => mean_step(positions),
        };
        let mut out = positions.to_owned();
        add_drift(&mut out, self.drift, rng);
        add_noise(&mut out, self.noise * scale, rng);
        add_offset(&mut out, [self.offset[0] * scale, self.offset[1] * scale]);
        out
    }
}

/// Checks that `positions` is `[N × 2]` with `N ≥ 1` and finite values; the
/// error names `what`.
pub fn check_positions(what: &str, positions: ArrayView2<f64>) -> Result<()> {
    if positions.nrows() == 0 || positions.ncols() != 2 {
        return Err(Error::Shape {
            what: what.into(),
            expected: "[frames ≥ 1, 2]".into(),
            got: format!("{:?}", positions.shape()),
        });
    }
    for ((row, col), &value) in positions.indexed_iter() {
        if !value.is_finite() {
            return Err(Error::NonFinite {
                what: what.into(),
                row,
                col,
                value: value as f32,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
