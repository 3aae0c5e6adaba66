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
//! - **Vision, hubs**: some places resemble every query frame more than the
//!   others do (a generic stretch of track, snow on every frame of it), and
//!   under "not the query's place" their z-scores are not `N(0, 1)` but
//!   biased upwards. Such a place draws the belief whenever vision is
//!   ambiguous, and a filter that sits on it does not let go (issue 33: on
//!   Nordland winter pixels the belief sat on places 3,300–3,320 for the
//!   first 90 frames of the route). The filter estimates each place's bias
//!   from the query frames it has already seen: `z_i` is replaced by
//!   `z_i − H_i / (t + k)`, `H_i` the sum of place `i`'s z-scores over the
//!   `t` frames before, `k` a shrinkage ([`FusionParams::hub_frames`],
//!   default 10, so that the first frames are hardly corrected), and the
//!   result is standardised again. It is causal (only past frames), costs
//!   `O(N)` per frame, and uses nothing but the query's own similarities.
//!   The true place is among a frame's `N` places once, so its own
//!   contribution to `H_i` is about `z_true / t`; a query that stands still at
//!   one place for a long share of its frames lowers that place (measured
//!   in the speed sweep of the report, whose speed 0.5 repeats frames).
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
//! which is float64); the hub sums are float64. Work per frame: the
//! similarities (`N·D`), then `O(models·N)`, the models in parallel with
//! rayon.
//!
//! Defaults are this crate's choices, each stated on its setter; the vision
//! factors and the speed prior were chosen with Gardens Point in view
//! (docs/results/fusion.md says how).
//!
//! # Layout
//!
//! [`FusionParams`] and its checks are in `params`; the calibration of the
//! vision signal-to-noise in `calibration`; the reference positions and the
//! position densities in `positions`; the streaming [`FusionFilter`] and its
//! bank of models in `filter`, one model's prediction and update in `step`;
//! the matcher [`Fusion`] over whole traversals in `matcher`.

mod calibration;
mod filter;
mod matcher;
mod params;
mod positions;
mod reduced;
mod step;
#[cfg(test)]
mod tests;

pub use calibration::{reference_mu, VisionCalibration, FALLBACK_REFERENCE_MU, MIN_REFERENCE_MU};
pub use filter::{FusionFilter, FusionStep};
pub use matcher::Fusion;
pub use params::FusionParams;
pub use positions::ONE_POINT;
