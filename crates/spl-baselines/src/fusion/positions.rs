//! The reference positions as the filter reads them (noise scales, the
//! route's extent, the displacement of every move) and the density of a
//! position error.

use super::params::FusionParams;
use crate::validate;
use ndarray::{Array2, ArrayView2};
use spl_core::Result;

#[derive(Debug, Clone)]
pub(super) struct Positions {
    pub(super) xy: Array2<f64>,
    /// Noise scales of the absolute models (the route's extent last).
    pub(super) sigmas: Vec<f64>,
    /// Noise scales of the odometry models.
    pub(super) odometry: Vec<f64>,
    pub(super) extent: f64,
    /// `moves[d][i] = x_{i+d} − x_i`, for every move `d` of the speed
    /// kernels; `None` where `i + d` is past the last place (the move leaves
    /// the reference). Filled by [`Positions::fill_moves`].
    pub(super) moves: Vec<Vec<Option<[f64; 2]>>>,
}

impl Positions {
    /// `ln` of the density of a position about which a model knows nothing:
    /// uniform over a square of side `extent + 6σ` around the route.
    pub(super) fn ln_uniform(&self, sigma: f64) -> f64 {
        -2.0 * (self.extent + 6.0 * sigma).ln()
    }
}

/// The density `(1 − ε)·N(e; 0, σ² I₂) + ε·u` of a 2-d error `e`, `u` the
/// uniform density of [`Positions::ln_uniform`], divided by its largest
/// value (at `e = 0`).
pub(super) struct GaussFloor {
    /// `(1 − ε)·N(0) / top` and `ε·u / top`.
    peak: f64,
    pub(super) floor: f64,
    inv_two_var: f64,
    /// `ln top`.
    pub(super) ln_top: f64,
}

impl GaussFloor {
    pub(super) fn new(sigma: f64, eps: f64, ps: &Positions) -> Self {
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
    pub(super) fn at(&self, d2: f64) -> f32 {
        let x = d2 * self.inv_two_var;
        let e = if x > 80.0 { 0.0 } else { (-x).exp() };
        (self.peak * e + self.floor) as f32
    }
}

impl Positions {
    pub(super) fn of(params: &FusionParams, xy: ArrayView2<f64>, n: usize) -> Result<Self> {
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

    /// The reference positions `xy` (one row per each of the `n` reference
    /// descriptors) as the filter reads them: `None` where they all lie at
    /// one point, with a warning in `warnings` (refused with vision off).
    pub(super) fn of_reference(
        params: &FusionParams,
        xy: ArrayView2<f64>,
        n: usize,
        warnings: &mut Vec<String>,
    ) -> Result<Option<Self>> {
        // Reference positions that all lie at one point tell the places
        // apart no better than none: with vision the filter drops them and
        // says so; positions only could match nothing and is refused.
        match one_point(xy) {
            Some(what) if !params.vision => Err(validate::param(
                "reference positions",
                what,
                "carry no information about place, so positions only cannot \
                     match any query; match on the descriptors (vision on) instead",
            )),
            Some(what) => {
                warnings.push(format!(
                    "fusion: the reference positions ({what}) carry no information about \
                         place; they are not used, and the queries are matched on the \
                         descriptors alone"
                ));
                Ok(None)
            }
            None => Ok(Some(Positions::of(params, xy, n)?)),
        }
    }

    /// Fills [`Positions::moves`] for the moves `0..width` of the speed
    /// kernels over the `n` reference places.
    pub(super) fn fill_moves(&mut self, width: usize, n: usize) {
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
        self.moves = (0..width)
            .map(|d| {
                (0..n)
                    .map(|i| {
                        (i + d < n).then(|| {
                            let j = i + d;
                            [
                                self.xy[[j, 0]] - self.xy[[i, 0]],
                                self.xy[[j, 1]] - self.xy[[i, 1]],
                            ]
                        })
                    })
                    .collect()
            })
            .collect();
    }
}

/// Positions whose bounding box is no larger than [`ONE_POINT`] times their
/// largest coordinate (float rounding of a single point, or exactly one
/// point): `Some(what)`, a description for the message.
pub(super) fn one_point(xy: ArrayView2<f64>) -> Option<String> {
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
