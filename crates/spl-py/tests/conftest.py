"""Shared fixtures of the pytest suite of the Python package `spl`.

The suite checks the package against the command-line tools it wraps: the
same inputs go through `spl.<method>` and `spl-match <method>` (and
`spl.evaluate` / `spl-eval evaluate`, `spl.perturb` / `spl-perturb`), and
the outputs must agree (integers exactly, floats within 1e-6 relative).
SPL_BIN names the folder of the release binaries (make test-python sets it).
"""

import csv
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
BIN = pathlib.Path(os.environ.get("SPL_BIN", ROOT / "target" / "release"))
GARDENS_POINT = ROOT / "data" / "cache" / "gardens_point"


def tool(name, *args, check=True):
    """Runs one of spl's binaries; returns the completed process."""
    exe = BIN / name
    if not exe.exists():
        pytest.fail(f"{exe} is missing: build the workspace (make build) or set SPL_BIN")
    p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        pytest.fail(f"{name} {' '.join(map(str, args))} failed:\n{p.stderr}")
    return p


def read_matches(path):
    """matches.csv as (best int64 with -1 for none, confidence float64 with NaN)."""
    best, conf = [], []
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["query", "reference", "score"], rows[0]
    for i, (q, r, s) in enumerate(rows[1:]):
        assert int(q) == i
        best.append(int(r) if r else -1)
        conf.append(float(s) if s else np.nan)
    return np.array(best, dtype=np.int64), np.array(conf, dtype=np.float64)


def assert_same(matches, out):
    """`matches` (spl.Matches) equals the run `spl-match` wrote into `out`."""
    best, conf = read_matches(out / "matches.csv")
    np.testing.assert_array_equal(matches.best, best)
    np.testing.assert_allclose(matches.confidence, conf, rtol=1e-6, atol=0, equal_nan=True)
    scores = np.load(out / "scores.npy")
    assert matches.scores.shape == scores.shape
    np.testing.assert_allclose(matches.scores, scores, rtol=1e-6, atol=0, equal_nan=True)
    run = json.loads((out / "run.json").read_text())
    assert matches.method == run["method"]
    assert matches.params == run["params"]


def route(n, dim, seed, noise=0.6):
    """A reference and a query of one route: a correlated random walk of
    descriptors, the query the reference seen again with noise."""
    rng = np.random.default_rng(seed)
    steps = rng.standard_normal((n, dim))
    reference = np.cumsum(steps, axis=0) / np.sqrt(np.arange(1, n + 1))[:, None] + 2.0
    query = reference + noise * rng.standard_normal((n, dim))
    return reference.astype(np.float32), query.astype(np.float32)


@pytest.fixture(scope="session")
def arrays(tmp_path_factory):
    """160 frames of 48-d descriptors, as arrays and as .npy files."""
    d = tmp_path_factory.mktemp("arrays")
    reference, query = route(160, 48, seed=7)
    np.save(d / "reference.npy", reference)
    np.save(d / "query.npy", query)
    return reference, query, d


@pytest.fixture(scope="session")
def image_folders(tmp_path_factory):
    """The first 40 frames of Gardens Point day_left and night_right (real
    images, from the data mirror make test fetches), as two folders."""
    if not (GARDENS_POINT / "day_left").is_dir():
        pytest.fail(f"{GARDENS_POINT} is missing: run make data-gardens_point")
    d = tmp_path_factory.mktemp("images")
    folders = []
    for side in ["day_left", "night_right"]:
        out = d / side
        out.mkdir()
        names = sorted(p.name for p in (GARDENS_POINT / side).glob("Image*.jpg"))[:40]
        for n in names:
            (out / n).symlink_to(GARDENS_POINT / side / n)
        folders.append(out)
    return folders
