"""Each matcher of spl.* against `spl-match` on the same inputs."""

import numpy as np
import pytest
import spl

from conftest import assert_same, tool

# (function, subcommand, keyword arguments, the same as CLI flags)
CASES = [
    ("pairwise", {}, []),
    ("pairwise", {"metric": "l2"}, ["--metric", "l2"]),
    ("seqslam", {"difference": "cosine"}, ["--difference", "cosine"]),
    (
        "seqslam",
        {"ds": 6, "vmin": 0.9, "vmax": 1.1, "r_window": 4, "window": "causal", "difference": "l2",
         "no_contrast": True},
        ["--ds", 6, "--vmin", 0.9, "--vmax", 1.1, "--r-window", 4, "--window", "causal",
         "--difference", "l2", "--no-contrast"],
    ),
    ("delta", {}, []),
    ("delta", {"l": 8}, ["--l", 8]),
    ("hmm", {"difference": "cosine"}, ["--difference", "cosine"]),
    ("hmm", {"difference": "cosine", "length": 6, "max_step": 3, "p_advance": 0.7,
             "no_place_prior": True}, ["--difference", "cosine", "--length", 6, "--max-step", 3,
                                       "--p-advance", 0.7, "--no-place-prior"]),
    ("able", {}, []),
    ("able", {"length": 5, "distance": "cosine"}, ["--length", 5, "--distance", "cosine"]),
    ("opr", {}, []),
    ("opr", {"fan_out": 3, "output": "online"}, ["--fan-out", 3, "--output", "online"]),
    ("vpr", {}, []),
    ("ism", {}, []),
    ("ism", {"fan_out": 2, "fan_out_window": "symmetric"},
     ["--fan-out", 2, "--fan-out-window", "symmetric"]),
    ("mcn", {"projection_dim": 256}, ["--projection-dim", 256]),
    ("mcn", {"projection_dim": 128, "projection": "gaussian", "seed": 3},
     ["--projection-dim", 128, "--projection", "gaussian", "--seed", 3]),
    ("fusion", {}, []),
    ("fusion", {"jump": 0.01, "speeds": [1.0], "speed_prior": [1.0]},
     ["--jump", 0.01, "--speeds", "1", "--speed-prior", "1"]),
    ("fusion", {"hub_frames": 0}, ["--hub-frames", 0]),
    ("fusion", {"hub_frames": 40}, ["--hub-frames", 40]),
    ("fusion", {"similarity_dim": 8, "rescore": 4}, ["--similarity-dim", 8, "--rescore", 4]),
]


@pytest.mark.parametrize("method,kwargs,flags", CASES)
def test_each_matcher_equals_spl_match(arrays, tmp_path, method, kwargs, flags):
    reference, query, d = arrays
    out = tmp_path / "out"
    tool("spl-match", method, "--reference", d / "reference.npy", "--query", d / "query.npy",
         "--out", out, "--quiet", *flags)
    m = getattr(spl, method)(reference, query, **kwargs)
    assert_same(m, out)
    assert len(m) == query.shape[0]


def test_float64_inputs_are_used_as_float32(arrays, tmp_path):
    reference, query, d = arrays
    a = spl.delta(reference.astype(np.float64), query.astype(np.float64))
    b = spl.delta(reference, query)
    np.testing.assert_array_equal(a.best, b.best)
    np.testing.assert_array_equal(a.scores, b.scores)


def test_fusion_with_positions_equals_spl_match(arrays, tmp_path):
    reference, query, d = arrays
    n = reference.shape[0]
    rp = np.c_[np.arange(n, dtype=np.float64), np.zeros(n)]
    rng = np.random.default_rng(1)
    qp = rp + rng.normal(0, 3.0, rp.shape)
    np.savetxt(d / "rp.csv", rp, delimiter=",", fmt="%.17g")
    np.savetxt(d / "qp.csv", qp, delimiter=",", fmt="%.17g")
    for kwargs, flags in [({}, []), ({"no_vision": True}, ["--no-vision"])]:
        out = tmp_path / f"out{len(flags)}"
        tool("spl-match", "fusion", "--reference", d / "reference.npy", "--query",
             d / "query.npy", "--reference-positions", d / "rp.csv", "--query-positions",
             d / "qp.csv", "--out", out, "--quiet", *flags)
        # Positions as arrays and as the files the CLI read.
        assert_same(spl.fusion(reference, query, reference_positions=rp, query_positions=qp,
                               **kwargs), out)
        assert_same(spl.fusion(reference, query, reference_positions=d / "rp.csv",
                               query_positions=str(d / "qp.csv"), **kwargs), out)


@pytest.mark.parametrize("method,kind", [("pairwise", "similarity"), ("seqslam", "difference"),
                                         ("hmm", "difference"), ("able", "difference"),
                                         ("opr", "similarity"), ("ism", "similarity"),
                                         ("ism", "difference")])
def test_a_precomputed_matrix_equals_spl_match(arrays, tmp_path, method, kind):
    reference, query, d = arrays
    r = reference / np.linalg.norm(reference, axis=1, keepdims=True)
    q = query / np.linalg.norm(query, axis=1, keepdims=True)
    s = (r @ q.T).astype(np.float32)
    matrix = s if kind == "similarity" else (1.0 - s).astype(np.float32)
    np.save(tmp_path / "m.npy", matrix)
    out = tmp_path / "out"
    tool("spl-match", method, "--matrix", tmp_path / "m.npy", "--matrix-kind", kind, "--out", out,
         "--quiet")
    assert_same(getattr(spl, method)(matrix=matrix, matrix_kind=kind), out)


def test_seqslam_on_images_equals_spl_match(image_folders, tmp_path):
    ref, qry = image_folders
    out = tmp_path / "out"
    tool("spl-match", "seqslam", "--reference", ref, "--query", qry, "--resize", "64x32",
         "--ds", 6, "--r-window", 4, "--out", out, "--quiet")
    m = spl.seqslam(ref, str(qry), resize=(64, 32), ds=6, r_window=4)
    assert_same(m, out)
    rows = spl.pixels(ref, resize=(64, 32))
    assert rows.shape == (40, 64 * 32) and rows.dtype == np.float32
    assert_same(spl.seqslam(rows, spl.pixels(qry, resize=(64, 32)), ds=6, r_window=4), out)


def test_the_streaming_filter_steps_to_the_batch_result(arrays):
    reference, query, _ = arrays
    batch = spl.fusion(reference, query)
    f = spl.FusionFilter(reference)
    assert f.n_places == reference.shape[0]
    for t in range(query.shape[0]):
        place, confidence = f.step(query[t])
        # The batch takes the similarities from one matrix product, a step from
        # one dot product per place: equal up to float32 rounding.
        assert place == batch.best[t]
        assert confidence == pytest.approx(batch.confidence[t], rel=1e-4)
        np.testing.assert_allclose(f.posterior, batch.scores[:, t], rtol=1e-3, atol=1e-6)
    assert f.model_weights.sum() == pytest.approx(1.0)


def test_matches_are_immutable_copies(arrays):
    reference, query, _ = arrays
    m = spl.pairwise(reference, query)
    with pytest.raises(ValueError):
        m.scores[0, 0] = 1.0
    b = m.best
    b[:] = 0
    assert (m.best != 0).any()
