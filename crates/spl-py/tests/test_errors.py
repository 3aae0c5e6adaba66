"""Bad input raises spl.SplError with the CLI's message; the GIL is released."""

import re
import threading
import time

import numpy as np
import pytest
import spl

from conftest import route, tool


def cli_error(*args):
    p = tool("spl-match", *args, check=False)
    assert p.returncode != 0
    return p.stderr


@pytest.mark.parametrize(
    "method,kwargs,flags",
    [
        ("seqslam", {"ds": 9}, ["--ds", 9]),
        ("hmm", {"p_advance": 1.5}, ["--p-advance", 1.5]),
        ("delta", {"l": 7}, ["--l", 7]),
        ("fusion", {"jump": 1.0}, ["--jump", 1.0]),
        ("fusion", {"hub_frames": -1.0}, ["--hub-frames", -1.0]),
        ("mcn", {"sparsity": 0.0}, ["--sparsity", 0.0]),
    ],
)
def test_bad_parameters_give_the_cli_message(arrays, tmp_path, method, kwargs, flags):
    reference, query, d = arrays
    with pytest.raises(spl.SplError) as e:
        getattr(spl, method)(reference, query, **kwargs)
    stderr = cli_error(method, "--reference", d / "reference.npy", "--query", d / "query.npy",
                       "--out", tmp_path / "o", "--quiet", *flags)
    # The CLI names the flag (--p-advance), Python the argument (p_advance); the rest is the same.
    as_python = re.sub(r"--([a-z][a-z-]*)", lambda f: f.group(1).replace("-", "_"), stderr)
    assert str(e.value) in as_python, (str(e.value), stderr)
    assert isinstance(e.value, ValueError)


def test_bad_arrays_are_named(arrays):
    reference, query, _ = arrays
    bad = query.copy()
    bad[3, 5] = np.nan
    with pytest.raises(spl.SplError, match="query"):
        spl.pairwise(reference, bad)
    with pytest.raises(spl.SplError, match=r"expected shape \[frames, 48\], got \[160, 10\]"):
        spl.pairwise(reference, query[:, :10])
    with pytest.raises(spl.SplError, match="2-D array"):
        spl.pairwise(reference, np.zeros(5))
    with pytest.raises(spl.SplError, match="possible values"):
        spl.seqslam(reference, query, window="sideways")
    with pytest.raises(spl.SplError, match="reference and query"):
        spl.seqslam(reference)
    with pytest.raises(spl.SplError):
        spl.seqslam(matrix=np.ones((10, 10), np.float32), matrix_kind="distances")
    with pytest.raises(spl.SplError, match="/no/such/folder"):
        spl.delta(reference, "/no/such/folder")
    with pytest.raises(spl.SplError, match="positions"):
        spl.fusion(reference, query, no_vision=True)


def test_bad_ground_truth_is_named(arrays):
    reference, query, _ = arrays
    m = spl.pairwise(reference, query)
    with pytest.raises(spl.SplError, match="lists no correct reference"):
        spl.evaluate(m, ground_truth=[[] for _ in range(len(m))])
    with pytest.raises(spl.SplError, match="reference 9999 is listed"):
        spl.evaluate(m, ground_truth=[[9999]] + [[0]] * (len(m) - 1))
    with pytest.raises(spl.SplError, match="cannot be used with"):
        spl.evaluate(m, 2, reference_positions=np.zeros((160, 2)),
                     query_positions=np.zeros((160, 2)), metres=1)
    with pytest.raises(spl.SplError, match="needs query_positions and metres"):
        spl.evaluate(m, reference_positions=np.zeros((160, 2)))
    with pytest.raises(spl.SplError, match="reference_positions: 10 rows, but the methods' reference has 160 frames"):
        spl.evaluate(m, reference_positions=np.zeros((10, 2)), query_positions=np.zeros((160, 2)),
                     metres=1)
    with pytest.raises(spl.SplError, match="spl.Matches"):
        spl.evaluate({"a": 3})
    with pytest.raises(spl.SplError, match="NaN"):
        spl.Matches([0, 1], [0.5, float("nan")])


def test_the_gil_is_released_while_spl_works():
    """A Python thread keeps running while another thread is inside spl: with
    the GIL held, the main thread's loop would stop for each whole call."""
    reference, query = route(2500, 512, seed=1)
    spl.pairwise(reference[:50], query[:50])  # warm up
    done = threading.Event()
    calls = []

    def work():
        while sum(calls) < 1.0 or len(calls) < 2:
            t = time.perf_counter()
            spl.seqslam(reference, query, difference="cosine")
            calls.append(time.perf_counter() - t)
        done.set()

    worker = threading.Thread(target=work)
    ticks = []
    worker.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    shortest = min(calls)
    gaps = np.diff(ticks)
    assert shortest > 0.02, f"a call took {shortest:.3f} s, too short to tell"
    # Held GIL: gaps as long as a call. Released: gaps of about 1 ms.
    assert gaps.max() < 0.5 * shortest, (gaps.max(), calls)
