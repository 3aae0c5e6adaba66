//! The streaming fusion filter: the bank of models, one step per query frame,
//! the models' evidence and weights, and the mixing of their beliefs.

use super::calibration::{calibrate, VisionCalibration};
use super::params::FusionParams;
use super::positions::{GaussFloor, Positions};
use super::reduced::Reduced;
use super::step::{standardise, step_kernel, z_scores, Step};
use crate::validate;
use ndarray::{Array2, ArrayView1, ArrayView2};
use rayon::prelude::*;
use spl_core::Result;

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
    /// Per place, the sum of its z-scores over the query frames seen with
    /// vision (empty with the correction off).
    hub_sum: Vec<f64>,
    /// Query frames in `hub_sum`.
    hub_seen: usize,
    /// The reference in a fitted subspace, for fast similarities
    /// ([`FusionParams::similarity_dim`]).
    reduced: Option<Reduced>,
}

impl FusionFilter {
    pub(super) fn new(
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
        let reduced = Reduced::fit(params, unit.view());
        let calibration = calibrate(params, reference);
        let mu_ref = calibration.used;
        let mut warnings: Vec<String> = calibration.warning().into_iter().collect();
        let mut positions = match reference_positions {
            Some(xy) => Positions::of_reference(params, xy, n, &mut warnings)?,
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
        let (models, log_prior) = bank(params, mus.len(), positions.as_ref());
        let kernels: Vec<Vec<(usize, f64)>> = params
            .speeds
            .iter()
            .map(|&v| step_kernel(v, params.blur))
            .collect();
        let width = kernels.iter().flatten().map(|e| e.0).max().unwrap_or(0) + 1;
        if let Some(ps) = positions.as_mut() {
            ps.fill_moves(width, n);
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
            hub_sum: match params.vision && params.hub_frames > 0.0 {
                true => vec![0.0; n],
                false => Vec::new(),
            },
            hub_seen: 0,
            reduced,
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

    /// Dimensions of the subspace of the streaming similarities (`None`:
    /// exact; [`FusionParams::similarity_dim`]).
    pub fn similarity_dim(&self) -> Option<usize> {
        self.reduced.as_ref().map(|r| r.dim())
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
        match &self.reduced {
            Some(r) => r.similarities(self.reference.view(), q, inv, &mut sim),
            None => {
                let flat = self.reference.as_slice().expect("owned, standard layout");
                sim.par_chunks_mut(256)
                    .zip(flat.par_chunks(256 * d))
                    .for_each(|(out, rows)| {
                        for (s, r) in out.iter_mut().zip(rows.chunks_exact(d)) {
                            *s = ArrayView1::from(r).dot(&q) * inv;
                        }
                    });
            }
        }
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
        let z = similarity.map(|s| self.unbiased(z_scores(s)));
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

    /// This frame's z-scores less each place's bias, `z_i − H_i/(t + k)`
    /// (`H_i` the sum of place `i`'s z-scores over the `t` query frames
    /// before, `k` [`FusionParams::hub_frames`]), standardised again; then
    /// this frame's raw z-scores join `H`. Unchanged with the correction off.
    fn unbiased(&mut self, z: Vec<f64>) -> Vec<f64> {
        if self.hub_sum.is_empty() {
            return z;
        }
        let t = self.hub_seen as f64;
        let scale = 1.0 / (t + self.params.hub_frames);
        let out: Vec<f64> = z
            .iter()
            .zip(&self.hub_sum)
            .map(|(&zi, &h)| zi - h * scale)
            .collect();
        self.hub_sum
            .iter_mut()
            .zip(&z)
            .for_each(|(h, &zi)| *h += zi);
        self.hub_seen += 1;
        match t > 0.0 {
            true => standardise(out),
            false => out,
        }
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

/// The models of the bank, every vision factor (`n_vision` of them; one
/// model without vision when it is off) with every way of reading the
/// positions and every speed, and their log prior weights.
fn bank(
    params: &FusionParams,
    n_vision: usize,
    positions: Option<&Positions>,
) -> (Vec<Model>, Vec<f64>) {
    let vis: Vec<Option<usize>> = if params.vision {
        (0..n_vision).map(Some).collect()
    } else {
        vec![None]
    };
    // Position models, each with every speed (its share of the prior
    // split by the speed prior).
    let pos: Vec<PositionModel> = match positions {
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
    (models, log_prior)
}
