//! Table VI: deployment time.

use super::format::Timed;
use super::select;
use crate::timing::TimedMethod;
use std::fmt::Write as _;

/// Table VI from the timing stages' `timing.json` (`timings`), the paper's
/// times beside ours; says `Not run` when there is none.
pub(super) fn table_vi(o: &mut String, timings: &[Timed]) {
    let _ = writeln!(
        o,
        "## Table VI: deployment time — ours (paper, i7-8700K 6 cores)\n"
    );
    if timings.is_empty() {
        let _ = writeln!(o, "Not run (`--skip-timing`, or Nordland was skipped).\n");
        return;
    }
    let _ = writeln!(o, "Each row ran alone (no other stage in parallel) with every core. Seconds of the method's own work as the tool reports it (model/image loading excluded), the whole process in brackets.\n");
    let _ = writeln!(o, "| Method | frames | device | ours (s) | paper |");
    let _ = writeln!(o, "|---|---:|---|---:|---:|");
    for (_, t) in timings {
        for r in &t.rows {
            let paper = select::paper_deployment_time(r.method, r.frames);
            let ours = match r.seconds {
                Some(v) => format!("{v:.2} ({:.1})", r.process_wall_s.unwrap_or(f64::NAN)),
                None => format!("unavailable: {}", r.unavailable.as_deref().unwrap_or("?")),
            };
            let m = serde_json::to_value(r.method).unwrap_or_default();
            let m = m.as_str().unwrap_or("?");
            let _ = writeln!(
                o,
                "| {m} | {} | {} | {ours} | {paper} |",
                r.frames, r.device
            );
        }
        let _ = writeln!(o, "\nData: {}; {} threads.\n", t.data, t.threads);
    }
    let _ = writeln!(o, "The paper's 3,577 frames are Nordland at 0.1 fps from frame 1; ours are the mirror's 3,576 (frames 10, 20, …). SeqSLAM here is the pixel front-end (2,048-d), SPL and DD run on 2,048-d pixel descriptors; the paper's SPL and DD ran on 4,096-d NetVLAD descriptors. ISM, VPR and MCN are Table IV methods the paper did not time; they run on the same pixel descriptors.\n");
    let per_frame: Vec<String> = timings
        .iter()
        .flat_map(|(_, t)| &t.rows)
        .filter(|r| r.method == TimedMethod::Fusion)
        .filter_map(|r| r.ms_per_frame)
        .map(|ms| format!("{ms:.2} ms"))
        .collect();
    if !per_frame.is_empty() {
        let _ = writeln!(o, "Fusion (not in the paper) is the fusion filter run over the query frame by frame, as a robot would stream it, with the query's positions: {} per frame, similarities included (`cargo bench -p spl-baselines --bench fusion` times the filter alone).\n", per_frame.join(", "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::TimingRun;
    use crate::stage::StageCache;
    use serde_json::json;

    #[test]
    fn the_fusion_row_and_its_time_per_frame_are_reported() {
        let cache = StageCache::new("/nonexistent".into(), "/nonexistent/cache".into());
        let run = TimingRun {
            stage: cache.stage("timing-nordland-3576", json!({})),
            experiment: None,
        };
        let t = json!({"threads": 2, "data": "Nordland", "rows": [
            {"method": "SPL", "device": "cpu", "frames": 3576, "seconds": 5.0, "process_wall_s": 6.0},
            {"method": "Fusion", "device": "cpu", "frames": 3576, "seconds": 7.152,
             "ms_per_frame": 2.0, "process_wall_s": 8.0},
        ]});
        let mut o = String::new();
        table_vi(&mut o, &[(run, serde_json::from_value(t).unwrap())]);
        assert!(
            o.contains("| Fusion | 3576 | cpu | 7.15 (8.0) | – |"),
            "{o}"
        );
        assert!(o.contains("2.00 ms per frame"), "{o}");
        let mut none = String::new();
        table_vi(&mut none, &[]);
        assert!(!none.contains("per frame"), "{none}");
    }
}
