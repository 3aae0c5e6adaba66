//! MCN against the reference fixture (`scripts/reference/mcn_fixture.py`, see
//! `tests/fixtures/mcn/README.md`) and through the `spl-match` binary.

use ndarray::Array2;
use spl_baselines::mcn::{slsbh, Codes};
use spl_baselines::{McnParams, McnTies};
use spl_core::{Matcher, Matches, ScoreMatrix};
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mcn")
}

fn npy(name: &str) -> Array2<f32> {
    spl_core::npy::read_f32_2d(&fixture_dir().join(name)).unwrap()
}

fn meta() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixture_dir().join("mcn.json")).unwrap()).unwrap()
}

/// The fixture's parameters (the port's names) as `McnParams`.
fn params(m: &serde_json::Value) -> McnParams {
    let p = &m["params"];
    let f = |k: &str| p[k].as_f64().unwrap();
    let u = |k: &str| p[k].as_u64().unwrap() as usize;
    McnParams::new()
        .sparsity(m["sparsity"].as_f64().unwrap())
        .prob_additional_connection(f("probAddCon"))
        .cells_per_column(u("nCellPerCol"))
        .connections_per_column(u("nConPerCol"))
        .min_column_activity(f("minColActivity"))
        .columns_per_pattern(u("nColPerPattern"))
        .max_active_columns(u("kActiveCol"))
        .ties(McnTies::Truncate)
        .seed(m["seed"].as_u64().unwrap())
}

fn winners(v: &serde_json::Value) -> Vec<Vec<u32>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|w| {
            w.as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_u64().unwrap() as u32)
                .collect()
        })
        .collect()
}

#[test]
fn slsbh_codes_equal_the_reference_bit_for_bit() {
    let (m, p) = (meta(), npy("projection.npy"));
    let s = m["sparsity"].as_f64().unwrap();
    for (x, c) in [
        ("reference.npy", "reference_codes.npy"),
        ("query.npy", "query_codes.npy"),
    ] {
        let ours = slsbh(npy(x).view(), p.view(), s).unwrap().to_dense();
        let theirs = npy(c).mapv(|v| v as u8);
        assert_eq!(ours, theirs, "{x}");
    }
}

#[test]
fn network_and_similarity_equal_the_reference() {
    let m = meta();
    let mcn = params(&m)
        .check()
        .unwrap()
        .with_projection(npy("projection.npy"))
        .unwrap();
    let r = mcn.codes(npy("reference.npy").view()).unwrap();
    let q = mcn.codes(npy("query.npy").view()).unwrap();
    assert_eq!(
        r,
        Codes::from_dense(npy("reference_codes.npy").mapv(|v| v as u8).view())
    );
    let run = mcn.run_codes(&r, &q).unwrap();
    assert_eq!(run.columns as u64, m["columns"].as_u64().unwrap());
    // Same winner cells in the same order, frame by frame.
    assert_eq!(run.reference_winners, winners(&m["reference_winners"]));
    assert_eq!(run.query_winners, winners(&m["query_winners"]));
    // The port's float64 Jaccard, rounded to float32 here.
    let expected = spl_core::npy::read_f64(&fixture_dir().join("similarity.npy")).unwrap();
    let expected = expected.into_dimensionality::<ndarray::Ix2>().unwrap();
    assert_eq!(run.similarity.dim(), expected.dim());
    for ((i, j), &e) in expected.indexed_iter() {
        let got = run.similarity[[i, j]] as f64;
        assert!(
            (got - e).abs() <= 1e-7 * e.max(1.0),
            "({i}, {j}): {got} vs {e}"
        );
    }
    // And the matcher returns exactly that matrix.
    let out = mcn
        .match_traversals(npy("reference.npy").view(), npy("query.npy").view())
        .unwrap();
    assert_eq!(out.scores.scores, run.similarity);
}

#[test]
fn the_default_tie_rule_keeps_more_columns_than_the_port() {
    // On the fixture the k-th activity ties somewhere: including the ties changes
    // the winners (so the fixture's Truncate setting is not a no-op).
    let m = meta();
    let p = npy("projection.npy");
    let run = |t: McnTies| {
        let mcn = params(&m)
            .ties(t)
            .check()
            .unwrap()
            .with_projection(p.clone())
            .unwrap();
        let r = mcn.codes(npy("reference.npy").view()).unwrap();
        let q = mcn.codes(npy("query.npy").view()).unwrap();
        mcn.run_codes(&r, &q).unwrap()
    };
    let (inc, tr) = (run(McnTies::Include), run(McnTies::Truncate));
    let total = |w: &Vec<Vec<u32>>| w.iter().map(Vec::len).sum::<usize>();
    assert!(total(&inc.query_winners) > total(&tr.query_winners));
}

#[test]
fn spl_match_mcn_writes_the_outputs_and_rejects_bad_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mcn");
    let (r, q) = (
        fixture_dir().join("reference.npy"),
        fixture_dir().join("query.npy"),
    );
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_spl-match"))
            .arg("mcn")
            .args([
                "--reference",
                r.to_str().unwrap(),
                "--query",
                q.to_str().unwrap(),
            ])
            .args(["--out", out.to_str().unwrap(), "--quiet"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--projection-dim", "256"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = ScoreMatrix::read_npy(&out.join("scores.npy")).unwrap();
    assert_eq!((s.n_reference(), s.n_query()), (40, 40));
    assert!(s.scores.iter().all(|v| (0.0..=1.0).contains(v)));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    let hits = (0..40)
        .filter(|&j| m.best[j].is_some_and(|b| b.reference.abs_diff(j) <= 1))
        .count();
    assert!(hits >= 28, "only {hits} of 40 matched");
    // The library on the same inputs gives the same matrix.
    let lib = McnParams::new()
        .projection_dim(256)
        .check()
        .unwrap()
        .match_traversals(npy("reference.npy").view(), npy("query.npy").view())
        .unwrap();
    assert_eq!(s.scores, lib.scores.scores);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(j["method"], "mcn");
    assert_eq!(j["params"]["projection_dim"], 256);
    // Bad values fail before any work, naming the value.
    let bad = dir.path().join("bad");
    let o = Command::new(env!("CARGO_BIN_EXE_spl-match"))
        .args([
            "mcn",
            "--sparsity",
            "1.5",
            "--reference",
            r.to_str().unwrap(),
        ])
        .args([
            "--query",
            q.to_str().unwrap(),
            "--out",
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("sparsity = 1.5"),
        "{err}"
    );
    assert!(!bad.exists());
    let o = Command::new(env!("CARGO_BIN_EXE_spl-match"))
        .args([
            "mcn",
            "--matrix",
            r.to_str().unwrap(),
            "--out",
            bad.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("method = mcn"), "{err}");
}
