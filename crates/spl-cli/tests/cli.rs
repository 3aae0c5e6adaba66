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
    let o = spl().args(["run", "--help"]).output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    for opt in [
        "--reference",
        "--query-positions",
        "--ground-truth",
        "--tolerance",
        "--radius",
        "--dry-run",
    ] {
        assert!(s.contains(opt), "spl run --help lacks {opt}: {s}");
    }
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
fn bad_nordland_schedules_are_rejected_before_any_work() {
    for (flag, value) in [
        ("--nordland-lr", "0"),
        ("--nordland-lr", "nan"),
        ("--nordland-position-weight", "0"),
        ("--nordland-stop-at-top1", "1.5"),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let o = spl()
            .args(["reproduce", "--dry-run", flag, value, "--out"])
            .arg(tmp.path())
            .output()
            .unwrap();
        assert!(!o.status.success(), "{flag} {value} was accepted");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.to_lowercase().contains(&format!("{flag} {value}")),
            "{flag}: {e}"
        );
        assert!(!tmp.path().join("cache").exists());
    }
}

#[test]
fn zero_jobs_or_threads_are_rejected_before_any_work() {
    for flag in ["--jobs", "--threads-per-job"] {
        let tmp = tempfile::tempdir().unwrap();
        let o = spl()
            .args(["reproduce", "--dry-run", flag, "0", "--out"])
            .arg(tmp.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{flag} 0 must be a usage error");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(flag) && e.contains("'0'"), "{flag}: {e}");
        assert!(!tmp.path().join("cache").exists());
    }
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

/// `spl reproduce --dry-run | head -1`: a reader that closes the pipe early is
/// no error (it used to panic with "failed printing to stdout: Broken pipe").
#[test]
fn dry_run_into_a_closed_pipe_exits_quietly() {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = spl()
        .args([
            "reproduce",
            "--dry-run",
            "--skip-gardens-point",
            "--bin-dir",
        ])
        .arg(tmp.path())
        .arg("--out")
        .arg(tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the plan is printed.
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("panicked"), "{e}");
    assert!(o.status.success(), "{:?}: {e}", o.status);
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
        "train-nordland-summer-spl-descriptors-only ",
        // The variant whose query gets winter's own GPS log (issue 15):
        // the models that read positions, sharing the trained models.
        "localize-nordland-summer-winter-own-gps-spl ",
        "localize-nordland-summer-winter-own-gps-spl-positions-only ",
        "eval-nordland-summer-winter-own-gps ",
        // Query-perturbation sweeps in metres around the synchronised
        // positions (issues 7, 15).
        "perturb-nordland-summer-winter-noise-5 ",
        "localize-nordland-summer-winter-drift-0.5-spl-positions-only",
        // descriptors alone: one localisation for every noise and drift level
        "localize-nordland-summer-winter-unperturbed-spl-descriptors-only",
        "localize-nordland-summer-winter-speed-2-spl-descriptors-only",
        "perturb-nordland-summer-winter-noise-500 ",
        "match-nordland-summer-winter-speed-2-dd",
        "eval-nordland-summer-winter-speed-0.5 ",
    ] {
        assert!(out.contains(stage), "no {stage} in\n{out}");
    }
    // Noise leaves the descriptors alone: the classical methods are not
    // re-run for it; the fusion filter, which reads positions, is (issue 17),
    // with its positions-only mode (issue 33).
    let noise_matches: Vec<&str> = out
        .lines()
        .filter(|l| l.contains("match-nordland-summer-winter-noise-"))
        .collect();
    assert_eq!(noise_matches.len(), 8, "{out}");
    assert!(
        noise_matches
            .iter()
            .all(|l| l.contains("-fusion ") || l.contains("-fusion-positions-only ")),
        "{noise_matches:?}"
    );
    // The variant differs in the query's positions only: of the classical
    // methods only the fusion filter runs (it reads positions), no
    // descriptors-only model and no training of its own.
    assert!(
        out.contains("match-nordland-summer-winter-own-gps-fusion "),
        "{out}"
    );
    for absent in [
        "match-nordland-summer-winter-own-gps-pairwise",
        "match-nordland-summer-winter-own-gps-fusion-descriptors-only",
        "localize-nordland-summer-winter-own-gps-spl-descriptors-only",
        "localize-nordland-summer-winter-noise-20-spl-descriptors-only",
        "localize-nordland-summer-winter-drift-0.5-spl-descriptors-only",
        "train-nordland-winter",
    ] {
        assert!(!out.contains(absent), "{absent} in\n{out}");
    }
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

/// A weights manifest and a stand-in safetensors file (planning only hashes it).
fn fake_weights(dir: &std::path::Path) -> std::path::PathBuf {
    let manifest = dir.join("w.json");
    std::fs::write(
        &manifest,
        r#"{"id": "fixture-weights", "description": "test stand-in", "paper_weights": false}"#,
    )
    .unwrap();
    std::fs::write(dir.join("w.safetensors"), b"not real weights").unwrap();
    manifest
}

/// Full-frame Nordland summer and fall in the 1-fps layout: the paper's
/// 0.1 fps frames (1, 11, …, 35,761) and a few 1-fps frames besides.
fn nordland_full_fixture(cache: &std::path::Path) {
    use spl_data::nordland::{frame_stem, FrameSet};
    let png = spl_data::fixtures::png_bytes(8, 6);
    for season in ["summer", "fall"] {
        let dir = cache.join(spl_data::nordland::NAME).join(season);
        std::fs::create_dir_all(&dir).unwrap();
        let mut frames = FrameSet::Fps01.frame_numbers();
        frames.extend([2, 3, 4]);
        for n in frames {
            std::fs::write(dir.join(format!("{}.png", frame_stem(n))), &png).unwrap();
        }
    }
}

fn dry_run(
    cache: &std::path::Path,
    mirror: &std::path::Path,
    args: &[&str],
) -> (bool, String, String) {
    let o = spl()
        .args(["reproduce", "--dry-run"])
        .args(args)
        .env("SPL_DATA_CACHE", cache)
        .env("SPL_DATA_MIRROR", mirror)
        .output()
        .unwrap();
    outcome(&o)
}

/// (success, stdout, stderr) of a finished `spl`.
fn outcome(o: &std::process::Output) -> (bool, String, String) {
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// With every dataset present (fixtures in the real layouts, nothing from
/// the mirror), the plan runs Nordland full-frame summer→fall, Oxford
/// RobotCar overcast→sunlight/night and St Lucia on the NetVLAD pipeline,
/// with the tolerance each is judged at, and no "does not run it" line.
/// The fixtures' images are tiny or header-only, so only the plan is checked.
#[test]
fn dry_run_plans_the_datasets_beyond_the_mirror_when_present() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, mirror, out) = (
        tmp.path().join("data"),
        tmp.path().join("mirror"),
        tmp.path().join("out"),
    );
    std::fs::create_dir_all(&mirror).unwrap();
    spl_data::fixtures::gardens_point(&cache, 200);
    spl_data::fixtures::nordland_64x32(&cache);
    spl_data::fixtures::nordland_gps(&cache, 50);
    nordland_full_fixture(&cache);
    for (run, _) in spl_data::oxford::RUNS {
        // 20 m/s at 16 Hz: 1.25 m a frame, so every other frame of 2,100 is
        // 2 m on from the last one kept, 1,000 of them in all.
        spl_data::fixtures::oxford_run(&cache, run, 2100, 20.0);
    }
    // The reference and two of the eight queries.
    for t in ["190809_0845", "100909_1000", "110909_1545"] {
        spl_data::fixtures::st_lucia(&cache, t, 4000, 4000);
    }
    let weights = fake_weights(tmp.path());
    let (ok, stdout, stderr) = dry_run(
        &cache,
        &mirror,
        &[
            "--tolerance",
            "3",
            "--weights",
            weights.to_str().unwrap(),
            "--bin-dir",
            tmp.path().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(ok, "{stderr}\n{stdout}");
    for stage in [
        // Gardens Point and the mirror's Nordland as before.
        "extract-gp-day_left ",
        "train-gp-day_left-spl-noise-aug ",
        "eval-gp-dl-nr ",
        "eval-nordland-summer-winter ",
        // Nordland full frames, summer→fall.
        "extract-nordland-full-summer ",
        "extract-nordland-full-fall ",
        "train-nordland-full-summer-spl ",
        "train-nordland-full-summer-spl-positions-only ",
        "localize-nordland-full-summer-fall-bl-deepseqslam ",
        "match-nordland-full-summer-fall-seqslam-sad-pixels ",
        "match-nordland-full-summer-fall-opr ",
        "eval-nordland-full-summer-fall ",
        // Oxford RobotCar.
        "extract-oxford-overcast ",
        "extract-oxford-sunlight ",
        "extract-oxford-night ",
        "train-oxford-overcast-bl-deepseqslam ",
        "localize-oxford-overcast-sunlight-spl ",
        "match-oxford-overcast-night-dd ",
        "eval-oxford-overcast-sunlight ",
        "eval-oxford-overcast-night ",
        // St Lucia.
        "extract-st-lucia-190809_0845 ",
        "extract-st-lucia-110909_1545 ",
        "train-st-lucia-190809_0845-spl-descriptors-only ",
        "localize-st-lucia-100909_1000-spl ",
        "match-st-lucia-110909_1545-seqslam-cosine ",
        "eval-st-lucia-100909_1000 ",
        "eval-st-lucia-110909_1545 ",
    ] {
        assert!(stdout.contains(stage), "no {stage} in\n{stdout}");
    }
    for line in [
        "experiment gp-dl-nr: Gardens Point D-L→N-R — 17 methods, ground truth ±3 frames",
        "experiment nordland-full-summer-fall: Nordland 0.1 fps summer→fall (full frames, 3577 frames) — 17 methods, ground truth ±3 frames",
        "experiment oxford-overcast-sunlight: Oxford RobotCar overcast→sunlight (1000 frames) — 17 methods, ground truth ±3 frames",
        "experiment oxford-overcast-night: Oxford RobotCar overcast→night (1000 frames) — 17 methods, ground truth ±3 frames",
        "experiment st-lucia-100909_1000: St Lucia 190809_0845→100909_1000 — 17 methods, ground truth within 20 m (positions)",
        "experiment st-lucia-110909_1545: St Lucia 190809_0845→110909_1545 — 17 methods, ground truth within 20 m (positions)",
    ] {
        assert!(stdout.contains(line), "no `{line}` in\n{stdout}");
    }
    assert!(!stdout.contains("does not run it"), "{stdout}");
    assert!(!stdout.contains("could not be planned"), "{stdout}");
    assert!(!stdout.contains("skipped: Table III Oxford"), "{stdout}");
    assert!(
        !stdout.contains("skipped: Table III Nordland summer→fall"),
        "{stdout}"
    );
    // The absent St Lucia queries are named, not planned.
    assert!(!stdout.contains("eval-st-lucia-100909_1210"), "{stdout}");
    let absent = stdout
        .lines()
        .find(|l| l.contains("skipped: St Lucia table: queries"))
        .unwrap_or_else(|| panic!("no St Lucia skipped line in\n{stdout}"));
    assert!(
        absent.contains("100909_1210, 100909_1410, 180809_1545")
            && absent.contains("data missing")
            && !absent.contains("110909_1545"),
        "{absent}"
    );
    // Costs follow the frames: 4,000-frame St Lucia extractions run before
    // the 200-frame Gardens Point ones.
    let pos = |s: &str| stdout.find(s).unwrap();
    assert!(pos("extract-st-lucia-190809_0845 ") < pos("extract-gp-day_left "));
    // The tools that read an image folder get one holding exactly the
    // traversal's frames: links for the 1-fps Nordland folder read at
    // 0.1 fps, the images' own folder for Gardens Point.
    let inputs: Vec<String> = std::fs::read_dir(out.join("cache/inputs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let fall = inputs
        .iter()
        .find(|n| n.starts_with("nordland-fall-frames-"))
        .unwrap_or_else(|| panic!("no fall frame links in {inputs:?}"));
    let links = std::fs::read_dir(out.join("cache/inputs").join(fall))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".png"))
        .count();
    assert_eq!(links, 3577);
    assert!(
        !inputs
            .iter()
            .any(|n| n.starts_with("gardens_point-") && n.contains("-frames-")),
        "{inputs:?}"
    );
}

/// Without the data, each experiment beyond the mirror is a skipped line
/// that says the data is missing, what exactly, and how to get it; a flag
/// that leaves out a dataset that is present says so.
#[test]
fn dry_run_says_data_missing_for_absent_datasets() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, mirror) = (tmp.path().join("data"), tmp.path().join("mirror"));
    std::fs::create_dir_all(&mirror).unwrap();
    // Nordland without fall/, St Lucia without its reference, Oxford complete
    // enough to be present.
    std::fs::create_dir_all(cache.join("nordland/summer")).unwrap();
    std::fs::create_dir_all(cache.join("st_lucia/100909_1000")).unwrap();
    for (run, _) in spl_data::oxford::RUNS {
        std::fs::create_dir_all(cache.join("oxford_robotcar").join(run)).unwrap();
    }
    let out = tmp.path().join("out");
    let base = [
        "--skip-gardens-point",
        "--skip-nordland",
        "--bin-dir",
        tmp.path().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let line = |stdout: &str, what: &str| -> String {
        stdout
            .lines()
            .find(|l| l.contains(&format!("skipped: {what}")))
            .unwrap_or_else(|| panic!("no skipped line for {what} in\n{stdout}"))
            .to_string()
    };
    let mut args = base.to_vec();
    args.push("--skip-oxford");
    let (ok, stdout, stderr) = dry_run(&cache, &mirror, &args);
    assert!(ok, "{stderr}\n{stdout}");
    let nl = line(&stdout, "Table III Nordland summer→fall");
    assert!(
        nl.contains("data missing: ")
            && nl.contains("has no fall/ folder")
            && nl.contains("make data DATASET=nordland"),
        "{nl}"
    );
    let sl = line(&stdout, "St Lucia table (8 query traversals, 20 m)");
    assert!(
        sl.contains("data missing: ")
            && sl.contains("has no 190809_0845/")
            && sl.contains("make data DATASET=st_lucia"),
        "{sl}"
    );
    let ox = line(&stdout, "Table III Oxford RobotCar");
    assert!(
        ox.contains("but not run: `--skip-oxford` was given"),
        "{ox}"
    );
    assert!(!stdout.contains("  experiment "), "{stdout}");

    // Nothing at all: every line says data missing and where it looked.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (ok, stdout, stderr) = dry_run(&empty, &mirror, &base);
    assert!(ok, "{stderr}\n{stdout}");
    for (what, name) in [
        ("Table III Nordland summer→fall", "nordland"),
        ("Table III Oxford RobotCar", "oxford_robotcar"),
        ("St Lucia table", "st_lucia"),
    ] {
        let l = line(&stdout, what);
        assert!(
            l.contains("data missing: ")
                && l.contains(&format!("make data DATASET={name}"))
                && l.contains(&empty.join(name).display().to_string()),
            "{l}"
        );
    }
    assert!(!stdout.contains("present"), "{stdout}");
}

/// Oxford RobotCar's extraction stages run spl-extract with `--bayer gbrg`
/// (its frames are raw GBRG mosaics, demosaiced before the resize), Gardens
/// Point's without. The tools are stand-ins that fail, so the run stops
/// after the extraction phase; only the command lines in the stages' logs
/// are looked at.
#[test]
fn oxford_extraction_demosaics_gbrg_and_gardens_point_does_not() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, mirror, out, bin) = (
        tmp.path().join("data"),
        tmp.path().join("mirror"),
        tmp.path().join("out"),
        tmp.path().join("bin"),
    );
    std::fs::create_dir_all(&mirror).unwrap();
    std::fs::create_dir_all(&bin).unwrap();
    spl_data::fixtures::gardens_point(&cache, 200);
    for (run, _) in spl_data::oxford::RUNS {
        spl_data::fixtures::oxford_run(&cache, run, 2100, 20.0);
    }
    for tool in [
        "spl-extract",
        "spl-train",
        "spl-localize",
        "spl-match",
        "spl-eval",
        "spl-perturb",
    ] {
        use std::os::unix::fs::PermissionsExt;
        let p = bin.join(tool);
        std::fs::write(&p, "#!/bin/sh\necho stand-in\nexit 1\n").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let weights = fake_weights(tmp.path());
    let o = spl()
        .arg("reproduce")
        .args(["--skip-nordland", "--skip-st-lucia", "--skip-timing"])
        .args(["--skip-sweeps", "--jobs", "1", "--device", "cpu"])
        .arg("--weights")
        .arg(&weights)
        .arg("--bin-dir")
        .arg(&bin)
        .arg("--out")
        .arg(&out)
        .env("SPL_DATA_CACHE", &cache)
        .env("SPL_DATA_MIRROR", &mirror)
        .output()
        .unwrap();
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Stage folders are `<name>-<key>`; each holds the command in log.txt.
    let logs: std::collections::BTreeMap<String, String> = std::fs::read_dir(out.join("cache"))
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let stage = name.rsplit_once('-')?.0.to_string();
            let log = std::fs::read_to_string(e.path().join("log.txt")).ok()?;
            stage.starts_with("extract-").then_some((stage, log))
        })
        .collect();
    for t in ["overcast", "sunlight", "night"] {
        let log = &logs[&format!("extract-oxford-{t}")];
        assert!(log.contains(r#""--bayer" "gbrg""#), "{log}");
    }
    for t in ["day_left", "day_right", "night_right"] {
        let log = &logs[&format!("extract-gp-{t}")];
        assert!(
            log.contains("spl-extract") && !log.contains("--bayer"),
            "{log}"
        );
    }
}

/// Two folders of `n` decodable PNGs (`ref/`, `qry/`) and positions files
/// for them, for `spl run`'s plan.
fn route_fixture(dir: &std::path::Path, n: usize) {
    let png = spl_data::fixtures::png_bytes(16, 12);
    for side in ["ref", "qry"] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
        for i in 0..n {
            std::fs::write(dir.join(side).join(format!("img{i}.png")), &png).unwrap();
        }
        let pos: String = (0..n).map(|i| format!("{},0\n", 3 * i)).collect();
        std::fs::write(dir.join(format!("{side}.csv")), pos).unwrap();
    }
}

/// `spl run --dry-run` in `dir` with `args`: (success, stdout, stderr).
fn run_dry(dir: &std::path::Path, args: &[&str]) -> (bool, String, String) {
    let w = fake_weights(dir);
    let o = spl()
        .args(["run", "--dry-run", "--reference", "ref", "--query", "qry"])
        .arg("--weights")
        .arg(&w)
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    outcome(&o)
}

/// Issue 19: `spl run` plans what the inputs allow — without positions only
/// the descriptor-only model beside the classical methods, saying why; with
/// them SPL, the baseline and both ablations — and the ground truth given.
#[test]
fn spl_run_plans_what_the_inputs_allow() {
    let tmp = tempfile::tempdir().unwrap();
    // Longer than every method's sequence (Delta Descriptors' L = 16).
    route_fixture(tmp.path(), 20);
    let (ok, out, err) = run_dry(tmp.path(), &[]);
    assert!(ok, "{err}");
    for stage in [
        "extract-route-reference",
        "extract-route-query",
        "train-route-reference-spl-descriptors-only",
        "localize-route-spl-descriptors-only",
        "match-route-pairwise",
        "match-route-seqslam-sad-pixels",
        "match-route-opr",
        "match-route-vpr",
        "eval-route",
    ] {
        assert!(out.contains(stage), "no {stage}: {out}");
    }
    assert!(!out.contains("train-route-reference-spl "), "{out}");
    assert!(
        out.contains("experiment route: ref → qry — 12 methods, ground truth ±2 frames"),
        "{out}"
    );
    assert!(
        out.contains("skipped: SPL, the DeepSeqSLAM baseline"),
        "{out}"
    );

    let (ok, out, err) = run_dry(
        tmp.path(),
        &[
            "--reference-positions",
            "ref.csv",
            "--query-positions",
            "qry.csv",
            "--radius",
            "5",
        ],
    );
    assert!(ok, "{err}");
    for label in [
        "spl",
        "bl-deepseqslam",
        "spl-descriptors-only",
        "spl-positions-only",
    ] {
        assert!(
            out.contains(&format!("train-route-reference-{label} ")),
            "{label}: {out}"
        );
    }
    // With positions on both sides the fusion filter reads them too.
    assert!(
        out.contains("17 methods, ground truth within 5 m (positions)")
            && out.contains("match-route-fusion "),
        "{out}"
    );

    std::fs::write(tmp.path().join("gt.csv"), "0,0\n0,1\n1,1\n").unwrap();
    let (ok, out, err) = run_dry(
        tmp.path(),
        &["--ground-truth", "gt.csv", "--tolerance", "1"],
    );
    assert!(ok, "{err}");
    assert!(out.contains("gt.csv lists, ±1 frames"), "{out}");
    assert!(!tmp
        .path()
        .join("results/cache")
        .read_dir()
        .is_ok_and(|mut d| d.any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("eval-"))));
}

/// Issue 29: a route of 10 images at the default TW 10 is planned with
/// every method that can run on it, and each one that cannot (the learned
/// model, SeqSLAM's ds + 1 frames, Delta Descriptors' L = 16) is listed as
/// not run with its reason; an odd --tw leaves SeqSLAM out naming --tw.
#[test]
fn spl_run_on_a_short_route_plans_what_can_run_and_says_why_not() {
    let tmp = tempfile::tempdir().unwrap();
    route_fixture(tmp.path(), 10);
    let (ok, out, err) = run_dry(tmp.path(), &[]);
    assert!(ok, "{err}");
    for stage in [
        "match-route-pairwise ",
        "match-route-hmm ",
        "match-route-able ",
        "match-route-opr ",
        "match-route-ism ",
        "match-route-mcn ",
        "match-route-vpr ",
        "eval-route ",
    ] {
        assert!(out.contains(stage), "no {stage}: {out}");
    }
    for absent in [
        "train-route-",
        "localize-route-",
        "match-route-dd ",
        "match-route-seqslam",
    ] {
        assert!(!out.contains(absent), "{absent} is planned: {out}");
    }
    for said in [
        "skipped: The learned models on your route reference — the reference has 10 frames, and training needs more than TW = 10 (`--tw`)",
        "skipped: DD on ref → qry — invalid parameter l = 16: a sequence of 16 frames is longer than the query traversal (10 frames)",
        "skipped: SeqSLAM-cosine on ref → qry — its sequence length is TW = 10 (`--tw`): invalid parameter ds = 10: a sequence of 11 frames is longer than the query traversal (10 frames)",
        "skipped: SeqSLAM-SAD-pixels on ref → qry — its sequence length is TW = 10",
    ] {
        assert!(out.contains(said), "the plan does not say `{said}`:\n{out}");
    }
    // HMM and ABLE need exactly TW frames: they run.
    assert!(
        out.contains("experiment route: ref → qry — 8 methods"),
        "{out}"
    );

    // An odd TW: SeqSLAM's ds must be even, and the reason names --tw.
    let (ok, out, err) = run_dry(tmp.path(), &["--tw", "5"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("train-route-reference-spl-descriptors-only "),
        "{out}"
    );
    assert!(
        out.contains("skipped: SeqSLAM-cosine on ref → qry — its sequence length is TW = 5 (`--tw`): invalid parameter ds = 5: must be even"),
        "{out}"
    );
}

/// Issue 29: what `spl run` used to find only after extraction and
/// training — a route of one image, a ground-truth file that does not fit
/// the folders or cannot be read — stops the plan, naming the file.
#[test]
fn spl_run_checks_route_length_and_ground_truth_at_planning() {
    let tmp = tempfile::tempdir().unwrap();
    route_fixture(tmp.path(), 6);
    std::fs::create_dir_all(tmp.path().join("one")).unwrap();
    std::fs::copy(
        tmp.path().join("ref/img0.png"),
        tmp.path().join("one/a.png"),
    )
    .unwrap();
    let w = fake_weights(tmp.path());
    let o = spl()
        .args(["run", "--dry-run", "--reference", "ref", "--query", "one"])
        .arg("--weights")
        .arg(&w)
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let (ok, _, err) = outcome(&o);
    assert!(
        !ok && err.contains("one: 1 image(s); a route needs at least 2 on each side"),
        "{err}"
    );
    for (file, text, said) in [
        ("late.csv", "0,0\n7,1\n", "query 7 out of range"),
        ("far.csv", "query,reference\n0,0\n1,6\n", "reference 6 is listed, but the reference folder has 6 images (0..6; are the indices 1-based"),
        ("bad.csv", "0,0\n1,x\n", "bad.csv"),
        ("none.csv", "query,reference\n", "none.csv"),
    ] {
        std::fs::write(tmp.path().join(file), text).unwrap();
        let (ok, _, err) = run_dry(tmp.path(), &["--ground-truth", file]);
        assert!(!ok, "{file} was accepted");
        assert!(
            err.contains("--ground-truth") && err.contains(said),
            "{file}: {err}"
        );
    }
    // Nothing was cached: the plan stopped before any stage.
    assert!(!tmp.path().join("results/cache").exists());
}

/// Issue 29: the same images as reference and query give 100 % everywhere;
/// the plan says so in the terminal and in the report's data lines.
#[test]
fn spl_run_warns_when_reference_and_query_are_the_same_images() {
    let tmp = tempfile::tempdir().unwrap();
    route_fixture(tmp.path(), 12);
    let w = fake_weights(tmp.path());
    let o = spl()
        .args(["run", "--dry-run", "--reference", "ref", "--query", "ref/"])
        .arg("--weights")
        .arg(&w)
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let (ok, _, err) = outcome(&o);
    assert!(ok, "{err}");
    assert!(
        err.contains("spl run: warning: the reference and the query are the same images"),
        "{err}"
    );
    // Other images in the query folder: no warning.
    let png = spl_data::fixtures::png_bytes(20, 12);
    std::fs::write(tmp.path().join("qry/img3.png"), png).unwrap();
    let (ok, _, err) = run_dry(tmp.path(), &[]);
    assert!(ok && !err.contains("same images"), "{err}");
}

/// Bad route inputs fail before any work, naming the file or option.
#[test]
fn spl_run_refuses_bad_inputs_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    route_fixture(tmp.path(), 6);
    std::fs::write(tmp.path().join("short.csv"), "0,0\n1,0\n").unwrap();
    let (ok, _, err) = run_dry(
        tmp.path(),
        &[
            "--reference-positions",
            "short.csv",
            "--query-positions",
            "qry.csv",
        ],
    );
    assert!(!ok);
    // Named as resolved, from the relative names given.
    let at = |name: &str| tmp.path().join(name).display().to_string();
    assert!(
        err.contains(&format!(
            "--reference-positions {}: 2 rows, but {} has 6 images",
            at("short.csv"),
            at("ref")
        )),
        "{err}"
    );
    // One side's positions only, or a radius without positions: usage errors.
    let (ok, _, err) = run_dry(tmp.path(), &["--query-positions", "qry.csv"]);
    assert!(!ok && err.contains("--reference-positions"), "{err}");
    let (ok, _, err) = run_dry(tmp.path(), &["--radius", "5"]);
    assert!(!ok && err.contains("--reference-positions"), "{err}");
    // An empty folder.
    std::fs::create_dir_all(tmp.path().join("empty")).unwrap();
    let w = fake_weights(tmp.path());
    let o = spl()
        .args(["run", "--dry-run", "--reference", "empty", "--query", "qry"])
        .arg("--weights")
        .arg(&w)
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains(&format!("--reference: {}: ", at("empty")))
            && err.contains("empty: no image files"),
        "{err}"
    );
}

/// Issue 14: weights whose NetVLAD was fitted on a query traversal's own
/// images (same names and contents, wherever they lie) are named in the
/// plan as not held out; fitted on other images, nothing is said.
#[test]
fn weights_fitted_on_a_query_are_flagged_not_held_out() {
    let tmp = tempfile::tempdir().unwrap();
    route_fixture(tmp.path(), 6);
    // The query's images under another folder, and other images.
    let copy = tmp.path().join("copy");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(tmp.path().join("qry")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
    }
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("a.png"), spl_data::fixtures::png_bytes(8, 8)).unwrap();
    let plan_with = |fitted: &std::path::Path| {
        let listed = spl_core::images::list_images(fitted).unwrap();
        let digest = spl_core::images::digest(&listed, spl_core::sha256_file).unwrap();
        let w = tmp.path().join("fitted.json");
        let manifest = serde_json::json!({
            "id": "fitted-weights", "description": "test stand-in", "paper_weights": false,
            "provenance": {"fitted_on": {"folder": fitted.display().to_string(),
                                         "images": listed.len(), "images_sha256": digest}}
        });
        std::fs::write(&w, manifest.to_string()).unwrap();
        std::fs::write(tmp.path().join("fitted.safetensors"), b"not real weights").unwrap();
        let o = spl()
            .args(["run", "--dry-run", "--reference", "ref", "--query", "qry"])
            .arg("--weights")
            .arg(&w)
            .current_dir(tmp.path())
            .output()
            .unwrap();
        outcome(&o)
    };
    let (ok, out, err) = plan_with(&copy);
    assert!(ok, "{err}");
    assert!(
        out.contains("warning: the weights' NetVLAD layer was fitted on the images of the query traversal your route query")
            && out.contains("not held out"),
        "{out}"
    );
    let (ok, out, err) = plan_with(&other);
    assert!(ok, "{err}");
    assert!(!out.contains("not held out"), "{out}");
}
