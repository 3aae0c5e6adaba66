//! The `spl` binary as a user runs it: help, and the plan of `reproduce`
//! (`--dry-run`, which loads the real data from the mirror but runs nothing).

use std::process::Command;

fn spl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spl"))
}

#[test]
fn help_lists_reproduce() {
    let o = spl().arg("--help").output().unwrap();
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("reproduce"), "{s}");
    let o = spl().args(["reproduce", "--help"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("--dry-run") && s.contains("--full"), "{s}");
}

#[test]
fn unknown_option_fails_with_message() {
    let o = spl()
        .args(["reproduce", "--no-such-flag"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--no-such-flag"));
}

#[test]
fn tw_sweep_of_zero_is_rejected_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let o = spl()
        .args(["reproduce", "--dry-run", "--tw-sweep", "4,0", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--tw-sweep 0"), "{e}");
    assert!(!tmp.path().join("cache").exists());
}

#[test]
fn missing_weights_is_an_error_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let o = spl()
        .args([
            "reproduce",
            "--dry-run",
            "--skip-nordland",
            "--weights",
            "/nonexistent/w.json",
            "--out",
        ])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("/nonexistent/w.json"), "{e}");
}

/// Needs the mirror's Nordland 64×32 (CI has it): plans the Nordland
/// experiment and lists every missing dataset as skipped.
#[test]
fn dry_run_plans_nordland_and_lists_skipped_experiments() {
    assert!(
        spl_core::data_mirror().is_some() || std::path::Path::new("../../data/cache/nordland_64x32").exists(),
        "the data mirror is needed (set SPL_DATA_MIRROR or run `make data-nordland_64x32 data-nordland_gps`)"
    );
    let tmp = tempfile::tempdir().unwrap();
    let o = spl()
        .args([
            "reproduce",
            "--dry-run",
            "--skip-gardens-point",
            "--bin-dir",
        ])
        .arg(tmp.path())
        .arg("--out")
        .arg(tmp.path())
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{out}",
        String::from_utf8_lossy(&o.stderr)
    );
    for stage in [
        "pixels-nordland",
        "train-nordland-summer-spl ",
        "match-nordland-summer-winter-seqslam-sad-pixels",
        "eval-nordland-summer-winter",
        "timing-nordland-3576",
        // Query-perturbation sweeps on the real GPS (issue 7).
        "perturb-nordland-summer-winter-noise-200 ",
        "localize-nordland-summer-winter-drift-0.5-spl-positions-only",
        "perturb-nordland-summer-winter-noise-1000 ",
        "match-nordland-summer-winter-speed-2-dd",
        "eval-nordland-summer-winter-speed-0.5 ",
    ] {
        assert!(out.contains(stage), "no {stage} in\n{out}");
    }
    // Noise leaves the descriptors alone: the classical methods are not re-run for it.
    assert!(
        !out.contains("match-nordland-summer-winter-noise-"),
        "{out}"
    );
    assert!(out.contains("skipped: Table III Oxford RobotCar"), "{out}");
    assert!(
        out.contains("skipped: Table VI on a 35,768-frame route"),
        "{out}"
    );
    // Nothing ran: no stage folder was made.
    let made: Vec<String> = std::fs::read_dir(tmp.path().join("cache"))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    assert!(
        made.iter().all(|n| n == "inputs"),
        "stage folders made by a dry run: {made:?}"
    );
}
