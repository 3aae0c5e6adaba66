"""spl.evaluate against `spl-eval evaluate` on the same method outputs,
for every ground-truth form it reads."""

import json

import numpy as np
import pytest
import spl

from conftest import tool


def cli_metrics(tmp_path, methods, *flags):
    """metrics.json's methods (by label) of `spl-eval evaluate` on `methods`
    ({label: spl-match output folder})."""
    out = tmp_path / "eval"
    args = []
    for label, d in methods.items():
        args += ["--method", f"{label}={d}"]
    tool("spl-eval", "evaluate", *args, *flags, "--no-figures", "--out", out, "--force")
    e = json.loads((out / "metrics.json").read_text())["evaluation"]
    return {m["label"]: m for m in e["methods"]}, e


def assert_metrics(py, cli):
    assert py.auc == pytest.approx(cli["auc"], rel=1e-6, abs=0)
    assert py.r_at_100p == pytest.approx(cli["recall_at_100_precision"], rel=1e-6, abs=0)
    assert py.recall_at_1 == pytest.approx(cli["recall_at_1"], rel=1e-6, abs=0)
    points = cli["pr"]["points"]
    np.testing.assert_allclose(py.precision, [p["precision"] for p in points], rtol=1e-6)
    np.testing.assert_allclose(py.recall, [p["recall"] for p in points], rtol=1e-6)
    if cli["recall_at_k"] is None:
        assert py.recall_at_n is None
    else:
        assert py.recall_at_n == pytest.approx(dict(cli["recall_at_k"]), rel=1e-6)
    tol, auc = py.auc_vs_tolerance
    np.testing.assert_allclose(auc, [p["auc"] for p in cli["sweep"]], rtol=1e-6)
    assert py.to_dict()["table"] == cli["table"]


@pytest.fixture(scope="module")
def runs(arrays, tmp_path_factory):
    """Three methods' outputs, from spl-match (folders) and spl (Matches)."""
    reference, query, d = arrays
    out = tmp_path_factory.mktemp("runs")
    folders, matches = {}, {}
    for label, method, kwargs, flags in [
        ("seq", "seqslam", {"difference": "cosine"}, ["--difference", "cosine"]),
        ("dd", "delta", {}, []),
        ("pw", "pairwise", {}, []),
    ]:
        folders[label] = out / label
        tool("spl-match", method, "--reference", d / "reference.npy", "--query",
             d / "query.npy", "--out", out / label, "--quiet", *flags)
        matches[label] = getattr(spl, method)(reference, query, **kwargs)
    return folders, matches


@pytest.mark.parametrize("tolerance", [0, 2, 10])
def test_frame_tolerances_match_the_cli(runs, tmp_path, tolerance):
    folders, matches = runs
    cli, e = cli_metrics(tmp_path, folders, "--tolerance", tolerance)
    py = spl.evaluate(matches, tolerance)
    assert set(py) == set(cli)
    for label in cli:
        assert_metrics(py[label], cli[label])
        np.testing.assert_array_equal(py[label].queries, e["queries"]["indices"])


def test_one_method_gives_one_metrics_and_the_default_tolerance_is_noted(runs, tmp_path):
    folders, matches = runs
    cli, _ = cli_metrics(tmp_path, {"dd": folders["dd"]})
    m = spl.evaluate(matches["dd"])
    assert isinstance(m, spl.Metrics)
    # Labelled by the method's name when given alone.
    assert m.label == "delta"
    assert any("default" in n and "10 frames" in n for n in m.notes)
    assert_metrics(m, cli["dd"])


def test_options_match_the_cli(runs, tmp_path):
    folders, matches = runs
    cli, _ = cli_metrics(tmp_path, folders, "--tolerance", 3, "--queries", "all",
                         "--recall-k", "1,3", "--thresholds", "vpr-tutorial-linspace-100",
                         "--recall-denominator", "correct-best-matches", "--query-offset", 1)
    py = spl.evaluate(matches, 3, queries="all", recall_k=[1, 3],
                      thresholds="vpr-tutorial-linspace-100",
                      recall_denominator="correct-best-matches", query_offset=1)
    for label in cli:
        assert_metrics(py[label], cli[label])
    cli, _ = cli_metrics(tmp_path, folders, "--tolerance", 2, "--queries", "20..=99,120")
    py = spl.evaluate(matches, 2, queries="20..=99,120")
    for label in cli:
        assert_metrics(py[label], cli[label])
    assert len(py["dd"].queries) == 81
    py = spl.evaluate(matches, 2, queries=list(range(20, 100)) + [120])
    for label in cli:
        assert_metrics(py[label], cli[label])


def test_ground_truth_files_and_lists_match_the_cli(runs, tmp_path):
    folders, matches = runs
    n = len(matches["dd"])
    rng = np.random.default_rng(3)
    # Each query's true references: its own frame and, for some, a second one.
    lists = [[j] + ([j + 1] if j % 7 == 0 and j + 1 < n else []) for j in range(n)]
    lists[5] = []
    rows = [(q, r) for q, refs in enumerate(lists) for r in refs]
    csv_path = tmp_path / "gt.csv"
    csv_path.write_text("query,reference\n" + "".join(f"{q},{r}\n" for q, r in rows))
    # VPR-Bench's ground_truth_new.npy: an object array of rows [query, [references]].
    vpr = np.empty((n, 2), dtype=object)
    for q, refs in enumerate(lists):
        vpr[q, 0], vpr[q, 1] = q, np.array(refs, dtype=np.int64)
    npy_path = tmp_path / "ground_truth_new.npy"
    np.save(npy_path, vpr, allow_pickle=True)
    for path in [csv_path, npy_path]:
        for tol in [None, 1]:
            flags = ["--ground-truth", path] + ([] if tol is None else ["--tolerance", tol])
            cli, _ = cli_metrics(tmp_path, folders, *flags)
            for gt in [path, str(path), lists]:
                py = spl.evaluate(matches, tol, gt)
                for label in cli:
                    assert_metrics(py[label], cli[label])
    cli, _ = cli_metrics(tmp_path, folders, "--query-map", csv_path, "--tolerance", 2)
    py = spl.evaluate(matches, 2, query_map=csv_path)
    for label in cli:
        assert_metrics(py[label], cli[label])
    del rng


def test_positions_match_the_cli(runs, tmp_path):
    folders, matches = runs
    n = len(matches["dd"])
    rp = np.c_[np.arange(n) * 2.0, np.zeros(n)]
    qp = rp + np.random.default_rng(5).normal(0, 1.0, rp.shape)
    np.savetxt(tmp_path / "rp.csv", rp, delimiter=",", fmt="%.17g")
    np.save(tmp_path / "qp.npy", qp)
    cli, _ = cli_metrics(tmp_path, folders, "--ref-positions", tmp_path / "rp.csv",
                         "--query-positions", tmp_path / "qp.npy", "--metres", 5)
    for r, q in [(tmp_path / "rp.csv", tmp_path / "qp.npy"), (rp, qp)]:
        py = spl.evaluate(matches, reference_positions=r, query_positions=q, metres=5)
        for label in cli:
            assert_metrics(py[label], cli[label])
    # Latitude/longitude: about 11 m per 1e-4 degree of latitude.
    lat = np.c_[50 + np.arange(n) * 1e-4, np.full(n, 8.0)]
    np.savetxt(tmp_path / "lat_r.csv", lat, delimiter=",", fmt="%.17g")
    np.savetxt(tmp_path / "lat_q.csv", lat + 2e-6, delimiter=",", fmt="%.17g")
    cli, _ = cli_metrics(tmp_path, folders, "--ref-positions", tmp_path / "lat_r.csv",
                         "--query-positions", tmp_path / "lat_q.csv", "--metres", 25, "--lat-lon")
    py = spl.evaluate(matches, reference_positions=tmp_path / "lat_r.csv",
                      query_positions=tmp_path / "lat_q.csv", metres=25, lat_lon=True)
    for label in cli:
        assert_metrics(py[label], cli[label])


def test_relocalisation_matches_the_cli(runs, tmp_path):
    folders, matches = runs
    (tmp_path / "jumps.json").write_text(json.dumps({"jumps": [40, 100]}))
    cli, _ = cli_metrics(tmp_path, folders, "--tolerance", 2, "--jumps", tmp_path / "jumps.json",
                         "--relocalised-after", 5)
    py = spl.evaluate(matches, 2, jumps=[40, 100], relocalised_after=5)
    for label in cli:
        assert py[label].relocalisation == cli[label]["relocalisation"]


def test_your_own_matches_evaluate_like_a_matches_csv(runs, tmp_path):
    folders, matches = runs
    m = matches["seq"]
    mine = spl.Matches(m.best, m.confidence, method="mine")
    (tmp_path / "m").mkdir()
    lines = ["query,reference,score"] + [
        f"{q},{b},{c!r}" if b >= 0 else f"{q},," for q, (b, c) in
        enumerate(zip(m.best.tolist(), np.asarray(m.confidence, dtype=np.float32).tolist()))
    ]
    (tmp_path / "m" / "matches.csv").write_text("\n".join(lines) + "\n")
    cli, _ = cli_metrics(tmp_path, {"mine": tmp_path / "m"}, "--tolerance", 2,
                         "--n-reference", m.scores.shape[0])
    py = spl.evaluate(mine, 2, n_reference=m.scores.shape[0])
    assert_metrics(py, cli["mine"])
