//! Training-time augmentation that makes SPL robust to imperfect query
//! positions and speeds (issue 7). Everything here is **off by default**: a
//! run without it trains exactly as the paper's setting did, bit for bit.
//!
//! The paper's Gardens Point protocol gives the query the reference's own
//! synthetic positions at the reference's own speed, so SPL can learn to read
//! the place off the position alone. Two kinds of augmentation break that:
//!
//! - **speed** ([`Augment::speed`], `--augment-speed MIN,MAX`): every epoch,
//!   besides the `P = N − TW + 1` plain windows, one window per class
//!   resampled at another speed. For class `k` (the window ending at frame
//!   `f = k + TW − 1`, see [`crate::windows`]) a speed `r` is drawn uniformly
//!   in `[MIN, MAX]` frames per step and step `s = 0 … TW−1` reads frame
//!   `round(f − r·(TW−1−s))` ([`resampled_window`]): the window still ends at
//!   `f` and keeps its label `k`, but its frames are repeated (`r < 1`, a
//!   slower traversal) or skipped (`r > 1`, a faster one). A window that would
//!   start before frame 0 is **clamped** (its first steps repeat frame 0, as
//!   if the robot had been standing at the start), not dropped, so every class
//!   gets its resampled copy and every epoch has the same `2P` windows.
//! - **positions** ([`Augment::noise`], [`Augment::drift`]): every epoch, the
//!   reference's raw positions (before the fitted standardisation `× w` that
//!   the checkpoint stores, [`crate::Preprocess`]) get a fresh realisation of
//!   odometry-like drift and GPS-like Gaussian noise
//!   ([`spl_core::perturb::Perturbation::perturb_positions`]: drift first,
//!   then noise), and are then transformed as usual. Descriptors are
//!   unchanged. σ is in the positions' own units or, with
//!   [`Unit::Steps`], in multiples of the reference's mean inter-frame step;
//!   the drift rate is dimensionless (σ of each step's error as a fraction of
//!   the step's length).
//!
//! Both apply together: resampled windows read the epoch's perturbed
//! positions. The draws of epoch `e` (1-based) come from generators seeded
//! by `(seed, e, component)` alone ([`epoch_rng`]), so a resumed run draws
//! what the uninterrupted run drew.
//!
//! With augmentation on, an epoch's loss and top-1 (the log, the
//! reduce-on-plateau monitor) are over **all** windows trained in that epoch
//! — the plain and the resampled ones, with that epoch's perturbed positions
//! — measured on the forward pass before the update. They are therefore
//! lower than, and not comparable with, an un-augmented run's.

use crate::error::{Error, Result};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
pub use spl_core::perturb::Unit;

/// The training-time augmentation of a run (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Augment {
    /// `[MIN, MAX]` speeds in frames per step of the resampled windows
    /// (`None`: no resampled windows).
    pub speed: Option<[f64; 2]>,
    /// σ of the Gaussian position noise per axis, in `unit`s (0: none).
    pub noise: f64,
    /// Drift rate, dimensionless (0: none).
    pub drift: f64,
    /// Unit of `noise`: native position units or mean reference steps.
    pub unit: Unit,
}

impl Augment {
    /// True when nothing is augmented (the default).
    pub fn is_off(&self) -> bool {
        self.speed.is_none() && !self.perturbs_positions()
    }

    /// True when positions are perturbed each epoch.
    pub fn perturbs_positions(&self) -> bool {
        self.noise != 0.0 || self.drift != 0.0
    }

    /// Checks the values; errors name the flag and the value.
    pub fn check(&self) -> Result<()> {
        if let Some([lo, hi]) = self.speed {
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi >= lo && hi > 0.0) {
                return Err(Error::param(
                    "--augment-speed",
                    format!("{lo},{hi}"),
                    "must be MIN,MAX with 0 ≤ MIN ≤ MAX, MAX > 0, both finite \
                     (frames per step: 1 = the reference's speed, 0.5 = half, 2 = twice)",
                ));
            }
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(Error::param(
                "--augment-noise",
                self.noise,
                "σ must be a finite number ≥ 0",
            ));
        }
        if !(self.drift.is_finite() && self.drift >= 0.0) {
            return Err(Error::param(
                "--augment-drift",
                self.drift,
                "the rate must be a finite number ≥ 0",
            ));
        }
        Ok(())
    }

    /// The position model applied each epoch (drift, noise; no offset, no
    /// resampling).
    pub fn perturbation(&self) -> spl_core::Perturbation {
        spl_core::Perturbation {
            noise: self.noise,
            drift: self.drift,
            unit: self.unit,
            ..Default::default()
        }
    }
}

/// Components drawing from their own generators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Speeds of the resampled windows.
    Speed = 1,
    /// Drift and noise of the positions.
    Positions = 2,
}

/// The generator of component `stream` in epoch `epoch` (1-based) of a run
/// seeded with `seed`: a function of the three alone, so a resumed run
/// draws what the uninterrupted one drew.
pub fn epoch_rng(seed: u64, epoch: u64, stream: Stream) -> StdRng {
    // SplitMix64's finaliser over the three, chained.
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    StdRng::seed_from_u64(mix(mix(mix(seed) ^ epoch) ^ stream as u64))
}

/// The frames of a window of `tw` steps ending at frame `end`, resampled at
/// `speed` frames per step: step `s` reads `round(end − speed·(tw−1−s))`,
/// clamped at frame 0. Strides between steps are 0 (a repeated frame), 1, 2, …
pub fn resampled_window(end: usize, tw: usize, speed: f64) -> impl Iterator<Item = i64> {
    (0..tw).map(move |s| {
        let x = end as f64 - speed * (tw - 1 - s) as f64;
        x.round().max(0.0) as i64
    })
}

/// One resampled window per class `0 … places−1` (row-major
/// `[places × tw]` frame indices), speeds drawn uniformly in
/// `[speed[0], speed[1]]` from `rng`, in class order.
pub fn resampled_windows(
    places: usize,
    tw: usize,
    speed: [f64; 2],
    rng: &mut impl Rng,
) -> Vec<i64> {
    let [lo, hi] = speed;
    let mut idx = Vec::with_capacity(places * tw);
    for k in 0..places {
        let r = lo + (hi - lo) * rng.gen::<f64>();
        idx.extend(resampled_window(k + tw - 1, tw, r));
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampled_windows_end_at_their_frame_with_strides_of_the_speed() {
        assert_eq!(
            resampled_window(20, 5, 1.0).collect::<Vec<_>>(),
            [16, 17, 18, 19, 20]
        );
        assert_eq!(
            resampled_window(20, 5, 0.5).collect::<Vec<_>>(),
            [18, 19, 19, 20, 20]
        );
        assert_eq!(
            resampled_window(20, 5, 2.0).collect::<Vec<_>>(),
            [12, 14, 16, 18, 20]
        );
        assert_eq!(resampled_window(20, 5, 0.0).collect::<Vec<_>>(), [20; 5]);
        // Would start before frame 0: clamped there.
        assert_eq!(
            resampled_window(4, 5, 2.0).collect::<Vec<_>>(),
            [0, 0, 0, 2, 4]
        );
    }

    #[test]
    fn every_class_gets_one_window_at_a_speed_in_range() {
        let (places, tw) = (300, 10);
        let mut rng = epoch_rng(5, 1, Stream::Speed);
        let idx = resampled_windows(places, tw, [0.5, 2.0], &mut rng);
        assert_eq!(idx.len(), places * tw);
        let mut spans = Vec::new();
        for (k, w) in idx.chunks(tw).enumerate() {
            assert_eq!(
                w[tw - 1],
                (k + tw - 1) as i64,
                "class {k} must end at its frame"
            );
            for s in 1..tw {
                let stride = w[s] - w[s - 1];
                assert!((0..=3).contains(&stride), "class {k}: stride {stride}");
            }
            if w[0] > 0 {
                spans.push((w[tw - 1] - w[0]) as f64 / (tw - 1) as f64);
            }
        }
        // Unclamped windows span between 0.5 and 2 frames per step, and the
        // speeds cover the range.
        let lo = spans.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = spans.iter().cloned().fold(0.0, f64::max);
        assert!(
            lo >= 0.5 - 0.5 / 9.0 && hi <= 2.0 + 0.5 / 9.0,
            "{lo} … {hi}"
        );
        assert!(lo < 0.7 && hi > 1.8, "speeds not spread: {lo} … {hi}");
    }

    #[test]
    fn epoch_generators_depend_on_seed_epoch_and_stream_only() {
        let draw = |s, e, st| epoch_rng(s, e, st).gen::<u64>();
        assert_eq!(draw(1, 3, Stream::Speed), draw(1, 3, Stream::Speed));
        assert_ne!(draw(1, 3, Stream::Speed), draw(1, 4, Stream::Speed));
        assert_ne!(draw(1, 3, Stream::Speed), draw(2, 3, Stream::Speed));
        assert_ne!(draw(1, 3, Stream::Speed), draw(1, 3, Stream::Positions));
    }

    #[test]
    fn invalid_values_name_the_flag_and_value() {
        let bad = [
            (
                Augment {
                    speed: Some([2.0, 0.5]),
                    ..Default::default()
                },
                "--augment-speed = 2,0.5",
            ),
            (
                Augment {
                    speed: Some([-1.0, 2.0]),
                    ..Default::default()
                },
                "--augment-speed = -1,2",
            ),
            (
                Augment {
                    speed: Some([0.0, 0.0]),
                    ..Default::default()
                },
                "--augment-speed = 0,0",
            ),
            (
                Augment {
                    noise: -1.0,
                    ..Default::default()
                },
                "--augment-noise = -1",
            ),
            (
                Augment {
                    drift: f64::NAN,
                    ..Default::default()
                },
                "--augment-drift = NaN",
            ),
        ];
        for (a, needle) in bad {
            let e = a.check().unwrap_err().to_string();
            assert!(e.contains(needle), "{e:?} should contain {needle:?}");
        }
        assert!(Augment::default().check().is_ok() && Augment::default().is_off());
    }
}
