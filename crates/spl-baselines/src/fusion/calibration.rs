//! The vision signal-to-noise `μ_ref`, calibrated on the reference traversal
//! alone (or given, or unused with vision off).

use super::params::FusionParams;
use crate::difference::Gemm;
use crate::pairwise::similarity_scores;
use ndarray::ArrayView2;
use serde::Serialize;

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

/// How `params` set the vision signal-to-noise `μ_ref` for `reference`: off,
/// given ([`FusionParams::vision_snr`]), or calibrated on the reference's own
/// similarities ([`reference_mu`]), with [`FALLBACK_REFERENCE_MU`] below
/// [`MIN_REFERENCE_MU`].
pub(super) fn calibrate(params: &FusionParams, reference: ArrayView2<f32>) -> VisionCalibration {
    match (params.vision, params.vision_snr) {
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
    }
}
