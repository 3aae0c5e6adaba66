//! Nordland's GPS as the learned models' positional input: how far the
//! query season's log is from the reference season's at the same
//! (synchronised) frame. Both Nordland experiments state it in the report.

/// How far the query season's GPS is from the reference season's at the
/// same (synchronised) frame: the positional input the learned models get on
/// Nordland. Median distance, and the median lag to the nearest reference
/// position, in frames.
pub(crate) fn gps_disagreement(
    reference: &ndarray::Array2<f64>,
    query: &ndarray::Array2<f64>,
    names: (&str, &str),
) -> String {
    let n = reference.nrows().min(query.nrows());
    let dist = |a: ndarray::ArrayView1<f64>, b: ndarray::ArrayView1<f64>| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    };
    let median = |mut v: Vec<f64>| -> f64 {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let same: Vec<f64> = (0..n)
        .map(|j| dist(reference.row(j), query.row(j)))
        .collect();
    let within = |m: f64| same.iter().filter(|&&d| d <= m).count() as f64 / n.max(1) as f64;
    // Lag to the nearest reference position, on every 10th query frame.
    let lags: Vec<f64> = (0..n)
        .step_by(10)
        .map(|j| {
            let best = (0..n)
                .min_by(|&a, &b| {
                    dist(reference.row(a), query.row(j))
                        .total_cmp(&dist(reference.row(b), query.row(j)))
                })
                .unwrap_or(j);
            (best as f64 - j as f64).abs()
        })
        .collect();
    let (r, q) = names;
    format!(
        "Nordland GPS as the learned models' positional input: the {q} log at frame j lies a median {:.1} km from the {r} log at the same frame ({:.0} % of frames within 200 m, {:.0} % within 1 km); the nearest {r} position is a median {:.0} frames away from j (measured here on the row-aligned logs). The frames are synchronised across seasons (ground truth j ↔ j), the per-second GPS logs are not: the query's positions point tens of frames away from its place, so on Nordland positions mislead SPL/BL rather than help them",
        median(same.clone()) / 1000.0,
        100.0 * within(200.0),
        100.0 * within(1000.0),
        median(lags)
    )
}

#[cfg(test)]
mod tests {
    use super::gps_disagreement;
    use ndarray::Array2;

    /// A straight track, 100 m per frame.
    fn track(n: usize, shift: f64) -> Array2<f64> {
        Array2::from_shape_fn((n, 2), |(i, c)| {
            if c == 0 {
                (i as f64 + shift) * 100.0
            } else {
                0.0
            }
        })
    }

    #[test]
    fn gps_disagreement_measures_distance_and_lag_in_frames() {
        let r = track(200, 0.0);
        let same = gps_disagreement(&r, &r, ("summer", "fall"));
        assert!(
            same.contains("the fall log at frame j lies a median 0.0 km from the summer log")
                && same.contains("100 % of frames within 200 m")
                && same.contains("median 0 frames away"),
            "{same}"
        );
        // The query's GPS lags 30 frames (3 km) behind its place.
        let lagged = gps_disagreement(&r, &track(200, -30.0), ("summer", "fall"));
        assert!(
            lagged.contains("median 3.0 km")
                && lagged.contains("0 % of frames within 200 m")
                && lagged.contains("median 30 frames away"),
            "{lagged}"
        );
    }
}
