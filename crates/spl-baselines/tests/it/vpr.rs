//! VPR against its authors' C++ code (`PRBonn/vpr_relocalization`), through
//! the fixtures that `scripts/reference/vpr_fixture.py` made by compiling and
//! running it (`tests/fixtures/vpr/README.md`), and `spl-match vpr` end to end.

use super::{spl_match, stderr};
use ndarray::Array2;
use serde_json::Value;
use spl_baselines::opr::OprOutput;
use spl_baselines::vpr::DimensionsHashing;
use spl_baselines::VprParams;
use spl_core::{Matcher, Matches};
use std::path::{Path, PathBuf};

const CASES: [&str; 3] = ["follow", "gap_jump", "loop_back"];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vpr")
}

fn read_json(name: &str) -> Value {
    let p = fixtures().join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn read_f32(name: &str) -> Array2<f32> {
    spl_core::npy::read_f32_2d(&fixtures().join(format!("{name}.npy"))).unwrap()
}

/// A JSON list of indices.
fn ids(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect()
}

/// `[[q, r, real], …]` as triples.
fn triples(v: &Value) -> Vec<(usize, usize, bool)> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let t = t.as_array().unwrap();
            let n = |i: usize| t[i].as_u64().unwrap() as usize;
            (n(0), n(1), n(2) == 1)
        })
        .collect()
}

fn params(doc: &Value) -> VprParams {
    let p = &doc["params"];
    VprParams::new()
        .fan_out(p["fan_out"].as_u64().unwrap() as usize)
        .expansion_rate(p["expansion_rate"].as_f64().unwrap())
        .non_match_cost(p["non_match_cost"].as_f64().unwrap())
        .lost_window(p["lost_window"].as_u64().unwrap() as usize)
        .lost_ratio(p["lost_ratio"].as_f64().unwrap())
        .candidate_fraction(p["candidate_fraction"].as_f64().unwrap())
}

#[test]
fn the_fixture_parameters_are_the_defaults() {
    for case in CASES {
        assert_eq!(params(&read_json(case)), VprParams::new(), "{case}");
    }
}

#[test]
fn paths_hypotheses_and_relocalizations_equal_the_reference_code() {
    let reference = read_f32("reference");
    for case in CASES {
        let doc = read_json(case);
        let query = read_f32(&format!("{case}_query"));
        let vpr = params(&doc).check().unwrap();
        let trace = vpr.trace(reference.view(), query.view()).unwrap();
        // Relocalisations: the queries and the hashing's candidates.
        let want: Vec<(usize, Vec<usize>)> = doc["relocalizations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r["query"].as_u64().unwrap() as usize, ids(&r["candidates"])))
            .collect();
        assert_eq!(trace.relocalizations, want, "{case}: relocalisations");
        assert_eq!(
            trace.lost_after,
            ids(&doc["lost_after"]),
            "{case}: lost after"
        );
        // The online hypotheses and the final path, with real / hidden.
        let online = triples(&doc["online"]);
        let got: Vec<(usize, usize)> = online.iter().map(|&(q, r, _)| (q, r)).collect();
        assert_eq!(trace.online, got, "{case}: online hypotheses");
        let path = triples(&doc["path"]);
        let got: Vec<usize> = path.iter().map(|&(_, r, _)| r).collect();
        assert_eq!(trace.path, got, "{case}: final path");
        // Through the Matcher: matches and hidden flags from the node costs.
        let nmc = doc["params"]["non_match_cost"].as_f64().unwrap() as f32;
        for (output, want) in [(OprOutput::FinalPath, &path), (OprOutput::Online, &online)] {
            let out = params(&doc)
                .output(output)
                .check()
                .unwrap()
                .match_traversals(reference.view(), query.view())
                .unwrap();
            for &(q, r, real) in want {
                let m = out.matches.best[q].expect("every query matched");
                assert_eq!(m.reference, r, "{case} {output:?}: query {q}");
                assert_eq!(m.score >= -nmc, real, "{case} {output:?}: query {q} real");
                assert!(out.scores.scores[[r, q]].is_finite());
            }
        }
    }
}

#[test]
fn relocalization_costs_equal_the_reference_code() {
    // The code prints each candidate's node cost with %2.5f.
    let reference = read_f32("reference");
    let hashing = DimensionsHashing::new(reference.view(), 0.7);
    let unit = |x: ndarray::ArrayView1<f32>| {
        let n = x.dot(&x).sqrt();
        x.mapv(|v| v / n)
    };
    let mut checked = 0;
    for case in CASES {
        let doc = read_json(case);
        let query = read_f32(&format!("{case}_query"));
        for r in doc["relocalizations"].as_array().unwrap() {
            let q = r["query"].as_u64().unwrap() as usize;
            let cands = ids(&r["candidates"]);
            assert_eq!(hashing.candidates(query.row(q)), cands, "{case} query {q}");
            for (c, want) in cands.iter().zip(r["costs"].as_array().unwrap()) {
                let s = unit(reference.row(*c)).dot(&unit(query.row(q)));
                let cost = 1.0 / s as f64;
                assert!(
                    (cost - want.as_f64().unwrap()).abs() <= 6e-6,
                    "{case} query {q} candidate {c}: {cost} vs {want}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 5, "only {checked} costs checked");
}

#[test]
fn spl_match_vpr_runs_end_to_end_and_names_bad_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let f = |n: &str| fixtures().join(n).to_str().unwrap().to_owned();
    let o = spl_match(&[
        "vpr",
        "--reference",
        &f("reference.npy"),
        "--query",
        &f("gap_jump_query.npy"),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    let path = triples(&read_json("gap_jump")["path"]);
    assert_eq!(m.len(), path.len());
    for &(q, r, _) in &path {
        assert_eq!(m.best[q].map(|b| b.reference), Some(r), "query {q}");
    }
    let run: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["method"], "vpr");
    assert_eq!(run["params"]["non_match_cost"], 3.7);
    let bad = spl_match(&[
        "vpr",
        "--reference",
        &f("reference.npy"),
        "--query",
        &f("gap_jump_query.npy"),
        "--out",
        dir.path().join("bad").to_str().unwrap(),
        "--lost-ratio",
        "1.5",
    ]);
    assert!(!bad.status.success());
    assert!(
        stderr(&bad).contains("--lost-ratio = 1.5"),
        "{}",
        stderr(&bad)
    );
}
