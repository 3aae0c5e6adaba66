//! The fusion filter's parameters: the builder, with each default stated on
//! its setter, and its checks.

use crate::validate;
use serde::{Deserialize, Serialize};
use spl_core::Result;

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
    /// Absent in run records written before issue 33: the correction was off.
    #[serde(default)]
    pub(crate) hub_frames: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) similarity_dim: Option<usize>,
    #[serde(default = "default_rescore")]
    pub(crate) rescore: usize,
}

fn default_rescore() -> usize {
    64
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
            hub_frames: 10.0,
            similarity_dim: None,
            rescore: default_rescore(),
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

    /// Shrinkage `k` of the per-place bias correction, in query frames (≥ 0;
    /// 0 turns the correction off). Each place's z-score is lowered by the
    /// sum of its z-scores over the past query frames divided by
    /// `frames seen + k` (the module docs, "Vision, hubs"). Default 10 (this
    /// crate's choice: 5, 10, 20 and 50 gave AUC within 0.4 points of each
    /// other on Nordland pixels and Gardens Point; docs/results/fusion.md).
    pub fn hub_frames(mut self, k: f64) -> Self {
        self.hub_frames = k;
        self
    }

    /// Streaming similarities in a `k`-dimensional subspace fitted on the
    /// reference (≥ 1; `None`, the default: exact, every place against every
    /// dimension). [`FusionFilter::step`] then reads `k·(N + D)` values per
    /// frame instead of `N·D` and computes the [`FusionParams::rescore`] best
    /// places again exactly. Fitting reads the reference three times more
    /// (seconds at 3,576 × 4,096). A `k` not below the dimension or the
    /// number of places changes nothing. Measured in docs/results/fusion.md.
    pub fn similarity_dim(mut self, k: Option<usize>) -> Self {
        self.similarity_dim = k;
        self
    }

    /// With [`FusionParams::similarity_dim`]: places whose similarity is
    /// computed again exactly each frame, the best by the subspace's
    /// approximation. Default 64.
    pub fn rescore(mut self, m: usize) -> Self {
        self.rescore = m;
        self
    }

    /// The checks of [`FusionParams::check`]: the error names the offending
    /// value.
    pub(super) fn validate(&self) -> Result<()> {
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
        if self.similarity_dim == Some(0) {
            return Err(validate::param(
                "similarity_dim",
                0,
                "must be at least 1 (leave it out for exact similarities)",
            ));
        }
        validate::finite("hub_frames", self.hub_frames)?;
        if self.hub_frames < 0.0 {
            return Err(validate::param(
                "hub_frames",
                self.hub_frames,
                "must be at least 0 (0: no correction)",
            ));
        }
        validate::finite("forget", self.forget)?;
        if self.forget <= 0.0 || self.forget > 1.0 {
            return Err(validate::param("forget", self.forget, "must lie in (0, 1]"));
        }
        Ok(())
    }
}
