//! The whole pipeline as a user runs it: the real release binaries on small
//! synthetic fixtures in temporary folders (see tests/README.md).
//!
//! - `tools_chain_extract_to_evaluate`: spl-extract → spl-train →
//!   spl-localize → spl-match (pairwise, SeqSLAM, Delta, HMM) → spl-perturb →
//!   spl-eval evaluate, each tool's files checked and checked against each
//!   other's;
//! - `reproduce_on_fixtures_writes_the_report_and_reuses_its_stages`: `spl
//!   reproduce` on a fixture data folder in the real layouts, twice.
//! - `spl_run_on_two_image_folders_writes_its_report`: `spl run` on two
//!   folders of images with a multi-reference ground truth, against the
//!   tools run by hand, twice.
//!
//! Floats are compared by structure, range and consistency only: libtorch
//! picks other kernels on other x86-64 CPUs, so the last bits differ.

use spl_pipeline_tests::*;
use std::path::Path;
use std::time::Instant;

/// Frames of each traversal of the tools test.
const FRAMES: usize = 24;
/// Encoder input size of the tools test (spl-extract `--size`).
const SIZE: &str = "64";
/// TW of the tools test.
const TW: usize = 5;

fn extract(images: &Path, out: &Path, weights: &Path) {
    run_ok(
        tool("spl-extract")
            .arg("--weights")
            .arg(weights)
            .arg("--images")
            .arg(images)
            .arg("--out")
            .arg(out)
            .args(["--size", SIZE, "--device", "cpu", "--precision", "fp32"])
            .args(["--batch-size", "8", "--quiet"]),
    );
}

/// descriptors.npy is `[frames, D]`, finite, not all alike; the sidecar
/// names the images in row order and the weights that made them.
fn check_descriptors(npy_path: &Path, images: &Path, weights: &Path) -> usize {
    let d = npy(npy_path);
    assert_eq!(d.nrows(), FRAMES, "{}", npy_path.display());
    assert!(d.ncols() > 0);
    assert!(
        d.iter().all(|v| v.is_finite()),
        "non-finite descriptor values"
    );
    for (i, row) in d.rows().into_iter().enumerate() {
        let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!(norm > 0.0, "row {i} of {} is zero", npy_path.display());
    }
    assert_ne!(d.row(0), d.row(1), "two places gave the same descriptor");

    let side = json(&npy_path.with_extension("json"));
    let text = side.to_string();
    let manifest = json(weights);
    let id = manifest["id"]
        .as_str()
        .expect("the weights manifest has an id");
    assert!(
        text.contains(id),
        "the sidecar does not name the weights {id}: {text}"
    );
    // Every image is named, in row order.
    let mut last = 0;
    for i in 0..FRAMES {
        let name = format!("Image{i:03}.png");
        let at = text
            .find(&name)
            .unwrap_or_else(|| panic!("the sidecar does not name {name}: {text}"));
        assert!(at >= last, "{name} out of order in the sidecar");
        last = at;
    }
    assert!(images.is_dir());
    d.ncols()
}

#[test]
fn tools_chain_extract_to_evaluate() {
    let t0 = Instant::now();
    let weights = default_weights();
    let tmp = work_dir("tools");
    let root = tmp.path();

    // Fixture: one route seen twice, the query darker and noisier.
    let reference = write_traversal(&root.join("data/day"), FRAMES, 0, 96, 96);
    let query = write_traversal(&root.join("data/night"), FRAMES, 1, 96, 96);
    let positions = write_positions(&root.join("data/positions.csv"), FRAMES);

    // spl-extract.
    let (ref_npy, q_npy) = (root.join("run/day.npy"), root.join("run/night.npy"));
    extract(&reference, &ref_npy, &weights);
    extract(&query, &q_npy, &weights);
    let dim = check_descriptors(&ref_npy, &reference, &weights);
    assert_eq!(check_descriptors(&q_npy, &query, &weights), dim);
    eprintln!("extract: {:.1} s", t0.elapsed().as_secs_f64());

    // spl-train.
    let model = root.join("run/spl");
    run_ok(
        tool("spl-train")
            .arg("--reference")
            .arg(&ref_npy)
            .arg("--positions")
            .arg(&positions)
            .arg("--out")
            .arg(&model)
            .args(["--tw", &TW.to_string(), "--hidden", "32", "--epochs", "3"])
            .args(["--checkpoint-every", "0", "--device", "cpu", "--quiet"]),
    );
    for f in [
        "model.safetensors",
        "model.json",
        "train_log.csv",
        "run.json",
    ] {
        assert_file(&model.join(f));
    }
    let log = std::fs::read_to_string(model.join("train_log.csv")).unwrap();
    let mut lines = log.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let loss_col = header
        .iter()
        .position(|h| h.contains("loss"))
        .unwrap_or_else(|| panic!("no loss column in train_log.csv: {header:?}"));
    let epochs: Vec<f64> = lines
        .map(|l| l.split(',').nth(loss_col).unwrap().parse().unwrap())
        .collect();
    assert_eq!(epochs.len(), 3, "one train_log.csv row per epoch:\n{log}");
    assert!(epochs.iter().all(|l| l.is_finite() && *l >= 0.0), "{log}");
    eprintln!("train: {:.1} s", t0.elapsed().as_secs_f64());

    // spl-localize: softmax scores [reference × query], the first TW−1 rows
    // and columns NaN, every other column a distribution.
    let loc = root.join("run/spl-night");
    run_ok(
        tool("spl-localize")
            .arg("--model")
            .arg(&model)
            .arg("--query")
            .arg(&q_npy)
            .arg("--positions")
            .arg(&positions)
            .arg("--out")
            .arg(&loc)
            .args(["--device", "cpu"]),
    );
    let s = npy(&loc.join("scores.npy"));
    assert_eq!(s.dim(), (FRAMES, FRAMES));
    for (j, col) in s.columns().into_iter().enumerate() {
        if j < TW - 1 {
            assert!(col.iter().all(|v| v.is_nan()), "query {j} < TW−1 is scored");
            continue;
        }
        for (i, v) in col.iter().enumerate() {
            if i < TW - 1 {
                assert!(v.is_nan(), "reference row {i} < TW−1 is scored");
            } else {
                assert!((0.0..=1.0).contains(v), "softmax score {v} at ({i}, {j})");
            }
        }
        let sum: f32 = col.iter().filter(|v| !v.is_nan()).sum();
        assert!((sum - 1.0).abs() < 1e-3, "query {j}: softmax sums to {sum}");
    }
    assert_eq!(assert_matches_agree_with_scores(&loc), FRAMES - TW + 1);
    assert_file(&loc.join("run.json"));
    eprintln!("localize: {:.1} s", t0.elapsed().as_secs_f64());

    // spl-match: the classical methods on the same descriptors.
    let mut methods = vec![("SPL".to_string(), loc.clone())];
    for (label, method, args) in [
        ("Pairwise", "pairwise", vec![]),
        (
            "SeqSLAM",
            "seqslam",
            vec!["--ds", "4", "--difference", "cosine"],
        ),
        ("Delta", "delta", vec!["--l", "4"]),
        (
            "HMM",
            "hmm",
            vec!["--length", "4", "--difference", "cosine"],
        ),
    ] {
        let out = root.join("run").join(method);
        run_ok(
            tool("spl-match")
                .arg(method)
                .args(&args)
                .arg("--reference")
                .arg(&ref_npy)
                .arg("--query")
                .arg(&q_npy)
                .arg("--out")
                .arg(&out)
                .args(["--threads", "2", "--quiet"]),
        );
        let s = npy(&out.join("scores.npy"));
        assert_eq!(s.dim(), (FRAMES, FRAMES), "{method}");
        // −∞ marks a place no sequence reaches (SeqSLAM's ends); +∞ would
        // be a score better than every other, which no method gives.
        assert!(
            s.iter().all(|v| *v != f32::INFINITY),
            "{method}: a score of +∞"
        );
        for (j, col) in s.columns().into_iter().enumerate() {
            assert!(
                col.iter().all(|v| v.is_nan()) || col.iter().any(|v| v.is_finite()),
                "{method}: query {j} is scored but no place has a finite score"
            );
        }
        let matched = assert_matches_agree_with_scores(&out);
        assert!(
            matched >= FRAMES / 2,
            "{method} matched only {matched} queries"
        );
        let run = json(&out.join("run.json"));
        assert!(
            run.to_string().to_lowercase().contains(method),
            "{method}: run.json does not name the method"
        );
        methods.push((label.to_string(), out));
    }
    // The query is the reference darkened: single-frame matching finds most
    // places (a check that the descriptors carry the place, not only noise).
    let pairwise = matches_csv(&root.join("run/pairwise/matches.csv"));
    let right = pairwise
        .iter()
        .filter(|(q, m)| m.is_some_and(|(r, _)| r.abs_diff(*q) <= 1))
        .count();
    assert!(
        right * 4 >= FRAMES * 3,
        "pairwise matching found only {right} of {FRAMES} places within ±1"
    );
    eprintln!("match: {:.1} s", t0.elapsed().as_secs_f64());

    // spl-perturb: a faster, noisy query; each output row is its input row.
    let pert = root.join("run/night-perturbed");
    let perturb = |out: &Path| {
        run_ok(
            tool("spl-perturb")
                .arg("--descriptors")
                .arg(&q_npy)
                .arg("--positions")
                .arg(&positions)
                .arg("--out")
                .arg(out)
                .args(["--speed", "1.5", "--noise", "0.5", "--drift", "0.02"])
                .args(["--unit", "steps", "--seed", "1"]),
        )
    };
    perturb(&pert);
    let pd = npy(&pert.join("descriptors.npy"));
    let qd = npy(&q_npy);
    let map = std::fs::read_to_string(pert.join("query_map.csv")).unwrap();
    let mut map_lines = map.lines();
    assert_eq!(map_lines.next(), Some("query,reference"));
    let map: Vec<(usize, usize)> = map_lines
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    assert_eq!(map.len(), pd.nrows());
    assert!(
        pd.nrows() >= TW && pd.nrows() < FRAMES,
        "speed 1.5 gave {} of {FRAMES} frames",
        pd.nrows()
    );
    for (i, &(k, orig)) in map.iter().enumerate() {
        assert_eq!(k, i);
        assert!(orig < FRAMES);
        assert_eq!(
            pd.row(i),
            qd.row(orig),
            "perturbed row {i} is not input row {orig}"
        );
    }
    assert!(
        map.windows(2).all(|w| w[1].1 >= w[0].1),
        "query_map goes back"
    );
    let pos = std::fs::read_to_string(pert.join("positions.csv")).unwrap();
    let pos: Vec<Vec<f64>> = pos
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(pos.len(), pd.nrows());
    assert!(pos
        .iter()
        .all(|r| r.len() == 2 && r.iter().all(|v| v.is_finite())));
    let pj = json(&pert.join("perturbation.json"));
    assert!(pj.is_object(), "{pj}");
    // Seeded: the same flags give the same bytes.
    let again = root.join("run/night-perturbed-again");
    perturb(&again);
    for f in ["descriptors.npy", "positions.csv", "query_map.csv"] {
        assert_eq!(
            std::fs::read(pert.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "spl-perturb with the same seed wrote another {f}"
        );
    }
    // SPL on the perturbed query.
    let loc_p = root.join("run/spl-night-perturbed");
    run_ok(
        tool("spl-localize")
            .arg("--model")
            .arg(&model)
            .arg("--query")
            .arg(pert.join("descriptors.npy"))
            .arg("--positions")
            .arg(pert.join("positions.csv"))
            .arg("--out")
            .arg(&loc_p)
            .args(["--device", "cpu"]),
    );
    let sp = npy(&loc_p.join("scores.npy"));
    assert_eq!(sp.dim(), (FRAMES, pd.nrows()));
    assert_eq!(
        assert_matches_agree_with_scores(&loc_p),
        pd.nrows() - TW + 1
    );
    eprintln!("perturb: {:.1} s", t0.elapsed().as_secs_f64());

    // spl-eval evaluate: every method, one report.
    let eval = root.join("run/eval");
    let mut c = tool("spl-eval");
    c.arg("evaluate");
    for (label, dir) in &methods {
        c.arg("--method").arg(format!("{label}={}", dir.display()));
    }
    c.args(["--tolerance", "2", "--tw", &TW.to_string()])
        .args(["--dataset", "gardens_point", "--reference", "day_left"])
        .args(["--query", "night_right", "--weights", "offline-default"])
        .arg("--reference-images")
        .arg(&reference)
        .arg("--query-images")
        .arg(&query)
        .arg("--out")
        .arg(&eval);
    run_ok(&mut c);
    let listed: Vec<(&str, &Path)> = methods
        .iter()
        .map(|(l, d)| (l.as_str(), d.as_path()))
        .collect();
    check_evaluation(&eval, &listed, 2, &|q| q, true);

    // And the perturbed query, judged through its query map.
    let eval_p = root.join("run/eval-perturbed");
    run_ok(
        tool("spl-eval")
            .arg("evaluate")
            .arg("--method")
            .arg(format!("SPL={}", loc_p.display()))
            .arg("--query-map")
            .arg(pert.join("query_map.csv"))
            .args(["--tolerance", "2", "--no-figures", "--out"])
            .arg(&eval_p),
    );
    let original = |q: usize| map[q].1;
    check_evaluation(&eval_p, &[("SPL", loc_p.as_path())], 2, &original, false);
    eprintln!("evaluate: {:.1} s", t0.elapsed().as_secs_f64());
}

/// metrics.json holds every method, in order, with AUC, recall at 100 %
/// precision and recall@1 in [0, 1], the recall@1 being what the method's
/// matches.csv gives on the evaluated queries (±`tolerance` frames, query j
/// ↔ reference `truth(j)`); metrics.csv, pr_curves.csv and report.md name
/// every method; with `figures`, the figures are PNGs.
fn check_evaluation(
    dir: &Path,
    methods: &[(&str, &Path)],
    tolerance: usize,
    truth: &dyn Fn(usize) -> usize,
    figures: bool,
) {
    for f in ["metrics.json", "metrics.csv", "pr_curves.csv", "report.md"] {
        assert_file(&dir.join(f));
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let curves = std::fs::read_to_string(dir.join("pr_curves.csv")).unwrap();
    let m = json(&dir.join("metrics.json"));
    let e = &m["evaluation"];
    let got = e["methods"]
        .as_array()
        .expect("metrics.json: evaluation.methods");
    assert_eq!(got.len(), methods.len(), "{}", dir.display());
    let queries: Vec<usize> = e["queries"]["indices"]
        .as_array()
        .expect("metrics.json: evaluation.queries.indices")
        .iter()
        .map(|q| q.as_u64().unwrap() as usize)
        .collect();
    assert!(!queries.is_empty());
    let positives = e["queries_with_true_match"].as_u64().unwrap() as usize;
    assert!(positives > 0 && positives <= queries.len());
    for ((label, run), r) in methods.iter().zip(got) {
        assert_eq!(r["label"].as_str(), Some(*label));
        assert!(report.contains(label) && csv.contains(label) && curves.contains(label));
        for key in ["auc", "recall_at_100_precision", "recall_at_1"] {
            let v = r[key]
                .as_f64()
                .unwrap_or_else(|| panic!("{label}: no {key}"));
            assert!((0.0..=1.0).contains(&v), "{label}: {key} = {v}");
        }
        // The common query set is matched by every method.
        let rows = matches_csv(&run.join("matches.csv"));
        let correct = queries
            .iter()
            .filter(|&&q| {
                let (_, m) = rows[q];
                let (r, _) = m.unwrap_or_else(|| panic!("{label}: evaluated query {q} unmatched"));
                r.abs_diff(truth(q)) <= tolerance
            })
            .count();
        let r1 = r["recall_at_1"].as_f64().unwrap();
        assert!(
            (r1 - correct as f64 / positives as f64).abs() < 1e-9,
            "{label}: recall@1 {r1}, but matches.csv has {correct} of {positives} right"
        );
        for p in r["pr"]["points"].as_array().unwrap() {
            for key in ["precision", "recall"] {
                let v = p[key].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&v), "{label}: PR {key} {v}");
            }
        }
    }
    if figures {
        for f in ["pr.png", "auc_vs_tolerance.png", "strip.png"] {
            let bytes = std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{f} is not a PNG");
        }
    }
}

/// The mirror's Nordland 64×32 layout (3,576 frames a season) with textured
/// images — summer and winter the same places, winter darker — and the GPS
/// logs with a row per 1-fps frame.
fn nordland_fixture(cache: &Path) {
    let root = spl_data::fixtures::nordland_64x32(cache);
    for (condition, season) in spl_data::nordland::SEASONS_64X32.iter().enumerate() {
        let dir = root.join(season);
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        names.sort();
        for (place, path) in names.iter().enumerate() {
            place_image(place, condition as u32, 64, 32)
                .save(path)
                .expect("write a Nordland fixture image");
        }
    }
    spl_data::fixtures::nordland_gps(cache, spl_data::nordland::FRAMES_1FPS);
}

/// Gardens Point in its real layout (200 frames a traversal, the synthetic
/// positions), its JPEG stubs replaced by decodable textured JPEGs at a
/// quarter of the real size: day_left and day_right the same light,
/// night_right darker.
fn gardens_point_fixture(cache: &Path) {
    let root = spl_data::fixtures::gardens_point(cache, spl_data::gardens_point::FRAMES);
    for (t, condition) in [("day_left", 0), ("day_right", 3), ("night_right", 2)] {
        let (w, h) = spl_data::gardens_point::expected_size(t).unwrap();
        for place in 0..spl_data::gardens_point::FRAMES {
            let path = root.join(t).join(format!("Image{place:03}.jpg"));
            place_image(place, condition, w / 4, h / 4)
                .save(&path)
                .expect("write a Gardens Point fixture image");
        }
    }
}

/// `spl reproduce` with the fixture data folder `cache` (and an empty
/// mirror, so nothing real is read), cheap settings and `extra` flags;
/// returns its stderr (the progress lines).
fn reproduce(
    (bin, cache, mirror): (&Path, &Path, &Path),
    out: &Path,
    run: &str,
    extra: &[&str],
) -> String {
    let mut spl = std::process::Command::new(bin.join("spl"));
    for var in ["SPL_WEIGHTS", "SPL_DATA_CACHE", "SPL_DATA_MIRROR"] {
        spl.env_remove(var);
    }
    let o = run_ok(
        spl.arg("reproduce")
            .args(extra)
            .args(["--device", "cpu", "--run", run])
            .arg("--weights")
            .arg(default_weights())
            .arg("--bin-dir")
            .arg(bin)
            .arg("--out")
            .arg(out)
            .env("SPL_DATA_CACHE", cache)
            .env("SPL_DATA_MIRROR", mirror),
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The body rows of the first Markdown table after the heading that starts
/// with `heading`, split into trimmed cells (`None`: no such heading).
fn table(report: &str, heading: &str) -> Option<Vec<Vec<String>>> {
    let start = report.find(&format!("\n{heading}"))?;
    let rows: Vec<Vec<String>> = report[start + 1..]
        .lines()
        .skip(1)
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2) // header and separator
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect();
    Some(rows)
}

/// The numbers of a report cell's own part (before the paper's numbers in
/// parentheses; `R@100P` is a label): `None` for a cell with no result
/// (`–`, `not run`).
fn ours(cell: &str) -> Option<Vec<f64>> {
    if cell == "–" || cell == "not run" {
        return None;
    }
    let own = cell.split(" (").next().unwrap().replace("R@100P", "");
    let v: Vec<f64> = own
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse()
                .unwrap_or_else(|_| panic!("`{t}` in cell `{cell}`"))
        })
        .collect();
    assert!(!v.is_empty(), "a report cell without a number: `{cell}`");
    Some(v)
}

/// Every table of the report's result sections has rows, every cell is a
/// number in range (percent, or a fraction in Table IV) or says the method
/// does not apply, and each table has numbers. Returns Table III's rows.
fn check_report_tables(report: &str, sections: &[&str]) -> Vec<Vec<String>> {
    assert!(
        !report.contains("Evaluation missing"),
        "an experiment's evaluation is missing:\n{report}"
    );
    assert!(!report.contains("NaN"), "NaN in the report:\n{report}");
    for heading in sections {
        let rows = table(report, heading)
            .unwrap_or_else(|| panic!("no `{heading}` table in the report:\n{report}"));
        assert!(!rows.is_empty(), "`{heading}` has no rows");
        let max = if heading.contains("Table IV") {
            1.0
        } else {
            100.0
        };
        let mut numbers = 0;
        for row in &rows {
            assert!(row.len() >= 2, "`{heading}`: row {row:?}");
            for cell in &row[1..] {
                if let Some(v) = ours(cell) {
                    numbers += 1;
                    assert!(
                        v.iter().all(|x| (0.0..=max).contains(x)),
                        "`{heading}`, {}: `{cell}` out of [0, {max}]",
                        row[0]
                    );
                }
            }
        }
        assert!(numbers > 0, "`{heading}` has no numbers");
    }
    table(report, "## Table III").unwrap()
}

/// The stages table: name → status.
fn stage_statuses(report: &str) -> std::collections::BTreeMap<String, String> {
    table(report, "## Stages of this run")
        .expect("the report lists its stages")
        .into_iter()
        .map(|r| (r[0].clone(), r[1].clone()))
        .collect()
}

/// What each kind of stage leaves in its folder.
fn stage_outputs(name: &str) -> &'static [&'static str] {
    let kind = name.split('-').next().unwrap();
    match kind {
        "extract" => &["descriptors.npy", "descriptors.json"],
        "pixels" => &["summer.npy", "winter.npy"],
        "train" => &[
            "run/model.safetensors",
            "run/model.json",
            "run/train_log.csv",
            "run/run.json",
        ],
        "localize" | "match" => &["scores.npy", "matches.csv", "run.json"],
        "perturb" => &[
            "descriptors.npy",
            "positions.csv",
            "query_map.csv",
            "perturbation.json",
        ],
        "eval" => &["metrics.json", "report.md", "pr.png"],
        other => panic!("a stage of unknown kind `{other}`: {name}"),
    }
}

/// Checks one finished `spl reproduce` run: REPORT.md's tables, its figure
/// links, every stage folder's files (scores against matches, metrics
/// against the report) and the stage statuses. Returns name → status.
fn check_reproduction(
    out: &Path,
    run: &str,
    sections: &[&str],
) -> std::collections::BTreeMap<String, String> {
    let run_dir = out.join(run);
    let report_path = run_dir.join("REPORT.md");
    let report = std::fs::read_to_string(&report_path)
        .unwrap_or_else(|e| panic!("{}: {e}", report_path.display()));
    let t3 = check_report_tables(&report, sections);
    // Every figure the report shows is there.
    let mut figures = 0;
    for part in report.split("](").skip(1) {
        let link = part.split(')').next().unwrap();
        if link.ends_with(".png") {
            figures += 1;
            assert_file(&run_dir.join(link));
        }
    }
    assert!(figures > 0, "the report shows no figure");

    // The stage folders: `<name>-<16 hex digits>`, each finished, with its
    // tool's files.
    let statuses = stage_statuses(&report);
    let mut folders = std::collections::BTreeMap::new();
    for e in std::fs::read_dir(out.join("cache")).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "inputs" {
            continue;
        }
        let (stage, key) = name.rsplit_once('-').unwrap();
        assert_eq!(key.len(), 16, "stage folder {name}");
        folders.insert(stage.to_string(), e.path());
    }
    assert_eq!(
        folders.keys().collect::<Vec<_>>(),
        statuses.keys().collect::<Vec<_>>(),
        "stage folders against the report's stages"
    );
    let mut metrics = Vec::new();
    for (stage, dir) in &folders {
        assert_file(&dir.join(".done.json"));
        for f in stage_outputs(stage) {
            assert_file(&dir.join(f));
        }
        if stage.starts_with("pixels-") || stage.starts_with("extract-") {
            for f in stage_outputs(stage).iter().filter(|f| f.ends_with(".npy")) {
                let d = npy(&dir.join(f));
                assert!(d.nrows() > 0 && d.ncols() > 0, "{stage}/{f}: {:?}", d.dim());
                assert!(d.iter().all(|v| v.is_finite()), "{stage}/{f}: not finite");
            }
        }
        if stage.ends_with("-opr") || stage.ends_with("-ism") || stage.ends_with("-vpr") {
            // OPR, ISM and VPR report their best path through the graph, not
            // each column's best node: only the structure is checked.
            let (scores, rows) = (
                npy(&dir.join("scores.npy")),
                matches_csv(&dir.join("matches.csv")),
            );
            assert_eq!(rows.len(), scores.ncols(), "{stage}");
            assert!(rows
                .iter()
                .enumerate()
                .all(|(i, (q, m))| *q == i && m.is_none_or(|(r, _)| r < scores.nrows())));
        } else if stage.starts_with("localize-") || stage.starts_with("match-") {
            let matched = assert_matches_agree_with_scores(dir);
            assert!(matched > 0, "{stage} matched no query");
        }
        if stage.starts_with("eval-") {
            let m = json(&dir.join("metrics.json"));
            for method in m["evaluation"]["methods"].as_array().unwrap() {
                let label = method["label"].as_str().unwrap().to_string();
                let auc = method["auc"].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&auc), "{stage}: {label} AUC {auc}");
                let table: Vec<f64> = method["table"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|t| 100.0 * t["auc"].as_f64().unwrap())
                    .collect();
                metrics.push((label, table));
            }
        }
    }
    // Table III shows what spl-eval measured (one decimal, percent).
    for row in &t3 {
        for cell in &row[1..] {
            if let Some(v) = ours(cell) {
                assert!(
                    metrics.iter().any(|(l, t)| l == &row[0]
                        && t.len() == v.len()
                        && t.iter().zip(&v).all(|(a, b)| (a - b).abs() <= 0.051)),
                    "Table III, {}: `{cell}` is no evaluation's AUC at 2 / 10 / 50 frames",
                    row[0]
                );
            }
        }
    }
    statuses
}

/// The Nordland 64×32 summer→winter experiment (pixel descriptors, SPL,
/// the baseline and an ablation trained one epoch, pairwise, SeqSLAM, Delta
/// and HMM) from the fixture data, then again from the cache.
#[test]
fn reproduce_on_fixtures_writes_the_report_and_reuses_its_stages() {
    let t0 = Instant::now();
    let tmp = work_dir("reproduce");
    let (cache, mirror, out) = (
        tmp.path().join("data"),
        tmp.path().join("mirror"),
        tmp.path().join("results"),
    );
    std::fs::create_dir_all(&mirror).unwrap();
    let bin = snapshot_tools(&tmp.path().join("bin"));
    let env = (bin.as_path(), cache.as_path(), mirror.as_path());
    nordland_fixture(&cache);
    let flags = [
        "--skip-gardens-point",
        "--skip-timing",
        "--skip-sweeps",
        "--nordland-epochs",
        "1",
    ];
    let sections = ["## Table III", "## Table V", "## Ablations"];
    reproduce(env, &out, "first", &flags);
    eprintln!("first spl reproduce: {:.1} s", t0.elapsed().as_secs_f64());
    let first = check_reproduction(&out, "first", &sections);
    for stage in [
        "pixels-nordland",
        "train-nordland-summer-spl",
        "localize-nordland-summer-winter-spl",
        "match-nordland-summer-winter-seqslam-sad-pixels",
        "eval-nordland-summer-winter",
    ] {
        assert!(first.contains_key(stage), "no stage {stage}: {first:?}");
    }
    assert!(first.values().all(|s| s == "ran"), "{first:?}");
    // The fixture's winter is its summer darkened: the classical methods on
    // pixels find it (a check that ground truth and frames line up).
    let report = std::fs::read_to_string(out.join("first/REPORT.md")).unwrap();
    for row in table(&report, "## Table III").unwrap() {
        if ["Pairwise", "SeqSLAM-SAD-pixels"].contains(&row[0].as_str()) {
            let auc2 = ours(&row[1]).unwrap()[0];
            assert!(auc2 >= 90.0, "{}: AUC {auc2} % at ±2 frames", row[0]);
        }
    }

    let t1 = Instant::now();
    let log = reproduce(env, &out, "second", &flags);
    eprintln!("second spl reproduce: {:.1} s", t1.elapsed().as_secs_f64());
    let second = check_reproduction(&out, "second", &sections);
    assert_eq!(
        first.keys().collect::<Vec<_>>(),
        second.keys().collect::<Vec<_>>()
    );
    assert!(
        second.values().all(|s| s == "cached"),
        "the second run did not reuse every stage: {second:?}\n{log}"
    );
    assert!(!log.contains(" started ("), "{log}");
    let tables = |r: &str| table(r, "## Table III").unwrap();
    assert_eq!(
        tables(&report),
        tables(&std::fs::read_to_string(out.join("second/REPORT.md")).unwrap()),
        "the cached run reports other numbers"
    );
}

/// Gardens Point from extraction (spl-extract on 600 images at 224×224)
/// through the perturbation sweeps: ~6 minutes on 2 cores, so not run by
/// default (`cargo test --release -p spl-pipeline-tests -- --ignored`).
#[test]
#[ignore = "Gardens Point extracts 600 images at 224×224: ~6 minutes on 2 cores"]
fn reproduce_gardens_point_from_extraction() {
    let t0 = Instant::now();
    let tmp = work_dir("reproduce-gp");
    let (cache, mirror, out) = (
        tmp.path().join("data"),
        tmp.path().join("mirror"),
        tmp.path().join("results"),
    );
    std::fs::create_dir_all(&mirror).unwrap();
    let bin = snapshot_tools(&tmp.path().join("bin"));
    let env = (bin.as_path(), cache.as_path(), mirror.as_path());
    gardens_point_fixture(&cache);
    let flags = ["--skip-nordland", "--skip-timing", "--gp-epochs", "2"];
    reproduce(env, &out, "gp", &flags);
    eprintln!(
        "spl reproduce (Gardens Point): {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let sections = ["## Table III", "## Table IV", "## Table V", "## Ablations"];
    let stages = check_reproduction(&out, "gp", &sections);
    for stage in [
        "extract-gp-day_left",
        "extract-gp-night_right",
        "train-gp-day_left-spl",
        "localize-gp-dl-nr-spl",
        "eval-gp-dl-nr",
    ] {
        assert!(stages.contains_key(stage), "no stage {stage}: {stages:?}");
    }
    assert!(
        stages.keys().any(|s| s.starts_with("perturb-")),
        "{stages:?}"
    );
}

/// `spl run` on two folders of images (issue 19): 4:3 images, no positions,
/// ground truth as a `query,reference` CSV with two references per query;
/// the report says what it chose, its results table is what spl-eval
/// measured, and a second run reuses every stage.
#[test]
fn spl_run_on_two_image_folders_writes_its_report() {
    let tmp = work_dir("spl-run");
    let bin = snapshot_tools(&tmp.path().join("bin"));
    let frames = 20;
    let reference = write_traversal(&tmp.path().join("day"), frames, 0, 96, 72);
    let query = write_traversal(&tmp.path().join("night"), frames, 2, 96, 72);
    // Query j is at reference j and j + 1 (two correct places each).
    let gt: String = (0..frames)
        .flat_map(|j| {
            [
                format!("{j},{j}"),
                format!("{j},{}", (j + 1).min(frames - 1)),
            ]
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(
        tmp.path().join("gt.csv"),
        format!("query,reference\n{gt}\n"),
    )
    .unwrap();
    let out = tmp.path().join("results");
    assert_eq!(
        (reference.as_path(), query.as_path()),
        (
            tmp.path().join("day").as_path(),
            tmp.path().join("night").as_path()
        )
    );
    // As the README shows it (issue 29): folders relative to where it runs.
    let spl_run = |name: &str| {
        let mut c = std::process::Command::new(bin.join("spl"));
        c.env_remove("SPL_WEIGHTS")
            .current_dir(tmp.path())
            .args(["run", "--reference", "day", "--query", "night"])
            .args(["--ground-truth", "gt.csv", "--out", "results"])
            .args([
                "--epochs", "2", "--tw", "4", "--device", "cpu", "--run", name,
            ])
            .arg("--weights")
            .arg(default_weights())
            .arg("--bin-dir")
            .arg(&bin);
        String::from_utf8_lossy(&run_ok(&mut c).stderr).into_owned()
    };
    let t0 = Instant::now();
    let log = spl_run("first");
    eprintln!("first spl run: {:.1} s", t0.elapsed().as_secs_f64());
    assert!(log.contains("[spl run "), "{log}");
    let report = std::fs::read_to_string(out.join("first/REPORT.md")).unwrap();
    for said in [
        "# Sequential Place Learning — your route",
        "changes their aspect ratio by 25 %",
        "gt.csv lists them (indices of the images in natural order), exactly those (tolerance 0)",
        "none given, so only the learned model on descriptors alone (SPL-descriptors-only) runs",
        "NOT the paper's weights",
    ] {
        assert!(
            report.contains(said),
            "the report does not say `{said}`:\n{report}"
        );
    }
    let rows = table(&report, "## Results").expect("a results table");
    let labels: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        labels,
        [
            "SPL-descriptors-only",
            "Pairwise",
            "SeqSLAM-cosine",
            "SeqSLAM-SAD-pixels",
            "DD",
            "HMM",
            "ABLE",
            "OPR",
            "ISM",
            "MCN",
            "VPR",
            // No positions were given: the fusion filter on descriptors alone.
            "Fusion-descriptors-only"
        ]
    );
    // The table is what spl-eval measured, one decimal in percent.
    let eval_dir = std::fs::read_dir(out.join("cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("eval-route-")
        })
        .expect("the evaluation stage");
    let m = json(&eval_dir.join("metrics.json"));
    assert!(
        m["evaluation"]["ground_truth"]["detail"]
            .as_str()
            .unwrap()
            .contains(&format!(
                "{frames} of {frames} queries with a true reference, {} true references",
                2 * frames - 1
            )),
        "{}",
        m["evaluation"]["ground_truth"]
    );
    for (row, method) in rows
        .iter()
        .zip(m["evaluation"]["methods"].as_array().unwrap())
    {
        assert_eq!(row[0], method["label"].as_str().unwrap());
        let auc: f64 = row[1].parse().unwrap();
        assert!(
            (auc - 100.0 * method["auc"].as_f64().unwrap()).abs() <= 0.051,
            "{row:?}"
        );
    }
    // The fixture's night is its day darkened: single-frame matching finds it.
    let pairwise: f64 = rows[1][1].parse().unwrap();
    assert!(pairwise >= 80.0, "Pairwise AUC {pairwise} %");
    for f in [
        "figures/route-pr.png",
        "figures/route-strip.png",
        "record.json",
    ] {
        assert_file(&out.join("first").join(f));
    }

    // The same numbers by hand: each tool run as the README says, on the
    // report's query set.
    let hand = tmp.path().join("hand");
    for (name, dir) in [("day", &reference), ("night", &query)] {
        run_ok(
            tool("spl-extract")
                .arg("--weights")
                .arg(default_weights())
                .arg("--images")
                .arg(dir)
                .arg("--out")
                .arg(hand.join(format!("{name}.npy")))
                .args([
                    "--precision",
                    "fp32",
                    "--device",
                    "cpu",
                    "--threads",
                    "1",
                    "--quiet",
                ]),
        );
    }
    for (method, extra) in [
        ("pairwise", &[][..]),
        ("seqslam", &["--difference", "cosine", "--ds", "4"][..]),
    ] {
        run_ok(
            tool("spl-match")
                .arg(method)
                .args(extra)
                .arg("--reference")
                .arg(hand.join("day.npy"))
                .arg("--query")
                .arg(hand.join("night.npy"))
                .arg("--out")
                .arg(hand.join(method))
                .args(["--threads", "1", "--quiet"]),
        );
    }
    let queries: Vec<String> = m["evaluation"]["queries"]["indices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| q.to_string())
        .collect();
    run_ok(
        tool("spl-eval")
            .arg("evaluate")
            .arg(format!(
                "--method=Pairwise={}",
                hand.join("pairwise").display()
            ))
            .arg(format!(
                "--method=SeqSLAM-cosine={}",
                hand.join("seqslam").display()
            ))
            .arg("--ground-truth")
            .arg(tmp.path().join("gt.csv"))
            .args(["--queries", &queries.join(","), "--no-figures"])
            .arg("--out")
            .arg(hand.join("eval")),
    );
    let by_hand = json(&hand.join("eval/metrics.json"));
    for method in by_hand["evaluation"]["methods"].as_array().unwrap() {
        let label = method["label"].as_str().unwrap();
        let row = rows.iter().find(|r| r[0] == label).unwrap();
        let auc = 100.0 * method["auc"].as_f64().unwrap();
        assert!(
            (row[1].parse::<f64>().unwrap() - auc).abs() <= 0.051,
            "{label}: the report says {} % AUC, the tools by hand {auc:.2} %",
            row[1]
        );
    }

    let t1 = Instant::now();
    spl_run("second");
    eprintln!("second spl run: {:.1} s", t1.elapsed().as_secs_f64());
    let second = std::fs::read_to_string(out.join("second/REPORT.md")).unwrap();
    let statuses = stage_statuses(&second);
    assert_eq!(statuses.len(), 16, "{statuses:?}");
    assert!(statuses.values().all(|s| s == "cached"), "{statuses:?}");
    assert_eq!(table(&second, "## Results"), Some(rows));
}

/// Issue 29: a route of 10 images, run exactly as the README shows `spl
/// run` (relative folders, the default TW 10 and tolerance), gets a report:
/// the methods that a route this short cannot feed are listed as not run,
/// with why, and every other one is evaluated.
#[test]
fn spl_run_on_a_ten_image_route_reports_what_could_run() {
    let tmp = work_dir("spl-run-short");
    let bin = snapshot_tools(&tmp.path().join("bin"));
    write_traversal(&tmp.path().join("my_route/day"), 10, 0, 64, 48);
    write_traversal(&tmp.path().join("my_route/night"), 10, 2, 64, 48);
    let mut c = std::process::Command::new(bin.join("spl"));
    c.env_remove("SPL_WEIGHTS")
        .current_dir(tmp.path())
        .args([
            "run",
            "--reference",
            "my_route/day",
            "--query",
            "my_route/night",
        ])
        .args(["--out", "results", "--run", "short", "--device", "cpu"])
        .arg("--weights")
        .arg(default_weights())
        .arg("--bin-dir")
        .arg(&bin);
    run_ok(&mut c);
    let report = std::fs::read_to_string(tmp.path().join("results/short/REPORT.md")).unwrap();
    let rows = table(&report, "## Results").expect("a results table");
    let labels: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        labels,
        [
            "Pairwise",
            "HMM",
            "ABLE",
            "OPR",
            "ISM",
            "MCN",
            "VPR",
            "Fusion-descriptors-only"
        ]
    );
    for said in [
        "**The learned models on your route reference** — skipped: the reference has 10 frames, and training needs more than TW = 10",
        "**DD on day → night** — skipped: invalid parameter l = 16: a sequence of 16 frames is longer than the query traversal (10 frames)",
        "**SeqSLAM-cosine on day → night** — skipped: its sequence length is TW = 10 (`--tw`)",
        "**SeqSLAM-SAD-pixels on day → night** — skipped",
    ] {
        assert!(report.contains(said), "the report does not say `{said}`:\n{report}");
    }
    for row in &rows {
        let auc: f64 = row[1].parse().unwrap_or(f64::NAN);
        assert!((0.0..=100.0).contains(&auc), "{row:?}");
    }
}

/// Issue 31: `spl run` on `.npy` descriptors (the reference's float32, the
/// query's float64) gives exactly the numbers of `spl run` on the images
/// that made them — the learned models and every classical method that
/// reads descriptors — and says where the descriptors came from; the
/// method on pixels is listed as not run, and no weights are claimed.
#[test]
fn spl_run_on_descriptors_gives_the_numbers_of_the_images_that_made_them() {
    let tmp = work_dir("spl-run-descriptors");
    let bin = snapshot_tools(&tmp.path().join("bin"));
    let frames = 16;
    write_traversal(&tmp.path().join("day"), frames, 0, 64, 48);
    write_traversal(&tmp.path().join("night"), frames, 2, 64, 48);
    write_positions(&tmp.path().join("day.csv"), frames);
    write_positions(&tmp.path().join("night.csv"), frames);
    // The evaluation's metrics of a run into `out` with `sides`.
    let spl_run = |out: &str, sides: &[&str]| {
        let mut c = std::process::Command::new(bin.join("spl"));
        c.env_remove("SPL_WEIGHTS")
            .current_dir(tmp.path())
            .arg("run")
            .args(sides)
            .args(["--reference-positions", "day.csv"])
            .args(["--query-positions", "night.csv"])
            .args(["--out", out, "--run", "r", "--epochs", "2", "--tw", "4"])
            .args(["--device", "cpu", "--jobs", "2"])
            .arg("--weights")
            .arg(default_weights())
            .arg("--bin-dir")
            .arg(&bin);
        run_ok(&mut c);
        let report = std::fs::read_to_string(tmp.path().join(out).join("r/REPORT.md")).unwrap();
        let eval = stage_in(&tmp.path().join(out), "eval-route-").unwrap();
        (report, json(&eval.join("metrics.json")))
    };
    let (_, from_images) = spl_run("images", &["--reference", "day", "--query", "night"]);
    let extracted = |side: &str| {
        stage_in(
            &tmp.path().join("images"),
            &format!("extract-route-{side}-"),
        )
        .expect("the extraction stage")
        .join("descriptors.npy")
    };
    std::fs::copy(extracted("reference"), tmp.path().join("day.npy")).unwrap();
    let query = npy(&extracted("query")).mapv(f64::from);
    spl_core::npy::write_f64(&tmp.path().join("night.npy"), &query).unwrap();
    let (report, from_npy) = spl_run(
        "npy",
        &[
            "--reference-descriptors",
            "day.npy",
            "--query-descriptors",
            "night.npy",
        ],
    );
    assert!(
        stage_in(&tmp.path().join("npy"), "extract-").is_none(),
        "descriptors given were extracted"
    );
    let methods = |m: &serde_json::Value| -> Vec<(String, f64)> {
        m["evaluation"]["methods"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                (
                    m["label"].as_str().unwrap().to_string(),
                    m["auc"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    let want: Vec<(String, f64)> = methods(&from_images)
        .into_iter()
        .filter(|(label, _)| label != "SeqSLAM-SAD-pixels")
        .collect();
    assert_eq!(want.len(), 16, "{want:?}");
    assert_eq!(methods(&from_npy), want);
    assert_eq!(
        from_npy["evaluation"]["queries"],
        from_images["evaluation"]["queries"]
    );
    let dim = query.ncols();
    for said in [
        format!(
            "descriptors given: reference {}",
            tmp.path().join("day.npy").display()
        ),
        format!(
            "-d float32), query {}",
            tmp.path().join("night.npy").display()
        ),
        format!("{dim}-d float64)"),
        "**Weights**: none used (the descriptors were given, not extracted)".to_string(),
        "**SeqSLAM-SAD-pixels on day → night** — skipped: it reads the images themselves".into(),
        // The fusion rows name what they fuse: these descriptors, not a CNN's.
        "found online; the given descriptors only".into(),
    ] {
        assert!(
            report.contains(&said),
            "the report does not say `{said}`:\n{report}"
        );
    }
    assert!(!report.contains("NOT the paper's weights"), "{report}");
    assert!(!report.contains("the CNN descriptors"), "{report}");
}

/// The stage of `out`'s cache whose folder name starts with `prefix`.
fn stage_in(out: &Path, prefix: &str) -> Option<std::path::PathBuf> {
    std::fs::read_dir(out.join("cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.file_name().unwrap().to_string_lossy().starts_with(prefix))
}

/// `spl run --model NET.pt`: the route's descriptors come from a TorchScript
/// network (the 16-d fixture of spl-encoder's tests) instead of the weights,
/// every method reads them, and the report names the network, not weights.
#[test]
fn spl_run_with_a_torchscript_model_extracts_with_it() {
    let tmp = work_dir("spl-run-model");
    let bin = snapshot_tools(&tmp.path().join("bin"));
    let frames = 16;
    write_traversal(&tmp.path().join("day"), frames, 0, 64, 48);
    write_traversal(&tmp.path().join("night"), frames, 2, 64, 48);
    let model = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../spl-encoder/tests/fixtures/torchscript/tiny.pt");
    let mut c = std::process::Command::new(bin.join("spl"));
    c.current_dir(tmp.path())
        .args(["run", "--reference", "day", "--query", "night", "--model"])
        .arg(&model)
        .args(["--out", "out", "--run", "r", "--epochs", "2", "--tw", "4"])
        .args(["--device", "cpu", "--jobs", "2", "--bin-dir"])
        .arg(&bin);
    run_ok(&mut c);
    let out = tmp.path().join("out");
    let d = npy(&stage_in(&out, "extract-route-reference-")
        .unwrap()
        .join("descriptors.npy"));
    assert_eq!(d.dim(), (frames, 16), "the model's 16-d descriptors");
    let report = std::fs::read_to_string(out.join("r/REPORT.md")).unwrap();
    assert!(
        report.contains("TorchScript network torchscript:tiny.pt"),
        "{report}"
    );
    assert!(!report.contains("offline-imagenet-vgg16"), "{report}");
    let metrics = json(&stage_in(&out, "eval-route-").unwrap().join("metrics.json"));
    assert!(metrics["evaluation"]["methods"].as_array().unwrap().len() > 5);
}
