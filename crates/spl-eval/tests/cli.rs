//! Runs the real `spl-eval` binary on small fixtures in temporary folders.

use ndarray::Array2;
use spl_core::{Match, Matches, ScoreMatrix};
use spl_eval::Report;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spl-eval"))
}

fn run(args: &[&str], cwd: &Path) -> Output {
    bin().args(args).current_dir(cwd).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 30 × 30 fixture: a perfect method (scores only) and a sequence method
/// that cannot match the first 4 queries and gets query 20 wrong (matches CSV).
fn fixture(dir: &Path) {
    let n = 30;
    let eye = Array2::from_shape_fn((n, n), |(r, q)| if r == q { 1.0f32 } else { 0.1 });
    std::fs::create_dir_all(dir.join("perfect")).unwrap();
    ScoreMatrix::new(eye)
        .write_npy(&dir.join("perfect/scores.npy"))
        .unwrap();
    std::fs::write(dir.join("perfect/run.json"), "{\"method\": \"fixture\"}\n").unwrap();
    let best = (0..n)
        .map(|q| match q {
            0..4 => None,
            20 => Some(Match {
                reference: 5,
                score: 0.2,
            }),
            _ => Some(Match {
                reference: q,
                score: 0.5 + q as f32 / 100.0,
            }),
        })
        .collect();
    Matches { best }.write_csv(&dir.join("seq.csv")).unwrap();
}

#[test]
fn evaluate_writes_every_output_and_refuses_to_overwrite() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let args = [
        "evaluate",
        "--method",
        "SPL=perfect",
        "--matches",
        "SeqSLAM=seq.csv",
        "--tolerance",
        "2",
        "--dataset",
        "gardens_point",
        "--reference",
        "day_left",
        "--query",
        "night_right",
        "--tw",
        "10",
        "--weights",
        "fixture",
        "--out",
        "out",
    ];
    let o = run(&args, d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "metrics.json",
        "metrics.csv",
        "pr_curves.csv",
        "report.md",
        "pr.png",
        "pr.svg",
        "auc_vs_tolerance.png",
        "auc_vs_tolerance.svg",
    ] {
        assert!(d.path().join("out").join(f).is_file(), "{f} missing");
    }
    let rep = Report::read_json(&d.path().join("out/metrics.json")).unwrap();
    // The run record rides along as "record"; Report reads past it.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("out/metrics.json")).unwrap())
            .unwrap();
    let rec = spl_core::record::RunRecord::from_output(&json).expect("a run record");
    assert_eq!(
        (rec.tool.as_str(), rec.version.as_str()),
        ("spl-eval", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(rec.git_commit, spl_core::record::git_commit());
    assert_eq!(rec.settings["subcommand"], "evaluate");
    assert_eq!(rec.settings["options"]["tw"], "10");
    assert_eq!(rec.settings["options"]["force"], false);
    assert!(rec.settings["resolved"]["eval_settings"]["recall_ks"].is_array());
    assert_eq!(rec.command[1], "evaluate");
    assert_eq!(rec.device, None);
    let ev = &rep.evaluation;
    assert_eq!(
        ev.queries.indices,
        (4..30).collect::<Vec<_>>(),
        "common set"
    );
    assert_eq!(ev.convention, "spec5-exact");
    let spl = &ev.methods[0];
    assert_eq!((spl.auc, spl.recall_at_100_precision), (1.0, 1.0));
    let seq = &ev.methods[1];
    // The only error has the lowest confidence: R@100P = 25/26.
    assert!((seq.recall_at_100_precision - 25.0 / 26.0).abs() < 1e-12);
    assert!(seq.recall_at_k.is_none(), "no score matrix, no recall@K");
    let roles: Vec<&str> = rep
        .provenance
        .inputs
        .iter()
        .map(|i| i.role.as_str())
        .collect();
    assert_eq!(
        roles,
        ["run", "scores", "matches"],
        "a run.json beside the outputs is recorded"
    );
    assert_eq!(rep.provenance.inputs[0].sha256.len(), 64);
    let csv = std::fs::read_to_string(d.path().join("out/metrics.csv")).unwrap();
    assert!(csv.starts_with("# spl-eval") && csv.contains("# convention: spec5-exact"));
    assert!(csv.contains("sha256:"), "CSV names its inputs");
    let md = std::fs::read_to_string(d.path().join("out/report.md")).unwrap();
    assert!(
        md.contains("| SPL | 100.0 / 100.0 / 100.0 | 100 / 100 / 100 |"),
        "{md}"
    );
    let png = std::fs::read(d.path().join("out/pr.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");

    let again = run(&args, d.path());
    assert!(!again.status.success());
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(run(&forced, d.path()).status.success());
}

#[test]
fn other_convention_is_named_in_every_output() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--thresholds",
            "vpr-tutorial-linspace-100",
            "--recall-denominator",
            "correct-best-matches",
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["metrics.json", "metrics.csv", "pr_curves.csv", "report.md"] {
        let t = std::fs::read_to_string(d.path().join("o").join(f)).unwrap();
        assert!(
            t.contains("vpr-tutorial-linspace-100")
                && t.contains("vpr-bench-delta-correct-best-matches"),
            "{f} does not name the convention"
        );
    }
}

#[test]
fn mismatched_shapes_fail_with_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    ScoreMatrix::new(Array2::zeros((30, 29)))
        .write_npy(&d.path().join("short.npy"))
        .unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--scores",
            "X=short.npy",
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.starts_with("error:") && e.contains("X") && e.contains("30 queries"),
        "{e}"
    );
    assert!(!d.path().join("o").exists(), "nothing written on error");
}

#[test]
fn position_ground_truth_in_metres() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let pos: String = (0..30).map(|i| format!("{},0\n", i as f64 * 5.0)).collect();
    std::fs::write(d.path().join("pos.csv"), format!("x,y\n{pos}")).unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--ref-positions",
            "pos.csv",
            "--query-positions",
            "pos.csv",
            "--metres",
            "20",
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let rep = Report::read_json(&d.path().join("o/metrics.json")).unwrap();
    assert_eq!(rep.evaluation.ground_truth.kind, "positions");
    assert_eq!(rep.evaluation.methods[0].auc, 1.0);
    assert_eq!(
        rep.provenance
            .inputs
            .iter()
            .filter(|i| i.role.ends_with("positions"))
            .count(),
        2
    );
}

#[test]
fn tables_and_point_figures_and_strip() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    // Tiny images for the strip: a colour per frame.
    for sub in ["ref", "qry"] {
        std::fs::create_dir_all(d.path().join(sub)).unwrap();
        for i in 0..30u8 {
            let img = image::RgbImage::from_pixel(16, 8, image::Rgb([i * 8, 100, 200 - i * 5]));
            img.save(d.path().join(sub).join(format!("Image{i:03}.png")))
                .unwrap();
        }
    }
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--matches",
            "SeqSLAM=seq.csv",
            "--dataset",
            "nordland",
            "--reference",
            "summer",
            "--query",
            "winter",
            "--reference-images",
            "ref",
            "--query-images",
            "qry",
            "--out",
            "o",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.path().join("o/strip.png").is_file() && d.path().join("o/strip.svg").is_file());
    let o = run(
        &["tables", "o/metrics.json", "--out", "tables.md"],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let t = std::fs::read_to_string(d.path().join("tables.md")).unwrap();
    assert!(
        t.contains("nordland: summer → winter") && t.contains("(37.8 / 82.4 / 97.8)"),
        "{t}"
    );
    std::fs::write(
        d.path().join("tw.csv"),
        "method,tw,auc\nSPL,1,0.5\nSPL,10,0.9\n",
    )
    .unwrap();
    let o = run(&["plot-tw", "tw.csv", "--out", "f"], d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(
        d.path().join("lat.csv"),
        "method,latency_s,auc\nSPL,5.7,0.9\nSeqSLAM,57,0.8\n",
    )
    .unwrap();
    let o = run(&["plot-latency", "lat.csv", "--out", "f"], d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let files: Vec<PathBuf> = std::fs::read_dir(d.path().join("f"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 4, "{files:?}");
}

#[test]
fn plot_sweep_names_its_x_column_and_refuses_a_wrong_header() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("noise.csv"),
        "method,noise,auc\nSPL,0,1\nSPL,2,0.4\nDD,0,0.9\nDD,2,0.9\n",
    )
    .unwrap();
    let o = run(
        &[
            "plot-sweep",
            "noise.csv",
            "--x-column",
            "noise",
            "--stem",
            "auc_vs_noise",
            "--out",
            "f",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.path().join("f/auc_vs_noise.png").is_file());
    assert!(d.path().join("f/auc_vs_noise.svg").is_file());
    // The header must name the X column asked for.
    let o = run(
        &[
            "plot-sweep",
            "noise.csv",
            "--x-column",
            "speed",
            "--out",
            "g",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("method,speed,auc"), "{}", stderr(&o));
}

#[test]
fn help_explains_inputs_and_ground_truth() {
    let o = bin().args(["evaluate", "--help"]).output().unwrap();
    let h = String::from_utf8_lossy(&o.stdout);
    for s in [
        "LABEL=DIR",
        "scores.npy",
        "matches.csv",
        "--tolerance",
        "--metres",
        "--queries",
        "--force",
        "--font",
    ] {
        assert!(h.contains(s), "--help lacks {s}");
    }
}

/// Issue 19: without --tolerance the default of 10 frames was used silently;
/// now the terminal and the report say so, and an explicit one says nothing.
#[test]
fn the_default_tolerance_is_stated() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    for (extra, out, noted) in [
        (&[][..], "o1", true),
        (&["--tolerance", "2"][..], "o2", false),
    ] {
        let mut args = vec![
            "evaluate",
            "--method",
            "P=perfect",
            "--out",
            out,
            "--no-figures",
        ];
        args.extend(extra);
        let o = run(&args, d.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let report = std::fs::read_to_string(d.path().join(out).join("report.md")).unwrap();
        for (what, text) in [("stderr", stderr(&o)), ("report.md", report)] {
            assert_eq!(
                text.contains("default 10 frames"),
                noted,
                "{extra:?}, {what}: {text}"
            );
        }
    }
}

/// Issue 13: `--method P=a --method P=b` used to keep only `b` and exit 0.
#[test]
fn a_label_given_twice_is_an_error_naming_both_paths() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    std::fs::create_dir_all(d.path().join("other")).unwrap();
    std::fs::copy(
        d.path().join("perfect/scores.npy"),
        d.path().join("other/scores.npy"),
    )
    .unwrap();
    for (second, path) in [
        (["--method", "P=other"], "other"),
        (["--scores", "P=other/scores.npy"], "other/scores.npy"),
    ] {
        let mut args = vec!["evaluate", "--method", "P=perfect"];
        args.extend(second);
        args.extend(["--out", "o", "--no-figures"]);
        let o = run(&args, d.path());
        assert!(!o.status.success(), "{second:?}: must fail");
        let e = stderr(&o);
        assert!(
            e.contains("\"P\" given twice")
                && e.contains("--method P=perfect")
                && e.contains(&format!("{} P={path}", second[0])),
            "{e}"
        );
        assert!(!d.path().join("o").exists(), "nothing written on error");
    }
    // One method's two files under one label stay allowed.
    let o = run(
        &[
            "evaluate",
            "--scores",
            "P=perfect/scores.npy",
            "--matches",
            "P=seq.csv",
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(
        &[
            "evaluate",
            "--matches",
            "P=seq.csv",
            "--matches",
            "P=seq.csv",
            "--out",
            "o2",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(
        stderr(&o).contains("--matches P=seq.csv and --matches P=seq.csv"),
        "{}",
        stderr(&o)
    );
}

/// Issue 13 end to end: `spl-extract --skip-bad` left the query's frame 4
/// out (its sidecar says so), `spl-match pairwise` (its library, the code the
/// binary runs) matched the 9 rows, and `spl-eval` must judge column 4 as
/// frame 5: every best match is its true frame, so recall is 1 at tolerance 0.
/// Rows taken as frames gave 4 of 9.
#[test]
fn skipped_frames_travel_from_the_sidecar_through_spl_match_to_the_evaluation() {
    use spl_baselines::run::{run as spl_match, MatchInputs, MethodSpec, RunConfig};
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let r = Array2::from_shape_fn((10, 8), |(i, j)| {
        if j == i % 8 {
            1.0f32
        } else {
            0.01 * (i + j) as f32
        }
    });
    let r = {
        let mut r = r;
        // Frames 8 and 9 differ from 0 and 1 in a second dimension.
        r[[8, 3]] = 0.7;
        r[[9, 5]] = 0.7;
        r
    };
    let qf = [0usize, 1, 2, 3, 5, 6, 7, 8, 9];
    let q = Array2::from_shape_fn((9, 8), |(k, j)| r[[qf[k], j]] + 0.001);
    spl_core::npy::write_f32(&dir.join("ref.npy"), &r).unwrap();
    spl_core::npy::write_f32(&dir.join("query.npy"), &q).unwrap();
    let sidecar = serde_json::json!({
        "format": "spl-descriptors/1",
        "frames": qf,
        "skipped": [{"image": "Image004.jpg", "reason": "truncated JPEG"}],
    });
    std::fs::write(dir.join("query.json"), sidecar.to_string()).unwrap();
    let cfg = RunConfig {
        method: MethodSpec::Pairwise(spl_baselines::PairwiseParams::new()),
        inputs: MatchInputs::Traversals {
            reference: dir.join("ref.npy"),
            query: dir.join("query.npy"),
        },
        pixel: spl_baselines::PixelParams::new(),
        out: dir.join("pw"),
        force: false,
        command: vec!["spl-match".into(), "pairwise".into()],
        record: None,
        progress: None,
    };
    spl_match(&cfg).unwrap();
    let m = Matches::read_csv(&dir.join("pw/matches.csv")).unwrap();
    assert!(
        (0..9).all(|k| m.best[k].unwrap().reference == qf[k]),
        "{m:?}"
    );

    let base = [
        "evaluate",
        "--method",
        "P=pw",
        "--no-figures",
        "--tolerance",
        "0",
    ];
    let with = |extra: &[&str]| {
        let mut v = base.to_vec();
        v.extend(extra);
        run(&v, dir)
    };
    let o = with(&["--queries", "all", "--out", "o"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("query 1 (frame 4)"), "{}", stderr(&o));
    let rep = Report::read_json(&dir.join("o/metrics.json")).unwrap();
    let ev = &rep.evaluation;
    assert_eq!(ev.methods[0].recall_at_1, 1.0);
    assert_eq!(ev.methods[0].auc, 1.0);
    assert_eq!(ev.queries_with_true_match, 9);
    assert_eq!(
        ev.ground_truth.skipped_frames.as_ref().unwrap().query,
        vec![4]
    );
    let md = std::fs::read_to_string(dir.join("o/report.md")).unwrap();
    assert!(
        md.contains("frames skipped at extraction: reference none, query 1 (frame 4)")
            && md.contains("0..=3, 5..=9"),
        "{md}"
    );

    // Positions files have one row per original frame (10 here, 5 m apart).
    let pos: String = (0..10).map(|i| format!("{},0\n", 5 * i)).collect();
    std::fs::write(dir.join("pos.csv"), pos).unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "P=pw",
            "--no-figures",
            "--ref-positions",
            "pos.csv",
            "--query-positions",
            "pos.csv",
            "--metres",
            "1",
            "--out",
            "op",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let rep = Report::read_json(&dir.join("op/metrics.json")).unwrap();
    assert_eq!(rep.evaluation.methods[0].recall_at_1, 1.0);

    // A query map is keyed by original query frame: frame j ↔ reference j.
    let map: String = (0..10).map(|j| format!("{j},{j}\n")).collect();
    std::fs::write(dir.join("map.csv"), format!("query,reference\n{map}")).unwrap();
    let o = with(&["--query-map", "map.csv", "--out", "om"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rep = Report::read_json(&dir.join("om/metrics.json")).unwrap();
    assert_eq!(rep.evaluation.methods[0].recall_at_1, 1.0);

    // Explicit query sets name original frames; a skipped one is an error.
    let o = with(&["--queries", "5..=9", "--out", "oq"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rep = Report::read_json(&dir.join("oq/metrics.json")).unwrap();
    assert_eq!(rep.evaluation.queries.indices, vec![4, 5, 6, 7, 8]);
    let o = with(&["--queries", "3..=5", "--out", "oq2"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("query frame = 4: has no descriptor row: it was skipped"),
        "{}",
        stderr(&o)
    );

    // A method whose run.json says its rows are frames disagrees: an error naming both.
    std::fs::create_dir(dir.join("plain")).unwrap();
    std::fs::copy(dir.join("pw/scores.npy"), dir.join("plain/scores.npy")).unwrap();
    std::fs::write(dir.join("plain/run.json"), "{\"method\": \"pairwise\"}\n").unwrap();
    let o = with(&["--method", "Q=plain", "--out", "od"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("P and Q were run on different query frames"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join("od").exists());
}

/// Issue 19: ground truth with several references per query, as a VPR-Bench
/// `.npy` (pickled object array) or a `query,reference` CSV with repeated
/// queries; exactly the listed references count unless --tolerance widens them.
#[test]
fn ground_truth_files_with_several_references_per_query() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    // VPR-Bench fixture: queries 0..12 match references q−1..=q+1 (the rest none).
    let npy = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vpr_bench/lists.npy");
    let gt_arg = npy.display().to_string();
    let o = run(
        &[
            "evaluate",
            "--method",
            "P=perfect",
            "--ground-truth",
            &gt_arg,
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("tolerance 0: exactly the references"),
        "{}",
        stderr(&o)
    );
    let rep = Report::read_json(&d.path().join("o/metrics.json")).unwrap();
    let ev = &rep.evaluation;
    assert_eq!(ev.queries_with_true_match, 12);
    assert!(
        ev.ground_truth.detail.contains("12 of 30 queries"),
        "{}",
        ev.ground_truth.detail
    );
    assert_eq!(ev.methods[0].recall_at_1, 1.0);
    assert!(rep
        .provenance
        .inputs
        .iter()
        .any(|i| i.role == "ground-truth"));
    // Issue 19: an unnamed experiment is said so, not `dataset ?, ? → ?`.
    let md = std::fs::read_to_string(d.path().join("o/report.md")).unwrap();
    assert!(
        md.contains("- **Experiment:** not named (--dataset"),
        "{md}"
    );

    // The CSV form: query 5's true places are 9 and 11, so the perfect method
    // (which names 5) is wrong there unless a tolerance reaches 5 from 9.
    let csv: String = (0..30)
        .flat_map(|q| match q {
            5 => vec!["5,9".to_string(), "5,11".to_string()],
            q => vec![format!("{q},{q}")],
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.path().join("gt.csv"), format!("query,reference\n{csv}\n")).unwrap();
    for (tol, r1) in [(None, 29.0 / 30.0), (Some("4"), 1.0)] {
        let out = format!("c{}", tol.unwrap_or("0"));
        let mut args = vec![
            "evaluate",
            "--method",
            "P=perfect",
            "--ground-truth",
            "gt.csv",
        ];
        if let Some(t) = tol {
            args.extend(["--tolerance", t]);
        }
        args.extend(["--out", &out, "--no-figures"]);
        let o = run(&args, d.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let rep = Report::read_json(&d.path().join(&out).join("metrics.json")).unwrap();
        let r = rep.evaluation.methods[0].recall_at_1;
        assert!((r - r1).abs() < 1e-12, "tolerance {tol:?}: recall@1 {r}");
    }

    // A reference past the traversal (1-based indices, say) is an error naming it.
    std::fs::write(d.path().join("bad.csv"), "0,30\n").unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "P=perfect",
            "--ground-truth",
            "bad.csv",
            "--out",
            "b",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("bad.csv: reference 30 is listed"),
        "{}",
        stderr(&o)
    );
}

/// Issue 29 (a second battery): a ground truth that lists no correct
/// reference at all — a header-only CSV, an empty VPR-Bench table — is an
/// error naming the file, not "no query has a true match".
#[test]
fn a_ground_truth_listing_nothing_is_an_error_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    std::fs::write(d.path().join("header-only.csv"), "query,reference\n").unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "P=perfect",
            "--ground-truth",
            "header-only.csv",
            "--out",
            "o",
            "--no-figures",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o)
            .contains("--ground-truth header-only.csv: lists no correct reference for any query"),
        "{}",
        stderr(&o)
    );
    assert!(!d.path().join("o").exists());
}

/// Issue 29 (a second battery): a positions file one row short was blamed
/// on a method ("query 29 is matched to reference 29, but there are only 29
/// reference places"); the file is named instead.
#[test]
fn a_positions_file_too_short_for_the_methods_is_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let pos = |n: usize| -> String { (0..n).map(|i| format!("{},0\n", i as f64 * 5.0)).collect() };
    std::fs::write(d.path().join("pos.csv"), pos(30)).unwrap();
    std::fs::write(d.path().join("short.csv"), pos(29)).unwrap();
    for (reference, query, flag) in [
        (
            "short.csv",
            "pos.csv",
            "--ref-positions short.csv: 29 rows, but the methods' reference has 30 frames",
        ),
        (
            "pos.csv",
            "short.csv",
            "--query-positions short.csv: 29 rows, but the methods' query has 30 frames",
        ),
    ] {
        let o = run(
            &[
                "evaluate",
                "--method",
                "SPL=perfect",
                "--ref-positions",
                reference,
                "--query-positions",
                query,
                "--metres",
                "20",
                "--out",
                "o",
                "--no-figures",
            ],
            d.path(),
        );
        assert!(!o.status.success());
        assert!(stderr(&o).contains(flag), "{}", stderr(&o));
    }
}

/// `--jumps` (a perturbation.json's list): per method, the frames to the
/// first 3 consecutive correct matches after the start and after each jump,
/// in metrics.json and report.md; a jump past the query is refused by name.
#[test]
fn jumps_give_the_frames_each_method_needs_to_relocalise() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    std::fs::write(
        d.path().join("perturbation.json"),
        "{\"tool\": \"spl-perturb\", \"jumps\": [18, 25]}\n",
    )
    .unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--matches",
            "SeqSLAM=seq.csv",
            "--tolerance",
            "0",
            "--jumps",
            "perturbation.json",
            "--relocalised-after",
            "3",
            "--no-figures",
            "--out",
            "eval",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r = Report::read_json(&d.path().join("eval/metrics.json")).unwrap();
    let frames = |label: &str| {
        let m = r
            .evaluation
            .methods
            .iter()
            .find(|m| m.label == label)
            .unwrap();
        m.relocalisation.as_ref().unwrap().frames.clone()
    };
    assert_eq!(frames("SPL"), vec![Some(0), Some(0), Some(0)]);
    // SeqSLAM matches nothing before query 4 and query 20 wrongly: its
    // run of 3 after the jump at 18 starts at 21.
    assert_eq!(frames("SeqSLAM"), vec![Some(4), Some(3), Some(0)]);
    let md = std::fs::read_to_string(d.path().join("eval/report.md")).unwrap();
    assert!(
        md.contains("## Relocalisation") && md.contains("| SeqSLAM | 3.0 | 4 | 0 | 4 3 0 |"),
        "{md}"
    );
    std::fs::write(d.path().join("far.json"), "[40]").unwrap();
    let o = run(
        &[
            "evaluate",
            "--method",
            "SPL=perfect",
            "--tolerance",
            "0",
            "--jumps",
            "far.json",
            "--no-figures",
            "--out",
            "far",
        ],
        d.path(),
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("far.json") && stderr(&o).contains("40"),
        "{}",
        stderr(&o)
    );
}
