//! Nordland's GPS as the learned models' positional input. The paper's
//! protocol gives both seasons summer's log, time-aligned: the frames are
//! synchronised across seasons, so that is frame j's position in every
//! season ([`synchronised`]). A season's own log does not line up with the
//! frames: [`gps_disagreement`] measures by how much, for the report.

/// Loader options for the paper's protocol on `frame_set`: every season's
/// positions from summer's log, aligned by time of day as seqNet's positions
/// are (row 0 = 1-fps frame 163), frames in gaps of the log interpolated.
pub(crate) fn synchronised(frame_set: spl_data::nordland::FrameSet) -> spl_data::LoadOptions {
    let mut o = spl_data::LoadOptions::default();
    o.nordland.frame_set = frame_set;
    o.nordland.alignment = spl_data::nordland::GpsAlignment::TimeOfDayInterpolated {
        first_row_frame: spl_data::nordland::SUMMER_FIRST_ROW_FRAME,
    };
    o.nordland.gps_season = Some("summer".into());
    o
}

/// The report's line on the synchronised positions of `summer` (loaded
/// with [`synchronised`]): where they come from and, from the log's
/// time-of-day alignment, how many frames fell in gaps of the log.
pub(crate) fn synchronised_line(summer: &spl_data::Traversal, query: &str) -> String {
    let gaps = summer
        .repairs
        .iter()
        .find(|r| r.kind == spl_data::RepairKind::Synchronised)
        .map(|r| r.message.clone())
        .unwrap_or_else(|| "no frame falls in a gap of the log".into());
    let before = summer
        .frame_ids
        .iter()
        .filter(|id| {
            id.trim_start_matches("images-")
                .parse::<u32>()
                .is_ok_and(|n| n < spl_data::nordland::SUMMER_FIRST_ROW_FRAME)
        })
        .count();
    format!(
        "Nordland positions (the paper's protocol): summer and {query} both get summer's GPS log (nordland_gps/summer.csv) aligned by time of day as seqNet's positions are (row 0 = 1-fps frame {}); the seasons' frames are synchronised, so frame j of {query} is at summer's position at j. {gaps}; {before} frames precede the log's start (1-fps frames before {}) and take its first position",
        spl_data::nordland::SUMMER_FIRST_ROW_FRAME,
        spl_data::nordland::SUMMER_FIRST_ROW_FRAME,
    )
}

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
        "Nordland {q}'s own GPS log (row-aligned, as DeepSeqSLAM's code reads it) against the positions above: at frame j it lies a median {:.1} km from {r}'s position at j ({:.0} % of frames within 200 m, {:.0} % within 1 km); the nearest {r} position is a median {:.0} frames away from j. The frames are synchronised across seasons (ground truth j ↔ j), the per-second logs are not, so a query given its own log gets positions that point tens of frames away from its place",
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
            same.contains("at frame j it lies a median 0.0 km from summer's position at j")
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
