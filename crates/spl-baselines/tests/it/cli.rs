//! Runs the real `spl-match` binary on small fixtures in temporary folders,
//! so that the driver and the library cannot drift apart.

use super::{mix, spl_match, stderr};
use ndarray::Array2;
use spl_core::{Matches, ScoreMatrix};
use std::path::Path;

/// Two aligned traversals of 40 frames × 16 dims with a distinctive pattern per frame.
fn fixture(dir: &Path) -> (String, String) {
    let r = Array2::from_shape_fn((40, 16), |(i, j)| (mix((i * 16 + j) as u64) >> 56) as f32);
    let q = r.mapv(|v| (v * 0.9 + 7.0).round());
    let (rp, qp) = (dir.join("ref.npy"), dir.join("query.npy"));
    spl_core::npy::write_f32(&rp, &r).unwrap();
    spl_core::npy::write_f32(&qp, &q).unwrap();
    (rp.display().to_string(), qp.display().to_string())
}

#[test]
fn every_method_writes_scores_matches_and_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    for method in ["pairwise", "seqslam", "delta", "hmm", "able", "opr"] {
        let out = dir.path().join(method);
        let o = spl_match(&[
            method,
            "--reference",
            &r,
            "--query",
            &q,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let s = ScoreMatrix::read_npy(&out.join("scores.npy")).unwrap();
        assert_eq!((s.n_reference(), s.n_query()), (40, 40), "{method}");
        let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
        assert_eq!(m.len(), 40);
        let hits = (0..40)
            .filter(|&j| m.best[j].is_some_and(|b| b.reference.abs_diff(j) <= 1))
            .count();
        assert!(hits >= 25, "{method}: only {hits} of 40 matched");
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        assert_eq!(run["inputs"]["reference"]["kind"], "descriptors");
        assert_eq!(
            run["inputs"]["reference"]["sha256"].as_str().unwrap().len(),
            64
        );
        assert!(run["params"].is_object() && run["timings_s"]["match"].is_number());
    }
    // Sequence methods leave border queries unscored; the score file agrees with the CSV.
    let m = Matches::read_csv(&dir.path().join("seqslam/matches.csv")).unwrap();
    assert!(m.best[0].is_none() && m.best[39].is_none() && m.best[20].is_some());
    let s = ScoreMatrix::read_npy(&dir.path().join("seqslam/scores.npy")).unwrap();
    assert!(s.scores.column(0).iter().all(|v| v.is_nan()));
    let col = s.scores.column(20);
    let argmax = (0..40).max_by(|&a, &b| col[a].total_cmp(&col[b])).unwrap();
    assert_eq!(argmax, m.best[20].unwrap().reference);
}

/// Issue 19: SeqSLAM's and HMM's default difference (sad, for pixels) on
/// descriptors is said, once; an explicit --difference says nothing.
#[test]
fn the_pixel_difference_on_descriptors_is_noted() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    for (method, extra, noted) in [
        ("seqslam", None, true),
        ("hmm", None, true),
        ("seqslam", Some("sad"), false),
    ] {
        let out = dir.path().join(format!("{method}-{noted}"));
        let mut args = vec![method, "--reference", &r, "--query", &q, "--quiet"];
        if let Some(d) = extra {
            args.extend(["--difference", d]);
        }
        args.extend(["--out", out.to_str().unwrap()]);
        let o = spl_match(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(
            stderr(&o).contains("--difference cosine usually suits CNN descriptors"),
            noted,
            "{method} {extra:?}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn refuses_to_overwrite_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let out = dir.path().join("o").display().to_string();
    let args = [
        "pairwise",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        &out,
        "--quiet",
    ];
    assert!(spl_match(&args).status.success());
    let before = std::fs::read(dir.path().join("o/run.json")).unwrap();
    let o = spl_match(&args);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("output exists; pass --force"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read(dir.path().join("o/run.json")).unwrap(),
        before
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(spl_match(&forced).status.success());
}

#[test]
fn invalid_parameters_fail_before_any_work_naming_the_value() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let out = dir.path().join("bad");
    let o = spl_match(&[
        "seqslam",
        "--ds",
        "9",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).starts_with("error: ") && stderr(&o).contains("ds = 9"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists(), "nothing is written for invalid parameters");
    let o = spl_match(&[
        "seqslam",
        "--vmin",
        "1.3",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr(&o).contains("vmin = 1.3") && stderr(&o).contains("vmax = 1.2"),
        "{}",
        stderr(&o)
    );
    let o = spl_match(&[
        "delta",
        "--l",
        "64",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr(&o).contains("l = 64") && stderr(&o).contains("40 frames"),
        "{}",
        stderr(&o)
    );
    let missing = dir.path().join("missing.npy");
    let o = spl_match(&[
        "pairwise",
        "--reference",
        missing.to_str().unwrap(),
        "--query",
        &q,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("missing.npy"),
        "{}",
        stderr(&o)
    );
}

/// Runs `spl-match` with `args` (the method and its options) on two
/// descriptor files, quietly, into `out`.
fn match_into(args: &[&str], reference: &str, query: &str, out: &Path) -> std::process::Output {
    let mut a = args.to_vec();
    a.extend([
        "--reference",
        reference,
        "--query",
        query,
        "--quiet",
        "--out",
    ]);
    a.push(out.to_str().unwrap());
    spl_match(&a)
}

/// Issue 29: every method that compares descriptors by cosine refuses
/// all-zero (and subnormal) rows, naming the file, the row and how many;
/// the differences that are not cosine take them as frames.
#[test]
fn zero_descriptor_rows_are_refused_by_every_cosine_method_naming_file_row_and_count() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let mut zr = spl_core::npy::read_f32_2d(Path::new(&r)).unwrap();
    zr.row_mut(3).fill(0.0);
    zr.row_mut(17).fill(1e-40);
    let zr_path = dir.path().join("zero-rows.npy");
    spl_core::npy::write_f32(&zr_path, &zr).unwrap();
    let zr_path = zr_path.display().to_string();
    let cosine: [&[&str]; 9] = [
        &["pairwise"],
        &["seqslam", "--difference", "cosine"],
        &["hmm", "--difference", "cosine"],
        &["able", "--distance", "cosine"],
        &["opr"],
        &["ism"],
        &["vpr"],
        &["mcn"],
        &["fusion"],
    ];
    for method in cosine {
        for (reference, query, side) in [(&zr_path, &q, "reference"), (&r, &zr_path, "query")] {
            let out = dir.path().join(format!("{}-{side}", method.join("-")));
            let o = match_into(method, reference, query, &out);
            let err = stderr(&o);
            assert!(!o.status.success(), "{method:?} {side}: {err}");
            assert!(
                err.contains(&format!(
                    "{side} descriptors {zr_path} (--{side}): 2 of 40 row(s) have zero L2 norm"
                )) && err.contains("first row 3 (rows 3, 17)")
                    && err.contains("cosine similarity is undefined"),
                "{method:?} {side}: {err}"
            );
            assert!(!out.exists(), "{method:?}: nothing is written");
        }
    }
    let others: [&[&str]; 4] = [
        &["pairwise", "--metric", "l2"],
        &["seqslam", "--difference", "sad"],
        &["hmm", "--difference", "l2"],
        &["able"],
    ];
    for method in others {
        let o = match_into(method, &zr_path, &q, &dir.path().join(method.join("-")));
        assert!(o.status.success(), "{method:?}: {}", stderr(&o));
    }
    // Delta Descriptors compare changes: a zero frame is a frame, but a still
    // stretch of zero frames gives zero deltas, which are refused.
    let delta = ["delta", "--l", "4"];
    let o = match_into(&delta, &zr_path, &q, &dir.path().join("delta-zero-frame"));
    assert!(o.status.success(), "{}", stderr(&o));
    let mut still = zr.clone();
    for t in 20..30 {
        still.row_mut(t).fill(0.0);
    }
    let still_path = dir.path().join("still.npy");
    spl_core::npy::write_f32(&still_path, &still).unwrap();
    let still = still_path.to_str().unwrap();
    let o = match_into(&delta, &r, still, &dir.path().join("delta-still"));
    assert!(
        !o.status.success()
            && stderr(&o).contains(&format!(
                "query delta descriptors {} (--query): 7 of 40 row(s) have zero L2 norm",
                still_path.display()
            )),
        "{}",
        stderr(&o)
    );
}

/// Issue 29: parameters that make a method meaningless, or its memory or
/// time unbounded, fail before any work, naming the option as typed.
#[test]
fn meaningless_or_unbounded_parameters_fail_before_any_work_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let max = usize::MAX.to_string();
    let max_step = format!("--max-step = {max}");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["mcn", "--sparsity", "1"],
            vec!["--sparsity = 1:", "every code is the same"],
        ),
        (
            vec!["mcn", "--projection-dim", "2", "--sparsity", "0.8"],
            vec!["--sparsity = 0.8", "every one of the 2 bits"],
        ),
        (
            vec!["mcn", "--columns-per-pattern", "200"],
            vec!["--columns-per-pattern = 200", "--max-active-columns = 100"],
        ),
        (
            vec!["mcn", "--cells-per-column", "1000000000"],
            vec!["--cells-per-column = 1000000000", "32-bit cell indices"],
        ),
        // Fits for one frame, not for the 40 of the traversals.
        (
            vec!["mcn", "--cells-per-column", "2000000"],
            vec![
                "--cells-per-column = 2000000",
                "on 40 reference and 40 query frame(s)",
                "more than the 8 GiB",
            ],
        ),
        (
            vec!["seqslam", "--vmax", "1e12"],
            vec![
                "--vmax = 1000000000000",
                "--ds = 10, --vmin = 0.8",
                "1048576",
            ],
        ),
        (
            vec!["seqslam", "--ds", "2000000", "--vmin", "1", "--vmax", "1"],
            vec!["--ds = 2000000", "trajectory offsets"],
        ),
        (
            vec!["seqslam", "--vmin", "5", "--vmax", "5"],
            vec!["--vmin = 5", "spans 51 reference frames", "(40 frames)"],
        ),
        (
            vec!["seqslam", "--r-window", "80"],
            vec!["--r-window = 80", "every confidence would be 1"],
        ),
        (
            vec!["hmm", "--max-step", &max],
            vec![&max_step, "at most 1048576"],
        ),
        (
            vec!["hmm", "--min-step", "40", "--max-step", "41"],
            vec!["--min-step = 40", "(40 places)"],
        ),
    ];
    for (args, needles) in &cases {
        let out = dir.path().join("bad");
        let t = std::time::Instant::now();
        let o = match_into(args, &r, &q, &out);
        let err = stderr(&o);
        assert!(
            !o.status.success() && err.starts_with("error: "),
            "{args:?}: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} not in {err}");
        }
        assert!(!out.exists(), "{args:?}: nothing is written");
        assert!(
            t.elapsed().as_secs() < 20,
            "{args:?}: refused before the work"
        );
    }
    // A fan-out beyond the reference overflowed r + K and panicked: it means
    // "any place" and runs.
    for method in ["opr", "vpr"] {
        let o = match_into(
            &[method, "--fan-out", &max],
            &r,
            &q,
            &dir.path().join(method),
        );
        assert!(o.status.success(), "{method}: {}", stderr(&o));
    }
}

/// Issue 29: a query that no reference frame resembles (cosine ≤ 0 with all:
/// node cost f64::MAX) was listed by VPR (and OPR) as matched with
/// confidence −inf; it is not scored now, and its scores column is NaN.
#[test]
fn a_query_with_no_finite_score_is_not_scored() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let mut neg = spl_core::npy::read_f32_2d(Path::new(&q)).unwrap();
    neg.row_mut(12).mapv_inplace(|v| -v);
    let neg_path = dir.path().join("negated.npy");
    spl_core::npy::write_f32(&neg_path, &neg).unwrap();
    for method in ["vpr", "opr"] {
        let out = dir.path().join(method);
        let o = match_into(&[method], &r, neg_path.to_str().unwrap(), &out);
        assert!(o.status.success(), "{method}: {}", stderr(&o));
        let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
        assert!(m.best[12].is_none(), "{method}: {:?}", m.best[12]);
        assert!(
            m.best.iter().flatten().all(|b| b.score.is_finite()),
            "{method}"
        );
        let s = ScoreMatrix::read_npy(&out.join("scores.npy")).unwrap();
        assert!(s.scores.column(12).iter().all(|v| v.is_nan()), "{method}");
        let csv = std::fs::read_to_string(out.join("matches.csv")).unwrap();
        assert!(!csv.contains("inf"), "{method}: {csv}");
    }
}

#[test]
fn image_folders_and_precomputed_matrices() {
    let dir = tempfile::tempdir().unwrap();
    for (season, gain) in [("summer", 1.0f32), ("winter", 0.7)] {
        let d = dir.path().join(season);
        std::fs::create_dir(&d).unwrap();
        for t in 0..30u32 {
            let img = image::GrayImage::from_fn(32, 16, |x, y| {
                let v = mix(((x + 2 * t) * 64 + y) as u64) >> 56;
                image::Luma([(v as f32 * gain) as u8])
            });
            // Natural order must put img-2 before img-10.
            img.save(d.join(format!("img-{t}.png"))).unwrap();
        }
    }
    let out = dir.path().join("px");
    let s = dir.path().join("summer").display().to_string();
    let w = dir.path().join("winter").display().to_string();
    let o = spl_match(&[
        "seqslam",
        "--reference",
        &s,
        "--query",
        &w,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["inputs"]["query"]["kind"], "images");
    assert_eq!(run["inputs"]["query"]["last"], "img-29.png");
    assert_eq!(run["pixel_front_end"]["patch"], 8);
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    assert_eq!(m.best[15].unwrap().reference, 15);

    // The same SeqSLAM on a precomputed difference matrix.
    let d = Array2::from_shape_fn((30, 30), |(i, j)| {
        if i == j {
            0.0
        } else {
            1.0 + ((i * 7 + j * 3) % 5) as f32
        }
    });
    let dp = dir.path().join("d.npy");
    spl_core::npy::write_f32(&dp, &d).unwrap();
    let out = dir.path().join("mx");
    let o = spl_match(&[
        "seqslam",
        "--matrix",
        dp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    assert_eq!(m.best[12].unwrap().reference, 12);
    // Pairwise on a similarity matrix is the identity; Delta cannot run on one.
    let out = dir.path().join("pw");
    let o = spl_match(&[
        "pairwise",
        "--matrix",
        dp.to_str().unwrap(),
        "--matrix-kind",
        "similarity",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        ScoreMatrix::read_npy(&out.join("scores.npy"))
            .unwrap()
            .scores,
        d
    );
    let o = spl_match(&[
        "delta",
        "--matrix",
        dp.to_str().unwrap(),
        "--out",
        dir.path().join("dx").to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("cannot run on a precomputed matrix"),
        "{}",
        stderr(&o)
    );
}

/// Issue 13 (`spl-extract --skip-bad`): the query's frame 4 was unreadable, so
/// its 9 descriptor rows are frames 0, 1, 2, 3, 5, …, 9. `run.json` must carry
/// each row's frame to `spl-eval`, or ground truth shifts from frame 4 on.
#[test]
fn run_json_records_the_frames_of_skipped_rows() {
    let dir = tempfile::tempdir().unwrap();
    let r = Array2::from_shape_fn((10, 16), |(i, j)| (mix((i * 16 + j) as u64) >> 56) as f32);
    let qf = [0usize, 1, 2, 3, 5, 6, 7, 8, 9];
    let q = Array2::from_shape_fn((9, 16), |(k, j)| r[[qf[k], j]] * 0.9 + 7.0);
    let (rp, qp) = (dir.path().join("ref.npy"), dir.path().join("query.npy"));
    spl_core::npy::write_f32(&rp, &r).unwrap();
    spl_core::npy::write_f32(&qp, &q).unwrap();
    let sidecar = serde_json::json!({
        "format": "spl-descriptors/1",
        "frames": qf,
        "skipped": [{"image": "Image004.jpg", "reason": "truncated JPEG"}],
    });
    std::fs::write(dir.path().join("query.json"), sidecar.to_string()).unwrap();
    let out = dir.path().join("pw");
    let o = spl_match(&[
        "pairwise",
        "--reference",
        rp.to_str().unwrap(),
        "--query",
        qp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o)
            .contains("query: 9 rows stand for frames 0..=9 (spl-extract --skip-bad left 1 out)"),
        "{}",
        stderr(&o)
    );
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(
        run["frames"],
        serde_json::json!({"reference": null, "query": qf})
    );
    let frames = spl_core::RunFrames::from_run_json(&run).unwrap();
    assert_eq!(frames.query_frame(4), 5);
    assert_eq!(run["inputs"]["query"]["frames_skipped_before_last_row"], 1);
    assert_eq!(
        run["inputs"]["query"]["sidecar"]["sha256"]
            .as_str()
            .unwrap()
            .len(),
        64
    );
    // Matching stays over rows: column 4 (frame 5) matches reference row 5.
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    assert_eq!(m.len(), 9);
    assert_eq!(m.best[4].unwrap().reference, 5);

    // A sidecar that lists skipped images but no frames (an older spl-extract)
    // cannot be paired with frames: an error, not a silent shift.
    let old = serde_json::json!({
        "format": "spl-descriptors/1",
        "skipped": [{"image": "Image004.jpg", "reason": "truncated JPEG"}],
    });
    std::fs::write(dir.path().join("query.json"), old.to_string()).unwrap();
    let o = spl_match(&[
        "pairwise",
        "--reference",
        rp.to_str().unwrap(),
        "--query",
        qp.to_str().unwrap(),
        "--out",
        dir.path().join("old").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("query.json frames") && stderr(&o).contains("extract again"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("old/run.json").exists());
}

#[test]
fn run_json_carries_the_run_record() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = fixture(dir.path());
    let out = dir.path().join("rec");
    let o = spl_match(&[
        "seqslam",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        out.to_str().unwrap(),
        "--ds",
        "6",
        "--threads",
        "1",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let rec = spl_core::record::RunRecord::from_output(&run).expect("a readable record");
    assert_eq!(rec.tool, "spl-match");
    assert_eq!(rec.version, env!("CARGO_PKG_VERSION"));
    assert_eq!(rec.git_commit, spl_core::record::git_commit());
    assert!(!rec.git_commit.is_empty() && rec.rustc.starts_with("rustc"));
    assert_eq!((rec.tch, rec.libtorch, rec.device), (None, None, None));
    assert_eq!(
        rec.command[1..3],
        ["seqslam".to_string(), "--reference".into()]
    );
    let s = &rec.settings;
    assert_eq!(s["subcommand"], "seqslam");
    assert_eq!(s["options"]["ds"], "6");
    // Defaults are there too, and what was resolved at run time.
    assert_eq!(s["options"]["vmax"], "1.2");
    assert_eq!(s["options"]["force"], false);
    assert_eq!(s["resolved"]["threads"], 1);
    assert_eq!(s["resolved"]["method"], "seqslam");
    assert_eq!(s["resolved"]["params"], run["params"]);
    // The fields the run record joined are unchanged.
    assert_eq!(run["threads"], 1);
    assert_eq!(run["command"][1], "seqslam");
}

/// A route of `n` frames × 16 dims whose neighbouring frames look alike
/// (each dimension a slow wave), which is what the fusion filter calibrates
/// its vision on, and a query that is the route with noise: their paths.
fn long_fixture(dir: &Path, n: usize) -> (String, String) {
    let wave = |t: usize, k: usize| {
        let w = 0.2 + 0.5 * (mix(k as u64) >> 11) as f64 / (1u64 << 53) as f64;
        (w * t as f64 + k as f64).sin() as f32
    };
    let reference = Array2::from_shape_fn((n, 16), |(t, k)| wave(t, k));
    let query = Array2::from_shape_fn((n, 16), |(t, k)| {
        wave(t, k) + 0.3 * ((mix((t * 16 + k + 999) as u64) >> 56) as f32 / 255.0 - 0.5)
    });
    let (r, q) = (dir.join("ref.npy"), dir.join("query.npy"));
    spl_core::npy::write_f32(&r, &reference).unwrap();
    spl_core::npy::write_f32(&q, &query).unwrap();
    (r.display().to_string(), q.display().to_string())
}

/// The fusion filter through the binary: descriptors only, with positions
/// (a query whose positions are offset by 5 places: the filter still finds
/// the places, from the descriptors and the positions' changes), and its
/// input errors, each naming the file or value.
#[test]
fn fusion_reads_positions_and_names_bad_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = long_fixture(dir.path(), 40);
    let line = |offset: f64| -> String {
        (0..40)
            .map(|t| format!("{},0\n", t as f64 + offset))
            .collect()
    };
    let rp = dir.path().join("ref.csv");
    let qp = dir.path().join("query.csv");
    std::fs::write(&rp, line(0.0)).unwrap();
    std::fs::write(&qp, line(5.0)).unwrap();
    let (rp, qp) = (rp.to_str().unwrap(), qp.to_str().unwrap());
    let hits = |out: &Path| {
        let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
        (10..40)
            .filter(|&j| m.best[j].is_some_and(|b| b.reference.abs_diff(j) <= 1))
            .count()
    };
    let run_json = |out: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap()
    };
    let vision = dir.path().join("vision");
    let o = spl_match(&[
        "fusion",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        vision.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        hits(&vision) >= 25,
        "descriptors only: {} of 30",
        hits(&vision)
    );
    assert_eq!(run_json(&vision)["method"], "fusion-descriptors-only");
    let s = ScoreMatrix::read_npy(&vision.join("scores.npy")).unwrap();
    let total: f32 = s.scores.column(20).sum();
    assert!(
        (total - 1.0).abs() < 1e-4,
        "a posterior column sums to {total}"
    );

    let fused = dir.path().join("fused");
    let o = spl_match(&[
        "fusion",
        "--reference",
        &r,
        "--query",
        &q,
        "--reference-positions",
        rp,
        "--query-positions",
        qp,
        "--out",
        fused.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(hits(&fused) >= 25, "fused: {} of 30", hits(&fused));
    assert_eq!(run_json(&fused)["method"], "fusion");
    assert_eq!(run_json(&fused)["params"]["positions"], true);
    let alone = dir.path().join("alone");
    let o = spl_match(&[
        "fusion",
        "--no-vision",
        "--reference",
        &r,
        "--query",
        &q,
        "--reference-positions",
        rp,
        "--query-positions",
        qp,
        "--out",
        alone.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        hits(&alone) <= 3,
        "positions alone follow the offset: {} of 30",
        hits(&alone)
    );

    // A positions file with a row too few, named; nothing written.
    let short = dir.path().join("short.csv");
    std::fs::write(&short, &line(0.0)[..line(0.0).rfind("39,0").unwrap()]).unwrap();
    let bad = dir.path().join("bad");
    let o = spl_match(&[
        "fusion",
        "--reference",
        &r,
        "--query",
        &q,
        "--reference-positions",
        short.to_str().unwrap(),
        "--query-positions",
        qp,
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("short.csv") && stderr(&o).contains("39 rows"),
        "{}",
        stderr(&o)
    );
    assert!(!bad.join("scores.npy").exists());
    let o = spl_match(&[
        "fusion",
        "--speeds",
        "1,2",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(
        stderr(&o).contains("--speed-prior") && stderr(&o).contains("2 speeds"),
        "{}",
        stderr(&o)
    );
    let o = spl_match(&[
        "fusion",
        "--no-vision",
        "--reference",
        &r,
        "--query",
        &q,
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--query-positions"),
        "{}",
        stderr(&o)
    );
    // Frames that do not resemble their neighbours: the calibration fails,
    // the fallback is used and said, on the terminal and in run.json.
    std::fs::create_dir_all(dir.path().join("hashed")).unwrap();
    let (hashed, _) = fixture(&dir.path().join("hashed"));
    let fallback = dir.path().join("fallback");
    let o = spl_match(&[
        "fusion",
        "--reference",
        &hashed,
        "--query",
        &hashed,
        "--out",
        fallback.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        o.status.success() && stderr(&o).contains("warning") && stderr(&o).contains("--vision-snr"),
        "{}",
        stderr(&o)
    );
    let cal = &run_json(&fallback)["vision_calibration"];
    assert_eq!(cal["used"], 2.0, "{cal}");
    assert!(
        cal["calibrated_on_reference"].as_f64().unwrap() < 0.5,
        "{cal}"
    );
    let o = spl_match(&[
        "fusion",
        "--vision-snr",
        "3",
        "--reference",
        &hashed,
        "--query",
        &hashed,
        "--out",
        bad.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A straight route of `n` frames one unit apart along x, its `x,y` CSV
/// with every position moved by `(dx, dy)`.
fn straight_csv(n: usize, dx: f64, dy: f64) -> String {
    (0..n)
        .map(|t| format!("{},{}\n", t as f64 + dx, dy))
        .collect()
}

/// `spl-match fusion` on the reference and query paths, into `out`, with
/// `extra` arguments.
fn fusion(r: &str, q: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["fusion", "--reference", r, "--query", q, "--quiet"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    spl_match(&args)
}

/// The two positions options naming `rp` and `qp`.
fn positions<'a>(rp: &'a Path, qp: &'a Path) -> [&'a str; 4] {
    [
        "--reference-positions",
        rp.to_str().unwrap(),
        "--query-positions",
        qp.to_str().unwrap(),
    ]
}

/// Issue 29, through the binary: positions only on a straight, evenly
/// spaced route whose query positions carry a constant bias of 0.15 steps.
/// Before, the odometry models took the bank and 186 of 200 queries went to
/// the last place, exit 0; now the filter keeps to the route.
#[test]
fn fusion_positions_only_keeps_to_a_straight_route_under_a_small_bias() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = long_fixture(dir.path(), 200);
    let (rp, qp) = (dir.path().join("ref.csv"), dir.path().join("query.csv"));
    std::fs::write(&rp, straight_csv(200, 0.0, 0.0)).unwrap();
    std::fs::write(&qp, straight_csv(200, 0.15, 0.0)).unwrap();
    let out = dir.path().join("alone");
    let o = fusion(
        &r,
        &q,
        &out,
        &[&positions(&rp, &qp)[..], &["--no-vision"]].concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    let hits = (0..200)
        .filter(|&j| m.best[j].is_some_and(|b| b.reference.abs_diff(j) <= 2))
        .count();
    assert!(hits >= 190, "{hits} of 200 within ±2 frames");
}

/// Issue 29: reference positions all at one point said nothing and every
/// query was "matched" to place 0. Positions only now fails naming them and
/// writes nothing; with the descriptors the positions are dropped, with a
/// warning on the terminal and in run.json, and the matches are those of
/// descriptors only.
#[test]
fn fusion_refuses_or_warns_about_reference_positions_at_one_point() {
    let dir = tempfile::tempdir().unwrap();
    let (r, q) = long_fixture(dir.path(), 40);
    let (rp, qp) = (dir.path().join("ref.csv"), dir.path().join("query.csv"));
    std::fs::write(&rp, "3,4\n".repeat(40)).unwrap();
    std::fs::write(&qp, straight_csv(40, 0.0, 0.0)).unwrap();
    let run = |out: &Path, extra: &[&str]| fusion(&r, &q, out, extra);
    let positions = positions(&rp, &qp);
    let alone = dir.path().join("alone");
    let o = run(&alone, &[&positions[..], &["--no-vision"]].concat());
    assert!(
        !o.status.success()
            && stderr(&o).contains("reference positions")
            && stderr(&o).contains("no information about place"),
        "{}",
        stderr(&o)
    );
    assert!(!alone.join("matches.csv").exists());
    let fused = dir.path().join("fused");
    let o = run(&fused, &positions);
    assert!(
        o.status.success() && stderr(&o).contains("warning: fusion: the reference positions"),
        "{}",
        stderr(&o)
    );
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fused.join("run.json")).unwrap()).unwrap();
    let warnings = record["warnings"].as_array().unwrap();
    assert!(
        warnings.len() == 1 && warnings[0].as_str().unwrap().contains("descriptors alone"),
        "{record}"
    );
    let vision = dir.path().join("vision");
    assert!(run(&vision, &[]).status.success());
    assert_eq!(
        Matches::read_csv(&fused.join("matches.csv")).unwrap(),
        Matches::read_csv(&vision.join("matches.csv")).unwrap()
    );
}
