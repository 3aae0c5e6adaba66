//! Table VI: deployment time.

use super::format::Timed;
use super::select;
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
        for r in t["rows"].as_array().into_iter().flatten() {
            let m = r["method"].as_str().unwrap_or("?");
            let frames = r["frames"].as_u64().unwrap_or(0);
            let paper = select::paper_deployment_time(m, frames);
            let ours = match r["seconds"].as_f64() {
                Some(v) => format!(
                    "{v:.2} ({:.1})",
                    r["process_wall_s"].as_f64().unwrap_or(f64::NAN)
                ),
                None => format!("unavailable: {}", r["unavailable"].as_str().unwrap_or("?")),
            };
            let _ = writeln!(
                o,
                "| {m} | {frames} | {} | {ours} | {paper} |",
                r["device"].as_str().unwrap_or("?")
            );
        }
        let _ = writeln!(
            o,
            "\nData: {}; {} threads.\n",
            t["data"].as_str().unwrap_or("?"),
            t["threads"]
        );
    }
    let _ = writeln!(o, "The paper's 3,577 frames are Nordland at 0.1 fps from frame 1; ours are the mirror's 3,576 (frames 10, 20, …). SeqSLAM here is the pixel front-end (2,048-d), SPL and DD run on 2,048-d pixel descriptors; the paper's SPL and DD ran on 4,096-d NetVLAD descriptors.\n");
}
