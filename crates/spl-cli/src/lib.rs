//! `spl reproduce`: the paper's experiments end to end on the data present,
//! ending in one report (`<out>/<run>/REPORT.md`).
//!
//! The orchestration runs the other binaries of the workspace (`spl-extract`,
//! `spl-train`, `spl-localize`, `spl-match`, `spl-eval`, found next to `spl`)
//! as subprocesses, so this crate does not link libtorch. Every stage is
//! cached under `<out>/cache/<stage>-<key>/` by the hash of its inputs
//! ([`stage`]); the plan of stages ([`plan`]) is built before anything runs,
//! which gives `--dry-run` (the datasets beyond the mirror are planned by
//! `family` when present); [`run`] executes it phase by phase on a pool of
//! jobs; [`report`] writes the paper-shaped tables.
//!
//! It depends on `spl-core`, `spl-data` (loaders), `spl-baselines` (the pixel
//! front-end) and `spl-eval` (the paper's numbers, metrics files); it must
//! not depend on libtorch.

mod family;
pub mod pixels;
pub mod plan;
pub mod report;
pub mod run;
pub mod stage;
pub mod sweep;

/// UTC date-time `YYYY-MM-DDTHH:MM:SSZ` of a Unix time (civil-from-days).
pub fn utc(unix: u64) -> String {
    let days = (unix / 86_400) as i64;
    let rem = unix % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_formats_known_instants() {
        assert_eq!(super::utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(super::utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(super::utc(1_700_000_000), "2023-11-14T22:13:20Z");
    }
}
