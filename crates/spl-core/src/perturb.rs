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
    /// What one `unit` of `noise` and `offset` came to in the positions' units:
    /// 1 for [`Unit::Native`], the original positions' [`mean_step`] for [`Unit::Steps`].
    pub scale: f64,
}

/// Sub-stream tags: each component draws from its own generator.
const STREAM_SPEED: u64 = 1;
const STREAM_DRIFT: u64 = 2;
const STREAM_NOISE: u64 = 3;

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
    /// added to the positions. With [`Unit::Steps`], σ and the offset are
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
        Ok(Perturbed {
            descriptors,
            positions: out,
            true_positions,
            frames,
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
mod tests {
    use super::*;
    use ndarray::Array1;

    /// A straight route along x with equal steps `s`.
    fn line(n: usize, s: f64) -> Array2<f64> {
        Array2::from_shape_fn((n, 2), |(t, c)| if c == 0 { t as f64 * s } else { 3.0 })
    }

    /// A curved route with unequal steps, and descriptors that encode the frame.
    fn route(n: usize) -> (Array2<f32>, Array2<f64>) {
        let p = Array2::from_shape_fn((n, 2), |(t, c)| {
            let a = t as f64 * 0.05;
            if c == 0 {
                10.0 * a.cos() + t as f64
            } else {
                10.0 * a.sin()
            }
        });
        let d = Array2::from_shape_fn((n, 5), |(t, j)| (t * 10 + j) as f32);
        (d, p)
    }

    fn mean_std(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
        (m, var.sqrt())
    }

    #[test]
    fn mean_step_of_known_routes() {
        assert_eq!(mean_step(line(11, 0.5).view()), 0.5);
        let p = ndarray::array![[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]];
        assert_eq!(mean_step(p.view()), 3.0);
        assert_eq!(mean_step(ndarray::array![[1.0, 2.0]].view()), 0.0);
    }

    #[test]
    fn apply_is_reproducible_from_the_seed() {
        let (d, p) = route(300);
        let pert = Perturbation {
            noise: 0.3,
            drift: 0.05,
            offset: [1.0, -2.0],
            speed: 1.3,
            speed_variation: 0.4,
            speed_period: 40.0,
            seed: 7,
            ..Default::default()
        };
        let a = pert.apply(d.view(), p.view()).unwrap();
        let b = pert.apply(d.view(), p.view()).unwrap();
        assert_eq!(a.frames, b.frames);
        assert_eq!(a.positions, b.positions);
        assert_eq!(a.descriptors, b.descriptors);
        let c = Perturbation { seed: 8, ..pert }
            .apply(d.view(), p.view())
            .unwrap();
        assert_ne!(a.frames, c.frames, "another seed, another speed profile");
        assert_ne!(a.positions.row(0), c.positions.row(0));
    }

    #[test]
    fn components_draw_from_independent_streams() {
        let (d, p) = route(300);
        let base = Perturbation {
            drift: 0.05,
            speed: 1.5,
            speed_variation: 0.5,
            speed_period: 30.0,
            seed: 11,
            ..Default::default()
        };
        let a = base.apply(d.view(), p.view()).unwrap();
        let noisy = Perturbation {
            noise: 2.0,
            ..base.clone()
        };
        let b = noisy.apply(d.view(), p.view()).unwrap();
        assert_eq!(a.frames, b.frames, "σ must not change the speed profile");
        assert_ne!(a.positions, b.positions);
        // Without drift, b − (no-drift, noisy) is exactly a's drift: compare the
        // noise realisation with and without drift instead.
        let no_drift = Perturbation {
            drift: 0.0,
            ..noisy.clone()
        }
        .apply(d.view(), p.view())
        .unwrap();
        let noise_with_drift = &b.positions - &a.positions;
        let noise_alone = &no_drift.positions - &no_drift.true_positions;
        for (x, y) in noise_with_drift.iter().zip(noise_alone.iter()) {
            assert!((x - y).abs() < 1e-9, "drift must not change the noise");
        }
    }

    #[test]
    fn noise_has_mean_zero_and_std_sigma() {
        let sigma = 0.7;
        let mut p = Array2::<f64>::zeros((20_000, 2));
        let mut rng = StdRng::seed_from_u64(3);
        add_noise(&mut p, sigma, &mut rng);
        for c in 0..2 {
            let col: Vec<f64> = p.column(c).to_vec();
            let (m, s) = mean_std(&col);
            // Standard errors: σ/√n ≈ 0.005 for the mean, ≈ 0.5 % for σ.
            assert!(m.abs() < 0.025, "axis {c}: mean {m}");
            assert!((s / sigma - 1.0).abs() < 0.03, "axis {c}: std {s}");
        }
        let r = mean_std(
            &p.column(0)
                .iter()
                .zip(p.column(1).iter())
                .map(|(a, b)| a * b)
                .collect::<Vec<_>>(),
        );
        assert!(
            r.0.abs() < 0.03,
            "axes must be independent: E[xy] = {}",
            r.0
        );
    }

    #[test]
    fn zero_noise_and_zero_drift_change_nothing() {
        let (_, p) = route(50);
        let mut q = p.clone();
        let mut rng = StdRng::seed_from_u64(1);
        add_noise(&mut q, 0.0, &mut rng);
        add_drift(&mut q, 0.0, &mut rng);
        assert_eq!(q, p);
    }

    #[test]
    fn drift_std_follows_rate_sqrt_step_distance() {
        let (n, s, rate) = (101, 0.5, 0.2);
        let clean = line(n, s);
        let seeds = 2_000;
        let (mut at_mid, mut at_end) = (Vec::new(), Vec::new());
        for seed in 0..seeds {
            let mut p = clean.clone();
            add_drift(&mut p, rate, &mut StdRng::seed_from_u64(seed));
            assert_eq!(p.row(0), clean.row(0), "e_0 must be 0");
            for c in 0..2 {
                at_mid.push(p[[50, c]] - clean[[50, c]]);
                at_end.push(p[[100, c]] - clean[[100, c]]);
            }
        }
        for (t, errs) in [(50usize, &at_mid), (100, &at_end)] {
            let distance = t as f64 * s;
            let expected = rate * (s * distance).sqrt();
            let (m, sd) = mean_std(errs);
            assert!(
                m.abs() < 4.0 * expected / (errs.len() as f64).sqrt(),
                "t {t}: mean {m}"
            );
            assert!(
                (sd / expected - 1.0).abs() < 0.05,
                "t {t}: std {sd}, formula {expected}"
            );
        }
    }

    #[test]
    fn drift_does_not_grow_while_standing_still() {
        // Frames 10..20 repeat one position: the error must stay put there.
        let mut clean = line(30, 1.0);
        for t in 10..20 {
            clean[[t, 0]] = 9.0;
        }
        let mut p = clean.clone();
        add_drift(&mut p, 0.3, &mut StdRng::seed_from_u64(5));
        let e = &p - &clean;
        for t in 10..20 {
            assert_eq!(e.row(t), e.row(9), "frame {t} moved no distance");
        }
        assert_ne!(e.row(20), e.row(9));
    }

    #[test]
    fn offset_is_exact() {
        let (_, p) = route(20);
        let mut q = p.clone();
        add_offset(&mut q, [2.5, -1.25]);
        for t in 0..20 {
            assert_eq!(q[[t, 0]], p[[t, 0]] + 2.5);
            assert_eq!(q[[t, 1]], p[[t, 1]] - 1.25);
        }
    }

    #[test]
    fn speed_identity() {
        let mut rng = StdRng::seed_from_u64(0);
        let f = speed_frames(57, 1.0, 0.0, 10.0, &mut rng).unwrap();
        assert_eq!(f, (0..57).collect::<Vec<_>>());
        assert_eq!(speed_frames(1, 3.0, 0.5, 10.0, &mut rng).unwrap(), vec![0]);
    }

    #[test]
    fn speed_ratio_two_skips_frames() {
        let n = 1_000;
        let f = speed_frames(n, 2.0, 0.2, 50.0, &mut StdRng::seed_from_u64(9)).unwrap();
        assert!(
            (f.len() as f64 - n as f64 / 2.0).abs() < 0.05 * n as f64 / 2.0,
            "{} frames",
            f.len()
        );
        assert_eq!(f[0], 0);
        assert!(*f.last().unwrap() >= n - 3);
        for w in f.windows(2) {
            assert!((1..=3).contains(&(w[1] - w[0])), "step {} → {}", w[0], w[1]);
        }
        // The speed varies: both short and long steps occur.
        assert!(f.windows(2).any(|w| w[1] - w[0] == 1 || w[1] - w[0] == 3));
    }

    #[test]
    fn speed_ratio_half_repeats_frames() {
        let n = 400;
        let f = speed_frames(n, 0.5, 0.0, 50.0, &mut StdRng::seed_from_u64(2)).unwrap();
        assert!(
            (f.len() as i64 - 2 * n as i64).abs() <= 2,
            "{} frames",
            f.len()
        );
        for w in f.windows(2) {
            assert!(w[1] == w[0] || w[1] == w[0] + 1, "{} → {}", w[0], w[1]);
        }
        let mut counts = vec![0usize; n];
        for &i in &f {
            counts[i] += 1;
        }
        assert!(counts.iter().all(|&c| c >= 1), "every frame shown");
        assert!(counts.iter().filter(|&&c| c >= 2).count() > n / 2);
    }

    #[test]
    fn speed_profile_is_smooth_and_seeded() {
        let a = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(4)).unwrap();
        let b = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(4)).unwrap();
        let c = speed_frames(2_000, 1.0, 0.9, 100.0, &mut StdRng::seed_from_u64(5)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Local speed over 20 output frames ranges close to 0.1 … 1.9.
        let speeds: Vec<f64> = a
            .windows(21)
            .map(|w| (w[20] - w[0]) as f64 / 20.0)
            .collect();
        let lo = speeds.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = speeds.iter().cloned().fold(0.0, f64::max);
        assert!(lo < 0.4 && hi > 1.6, "speeds {lo} … {hi}");
    }

    #[test]
    fn speed_rejects_bad_values_by_name() {
        let mut rng = StdRng::seed_from_u64(0);
        for (ratio, var, per, needle) in [
            (0.0, 0.0, 10.0, "ratio = 0"),
            (-1.0, 0.0, 10.0, "ratio = -1"),
            (f64::NAN, 0.0, 10.0, "ratio = NaN"),
            (f64::INFINITY, 0.0, 10.0, "ratio = inf"),
            (1.0, 1.0, 10.0, "variation = 1"),
            (1.0, -0.1, 10.0, "variation = -0.1"),
            (1.0, 0.5, 0.0, "period = 0"),
            (1e-12, 0.0, 10.0, "ratio = 0.000000000001"),
        ] {
            let e = speed_frames(100, ratio, var, per, &mut rng)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{e:?} should name {needle:?}");
        }
        let e = speed_frames(0, 1.0, 0.0, 10.0, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frames = 0"), "{e}");
    }

    #[test]
    fn apply_keeps_descriptors_and_positions_paired() {
        let (d, p) = route(120);
        let pert = Perturbation {
            speed: 1.7,
            speed_variation: 0.6,
            speed_period: 15.0,
            noise: 0.5,
            drift: 0.1,
            seed: 3,
            ..Default::default()
        };
        let out = pert.apply(d.view(), p.view()).unwrap();
        let m = out.frames.len();
        assert_eq!(out.descriptors.dim(), (m, 5));
        assert_eq!(out.positions.dim(), (m, 2));
        assert!(m < 120 && m > 40, "{m} frames");
        for (i, &f) in out.frames.iter().enumerate() {
            assert_eq!(out.descriptors.row(i), d.row(f), "descriptor row {i}");
            assert_eq!(out.true_positions.row(i), p.row(f), "position row {i}");
            assert_eq!(out.descriptors[[i, 0]], (f * 10) as f32);
        }
        // Positions were perturbed; the same frames without noise are exact.
        assert_ne!(out.positions, out.true_positions);
        let clean = Perturbation {
            noise: 0.0,
            drift: 0.0,
            ..pert
        }
        .apply(d.view(), p.view())
        .unwrap();
        assert_eq!(clean.frames, out.frames);
        assert_eq!(clean.positions, clean.true_positions);
    }

    /// Issue 29's second battery: `spl-perturb --speed 1e-9` was refused
    /// naming `--ratio`, which it does not have.
    #[test]
    fn a_speed_too_slow_to_resample_is_named_as_the_speed() {
        let (d, p) = route(40);
        let pert = Perturbation {
            speed: 1e-9,
            ..Default::default()
        };
        let e = pert.apply(d.view(), p.view()).unwrap_err().to_string();
        assert!(
            e.contains("speed = 0.000000001") && !e.contains("ratio"),
            "{e}"
        );
    }

    #[test]
    fn default_changes_nothing() {
        let (d, p) = route(40);
        let pert = Perturbation::default();
        assert!(pert.is_identity());
        let out = pert.apply(d.view(), p.view()).unwrap();
        assert_eq!(out.frames, (0..40).collect::<Vec<_>>());
        assert_eq!(out.descriptors, d);
        assert_eq!(out.positions, p);
        assert_eq!(out.scale, 1.0);
    }

    #[test]
    fn unit_steps_scales_noise_and_offset_by_mean_step() {
        let p = line(2_001, 2.0);
        let d = Array2::<f32>::zeros((2_001, 1));
        let pert = Perturbation {
            offset: [1.0, -0.5],
            unit: Unit::Steps,
            ..Default::default()
        };
        let out = pert.apply(d.view(), p.view()).unwrap();
        assert_eq!(out.scale, 2.0);
        for t in 0..p.nrows() {
            assert_eq!(out.positions[[t, 0]], p[[t, 0]] + 2.0);
            assert_eq!(out.positions[[t, 1]], p[[t, 1]] - 1.0);
        }
        let noisy = Perturbation {
            noise: 0.5,
            unit: Unit::Steps,
            ..Default::default()
        }
        .apply(d.view(), p.view())
        .unwrap();
        let err: Vec<f64> = (&noisy.positions - &p).iter().cloned().collect();
        let (_, sd) = mean_std(&err);
        assert!(
            (sd / 1.0 - 1.0).abs() < 0.04,
            "σ = 0.5 steps of 2.0 → std {sd}"
        );
        // Native: the same σ is taken as is.
        let native = Perturbation {
            noise: 0.5,
            ..Default::default()
        }
        .apply(d.view(), p.view())
        .unwrap();
        assert_eq!(native.scale, 1.0);
        let (_, sd) = mean_std(&(&native.positions - &p).iter().cloned().collect::<Vec<_>>());
        assert!((sd / 0.5 - 1.0).abs() < 0.04, "std {sd}");
    }

    #[test]
    fn unit_steps_uses_the_original_mean_step() {
        // A slower query repeats frames (steps of 0); the scale must still be
        // the original traversal's mean step.
        let p = line(100, 3.0);
        let d = Array2::<f32>::zeros((100, 1));
        let out = Perturbation {
            offset: [1.0, 0.0],
            speed: 0.25,
            unit: Unit::Steps,
            ..Default::default()
        }
        .apply(d.view(), p.view())
        .unwrap();
        assert_eq!(out.scale, 3.0);
        assert_eq!(out.positions[[0, 0]], 3.0);
    }

    #[test]
    fn unit_steps_needs_moving_positions() {
        let p = Array2::from_elem((10, 2), 1.0);
        let d = Array2::<f32>::zeros((10, 3));
        let e = Perturbation {
            noise: 1.0,
            unit: Unit::Steps,
            ..Default::default()
        }
        .apply(d.view(), p.view())
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("unit = steps") && e.contains("mean step is 0"),
            "{e}"
        );
    }

    #[test]
    fn validate_names_the_field_and_value() {
        let cases: Vec<(Perturbation, &str)> = vec![
            (
                Perturbation {
                    noise: -1.0,
                    ..Default::default()
                },
                "noise = -1",
            ),
            (
                Perturbation {
                    noise: f64::NAN,
                    ..Default::default()
                },
                "noise = NaN",
            ),
            (
                Perturbation {
                    drift: -0.5,
                    ..Default::default()
                },
                "drift = -0.5",
            ),
            (
                Perturbation {
                    offset: [0.0, f64::INFINITY],
                    ..Default::default()
                },
                "offset = [0, inf]",
            ),
            (
                Perturbation {
                    speed: 0.0,
                    ..Default::default()
                },
                "speed = 0",
            ),
            (
                Perturbation {
                    speed_variation: 1.5,
                    ..Default::default()
                },
                "speed_variation = 1.5",
            ),
            (
                Perturbation {
                    speed_period: -3.0,
                    ..Default::default()
                },
                "speed_period = -3",
            ),
        ];
        for (p, needle) in cases {
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(needle), "{e:?} should contain {needle:?}");
        }
        assert!(Perturbation::default().validate().is_ok());
    }

    #[test]
    fn apply_rejects_bad_inputs() {
        let (d, p) = route(10);
        let pert = Perturbation::default();
        let e = pert
            .apply(
                d.select(Axis(0), &(0..9).collect::<Vec<_>>()).view(),
                p.view(),
            )
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("9 descriptor rows") && e.contains("10 rows"),
            "{e}"
        );
        let mut bad = p.clone();
        bad[[4, 1]] = f64::NAN;
        let e = pert.apply(d.view(), bad.view()).unwrap_err().to_string();
        assert!(e.contains("row 4") && e.contains("NaN"), "{e}");
        let three = Array2::<f64>::zeros((10, 3));
        let e = pert.apply(d.view(), three.view()).unwrap_err().to_string();
        assert!(e.contains("[10, 3]"), "{e}");
        let e = Perturbation {
            noise: -2.0,
            ..Default::default()
        }
        .apply(d.view(), p.view())
        .unwrap_err()
        .to_string();
        assert!(e.contains("noise = -2"), "{e}");
    }

    #[test]
    fn perturb_positions_keeps_frames_and_follows_rng() {
        let (_, p) = route(200);
        let pert = Perturbation {
            noise: 0.2,
            drift: 0.05,
            offset: [1.0, 1.0],
            speed: 3.0, // ignored: no resampling here
            ..Default::default()
        };
        let a = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
        let b = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
        let c = pert.perturb_positions(p.view(), &mut StdRng::seed_from_u64(2));
        assert_eq!(a.dim(), p.dim());
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Without drift the mean shift is the offset (noise averages out).
        let no_drift = Perturbation { drift: 0.0, ..pert };
        let n = no_drift.perturb_positions(p.view(), &mut StdRng::seed_from_u64(1));
        let shift: Array1<f64> = (&n - &p).mean_axis(Axis(0)).unwrap();
        assert!(
            (shift[0] - 1.0).abs() < 0.06 && (shift[1] - 1.0).abs() < 0.06,
            "{shift}"
        );
        assert_ne!(n, a, "the drift was applied");
        let steps = Perturbation {
            offset: [1.0, 0.0],
            unit: Unit::Steps,
            ..Default::default()
        };
        let q = line(10, 4.0);
        let moved = steps.perturb_positions(q.view(), &mut StdRng::seed_from_u64(0));
        assert_eq!(moved[[3, 0]], q[[3, 0]] + 4.0);
    }

    #[test]
    fn serde_round_trip_and_defaults() {
        let p = Perturbation {
            noise: 1.5,
            unit: Unit::Steps,
            seed: 42,
            ..Default::default()
        };
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.contains("\"unit\":\"steps\""), "{json}");
        let back: Perturbation = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        let partial: Perturbation = serde_json::from_str(r#"{"drift": 0.1}"#).unwrap();
        assert_eq!(
            partial,
            Perturbation {
                drift: 0.1,
                ..Default::default()
            }
        );
        assert!(serde_json::from_str::<Perturbation>(r#"{"sigma": 1}"#).is_err());
        assert_eq!("steps".parse::<Unit>().unwrap(), Unit::Steps);
        let e = "metres".parse::<Unit>().unwrap_err().to_string();
        assert!(e.contains("unit = metres"), "{e}");
    }
}
