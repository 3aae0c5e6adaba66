//! ISM against its authors' Python code (`ovysotska/image_sequence_matcher`),
//! through the fixtures that `scripts/reference/ism_fixture.py` made with it
//! (`tests/fixtures/ism/README.md`), and the `spl-match ism` driver end to end.

use super::{mix, spl_match, stderr};
use ndarray::Array2;
use serde_json::Value;
use spl_baselines::ism::{Parent, PathNode};
use spl_baselines::{FanOutWindow, Ism, IsmParams, IsmSolution, PairwiseParams};
use spl_core::{Matcher, Matches, ScoreMatrix};
use std::path::{Path, PathBuf};
use std::time::Instant;

const CASES: [&str; 13] = [
    "planted",
    "nonmatching",
    "fanout1",
    "forward_by_k",
    "wide_fanout",
    "origin",
    "ties",
    "wall",
    "blocked",
    "single_query",
    "single_reference",
    "descriptors",
    "example_crop",
];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/ism")
}

fn read_json(name: &str) -> Value {
    let p = fixtures().join(format!("{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
}

fn read_f64(name: &str) -> Array2<f64> {
    let p = fixtures().join(format!("{name}.npy"));
    spl_core::npy::read_f64(&p)
        .unwrap()
        .into_dimensionality()
        .unwrap()
}

fn read_f32(name: &str) -> Array2<f32> {
    spl_core::npy::read_f32_2d(&fixtures().join(format!("{name}.npy"))).unwrap()
}

fn params(j: &Value) -> Ism {
    IsmParams::new()
        .fan_out(j["fan_out"].as_u64().unwrap() as usize)
        .non_matching_cost(j["non_matching_cost"].as_f64().unwrap())
        .check()
        .unwrap()
}

/// `[[q, r], …]` as the reference code writes its pairs.
fn pairs(v: &Value) -> Vec<(usize, usize)> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p[0].as_u64().unwrap() as usize,
                p[1].as_u64().unwrap() as usize,
            )
        })
        .collect()
}

/// The case's solution and the output of the matcher on the same input. The
/// descriptor case is solved on the similarity the fixture gives the code
/// (`CASE_similarity.npy`), so that both see the same costs; the matcher's own
/// similarity from the descriptors is checked by [`descriptors_match_the_reference_path`].
fn solve(name: &str, j: &Value) -> (IsmSolution, spl_core::MatchOutput) {
    let ism = params(j);
    if name == "descriptors" {
        let s = read_f32(&format!("{name}_similarity"));
        let out = ism.match_similarity(s.view()).unwrap();
        (ism.solve_similarity(s.view()).unwrap(), out)
    } else {
        let c = read_f32(&format!("{name}_cost"));
        let out = ism.match_cost(c.view()).unwrap();
        (ism.solve_cost(c.view()).unwrap(), out)
    }
}

/// The code's path in query order, without the target node (row `n_q`).
fn reference_path(j: &Value, n_q: usize) -> Vec<(usize, usize)> {
    let mut corr: Vec<(usize, usize)> = pairs(&j["reference_output"]["correspondences"])
        .into_iter()
        .filter(|&(q, _)| q < n_q)
        .collect();
    corr.reverse();
    corr
}

/// From the descriptors themselves (the matcher's `f32` cosine similarity,
/// not the fixture's), the same path as the code.
#[test]
fn descriptors_match_the_reference_path() {
    let j = read_json("descriptors");
    let r = read_f32("descriptors_reference");
    let q = read_f32("descriptors_query");
    let out = params(&j).match_traversals(r.view(), q.view()).unwrap();
    let ours: Vec<(usize, usize)> = out
        .matches
        .best
        .iter()
        .enumerate()
        .map(|(i, m)| (i, m.unwrap().reference))
        .collect();
    assert_eq!(ours, reference_path(&j, q.nrows()));
    // Its similarity is the fixture's within f32 rounding of a 16-d product.
    let s = read_f32("descriptors_similarity");
    let cos = PairwiseParams::new()
        .check()
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap()
        .scores
        .scores;
    for (a, b) in cos.iter().zip(s.iter()) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
}

/// Every fixture: the same parents at every node, the same accumulated costs
/// (relative 1e-6: only the `f32` score rounds), bitwise the same path cost, and the same
/// path and real/hidden split as the code returns, but for the documented
/// deviation: the code drops query 0 when the path starts at node 0.
#[test]
fn every_fixture_matches_the_reference_code() {
    let mut origin_drops = 0;
    let mut parentless = 0;
    let mut hidden_total = 0;
    for name in CASES {
        let j = read_json(name);
        let dist = read_f64(&format!("{name}_dist"));
        let (n_ref, n_q) = dist.dim();
        assert_eq!(
            [n_ref as u64, n_q as u64],
            [
                j["shape"][0].as_u64().unwrap(),
                j["shape"][1].as_u64().unwrap()
            ]
        );
        let (sol, out) = solve(name, &j);
        assert_eq!(sol.scores.dim(), (n_ref, n_q), "{name}");
        // Only the f32 rounding of the scores separates them from the code's f64.
        let tol = 1e-6;

        // Accumulated costs and parents, node by node.
        for q in 0..n_q {
            for r in 0..n_ref {
                let want = dist[[r, q]];
                let got = -(sol.scores[[r, q]] as f64);
                if want.is_infinite() {
                    assert_eq!(got, f64::INFINITY, "{name} ({q}, {r})");
                } else {
                    assert!(
                        (got - want).abs() <= tol * want.abs().max(1.0),
                        "{name} ({q}, {r}): {got} vs the code's {want}"
                    );
                }
                let p = &j["parent"][r][q];
                let want = match p.as_i64() {
                    None => None,
                    Some(-1) => Some(Parent::Source),
                    Some(k) => Some(Parent::Reference(k as usize)),
                };
                assert_eq!(sol.parent(q, r), want, "{name}: parent of ({q}, {r})");
                parentless += usize::from(want.is_none());
            }
        }

        let out_ref = &j["reference_output"];
        let corr = reference_path(&j, n_q);
        match (&sol.path, out_ref["target_parent"].as_u64()) {
            (None, None) => {
                assert!(corr.is_empty(), "{name}");
                assert_eq!(sol.total_cost, f64::INFINITY);
            }
            (Some(path), Some(end)) => {
                let end = end as usize;
                assert_eq!(path.last().unwrap().reference, end, "{name}");
                // Bitwise the code's accumulated cost at the end of the path.
                assert_eq!(sol.total_cost, dist[[end, n_q - 1]], "{name}");
                let ours: Vec<(usize, usize)> = path
                    .iter()
                    .enumerate()
                    .map(|(q, n)| (q, n.reference))
                    .collect();
                // The code's read-back stops at node index 0 = (query 0, reference 0).
                let dropped = corr.len() + 1 == n_q;
                if dropped {
                    assert_eq!(ours[0], (0, 0), "{name}: only node 0 may be dropped");
                    origin_drops += 1;
                }
                let listed = &path[usize::from(dropped)..];
                assert_eq!(&ours[usize::from(dropped)..], &corr[..], "{name}");
                // Real and hidden as filterPath splits them.
                for (key, hidden) in [("real", false), ("hidden", true)] {
                    let mut want = pairs(&out_ref[key]);
                    want.reverse();
                    let got: Vec<(usize, usize)> = listed
                        .iter()
                        .zip(usize::from(dropped)..)
                        .filter(|(n, _)| n.hidden == hidden)
                        .map(|(n, q)| (q, n.reference))
                        .collect();
                    assert_eq!(got, want, "{name}: {key}");
                }
                hidden_total += pairs(&out_ref["hidden"]).len();
            }
            (p, t) => panic!("{name}: path {p:?}, the code's end {t:?}"),
        }

        // The output contract: the path's node per query, confidence nm − cost.
        {
            let nm = j["non_matching_cost"].as_f64().unwrap();
            match &sol.path {
                None => assert!(out.matches.best.iter().all(|m| m.is_none()), "{name}"),
                Some(path) => {
                    for (q, n) in path.iter().enumerate() {
                        let m = out.matches.best[q].expect("every query matched");
                        assert_eq!(m.reference, n.reference, "{name} query {q}");
                        assert_eq!(m.score, (nm - n.cost) as f32, "{name} query {q}");
                        assert_eq!(m.score <= 0.0, n.hidden, "{name} query {q}");
                    }
                }
            }
            // The scores, but a query that no path of finite cost reaches
            // is not scored: a NaN column where the solution has only −∞.
            for (q, (got, want)) in out
                .scores
                .scores
                .columns()
                .into_iter()
                .zip(sol.scores.columns())
                .enumerate()
            {
                if want.iter().any(|v| v.is_finite()) {
                    assert_eq!(got, want, "{name} query {q}");
                } else {
                    assert!(got.iter().all(|v| v.is_nan()), "{name} query {q}");
                }
            }
        }
    }
    // The fixtures exercise what they are there for.
    assert_eq!(
        origin_drops, 2,
        "origin and single_reference start at node 0"
    );
    assert!(
        parentless > 0,
        "the wall and blocked cases leave nodes without parent"
    );
    assert!(
        hidden_total >= 6,
        "the nonmatching case has a hidden stretch"
    );
}

/// The planted cases: where the path may go, the code's graph follows it;
/// where a step is beyond its window (fan-out 1 forward; +K), it cannot.
#[test]
fn the_reference_window_follows_planted_paths_only_within_it() {
    for (name, follows) in [
        ("planted", true),
        ("origin", true),
        ("descriptors", true),
        ("fanout1", false),
        ("forward_by_k", false),
    ] {
        let j = read_json(name);
        let planted: Vec<usize> = j["planted"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let (sol, _) = solve(name, &j);
        let path: Vec<usize> = sol.path.unwrap().iter().map(|n| n.reference).collect();
        assert_eq!(path == planted, follows, "{name}: {path:?} vs {planted:?}");
    }
    // The symmetric window (the code's docstring) follows both.
    for name in ["fanout1", "forward_by_k"] {
        let j = read_json(name);
        let c = read_f32(&format!("{name}_cost"));
        let sol = IsmParams::new()
            .fan_out(j["fan_out"].as_u64().unwrap() as usize)
            .window(FanOutWindow::Symmetric)
            .check()
            .unwrap()
            .solve_cost(c.view())
            .unwrap();
        let planted: Vec<usize> = j["planted"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let path: Vec<usize> = sol.path.unwrap().iter().map(|n| n.reference).collect();
        assert_eq!(path, planted, "{name} with the symmetric window");
    }
}

/// The hidden stretch of the `nonmatching` case is what filterPath calls hidden.
#[test]
fn the_non_matching_stretch_is_hidden() {
    let j = read_json("nonmatching");
    let (sol, _) = solve("nonmatching", &j);
    let path: Vec<PathNode> = sol.path.unwrap();
    let hidden: Vec<usize> = (0..path.len()).filter(|&q| path[q].hidden).collect();
    assert_eq!(hidden, (12..18).collect::<Vec<_>>());
}

/// Uniform in [−0.5, 0.5).
fn unit(x: u64) -> f32 {
    (mix(x) >> 40) as f32 / 16_777_216.0 - 0.5
}

#[test]
fn spl_match_ism_writes_scores_matches_and_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    // 50 reference frames; the query revisits frames 4, 5, 7, 8, 9, 11, … (steps 1 and 2).
    let r = Array2::from_shape_fn((50, 24), |(t, k)| unit((t * 24 + k) as u64));
    let places: Vec<usize> = (0..30).map(|q| 4 + q + q / 2).collect();
    let q = Array2::from_shape_fn((30, 24), |(i, k)| {
        r[[places[i], k]] + 0.3 * unit((i * 24 + k) as u64 + 99_999)
    });
    let (rp, qp) = (dir.path().join("ref.npy"), dir.path().join("query.npy"));
    spl_core::npy::write_f32(&rp, &r).unwrap();
    spl_core::npy::write_f32(&qp, &q).unwrap();
    let out = dir.path().join("ism");
    let o = spl_match(&[
        "ism",
        "--reference",
        rp.to_str().unwrap(),
        "--query",
        qp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = ScoreMatrix::read_npy(&out.join("scores.npy")).unwrap();
    assert_eq!((s.n_reference(), s.n_query()), (50, 30));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    let got: Vec<usize> = m.best.iter().map(|b| b.unwrap().reference).collect();
    assert_eq!(got, places);
    assert!(m.best.iter().all(|b| b.unwrap().score > 0.0));
    // The files are the library's output on the same inputs.
    let lib = IsmParams::new()
        .check()
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap();
    assert_eq!(s.scores, lib.scores.scores);
    let run: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(run["method"], "ism");
    assert_eq!(run["params"]["fan_out"], 5);
    assert_eq!(run["params"]["non_matching_cost"], 6.0);
    assert_eq!(run["params"]["window"], "reference");
    assert!(run["outputs"]["matches.csv"]["score"]
        .as_str()
        .unwrap()
        .contains("hidden"));
}

/// `--matrix` with a difference matrix is the reference code's own input:
/// the driver reproduces the code's path on a fixture, end to end.
#[test]
fn spl_match_ism_on_a_cost_matrix_gives_the_reference_path() {
    let dir = tempfile::tempdir().unwrap();
    let j = read_json("planted");
    let cost = fixtures().join("planted_cost.npy");
    let out = dir.path().join("m");
    let o = spl_match(&[
        "ism",
        "--matrix",
        cost.to_str().unwrap(),
        "--matrix-kind",
        "difference",
        "--non-matching-cost",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = Matches::read_csv(&out.join("matches.csv")).unwrap();
    let mut corr: Vec<(usize, usize)> = pairs(&j["reference_output"]["correspondences"])
        .into_iter()
        .filter(|&(q, _)| q < m.len())
        .collect();
    corr.reverse();
    let ours: Vec<(usize, usize)> = m
        .best
        .iter()
        .enumerate()
        .map(|(q, b)| (q, b.unwrap().reference))
        .collect();
    assert_eq!(ours, corr);
    let dist = read_f64("planted_dist");
    let s = ScoreMatrix::read_npy(&out.join("scores.npy")).unwrap();
    for ((r, q), &d) in dist.indexed_iter() {
        assert!((-(s.scores[[r, q]] as f64) - d).abs() <= 1e-6 * d.max(1.0));
    }
}

#[test]
fn spl_match_ism_rejects_bad_parameters_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let cost = fixtures().join("planted_cost.npy");
    let out = dir.path().join("bad");
    for (flag, value, named) in [
        ("--fan-out", "0", "--fan-out = 0"),
        ("--non-matching-cost=-2", "", "--non-matching-cost = -2"),
    ] {
        let mut args = vec!["ism", flag];
        if !value.is_empty() {
            args.push(value);
        }
        let o = spl_match(
            &[
                &args[..],
                &[
                    "--matrix",
                    cost.to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                ],
            ]
            .concat(),
        );
        assert!(!o.status.success());
        assert!(
            stderr(&o).starts_with("error: ") && stderr(&o).contains(named),
            "{}",
            stderr(&o)
        );
        assert!(!out.exists(), "nothing is written for invalid parameters");
    }
    // A negative cost in a difference matrix is named with its cell.
    let c = ndarray::array![[1.0f32, 2.0], [3.0, -4.0]];
    let cp = dir.path().join("neg.npy");
    spl_core::npy::write_f32(&cp, &c).unwrap();
    let o = spl_match(&[
        "ism",
        "--matrix",
        cp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("reference 1, query 1"),
        "{}",
        stderr(&o)
    );
    let o = spl_match(&[
        "ism",
        "--fan-out-window",
        "sideways",
        "--matrix",
        "x.npy",
        "--out",
        "y",
    ]);
    assert!(!o.status.success() && stderr(&o).contains("sideways"));
}

/// The speed target: 3,576 × 3,576 (Nordland's 0.1-fps length) under 5 s in a
/// release build, asserted on a random similarity matrix (the method itself:
/// costs, search, outputs); from random 4,096-d descriptors the cosine
/// similarity (the crate's shared `f32` product, as pairwise matching's) comes
/// on top and is timed and printed beside it. Also the search on random cost
/// matrices of the sizes `scripts/reference/ism_fixture.py --time` runs the
/// reference code on (`scripts/reference/bench_ism.sh` runs both).
/// `cargo test --release -p spl-baselines --test it -- --ignored --nocapture ism_timing`
#[test]
#[ignore = "timing; run explicitly in a release build"]
fn ism_timing_3576_frames() {
    let n = 3576;
    let ism = IsmParams::new().check().unwrap();
    let s = Array2::from_shape_fn((n, n), |(i, j)| 0.55 + 0.9 * unit((i * n + j) as u64));
    let t = Instant::now();
    let out = ism.match_similarity(s.view()).unwrap();
    let on_similarity = t.elapsed().as_secs_f64();
    assert_eq!(out.matches.best.iter().flatten().count(), n);

    let dim = 4096;
    let r = Array2::from_shape_fn((n, dim), |(t, k)| unit((t * dim + k) as u64));
    let q = Array2::from_shape_fn((n, dim), |(t, k)| {
        r[[t, k]] + 0.5 * unit((t * dim + k) as u64 + (1 << 40))
    });
    let t = Instant::now();
    let out = ism.match_traversals(r.view(), q.view()).unwrap();
    let on_descriptors = t.elapsed().as_secs_f64();
    let hits = (0..n)
        .filter(|&j| out.matches.best[j].is_some_and(|m| m.reference == j))
        .count();
    let t = Instant::now();
    let _ = PairwiseParams::new()
        .check()
        .unwrap()
        .match_traversals(r.view(), q.view())
        .unwrap();
    let similarity = t.elapsed().as_secs_f64();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "ism {n}x{n}: random similarity matrix {on_similarity:.3} s; random {dim}-d descriptors \
         {on_descriptors:.3} s (their cosine similarity alone {similarity:.3} s), {hits} of {n} \
         exact; {} threads; load average {}",
        rayon::current_num_threads(),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    for m in [250usize, 500, 1000, 2000] {
        let c = Array2::from_shape_fn((m, m), |(i, j)| {
            1.0 + 9.0 * (unit((i * m + j) as u64) + 0.5)
        });
        // Best of 5: the fastest run is the least disturbed by other work on the machine.
        let best = (0..5)
            .map(|_| {
                let t = Instant::now();
                let _ = ism.solve_cost(c.view()).unwrap();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        println!("ism search on random {m}x{m} costs: {best:.4} s (best of 5)");
    }
    assert_eq!(hits, n, "the diagonal is found");
    assert!(on_similarity < 5.0, "{on_similarity:.2} s");
}
