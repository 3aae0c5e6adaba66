//! A filter that fuses vision with imperfect positions (issue 17): a bank of
//! discrete Bayes filters over the reference places, each with its own vision
//! sharpness, way of reading the positions, noise scale and speed, weighted
//! online by how well it predicts what it sees.
//!
//! This is not one of the paper's methods. It answers the trade-off of the
//! query-perturbation sweeps: SPL reads positions and collapses when they are
//! poor; the classical methods read none and cannot use good ones.
//!
//! # Model
//!
//! The hidden state is the reference place `i ∈ 0…N−1` at the current query
//! frame. Every model `k` of the bank is a forward (causal) filter
//! `b_k(i) ∝ p(i | observations so far, model k)`:
//!
//! - **Motion**: the place advances `Δ` places per query frame, `Δ` drawn
//!   around the model's speed `v` (the mass split between `⌊v⌋` and `⌈v⌉`,
//!   each blurred by [`FusionParams::blur`] to its two neighbours); with
//!   probability [`FusionParams::jump`] the vehicle is anywhere (recovery
//!   from a lost track). The last place absorbs moves past the end. The first
//!   frame is not moved: the uniform prior is its prediction.
//! - **Vision**: `s_i` the cosine similarity of the query to place `i`,
//!   `z_i = (s_i − mean) / std` over all places. Under "place `i` is not
//!   the query's" `z_i ~ N(0, 1)` (true for all but a few places, by
//!   construction); under "it is", `z_i ~ N(μ, 1)` with probability
//!   `1 − ρ`, or vision failed on that frame and `z_i ~ N(0, 1)` with
//!   probability `ρ` ([`FusionParams::vision_outlier`]). The likelihood ratio
//!   is `ρ + (1 − ρ)·exp(μ z_i − μ²/2)`; it is never below `ρ`, so no single
//!   misleading frame can rule out the true place.
//! - **`μ` is calibrated on the reference traversal alone**: `μ_ref` is the
//!   median, over reference frames `j`, of the z-score of frames `j ± 1` among
//!   the similarities of frame `j` to every other reference frame (the
//!   signal-to-noise of "the same stretch of road seen again" under the
//!   reference's own conditions; [`reference_mu`]). Below
//!   [`MIN_REFERENCE_MU`] neighbouring frames are hardly more alike than any
//!   two (frames far apart, or a fixture of unrelated frames): the filter
//!   then uses [`FALLBACK_REFERENCE_MU`] and says so
//!   ([`Fusion::calibration`]); [`FusionParams::vision_snr`] gives the value
//!   instead. A query under other conditions (night, winter) sees
//!   less; the bank holds `μ_ref × f` for every factor `f` of
//!   [`FusionParams::vision_factors`] (default ½, ¼, ⅛), and the data choose
//!   among them online (below). No query frame is used for fitting.
//! - **Positions, absolute** (when the query has positions):
//!   `p_t ~ N(x_i, σ² I)` with probability `1 − ε`, or anywhere in a square
//!   of side `extent + 6σ` around the route with probability `ε`
//!   ([`FusionParams::position_outlier`]), `x_i` the reference positions,
//!   `extent` the diagonal of their bounding box. `σ` is **not known**: the
//!   bank holds `σ = f × step` for each factor of
//!   [`FusionParams::sigma_steps`] (default 0.1, ½, 2, 8, 32 mean reference
//!   steps) and `σ = extent` (positions all but ignored).
//! - **Positions, as odometry**: a biased position (a map offset, or drift
//!   that grows with distance) looks, frame by frame, like a precise one, and
//!   an absolute model with a small `σ` would follow it. An odometry model
//!   reads only the change `Δp = p_t − p_{t−1}`: each move `i → i + d` of its
//!   speed kernel is weighted by `(1 − ε)·N(Δp; x_{i+d} − x_i, σ_o² I) + ε·u`,
//!   `σ_o` from [`FusionParams::odometry_steps`] (default 0.1, ½, 2 steps).
//!   A move past the last place leaves the reference, which says nothing of
//!   where the vehicle then is: it is weighted by `ε·u` alone. (With no
//!   displacement there, the last place was the one place where every
//!   speed explained a query that stands still; odometry models piled their
//!   belief there and took the bank, and after a dozen still frames every
//!   query went to the last place with confidence 1.)
//!   Every model reads each position as a density of `p_t` given the past, so
//!   the two kinds compare by their evidence. No value is ever read from how
//!   a test input was perturbed.
//!
//! # Model weights
//!
//! Each model's evidence for frame `t` is its predictive likelihood
//! `c_k(t) = Σ_i pred_k(i) · L_k(i, t)` (vision likelihood ratio times
//! position density: comparable across models, as every model explains the
//! same observations). The log weights follow
//! `log w_k ← λ log w_k + (1 − λ) log π_k + log c_k(t)` with forgetting
//! `λ` ([`FusionParams::forget`], default 0.99: an effective memory of about
//! 100 frames, so that the bank can switch when, say, odometry starts to
//! drift) and prior `π_k`: half for absolute and half for odometry models
//! (each shared equally by its noise scales), uniform over vision factors,
//! [`FusionParams::speed_prior`] over speeds. The output posterior is
//! `Σ_k w_k b_k`. With the defaults the bank holds 81 models with positions
//! (3 vision factors × (6 absolute + 3 odometry scales) × 3 speeds) and 9
//! without.
//!
//! **The models share what they know about place.** Forgetting treats the
//! bank as a process that switches model now and then: about once in
//! `1/(1 − λ)` frames it takes a new one, drawn from the prior. Under that
//! process the belief of model `k` is not the belief of a filter that ran
//! model `k` from the start, but one that may have run any model before:
//! before each prediction the filter replaces a share
//! `β_k = α π_k / ((1 − α) w_k + α π_k)`, `α = 1 − λ`, of `b_k` by the last
//! posterior (the mixing step of the interacting multiple model filter,
//! Blom & Bar-Shalom 1988, for this switching prior). A model with much
//! weight keeps nearly all of its own belief; one with little starts from
//! what the bank knows. Without this, an odometry model on a straight,
//! evenly spaced route, where every move looks the same, learned nothing
//! about place from the positions (its belief stayed flat and piled up at
//! the last place), yet it explained a biased position stream better than
//! any absolute model frame by frame, took the weight, and sent every query
//! to the last place (issue 29: R@1 within ±2 frames 0.035 at a bias of
//! 0.15 steps, 1.0 now). Now it starts from the absolute models' place and
//! carries it along by the changes of position, which is what odometry is
//! for.
//!
//! Reference positions that all lie at one point (their bounding box at
//! most [`ONE_POINT`] of their largest coordinate) say nothing about place:
//! with vision they are dropped, with a warning ([`FusionFilter::warnings`]);
//! positions only is refused.
//!
//! # Output
//!
//! The best match of a query frame is the arg-max of the posterior; its
//! confidence is the posterior mass within ±[`FusionParams::confidence_radius`]
//! places of it. `scores.npy` holds the posterior itself (`[reference ×
//! query]`, every column sums to 1).
//!
//! Modes: with descriptors and positions (the default when positions are
//! given), descriptors only (no positions given), or positions only
//! ([`FusionParams::vision`] off). [`FusionFilter`] is the streaming form:
//! one [`FusionFilter::step`] per frame, as a robot would run it.
//!
//! Numerics: beliefs and factors are float32 (renormalised every frame; each
//! factor divided by its largest value, whose log goes into the evidence,
//! which is float64). Work per frame: the similarities (`N·D`), then
//! `O(models·N)`, the models in parallel with rayon.
//!
//! Defaults are this crate's choices, each stated on its setter; the vision
//! factors and the speed prior were chosen with Gardens Point in view
//! (docs/results/fusion.md says how).

use crate::difference::Gemm;
use crate::pairwise::similarity_scores;
use crate::validate;
use ndarray::{Array2, ArrayView1, ArrayView2, ShapeBuilder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use spl_core::{Match, MatchOutput, Matcher, Matches, Result, ScoreMatrix};

/// Parameters of the fusion filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FusionParams {
    pub(crate) vision: bool,
    pub(crate) vision_outlier: f64,
    pub(crate) vision_factors: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) vision_snr: Option<f64>,
    pub(crate) sigma_steps: Vec<f64>,
    pub(crate) position_outlier: f64,
    pub(crate) odometry_steps: Vec<f64>,
    pub(crate) speeds: Vec<f64>,
    pub(crate) speed_prior: Vec<f64>,
    pub(crate) blur: f64,
    pub(crate) jump: f64,
    pub(crate) forget: f64,
    pub(crate) confidence_radius: usize,
}

impl Default for FusionParams {
    fn default() -> Self {
        FusionParams {
            vision: true,
            vision_outlier: 0.5,
            vision_factors: vec![0.5, 0.25, 0.125],
            vision_snr: None,
            sigma_steps: vec![0.1, 0.5, 2.0, 8.0, 32.0],
            position_outlier: 0.05,
            odometry_steps: vec![0.1, 0.5, 2.0],
            speeds: vec![0.5, 1.0, 2.0],
            speed_prior: vec![0.1, 0.8, 0.1],
            blur: 0.05,
            jump: 1e-3,
            forget: 0.99,
            confidence_radius: 2,
        }
    }
}

impl FusionParams {
    /// The defaults below.
    pub fn new() -> Self {
        Self::default()
    }

    /// Use the descriptors (default on). Off: positions only.
    pub fn vision(mut self, on: bool) -> Self {
        self.vision = on;
        self
    }

    /// `ρ`, the probability that vision says nothing about a frame, in
    /// `(0, 1)`. Default 0.5 (this crate's choice: under a change of
    /// conditions half the frames may be unrecognisable).
    pub fn vision_outlier(mut self, rho: f64) -> Self {
        self.vision_outlier = rho;
        self
    }

    /// Factors of the reference-calibrated `μ_ref` in the bank, each in
    /// `(0, 1]`. Default ½, ¼, ⅛ (this crate's choice, made on Gardens
    /// Point: with 1 in the bank the filter trusted night-time vision too
    /// much; a query never sees under the reference's own conditions).
    pub fn vision_factors(mut self, f: Vec<f64>) -> Self {
        self.vision_factors = f;
        self
    }

    /// `μ_ref` given instead of calibrated on the reference (> 0), for a
    /// reference whose neighbouring frames do not resemble each other
    /// (frames far apart), where the calibration fails. Default: calibrated.
    pub fn vision_snr(mut self, mu: Option<f64>) -> Self {
        self.vision_snr = mu;
        self
    }

    /// Position noise scales of the absolute models, in mean reference
    /// steps, each > 0 (the route's extent is always added). Default 0.1, ½,
    /// 2, 8, 32: a tenth of a step (positions as good as the reference's) to
    /// a long way off.
    pub fn sigma_steps(mut self, s: Vec<f64>) -> Self {
        self.sigma_steps = s;
        self
    }

    /// `ε`, the probability that a position is an outlier, in `(0, 1)`.
    /// Default 0.05.
    pub fn position_outlier(mut self, e: f64) -> Self {
        self.position_outlier = e;
        self
    }

    /// Noise scales of the odometry models, in mean reference steps, each
    /// positive: the error of one frame's change of position. Default 0.1, 0.5, 2
    /// (a tenth of a step to twice a step, the drift rates of the sweep).
    /// Each odometry model also has a speed (its moves weighted by the speed's
    /// kernel and by how well they explain the change of position).
    pub fn odometry_steps(mut self, s: Vec<f64>) -> Self {
        self.odometry_steps = s;
        self
    }

    /// Query speeds of the bank, in reference places per query frame, each
    /// in `(0, 8]`. Default 0.5, 1, 2 (half to twice the reference's speed,
    /// the range of the speed sweep).
    pub fn speeds(mut self, v: Vec<f64>) -> Self {
        self.speeds = v;
        self
    }

    /// Prior weight of each speed (same length as the speeds, positive; they
    /// are normalised). Default 0.1, 0.8, 0.1: the query most likely drives as
    /// the reference did.
    pub fn speed_prior(mut self, p: Vec<f64>) -> Self {
        self.speed_prior = p;
        self
    }

    /// Mass each step moves to each neighbouring step, in `[0, 0.5)`. Default 0.05.
    pub fn blur(mut self, b: f64) -> Self {
        self.blur = b;
        self
    }

    /// Probability per frame of a jump to anywhere, in `[0, 1)`. Default 1e-3.
    pub fn jump(mut self, p: f64) -> Self {
        self.jump = p;
        self
    }

    /// Forgetting `λ` of the model weights, in `(0, 1]` (1: plain Bayesian
    /// model averaging over the whole query, and the models share no
    /// belief; `1 − λ` is also the switching rate behind the sharing of the
    /// module docs). Default 0.99.
    pub fn forget(mut self, l: f64) -> Self {
        self.forget = l;
        self
    }

    /// Half-width of the window whose posterior mass is the confidence.
    /// Default 2 (the ±2-frame tolerance of Tables IV and V).
    pub fn confidence_radius(mut self, r: usize) -> Self {
        self.confidence_radius = r;
        self
    }

    /// Validates; the error names the offending value.
    pub fn check(&self) -> Result<Fusion> {
        let open01 = |name: &str, v: f64| -> Result<()> {
            validate::finite(name, v)?;
            if v <= 0.0 || v >= 1.0 {
                return Err(validate::param(
                    name,
                    v,
                    "must lie strictly between 0 and 1",
                ));
            }
            Ok(())
        };
        open01("vision_outlier", self.vision_outlier)?;
        open01("position_outlier", self.position_outlier)?;
        let list = |name: &str, v: &[f64], lo: f64, hi: f64| -> Result<()> {
            if v.is_empty() {
                return Err(validate::param(name, "[]", "needs at least one value"));
            }
            for &x in v {
                validate::finite(name, x)?;
                if x <= lo || x > hi {
                    return Err(validate::param(
                        name,
                        x,
                        format!("must lie in ({lo}, {hi}]"),
                    ));
                }
            }
            Ok(())
        };
        list("vision_factors", &self.vision_factors, 0.0, 1.0)?;
        if let Some(mu) = self.vision_snr {
            list("vision_snr", &[mu], 0.0, 1e3)?;
        }
        list("sigma_steps", &self.sigma_steps, 0.0, 1e6)?;
        list("odometry_steps", &self.odometry_steps, 0.0, 1e6)?;
        list("speeds", &self.speeds, 0.0, 8.0)?;
        list("speed_prior", &self.speed_prior, 0.0, f64::MAX)?;
        if self.speed_prior.len() != self.speeds.len() {
            return Err(validate::param(
                "speed_prior",
                format!("{} values", self.speed_prior.len()),
                format!("needs one value per speed ({} speeds)", self.speeds.len()),
            ));
        }
        validate::finite("blur", self.blur)?;
        if !(0.0..0.5).contains(&self.blur) {
            return Err(validate::param("blur", self.blur, "must lie in [0, 0.5)"));
        }
        validate::finite("jump", self.jump)?;
        if !(0.0..1.0).contains(&self.jump) {
            return Err(validate::param("jump", self.jump, "must lie in [0, 1)"));
        }
        validate::finite("forget", self.forget)?;
        if self.forget <= 0.0 || self.forget > 1.0 {
            return Err(validate::param("forget", self.forget, "must lie in (0, 1]"));
        }
        Ok(Fusion {
            params: self.clone(),
            positions: None,
            calibration: Default::default(),
            warnings: Default::default(),
        })
    }
}

/// Validated fusion filter; [`Fusion::with_positions`] gives it the
/// traversals' positions.
#[derive(Debug, Clone)]
pub struct Fusion {
    params: FusionParams,
    positions: Option<(Array2<f64>, Array2<f64>)>,
    /// The vision calibration of the last match, for the run's record.
    calibration: std::sync::Arc<std::sync::Mutex<Option<VisionCalibration>>>,
    /// The warnings of the last match ([`FusionFilter::warnings`]).
    warnings: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Fusion {
    /// The reference's and the query's positions (`[frames × 2]`, one row
    /// per descriptor row, any planar unit); checked against the descriptors
    /// when matching.
    pub fn with_positions(mut self, reference: Array2<f64>, query: Array2<f64>) -> Result<Self> {
        spl_core::perturb::check_positions("reference positions", reference.view())?;
        spl_core::perturb::check_positions("query positions", query.view())?;
        self.positions = Some((reference, query));
        Ok(self)
    }

    /// The parameters.
    pub fn params_ref(&self) -> &FusionParams {
        &self.params
    }

    /// How the last [`Matcher::match_traversals`] set the vision
    /// signal-to-noise (`None` before any match).
    pub fn calibration(&self) -> Option<VisionCalibration> {
        *self.calibration.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The warnings of the last [`Matcher::match_traversals`]
    /// ([`FusionFilter::warnings`]; empty before any match).
    pub fn warnings(&self) -> Vec<String> {
        self.warnings
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// A streaming filter over `reference` (and its positions, when the
    /// queries will bring positions).
    pub fn filter(
        &self,
        reference: ArrayView2<f32>,
        reference_positions: Option<ArrayView2<f64>>,
    ) -> Result<FusionFilter> {
        FusionFilter::new(&self.params, reference, reference_positions)
    }
}

/// The smallest calibrated `μ_ref` the filter accepts (below it, neighbouring
/// reference frames are about as alike as any two).
pub const MIN_REFERENCE_MU: f64 = 0.5;

/// The `μ_ref` used when the calibration gives less than
/// [`MIN_REFERENCE_MU`]: a middle value of the routes measured here
/// (Nordland 64×32 summer 1.6, Gardens Point 4.2–4.4; docs/results/fusion.md).
pub const FALLBACK_REFERENCE_MU: f64 = 2.0;

/// How the vision signal-to-noise `μ_ref` was set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VisionCalibration {
    /// Calibrated on the reference (`None`: given, or vision off).
    pub calibrated: Option<f64>,
    /// The value used.
    pub used: f64,
}

impl VisionCalibration {
    /// A warning when the calibration failed and the fallback was used.
    pub fn warning(&self) -> Option<String> {
        let c = self.calibrated?;
        (c < MIN_REFERENCE_MU).then(|| {
            format!(
                "fusion: neighbouring reference frames hardly resemble each other (calibrated vision \
                 signal-to-noise {c:.2} < {MIN_REFERENCE_MU}); using {FALLBACK_REFERENCE_MU} \
                 (--vision-snr sets it)"
            )
        })
    }
}

/// The reference's own vision signal-to-noise `μ_ref` (module docs) from its
/// similarity matrix `s` (`[N × N]`, symmetric). `None` with fewer than three
/// frames or no spread.
pub fn reference_mu(s: ArrayView2<f32>) -> Option<f64> {
    let n = s.nrows();
    if n < 3 {
        return None;
    }
    let mut z = Vec::with_capacity(2 * n);
    for j in 0..n {
        let col = s.column(j);
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for (i, &v) in col.iter().enumerate() {
            if i != j {
                sum += v as f64;
                sq += (v as f64) * (v as f64);
            }
        }
        let m = (n - 1) as f64;
        let mean = sum / m;
        let sd = (sq / m - mean * mean).max(0.0).sqrt();
        if sd <= 0.0 {
            continue;
        }
        for i in [j.wrapping_sub(1), j + 1] {
            if i < n {
                z.push((col[i] as f64 - mean) / sd);
            }
        }
    }
    if z.is_empty() {
        return None;
    }
    z.sort_by(f64::total_cmp);
    let k = z.len();
    let med = if k % 2 == 1 {
        z[k / 2]
    } else {
        0.5 * (z[k / 2 - 1] + z[k / 2])
    };
    Some(med.max(0.0))
}

/// How a model of the bank reads the query's positions.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PositionModel {
    /// Not at all (no positions, or the query frame has none).
    Unused,
    /// As measurements of the place, with the `k`-th noise scale.
    Absolute(usize),
    /// As odometry: the change of position since the last frame, with the
    /// `k`-th noise scale, drives the motion.
    Odometry(usize),
}

/// One model of the bank.
#[derive(Debug, Clone, Copy)]
struct Model {
    /// Index into the vision factors (`None`: vision off).
    vision: Option<usize>,
    position: PositionModel,
    /// Index into the speeds.
    speed: usize,
}

/// What one filter step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionStep {
    /// The most probable reference place.
    pub place: usize,
    /// Posterior mass within ± the confidence radius of it.
    pub confidence: f64,
}

/// The streaming fusion filter: one [`FusionFilter::step`] per query frame.
#[derive(Debug, Clone)]
pub struct FusionFilter {
    params: FusionParams,
    /// Unit-norm reference descriptors (`[N × D]`).
    reference: Array2<f32>,
    n: usize,
    calibration: VisionCalibration,
    /// What the caller should be told about the inputs ([`FusionFilter::warnings`]).
    warnings: Vec<String>,
    mus: Vec<f64>,
    /// Reference positions and the route's scale, when positions are used.
    positions: Option<Positions>,
    models: Vec<Model>,
    /// Step kernels per speed: `(step, probability)`.
    kernels: Vec<Vec<(usize, f64)>>,
    log_prior: Vec<f64>,
    log_w: Vec<f64>,
    /// `[K × N]` beliefs (float32: they are renormalised every frame).
    belief: Vec<f32>,
    /// The mixed posterior of the last step.
    posterior: Vec<f64>,
    /// Frames seen (the first is not moved: the prior is its prediction).
    steps: usize,
    /// The last frame's position.
    last_position: Option<[f64; 2]>,
    /// Scratch for the similarities of [`FusionFilter::step`].
    sim: Vec<f32>,
}

#[derive(Debug, Clone)]
struct Positions {
    xy: Array2<f64>,
    /// Noise scales of the absolute models (the route's extent last).
    sigmas: Vec<f64>,
    /// Noise scales of the odometry models.
    odometry: Vec<f64>,
    extent: f64,
    /// `moves[d][i] = x_{i+d} − x_i`, for every move `d` of the speed
    /// kernels; `None` where `i + d` is past the last place (the move leaves
    /// the reference). Filled by [`FusionFilter::new`].
    moves: Vec<Vec<Option<[f64; 2]>>>,
}

impl Positions {
    /// `ln` of the density of a position about which a model knows nothing:
    /// uniform over a square of side `extent + 6σ` around the route.
    fn ln_uniform(&self, sigma: f64) -> f64 {
        -2.0 * (self.extent + 6.0 * sigma).ln()
    }
}

/// The density `(1 − ε)·N(e; 0, σ² I₂) + ε·u` of a 2-d error `e`, `u` the
/// uniform density of [`Positions::ln_uniform`], divided by its largest
/// value (at `e = 0`).
struct GaussFloor {
    /// `(1 − ε)·N(0) / top` and `ε·u / top`.
    peak: f64,
    floor: f64,
    inv_two_var: f64,
    /// `ln top`.
    ln_top: f64,
}

impl GaussFloor {
    fn new(sigma: f64, eps: f64, ps: &Positions) -> Self {
        let peak = (1.0 - eps) / (2.0 * std::f64::consts::PI * sigma * sigma);
        let floor = eps * ps.ln_uniform(sigma).exp();
        let top = peak + floor;
        GaussFloor {
            peak: peak / top,
            floor: floor / top,
            inv_two_var: 0.5 / (sigma * sigma),
            ln_top: top.ln(),
        }
    }

    /// At squared error `d2`.
    fn at(&self, d2: f64) -> f32 {
        let x = d2 * self.inv_two_var;
        let e = if x > 80.0 { 0.0 } else { (-x).exp() };
        (self.peak * e + self.floor) as f32
    }
}

impl FusionFilter {
    fn new(
        params: &FusionParams,
        reference: ArrayView2<f32>,
        reference_positions: Option<ArrayView2<f64>>,
    ) -> Result<Self> {
        spl_core::check_descriptors("reference descriptors", reference, None)?;
        if params.vision {
            spl_core::matcher::check_row_norms("reference descriptors", reference)?;
        }
        let n = reference.nrows();
        let unit = spl_core::l2_normalize_rows(reference);
        let calibration = match (params.vision, params.vision_snr) {
            (false, _) => VisionCalibration {
                calibrated: None,
                used: 0.0,
            },
            (true, Some(mu)) => VisionCalibration {
                calibrated: None,
                used: mu,
            },
            (true, None) => {
                let s = similarity_scores(&Gemm::cosine(reference, reference), None);
                let mu = reference_mu(s.view()).unwrap_or(0.0);
                VisionCalibration {
                    calibrated: Some(mu),
                    used: if mu < MIN_REFERENCE_MU {
                        FALLBACK_REFERENCE_MU
                    } else {
                        mu
                    },
                }
            }
        };
        let mu_ref = calibration.used;
        // Reference positions that all lie at one point tell the places
        // apart no better than none: with vision the filter drops them and
        // says so; positions only could match nothing and is refused.
        let mut warnings: Vec<String> = calibration.warning().into_iter().collect();
        let positions = match reference_positions {
            Some(xy) => match one_point(xy) {
                Some(what) if !params.vision => {
                    return Err(validate::param(
                        "reference positions",
                        what,
                        "carry no information about place, so positions only cannot \
                         match any query; match on the descriptors (vision on) instead",
                    ));
                }
                Some(what) => {
                    warnings.push(format!(
                        "fusion: the reference positions ({what}) carry no information about \
                         place; they are not used, and the queries are matched on the \
                         descriptors alone"
                    ));
                    None
                }
                None => Some(Positions::of(params, xy, n)?),
            },
            None => None,
        };
        if !params.vision && positions.is_none() {
            return Err(validate::param(
                "vision",
                "off",
                "positions only needs the reference's and the query's positions",
            ));
        }
        let mus: Vec<f64> = params.vision_factors.iter().map(|f| f * mu_ref).collect();
        let vis: Vec<Option<usize>> = if params.vision {
            (0..mus.len()).map(Some).collect()
        } else {
            vec![None]
        };
        // Position models, each with every speed (its share of the prior
        // split by the speed prior).
        let pos: Vec<PositionModel> = match &positions {
            Some(p) => (0..p.sigmas.len())
                .map(PositionModel::Absolute)
                .chain((0..p.odometry.len()).map(PositionModel::Odometry))
                .collect(),
            None => vec![PositionModel::Unused],
        };
        let prior_sum: f64 = params.speed_prior.iter().sum();
        // Half the prior for each way of reading positions, shared equally
        // by its noise scales.
        let n_abs = pos
            .iter()
            .filter(|p| matches!(p, PositionModel::Absolute(_)))
            .count();
        let n_odo = pos.len() - n_abs;
        let share_of = |p: PositionModel| -> f64 {
            let family = if n_abs > 0 && n_odo > 0 { 0.5 } else { 1.0 };
            let size = match p {
                PositionModel::Odometry(_) => n_odo,
                PositionModel::Absolute(_) => n_abs,
                PositionModel::Unused => 1,
            };
            family / (size * vis.len()) as f64
        };
        let mut models = Vec::new();
        let mut log_prior = Vec::new();
        for &v in &vis {
            for &p in &pos {
                for (k, w) in params.speed_prior.iter().enumerate() {
                    models.push(Model {
                        vision: v,
                        position: p,
                        speed: k,
                    });
                    log_prior.push((share_of(p) * w / prior_sum).ln());
                }
            }
        }
        let kernels: Vec<Vec<(usize, f64)>> = params
            .speeds
            .iter()
            .map(|&v| step_kernel(v, params.blur))
            .collect();
        let width = kernels.iter().flatten().map(|e| e.0).max().unwrap_or(0) + 1;
        let mut positions = positions;
        if let Some(ps) = positions.as_mut() {
            // A move past the last place leaves the reference: where the
            // vehicle then is, the reference does not say, so such a move
            // explains any change of position only as well as an outlier
            // does (`None`: the density `ε·u`). Were its displacement that
            // of the last place (none), the last place would be the one
            // place where every speed explains a standing vehicle; were it
            // the route's last step continued, the one place where a moving
            // vehicle's belief gathers from every place behind it. Either
            // way an odometry model piled its belief there and took the
            // bank (a query that stands still; a biased one that moves).
            ps.moves = (0..width)
                .map(|d| {
                    (0..n)
                        .map(|i| {
                            (i + d < n).then(|| {
                                let j = i + d;
                                [ps.xy[[j, 0]] - ps.xy[[i, 0]], ps.xy[[j, 1]] - ps.xy[[i, 1]]]
                            })
                        })
                        .collect()
                })
                .collect();
        }
        let k = models.len();
        Ok(FusionFilter {
            params: params.clone(),
            reference: unit,
            n,
            calibration,
            warnings,
            mus,
            positions,
            log_w: log_prior.clone(),
            log_prior,
            models,
            kernels,
            belief: vec![1.0 / n as f32; k * n],
            posterior: vec![1.0 / n as f64; n],
            steps: 0,
            last_position: None,
            sim: vec![0.0; n],
        })
    }

    /// Reference places.
    pub fn n_places(&self) -> usize {
        self.n
    }

    /// `μ_ref`, the reference's own vision signal-to-noise (0 with vision off).
    pub fn mu_ref(&self) -> f64 {
        self.calibration.used
    }

    /// How `μ_ref` was set.
    pub fn calibration(&self) -> VisionCalibration {
        self.calibration
    }

    /// Warnings about the inputs, each a sentence for the user: a failed
    /// vision calibration ([`VisionCalibration::warning`]), reference
    /// positions that all lie at one point (not used).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Whether the filter reads positions (reference positions given and
    /// not all at one point).
    pub fn uses_positions(&self) -> bool {
        self.positions.is_some()
    }

    /// Models in the bank.
    pub fn n_models(&self) -> usize {
        self.models.len()
    }

    /// The posterior over places after the last step (sums to 1).
    pub fn posterior(&self) -> &[f64] {
        &self.posterior
    }

    /// The current model weights (sum to 1), in bank order.
    pub fn model_weights(&self) -> Vec<f64> {
        let m = self.log_w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = self.log_w.iter().map(|l| (l - m).exp()).collect();
        let s: f64 = w.iter().sum();
        w.into_iter().map(|x| x / s).collect()
    }

    /// The weight the bank puts on each way of reading positions:
    /// `(absolute, odometry, unused)`, summing to 1.
    pub fn position_weights(&self) -> (f64, f64, f64) {
        let mut out = (0.0, 0.0, 0.0);
        for (m, w) in self.models.iter().zip(self.model_weights()) {
            match m.position {
                PositionModel::Absolute(_) => out.0 += w,
                PositionModel::Odometry(_) => out.1 += w,
                PositionModel::Unused => out.2 += w,
            }
        }
        out
    }

    /// One query frame: its descriptor (ignored with vision off; must have the
    /// reference's dimension) and its position, if it has one.
    pub fn step(&mut self, descriptor: &[f32], position: Option<[f64; 2]>) -> Result<FusionStep> {
        if !self.params.vision {
            return self.step_similarity(None, position);
        }
        let d = self.reference.ncols();
        if descriptor.len() != d {
            return Err(validate::param(
                "query descriptor",
                format!("{} values", descriptor.len()),
                format!("needs the reference's dimension {d}"),
            ));
        }
        if let Some(i) = descriptor.iter().position(|x| !x.is_finite()) {
            return Err(validate::param(
                "query descriptor",
                format!("value {} at {i}", descriptor[i]),
                "must be finite",
            ));
        }
        let row = ArrayView2::from_shape((1, d), descriptor).expect("d values");
        spl_core::matcher::check_row_norms("query descriptor", row)?;
        // Squares that overflow or underflow f32: normalised in f64 first.
        let ss = descriptor.iter().map(|x| x * x).sum::<f32>();
        let unit;
        let (q, inv) = if ss.is_finite() && ss >= 1e-20 {
            (ArrayView1::from(descriptor), 1.0 / ss.sqrt())
        } else {
            unit = spl_core::l2_normalize_rows(row);
            (unit.row(0), 1.0)
        };
        let mut sim = std::mem::take(&mut self.sim);
        let d = self.reference.ncols();
        let flat = self.reference.as_slice().expect("owned, standard layout");
        sim.par_chunks_mut(256)
            .zip(flat.par_chunks(256 * d))
            .for_each(|(out, rows)| {
                for (s, r) in out.iter_mut().zip(rows.chunks_exact(d)) {
                    *s = ArrayView1::from(r).dot(&q) * inv;
                }
            });
        let out = self.step_similarity(Some(&sim), position);
        self.sim = sim;
        out
    }

    /// One query frame given its cosine similarity to every reference place
    /// (`None` with vision off) and its position.
    pub fn step_similarity(
        &mut self,
        similarity: Option<&[f32]>,
        position: Option<[f64; 2]>,
    ) -> Result<FusionStep> {
        let n = self.n;
        if let Some(s) = similarity {
            if s.len() != n {
                return Err(validate::param(
                    "similarity",
                    format!("{} values", s.len()),
                    format!("needs one per reference place ({n})"),
                ));
            }
        }
        if let Some(p) = position {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(validate::param(
                    "query position",
                    format!("({}, {})", p[0], p[1]),
                    "must be finite",
                ));
            }
        }
        // Odometry needs this frame's and the last frame's positions.
        let moved = match (self.last_position, position) {
            (Some(a), Some(b)) if self.steps > 0 => Some([b[0] - a[0], b[1] - a[1]]),
            _ => None,
        };
        // Prediction, with the odometry models' position density (log shift per model).
        let odometry = self.odometry_tables(moved);
        // Per-place factors, each computed once and shared by the models
        // that use it, divided by their largest value (the log of which
        // goes into the evidence).
        let z = similarity.map(z_scores);
        let vis: Vec<(Vec<f32>, f64)> = match &z {
            Some(z) => (0..self.mus.len())
                .into_par_iter()
                .map(|v| self.vision_factor(v, z))
                .collect(),
            None => Vec::new(),
        };
        let abs: Vec<(Vec<f32>, f64)> = match (&self.positions, position) {
            (Some(ps), Some(p)) => (0..ps.sigmas.len())
                .into_par_iter()
                .map(|s| self.absolute_factor(s, p))
                .collect(),
            _ => Vec::new(),
        };
        let jump = self.params.jump;
        let first = self.steps == 0;
        let kernels = &self.kernels;
        let positions = self.positions.as_ref();
        let share = self.shares();
        let last: Vec<f32> = match first {
            true => Vec::new(),
            false => self.posterior.iter().map(|&p| p as f32).collect(),
        };
        let log_c: Vec<f64> = self
            .belief
            .par_chunks_mut(n)
            .zip(self.models.par_iter().zip(&share))
            .map_init(
                || vec![0f32; n],
                |pred, (bel, (m, &beta))| {
                    if beta > 0.0 && !first {
                        let (keep, take) = ((1.0 - beta) as f32, beta as f32);
                        for (b, &p) in bel.iter_mut().zip(&last) {
                            *b = keep * *b + take * p;
                        }
                    }
                    let (table, odo_shift, jump_mass) = match (m.position, positions) {
                        (PositionModel::Odometry(s), Some(ps)) => {
                            let (t, shift) = &odometry[s];
                            let mass = match t {
                                Some(_) => (ps.ln_uniform(ps.odometry[s]) - shift).exp(),
                                None => 1.0,
                            };
                            (t.as_deref(), *shift, mass)
                        }
                        _ => (None, 0.0, 1.0),
                    };
                    let v = m.vision.and_then(|i| vis.get(i));
                    let p = match m.position {
                        PositionModel::Absolute(i) => abs.get(i),
                        _ => None,
                    };
                    let step = Step {
                        kernel: &kernels[m.speed],
                        odometry: table,
                        jump: if first { None } else { Some((jump, jump_mass)) },
                        vision: v.map(|x| x.0.as_slice()),
                        position: p.map(|x| x.0.as_slice()),
                    };
                    let c = step.run(bel, pred);
                    if c > 0.0 && c.is_finite() {
                        c.ln() + odo_shift + v.map_or(0.0, |x| x.1) + p.map_or(0.0, |x| x.1)
                    } else {
                        // Nothing this model predicted is possible: it starts over.
                        bel.iter_mut().for_each(|b| *b = 1.0 / n as f32);
                        f64::NEG_INFINITY
                    }
                },
            )
            .collect();
        self.steps += 1;
        if position.is_some() {
            self.last_position = position;
        }
        self.mix(&log_c);
        let mut place = 0;
        for (i, &p) in self.posterior.iter().enumerate() {
            if p > self.posterior[place] {
                place = i;
            }
        }
        let r = self.params.confidence_radius;
        let lo = place.saturating_sub(r);
        let hi = (place + r + 1).min(n);
        let confidence = self.posterior[lo..hi].iter().sum::<f64>().min(1.0);
        Ok(FusionStep { place, confidence })
    }

    /// The vision factor of the `v`-th vision factor, `ρ + (1 − ρ) e^{μz − μ²/2}`,
    /// divided by its largest value; with the log of that divisor.
    fn vision_factor(&self, v: usize, z: &[f64]) -> (Vec<f32>, f64) {
        let rho = self.params.vision_outlier;
        let mu = self.mus[v];
        let a_max = z.iter().fold(f64::NEG_INFINITY, |m, &zi| m.max(mu * zi)) - 0.5 * mu * mu;
        // ρ + (1 − ρ) e^{a} = e^{a_max}·(ρ e^{−a_max} + (1 − ρ) e^{a − a_max}).
        let floor = rho * (-a_max).exp();
        let top = floor + (1.0 - rho);
        let f = z
            .iter()
            .map(|&zi| {
                let x = mu * zi - 0.5 * mu * mu - a_max;
                let e = if x < -80.0 { 0.0 } else { x.exp() };
                ((floor + (1.0 - rho) * e) / top) as f32
            })
            .collect();
        (f, a_max + top.ln())
    }

    /// The position density of the `s`-th absolute noise scale at `p`,
    /// divided by its largest value; with the log of that divisor.
    fn absolute_factor(&self, s: usize, p: [f64; 2]) -> (Vec<f32>, f64) {
        let ps = self
            .positions
            .as_ref()
            .expect("absolute models have positions");
        let g = GaussFloor::new(ps.sigmas[s], self.params.position_outlier, ps);
        let f = ps
            .xy
            .rows()
            .into_iter()
            .map(|r| g.at((r[0] - p[0]).powi(2) + (r[1] - p[1]).powi(2)))
            .collect();
        (f, g.ln_top)
    }

    /// For each odometry noise scale: `g(i, d)` (move-major `[(D + 1) × N]`,
    /// `D` the longest step of any speed kernel, one row per row of
    /// `Positions::moves`), the density of this frame's
    /// move `Δp` given a move from place `i` to place `i + d`,
    /// `(1 − ε)·N(Δp; x_{i+d} − x_i, σ_o² I) + ε·u` (`ε·u` alone for a move
    /// past the last place, which leaves the reference), divided by its largest
    /// possible value; with the log of that divisor. Without a move (the first
    /// frame, or a frame without a position) every move gets the uniform
    /// density `u`: `None`, with `ln u` as the divisor.
    fn odometry_tables(&self, moved: Option<[f64; 2]>) -> Vec<(Option<Vec<f32>>, f64)> {
        let Some(ps) = &self.positions else {
            return Vec::new();
        };
        let n = self.n;
        let width = ps.moves.len();
        let eps = self.params.position_outlier;
        ps.odometry
            .par_iter()
            .map(|&sigma| {
                let Some(dp) = moved else {
                    return (None, ps.ln_uniform(sigma));
                };
                let gauss = GaussFloor::new(sigma, eps, ps);
                let mut g = vec![0f32; n * width];
                for (row, moves) in g.chunks_mut(n).zip(&ps.moves) {
                    for (o, m) in row.iter_mut().zip(moves) {
                        *o = match m {
                            Some(m) => {
                                let (ex, ey) = (m[0] - dp[0], m[1] - dp[1]);
                                gauss.at(ex * ex + ey * ey)
                            }
                            None => gauss.floor as f32,
                        };
                    }
                }
                (Some(g), gauss.ln_top)
            })
            .collect()
    }

    /// For each model, the share `β_k` of its belief that the bank's last
    /// posterior replaces before the prediction (module docs, "Model
    /// weights"): `α π_k / ((1 − α) w_k + α π_k)`, `α = 1 − λ`.
    fn shares(&self) -> Vec<f64> {
        let alpha = 1.0 - self.params.forget;
        let prior_sum: f64 = self.log_prior.iter().map(|l| l.exp()).sum();
        self.model_weights()
            .iter()
            .zip(&self.log_prior)
            .map(|(&w, &lp)| {
                let pi = lp.exp() / prior_sum;
                let d = (1.0 - alpha) * w + alpha * pi;
                if d > 0.0 {
                    alpha * pi / d
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Updates the model weights with this frame's log evidence and mixes
    /// the beliefs into the posterior.
    fn mix(&mut self, log_c: &[f64]) {
        let n = self.n;
        let lambda = self.params.forget;
        for (k, &c) in log_c.iter().enumerate() {
            let l = lambda * self.log_w[k] + (1.0 - lambda) * self.log_prior[k] + c;
            self.log_w[k] = if l.is_finite() {
                l
            } else {
                self.log_prior[k] - 1e3
            };
        }
        let top = self.log_w.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        self.log_w.iter_mut().for_each(|l| *l -= top);
        let w: Vec<f64> = self.log_w.iter().map(|l| l.exp()).collect();
        let ws: f64 = w.iter().sum();
        let active: Vec<(usize, f64)> = w
            .iter()
            .enumerate()
            .map(|(k, wk)| (k, wk / ws))
            .filter(|e| e.1 >= 1e-12)
            .collect();
        let belief = &self.belief;
        self.posterior
            .par_chunks_mut(512)
            .enumerate()
            .for_each(|(c, out)| {
                out.iter_mut().for_each(|p| *p = 0.0);
                let i0 = c * 512;
                for &(k, wk) in &active {
                    let bel = &belief[k * n + i0..k * n + i0 + out.len()];
                    for (p, &b) in out.iter_mut().zip(bel) {
                        *p += wk * b as f64;
                    }
                }
            });
    }
}

impl Positions {
    fn of(params: &FusionParams, xy: ArrayView2<f64>, n: usize) -> Result<Self> {
        spl_core::perturb::check_positions("reference positions", xy)?;
        if xy.nrows() != n {
            return Err(validate::param(
                "reference positions",
                format!("{} rows", xy.nrows()),
                format!("need one row per reference descriptor ({n})"),
            ));
        }
        let step = spl_core::perturb::mean_step(xy).max(f64::MIN_POSITIVE);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for r in xy.rows() {
            for a in 0..2 {
                lo[a] = lo[a].min(r[a]);
                hi[a] = hi[a].max(r[a]);
            }
        }
        let extent = ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2))
            .sqrt()
            .max(step);
        let mut sigmas: Vec<f64> = params.sigma_steps.iter().map(|f| f * step).collect();
        sigmas.push(extent);
        Ok(Positions {
            xy: xy.to_owned(),
            sigmas,
            odometry: params.odometry_steps.iter().map(|f| f * step).collect(),
            extent,
            moves: Vec::new(),
        })
    }
}

/// Positions whose bounding box is no larger than [`ONE_POINT`] times their
/// largest coordinate (float rounding of a single point, or exactly one
/// point): `Some(what)`, a description for the message.
fn one_point(xy: ArrayView2<f64>) -> Option<String> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut scale = 0f64;
    for r in xy.rows() {
        for a in 0..2 {
            lo[a] = lo[a].min(r[a]);
            hi[a] = hi[a].max(r[a]);
            scale = scale.max(r[a].abs());
        }
    }
    let extent = (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    (extent <= ONE_POINT * scale).then(|| {
        format!(
            "{} rows, all at ({}, {}) to within {extent:.1e}",
            xy.nrows(),
            lo[0],
            lo[1]
        )
    })
}

/// The relative extent below which reference positions are one point.
pub const ONE_POINT: f64 = 1e-9;

/// z-scores of one query's similarities over the places.
fn z_scores(s: &[f32]) -> Vec<f64> {
    let n = s.len() as f64;
    let mean = s.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = s.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
    let sd = var.sqrt();
    let inv = if sd > 0.0 { 1.0 / sd } else { 0.0 };
    s.iter().map(|&v| (v as f64 - mean) * inv).collect()
}

/// `Σ x` in eight float32 lanes (which the compiler vectorises; a plain
/// `sum` of floats must keep its order and does not), added up in float64.
fn sum8(x: &[f32]) -> f64 {
    let mut acc = [0f32; 8];
    let chunks = x.chunks_exact(8);
    let rest: f64 = chunks.remainder().iter().map(|&v| v as f64).sum();
    for c in chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    acc.iter().map(|&a| a as f64).sum::<f64>() + rest
}

/// One model's frame: prediction and update of its belief, in one pass.
struct Step<'a> {
    /// The speed's step distribution.
    kernel: &'a [(usize, f64)],
    /// The odometry density of each move, `[(D + 1) × N]` (move-major).
    odometry: Option<&'a [f32]>,
    /// `(jump probability, density of the positions after a jump)`; `None`
    /// on the first frame, whose prediction is the prior itself.
    jump: Option<(f64, f64)>,
    vision: Option<&'a [f32]>,
    position: Option<&'a [f32]>,
}

impl Step<'_> {
    /// `pred(j) = (1 − jump)·Σ_d belief(j − d)·a(d)·g_d(j − d) + jump/N·u`
    /// (`a` the speed kernel, `g_d` the odometry density of move `d`, 1
    /// without odometry, `u` the density after a jump; moves past the last
    /// place stay there), then `belief ∝ pred · vision · position`. Returns
    /// the normaliser `Σ pred · vision · position`.
    fn run(&self, bel: &mut [f32], pred: &mut [f32]) -> f64 {
        let n = bel.len();
        match self.jump {
            None => pred.copy_from_slice(bel),
            Some((jump, mass)) => {
                pred.fill((jump / n as f64 * mass) as f32);
                for &(d, w) in self.kernel {
                    let w = (w * (1.0 - jump)) as f32;
                    let d = d.min(n - 1);
                    let (head, tail) = bel.split_at(n - d);
                    match self.odometry {
                        None => {
                            for (p, &b) in pred[d..].iter_mut().zip(head) {
                                *p += w * b;
                            }
                            if d > 0 {
                                pred[n - 1] += w * tail.iter().sum::<f32>();
                            }
                        }
                        Some(g) => {
                            let g = &g[d * n..(d + 1) * n];
                            for ((p, &b), &gi) in pred[d..].iter_mut().zip(head).zip(&g[..n - d]) {
                                *p += w * b * gi;
                            }
                            if d > 0 {
                                let t: f32 = tail.iter().zip(&g[n - d..]).map(|(b, g)| b * g).sum();
                                pred[n - 1] += w * t;
                            }
                        }
                    }
                }
            }
        }
        let mut c = 0.0f64;
        match (self.vision, self.position) {
            (Some(v), Some(p)) => {
                for (((b, &q), &v), &p) in bel.iter_mut().zip(pred.iter()).zip(v).zip(p) {
                    *b = q * v * p;
                }
            }
            (Some(f), None) | (None, Some(f)) => {
                for ((b, &q), &f) in bel.iter_mut().zip(pred.iter()).zip(f) {
                    *b = q * f;
                }
            }
            (None, None) => bel.copy_from_slice(pred),
        }
        c += sum8(bel);
        if c > 0.0 && c.is_finite() {
            let inv = (1.0 / c) as f32;
            bel.iter_mut().for_each(|b| *b *= inv);
        }
        c
    }
}

/// The step distribution of speed `v`: `⌊v⌋` with `1 − frac`, `⌈v⌉` with
/// `frac`, each spreading `blur` to each neighbour (a step below 0 is 0).
pub(crate) fn step_kernel(v: f64, blur: f64) -> Vec<(usize, f64)> {
    let f = v.floor();
    let frac = v - f;
    let mut acc: Vec<(usize, f64)> = Vec::new();
    let mut add = |d: i64, w: f64| {
        let d = d.max(0) as usize;
        match acc.iter_mut().find(|(s, _)| *s == d) {
            Some(e) => e.1 += w,
            None => acc.push((d, w)),
        }
    };
    for (d, w) in [(f as i64, 1.0 - frac), (f as i64 + 1, frac)] {
        if w <= 0.0 {
            continue;
        }
        add(d - 1, w * blur);
        add(d, w * (1.0 - 2.0 * blur));
        add(d + 1, w * blur);
    }
    acc.retain(|e| e.1 > 0.0);
    acc.sort_by_key(|e| e.0);
    acc
}

impl Fusion {
    /// Runs the filter over a whole query: the posterior per column and the
    /// best match per query. `similarity`: `[reference × query]` cosine
    /// similarities (`None` with vision off).
    fn run(
        &self,
        reference: ArrayView2<f32>,
        similarity: Option<ArrayView2<f32>>,
        n_query: usize,
    ) -> Result<MatchOutput> {
        let (rp, qp) = match &self.positions {
            Some((r, q)) => (Some(r.view()), Some(q.view())),
            None => (None, None),
        };
        if let Some(q) = qp {
            if q.nrows() != n_query {
                return Err(validate::param(
                    "query positions",
                    format!("{} rows", q.nrows()),
                    format!("need one row per query descriptor ({n_query})"),
                ));
            }
        }
        let mut f = FusionFilter::new(&self.params, reference, rp)?;
        *self.calibration.lock().unwrap_or_else(|e| e.into_inner()) = Some(f.calibration());
        *self.warnings.lock().unwrap_or_else(|e| e.into_inner()) = f.warnings().to_vec();
        let n = f.n_places();
        let mut scores = Array2::<f32>::zeros((n, n_query).f());
        let mut best = Vec::with_capacity(n_query);
        let mut col = vec![0f32; n];
        for t in 0..n_query {
            let pos = qp.map(|q| [q[[t, 0]], q[[t, 1]]]);
            let s = match similarity {
                Some(sim) => {
                    for (c, v) in col.iter_mut().zip(sim.column(t)) {
                        *c = *v;
                    }
                    Some(col.as_slice())
                }
                None => None,
            };
            let st = f.step_similarity(s, pos)?;
            for (o, p) in scores.column_mut(t).iter_mut().zip(f.posterior()) {
                *o = *p as f32;
            }
            best.push(Some(Match {
                reference: st.place,
                score: st.confidence as f32,
            }));
        }
        Ok(MatchOutput {
            scores: ScoreMatrix::new(scores),
            matches: Matches { best },
        })
    }
}

impl Matcher for Fusion {
    fn name(&self) -> String {
        match (self.params.vision, self.positions.is_some()) {
            (true, true) => "fusion".into(),
            (true, false) => "fusion-descriptors-only".into(),
            (false, _) => "fusion-positions-only".into(),
        }
    }

    fn params(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.params).expect("params serialise");
        v["positions"] = serde_json::json!(self.positions.is_some());
        v
    }

    fn match_traversals(
        &self,
        reference: ArrayView2<f32>,
        query: ArrayView2<f32>,
    ) -> Result<MatchOutput> {
        if self.params.vision {
            validate::cosine_pair(reference, query)?;
        } else {
            validate::descriptor_pair(reference, query)?;
        }
        let sim = if self.params.vision {
            Some(similarity_scores(&Gemm::cosine(reference, query), None))
        } else {
            None
        };
        self.run(reference, sim.as_ref().map(|s| s.view()), query.nrows())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, Array2};

    /// Well-mixed pseudo-random values in `[0, 1)` (splitmix64).
    fn u(i: u64) -> f64 {
        let mut z = i.wrapping_add(0x9E3779B97F4A7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A route of `n` distinct frames and a query that is the route with
    /// noise added (query frame `t` is reference place `t`).
    /// Each dimension is a sinusoid of its own frequency and phase, so that
    /// neighbouring frames look alike and distant ones do not, as on a road.
    fn route(n: usize, dim: usize, noise: f64) -> (Array2<f32>, Array2<f32>) {
        let r = Array2::from_shape_fn((n, dim), |(t, k)| {
            let w = 0.15 + 0.5 * u(7_000 + k as u64);
            let phase = std::f64::consts::TAU * u(9_000 + k as u64);
            (w * t as f64 + phase).sin() as f32
        });
        let q = Array2::from_shape_fn((n, dim), |(t, k)| {
            r[[t, k]] + (noise * (u((1 << 40) + (t * dim + k) as u64) - 0.5)) as f32
        });
        (r, q)
    }

    fn line(n: usize) -> Array2<f64> {
        Array2::from_shape_fn((n, 2), |(t, a)| if a == 0 { t as f64 } else { 0.0 })
    }

    /// `n` places one unit apart along a winding road: the heading swings
    /// ±0.6 rad with a period of 50 places.
    fn winding(n: usize) -> Array2<f64> {
        let mut xy = Array2::zeros((n, 2));
        for t in 1..n {
            let h = 0.6 * (std::f64::consts::TAU * t as f64 / 50.0).sin();
            xy[[t, 0]] = xy[[t - 1, 0]] + h.cos();
            xy[[t, 1]] = xy[[t - 1, 1]] + h.sin();
        }
        xy
    }

    /// Share of the queries matched within `tol` places of their own (query
    /// frame `t` is place `t`).
    fn recall_within(out: &MatchOutput, tol: usize) -> f64 {
        let best = &out.matches.best;
        let hits = best
            .iter()
            .enumerate()
            .filter(|(t, m)| m.is_some_and(|m| m.reference.abs_diff(*t) <= tol))
            .count();
        hits as f64 / best.len() as f64
    }

    /// Positions only, the query's positions the reference's plus a constant
    /// bias `(dx, dy)` (in mean steps: the routes here have unit steps).
    fn positions_only_recall(rp: &Array2<f64>, dx: f64, dy: f64) -> f64 {
        let n = rp.nrows();
        let (r, q) = route(n, 4, 0.0);
        let qp = rp + &array![[dx, dy]];
        let out = FusionParams::new()
            .vision(false)
            .check()
            .unwrap()
            .with_positions(rp.clone(), qp)
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap();
        recall_within(&out, 2)
    }

    /// Issue 29: on a straight, evenly spaced route every move is the same,
    /// so the odometry models learn nothing about place from the positions;
    /// yet they explain a biased stream best frame by frame. They took the
    /// bank and every query after a dozen frames went to the last place
    /// (R@1 0.07 at a bias of 0.15 steps). A bias of up to half a step, along
    /// the route or across it, either sign, must leave the filter on track
    /// (R@1 within ±2 places at least 0.9), on a straight and a winding road.
    #[test]
    fn a_small_position_bias_cannot_capture_the_filter() {
        let mut failed = Vec::new();
        let mut table = String::new();
        for (road, rp) in [("straight", line(200)), ("winding", winding(200))] {
            for b in [0.15, 0.3, 0.5, -0.15, -0.3, -0.5] {
                for (dir, dx, dy) in [("along", b, 0.0), ("across", 0.0, b)] {
                    let r = positions_only_recall(&rp, dx, dy);
                    table += &format!("{road} {dir} {b:+}: {r:.3}\n");
                    if r < 0.9 {
                        failed.push(format!("{road} {dir} {b:+}"));
                    }
                }
            }
        }
        eprintln!("{table}");
        assert!(failed.is_empty(), "R@1 ±2 below 0.9: {failed:?}\n{table}");
    }

    /// A query that stands still at place `at` for `frames` frames: its
    /// position that of the place plus a small offset, its descriptor (with
    /// vision) the place's with a little noise, the same every frame. Share
    /// of its frames matched within ±2 places of `at`.
    fn stationary_recall(rp: &Array2<f64>, at: usize, frames: usize, vision: bool) -> f64 {
        let n = rp.nrows();
        let (r, noisy) = route(n, 8, 0.5);
        let q = Array2::from_shape_fn((frames, 8), |(_, k)| noisy[[at, k]]);
        let qp = Array2::from_shape_fn((frames, 2), |(_, a)| rp[[at, a]] + 0.05);
        let out = FusionParams::new()
            .vision(vision)
            .check()
            .unwrap()
            .with_positions(rp.clone(), qp)
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap();
        let best = &out.matches.best;
        let hits = best
            .iter()
            .filter(|m| m.is_some_and(|m| m.reference.abs_diff(at) <= 2))
            .count();
        hits as f64 / best.len() as f64
    }

    /// A query that stands still must stay at its place: the absolute
    /// models say so every frame. Moves past the last place used to have no
    /// displacement, so the last place was the one place where an odometry
    /// model of any speed explained a standing vehicle: those models piled
    /// their belief there, explained the still positions better than any
    /// model that stays put (which pays for the chance of moving), took the
    /// bank, and after a dozen frames every query went to the last place
    /// with confidence 1. Straight and winding roads, standing at the start,
    /// in the middle and near the end, positions only and with descriptors
    /// that stand still too: R@1 within ±2 places at least 0.9.
    #[test]
    fn a_query_that_stands_still_stays_at_its_place() {
        let mut failed = Vec::new();
        let mut table = String::new();
        for (road, rp) in [("straight", line(200)), ("winding", winding(200))] {
            for at in [5, 100, 190] {
                for vision in [false, true] {
                    let r = stationary_recall(&rp, at, 80, vision);
                    table += &format!("{road} at {at} vision {vision}: {r:.3}\n");
                    if r < 0.9 {
                        failed.push(format!("{road} at {at} vision {vision}"));
                    }
                }
            }
        }
        eprintln!("{table}");
        assert!(failed.is_empty(), "R@1 ±2 below 0.9: {failed:?}\n{table}");
    }

    /// Issue 29: reference positions that all lie at one point gave a
    /// uniform posterior and every query "matched" to place 0, silently.
    /// Positions only is now refused, naming the positions; with vision the
    /// positions are dropped with a warning, and the matches are those of
    /// descriptors only.
    #[test]
    fn one_point_reference_positions_are_refused_alone_and_dropped_with_vision() {
        let n = 40;
        let (r, q) = route(n, 8, 1.0);
        let qp = line(n);
        for at in [0.0, 1e6] {
            let one = Array2::from_elem((n, 2), at);
            let e = FusionParams::new()
                .vision(false)
                .check()
                .unwrap()
                .with_positions(one.clone(), qp.clone())
                .unwrap()
                .match_traversals(r.view(), q.view())
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("reference positions") && e.contains("no information about place"),
                "{e}"
            );
            let fused = FusionParams::new()
                .check()
                .unwrap()
                .with_positions(one.clone(), qp.clone())
                .unwrap();
            let got = fused.match_traversals(r.view(), q.view()).unwrap();
            let w = fused.warnings();
            assert!(w.len() == 1 && w[0].contains("descriptors alone"), "{w:?}");
            let f = fused.filter(r.view(), Some(one.view())).unwrap();
            assert!(!f.uses_positions());
            let want = FusionParams::new()
                .check()
                .unwrap()
                .match_traversals(r.view(), q.view())
                .unwrap();
            assert_eq!(got.matches.best, want.matches.best);
            assert!(recall_within(&got, 2) > 0.8, "{}", recall_within(&got, 2));
        }
        // Float rounding about one point is one point; a route of a
        // millionth of its coordinates is not.
        let mut jitter = Array2::from_elem((n, 2), 1e6);
        jitter[[7, 0]] += 1e-4;
        assert!(one_point(jitter.view()).is_some());
        let tiny = line(n).mapv(|x| 1e6 + x * 1e-2);
        assert!(one_point(tiny.view()).is_none());
        let fused = FusionParams::new()
            .check()
            .unwrap()
            .with_positions(line(n), qp)
            .unwrap();
        fused.match_traversals(r.view(), q.view()).unwrap();
        assert!(fused.warnings().is_empty(), "{:?}", fused.warnings());
    }

    #[test]
    fn step_kernels_split_fractional_speeds_and_blur() {
        let k = step_kernel(1.0, 0.05);
        assert_eq!(k.len(), 3);
        for ((d, w), (de, we)) in k.iter().zip([(0, 0.05), (1, 0.9), (2, 0.05)]) {
            assert_eq!(*d, de);
            assert!((w - we).abs() < 1e-12, "{k:?}");
        }
        // v = 0.5: ⌊v⌋ = 0 and ⌈v⌉ = 1 half each; the blur below 0 folds onto 0.
        let k = step_kernel(0.5, 0.05);
        let want = [(0, 0.5), (1, 0.475), (2, 0.025)];
        assert_eq!(k.len(), 3, "{k:?}");
        for ((d, w), (de, we)) in k.iter().zip(want) {
            assert_eq!(*d, de);
            assert!((w - we).abs() < 1e-12, "{k:?}");
        }
        for v in [0.25, 0.5, 1.0, 1.5, 2.0, 3.7] {
            let s: f64 = step_kernel(v, 0.05).iter().map(|e| e.1).sum();
            assert!((s - 1.0).abs() < 1e-12, "v = {v}: {s}");
        }
    }

    #[test]
    fn reference_mu_is_the_median_neighbour_z_score() {
        // Four frames; column j's similarities to the others are known.
        let s = array![
            [1.0f32, 0.9, 0.1, 0.2],
            [0.9, 1.0, 0.8, 0.0],
            [0.1, 0.8, 1.0, 0.7],
            [0.2, 0.0, 0.7, 1.0],
        ];
        let mut z = Vec::new();
        for j in 0..4usize {
            let others: Vec<f64> = (0..4)
                .filter(|&i| i != j)
                .map(|i| s[[i, j]] as f64)
                .collect();
            let m = others.iter().sum::<f64>() / 3.0;
            let sd = (others.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 3.0).sqrt();
            for i in [j as i64 - 1, j as i64 + 1] {
                if (0..4).contains(&i) {
                    z.push((s[[i as usize, j]] as f64 - m) / sd);
                }
            }
        }
        z.sort_by(f64::total_cmp);
        let want = 0.5 * (z[2] + z[3]);
        let got = reference_mu(s.view()).unwrap();
        assert!(
            (got - want).abs() < 1e-6 * want.abs().max(1.0),
            "{got} vs {want}"
        );
        assert!(reference_mu(array![[1.0f32, 0.5], [0.5, 1.0]].view()).is_none());
    }

    /// The bank with one model (one vision factor, one speed, no positions)
    /// is a plain forward filter: checked against a dense-matrix forward
    /// algorithm written out here from the module's equations.
    #[test]
    fn one_model_is_the_textbook_forward_filter() {
        let (r, q) = route(12, 6, 1.5);
        let p = FusionParams::new()
            .vision_factors(vec![0.5])
            .speeds(vec![1.5])
            .speed_prior(vec![1.0])
            .jump(0.01)
            .blur(0.1);
        let fusion = p.check().unwrap();
        let mut f = fusion.filter(r.view(), None).unwrap();
        assert_eq!(f.n_models(), 1);
        let n = 12;
        // Transition matrix T[i][j] = p(next = j | now = i).
        let k = step_kernel(1.5, 0.1);
        let mut t = vec![vec![0.01 / n as f64; n]; n];
        for (i, row) in t.iter_mut().enumerate() {
            for &(d, w) in &k {
                row[(i + d).min(n - 1)] += 0.99 * w;
            }
        }
        let mu = 0.5 * f.mu_ref();
        assert!(mu > 0.0);
        let rn = spl_core::l2_normalize_rows(r.view());
        let mut b = vec![1.0 / n as f64; n];
        for frame in 0..q.nrows() {
            let first = frame == 0;
            let qn = {
                let row = q.row(frame);
                let norm = row.dot(&row).sqrt();
                row.mapv(|x| x / norm)
            };
            let s: Vec<f64> = (0..n).map(|i| rn.row(i).dot(&qn) as f64).collect();
            let m = s.iter().sum::<f64>() / n as f64;
            let sd = (s.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            // The first frame's prediction is the uniform prior itself.
            let pred: Vec<f64> = match first {
                true => b.clone(),
                false => (0..n)
                    .map(|j| (0..n).map(|i| b[i] * t[i][j]).sum())
                    .collect(),
            };
            let like: Vec<f64> = s
                .iter()
                .map(|v| {
                    let z = (v - m) / sd;
                    0.5 + 0.5 * (mu * z - 0.5 * mu * mu).exp()
                })
                .collect();
            let un: Vec<f64> = pred.iter().zip(&like).map(|(a, l)| a * l).collect();
            let c: f64 = un.iter().sum();
            b = un.iter().map(|x| x / c).collect();
            let st = f.step(q.row(frame).as_slice().unwrap(), None).unwrap();
            for (i, (got, want)) in f.posterior().iter().zip(&b).enumerate() {
                assert!(
                    // The beliefs are float32 and the similarities float32
                    // dot products summed in another order here: 1e-4 relative.
                    (got - want).abs() <= 1e-4 * want.max(1e-12) + 1e-9,
                    "frame {frame}, place {i}: {got} vs {want}"
                );
            }
            let best = (0..n).max_by(|&a, &c| b[a].total_cmp(&b[c])).unwrap();
            assert_eq!(st.place, best);
            let lo = best.saturating_sub(2);
            let conf: f64 = b[lo..(best + 3).min(n)].iter().sum();
            assert!((st.confidence - conf).abs() < 1e-4);
        }
    }

    #[test]
    fn streaming_and_whole_traversal_agree() {
        let (r, q) = route(30, 8, 1.0);
        let (rp, mut qp) = (line(30), line(30));
        qp.mapv_inplace(|x| x + 0.3);
        let fusion = FusionParams::new()
            .check()
            .unwrap()
            .with_positions(rp.clone(), qp.clone())
            .unwrap();
        let out = fusion.match_traversals(r.view(), q.view()).unwrap();
        let mut f = fusion.filter(r.view(), Some(rp.view())).unwrap();
        for t in 0..30 {
            let st = f
                .step(q.row(t).as_slice().unwrap(), Some([qp[[t, 0]], qp[[t, 1]]]))
                .unwrap();
            let m = out.matches.best[t].unwrap();
            assert_eq!(m.reference, st.place, "frame {t}");
            assert!((m.score as f64 - st.confidence).abs() < 1e-5);
            for (a, b) in out.scores.scores.column(t).iter().zip(f.posterior()) {
                assert!((*a as f64 - b).abs() < 1e-5 * b.max(1e-3));
            }
            let total: f32 = out.scores.scores.column(t).sum();
            assert!((total - 1.0).abs() < 1e-4, "column {t} sums to {total}");
        }
    }

    #[test]
    fn exact_positions_alone_localise_every_frame() {
        let (r, q) = route(40, 4, 0.0);
        let fusion = FusionParams::new()
            .vision(false)
            .check()
            .unwrap()
            .with_positions(line(40), line(40))
            .unwrap();
        assert_eq!(fusion.name(), "fusion-positions-only");
        let out = fusion.match_traversals(r.view(), q.view()).unwrap();
        for (t, m) in out.matches.best.iter().enumerate() {
            assert_eq!(m.unwrap().reference, t);
        }
    }

    /// Vision that is good but not perfect, positions that are poor (a
    /// constant 6-place offset): the fused filter does as well as vision and
    /// far better than positions alone, and the bank moves its weight to the
    /// odometry models.
    #[test]
    fn poor_positions_are_outweighed_by_good_vision() {
        let n = 60;
        let (r, q) = route(n, 16, 0.8);
        let rp = line(n);
        let qp = rp.mapv(|x| x) + &array![[6.0, 0.0]];
        let hits = |out: &MatchOutput| {
            out.matches
                .best
                .iter()
                .enumerate()
                .skip(10)
                .filter(|(t, m)| m.unwrap().reference.abs_diff(*t) <= 1)
                .count()
        };
        let fused = FusionParams::new()
            .check()
            .unwrap()
            .with_positions(rp.clone(), qp.clone())
            .unwrap();
        let positions_only = FusionParams::new()
            .vision(false)
            .check()
            .unwrap()
            .with_positions(rp.clone(), qp.clone())
            .unwrap();
        let vision_only = hits(
            &FusionParams::new()
                .check()
                .unwrap()
                .match_traversals(r.view(), q.view())
                .unwrap(),
        );
        let a = hits(&fused.match_traversals(r.view(), q.view()).unwrap());
        let b = hits(&positions_only.match_traversals(r.view(), q.view()).unwrap());
        assert!(vision_only >= 45, "vision only {vision_only} of 50");
        assert!(a >= 45 && b <= 5, "fused {a}, positions only {b} of 50");
        let mut f = fused.filter(r.view(), Some(rp.view())).unwrap();
        for t in 0..n {
            f.step(q.row(t).as_slice().unwrap(), Some([qp[[t, 0]], qp[[t, 1]]]))
                .unwrap();
        }
        // The offset looks precise frame by frame; the odometry models, which
        // read only the change of position, hold the weight.
        let (abs, odo, _) = f.position_weights();
        assert!(odo > 0.9, "absolute {abs}, odometry {odo}");
    }

    #[test]
    fn invalid_parameters_name_the_value() {
        let cases: Vec<(FusionParams, &str)> = vec![
            (
                FusionParams::new().vision_outlier(1.0),
                "vision_outlier = 1",
            ),
            (
                FusionParams::new().position_outlier(0.0),
                "position_outlier = 0",
            ),
            (FusionParams::new().vision_factors(vec![]), "vision_factors"),
            (
                FusionParams::new().vision_factors(vec![1.5]),
                "vision_factors = 1.5",
            ),
            (
                FusionParams::new().sigma_steps(vec![-1.0]),
                "sigma_steps = -1",
            ),
            (FusionParams::new().speeds(vec![0.0]), "speeds = 0"),
            (FusionParams::new().speed_prior(vec![1.0]), "speed_prior"),
            (FusionParams::new().blur(0.5), "blur = 0.5"),
            (FusionParams::new().jump(1.0), "jump = 1"),
            (FusionParams::new().forget(0.0), "forget = 0"),
            (FusionParams::new().jump(f64::NAN), "jump = NaN"),
        ];
        for (p, want) in cases {
            let e = p.check().unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
        // Positions only needs positions; positions must match the frames.
        let (r, q) = route(10, 4, 0.0);
        let e = FusionParams::new()
            .vision(false)
            .check()
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(e.contains("vision = off"), "{e}");
        let e = FusionParams::new()
            .check()
            .unwrap()
            .with_positions(line(9), line(10))
            .unwrap()
            .match_traversals(r.view(), q.view())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reference positions") && e.contains("9 rows"),
            "{e}"
        );
        let mut f = FusionParams::new()
            .check()
            .unwrap()
            .filter(r.view(), None)
            .unwrap();
        let e = f.step(&[0.0; 3], None).unwrap_err().to_string();
        assert!(
            e.contains("query descriptor") && e.contains("3 values"),
            "{e}"
        );
        let e = f
            .step(&[0.0, f32::NAN, 0.0, 0.0], None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be finite"), "{e}");
    }
}
