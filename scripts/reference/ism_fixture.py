#!/usr/bin/env python3
"""Fixtures for spl's ISM (`crates/spl-baselines/src/ism.rs`) from the authors' own Python code.

Runs `ovysotska/image_sequence_matcher` (Vysotska et al., ICRA 2015; its `Graph.initFromMatrix`,
`Graph.computePath`, `Graph.getImageCorrespodences` and `path_tools.filterPath`, unchanged) on
small cost matrices and writes, per case, into OUT (default
`crates/spl-baselines/tests/fixtures/ism/`):

  CASE_cost.npy   float32 [reference x query]: the costs given to the reference code (transposed:
                  the code's cost matrix has one row per query image); every value is an exact
                  float32, so the code's float64 arithmetic sees exactly what Rust reads
  CASE_dist.npy   float64 [reference x query]: the code's accumulated cost `dist` of every node
  CASE.json       parameters; the code's outputs as it returns them (`correspondences` from
                  getImageCorrespodences, target node included, path order; `real` and `hidden`
                  from filterPath); `parent[r][q]`, the reference index of the parent that the
                  code's shortest-path search kept for node (q, r) (-1: the source, null: none);
                  `target_parent`, the last-row node the path ends at, and `total_cost`, the
                  code's accumulated cost at the target (null for both: no path)

The code keeps `dist` and its parent map `p` local to `topological_sorting.shortestPath`; this
driver reads them from that function's frame as it returns (`sys.setprofile`), without changing
the code. The `descriptors` case also writes CASE_reference.npy and CASE_query.npy (float32
[frames x dim]) and CASE_similarity.npy (float32 [reference x query], their cosine similarity s,
computed in float64 and rounded), and gives the code the costs 1 / max(s, 1e-9) in float64 (the
reference code itself takes costs only).

Usage: ism_fixture.py REFERENCE_CHECKOUT [OUT]
REFERENCE_CHECKOUT is a work tree of the reference repository (this script fetches nothing). The
reference imports matplotlib (it plots), so the interpreter needs numpy and matplotlib; MPLBACKEND
is set to Agg. Its own prints are silenced.

Timing mode: ism_fixture.py REFERENCE_CHECKOUT --time N [N ...] times the code (graph building
and shortest path, wall and CPU time) on random N x N cost matrices, fan-out 5, and prints one
line per size. The code holds its graph as Python dicts of tuples: about 1.8 GB at N = 1,000.
"""
import contextlib
import io
import json
import os
import platform
import sys
import time

import numpy as np


def load_reference(checkout):
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.path.insert(0, os.path.abspath(checkout))
    from src.graph import Graph  # noqa: E402
    import src.path_tools as path_tools  # noqa: E402
    import src.topological_sorting as topological_sorting  # noqa: E402

    return Graph, path_tools, topological_sorting


def run_reference(ref, cost_rq, fan_out, non_matching_cost):
    """The code on a [reference x query] cost matrix; returns its outputs and its search state."""
    Graph, path_tools, ts = ref
    cost = np.ascontiguousarray(cost_rq.T.astype(np.float64))  # rows = query images
    captured = {}

    def profiler(frame, event, _arg):
        if event == "return" and frame.f_code is ts.shortestPath.__code__:
            captured["dist"] = dict(frame.f_locals["dist"])
            captured["p"] = dict(frame.f_locals["p"])

    with contextlib.redirect_stdout(io.StringIO()):
        graph = Graph()
        graph.initFromMatrix(cost, fan_out)
        sys.setprofile(profiler)
        try:
            graph.computePath()
        finally:
            sys.setprofile(None)
        correspondences = graph.getImageCorrespodences()
        real, hidden = path_tools.filterPath(cost, correspondences, non_matching_cost)
    rows, cols = cost.shape
    dist = np.empty((cols, rows))
    parent = [[None] * rows for _ in range(cols)]
    for q in range(rows):
        for r in range(cols):
            node = q * cols + r
            dist[r, q] = captured["dist"][node]
            p = captured["p"][node]
            if p is None:
                parent[r][q] = None
            elif p == -1:
                parent[r][q] = -1
            else:
                pq, pr = divmod(p, cols)
                assert pq == q - 1, (q, r, p)
                parent[r][q] = int(pr)
    target = rows * cols
    tp = captured["p"][target]
    target_parent = None if tp is None else int(tp - (rows - 1) * cols)

    def pairs(a):
        return [[int(x) for x in row] for row in np.asarray(a).reshape(-1, 2)] if len(a) else []

    return {
        "correspondences": pairs(correspondences),
        "real": pairs(real),
        "hidden": pairs(hidden),
        "target_parent": target_parent,
        # JSON has no infinity: null when no path reaches the target.
        "total_cost": (float(captured["dist"][target])
                       if np.isfinite(captured["dist"][target]) else None),
    }, dist, parent


def planted(rng, n_ref, n_q, start, steps, lo=4.0, hi=10.0, path_lo=0.5, path_hi=2.0):
    """Uniform costs in [lo, hi) with a cheap path r(q) = start + cumulative steps."""
    c = rng.uniform(lo, hi, size=(n_ref, n_q)).astype(np.float32)
    places = [start]
    for q in range(1, n_q):
        places.append(places[-1] + steps[(q - 1) % len(steps)])
    for q, r in enumerate(places):
        c[r, q] = np.float32(rng.uniform(path_lo, path_hi))
    return c, places


def cases(rng, checkout):
    out = {}
    # A path at varying speed (stops, steps of 1 to 3, a step back) within the fan-out of 5.
    c, places = planted(rng, 30, 24, 3, [1, 0, 2, 1, 3, -1, 1, 1])
    out["planted"] = dict(cost=c, fan_out=5, non_matching_cost=3.0, planted=places,
                          note="path at varying speed within the reference window r-5 ... r+4")
    # The path loses its cheap nodes for queries 12..17: those nodes become hidden (cost >= 3).
    c, places = planted(rng, 32, 24, 2, [1])
    for q in range(12, 18):
        c[places[q], q] = np.float32(rng.uniform(4.0, 10.0))
    out["nonmatching"] = dict(cost=c, fan_out=3, non_matching_cost=3.0, planted=places,
                              note="queries 12-17 have no cheap node: hidden stretch")
    # Fan-out 1: the code's window is r-1 ... r, so a path that moves forward cannot be followed.
    c, places = planted(rng, 12, 10, 1, [1])
    out["fanout1"] = dict(cost=c, fan_out=1, non_matching_cost=3.0, planted=places,
                          note="fan-out 1: the code's window r-1 ... r allows no forward move")
    # Steps of +K = +2: the code's window allows at most +1 forward.
    c, places = planted(rng, 25, 10, 1, [2])
    out["forward_by_k"] = dict(cost=c, fan_out=2, non_matching_cost=3.0, planted=places,
                               note="path moves +K per frame; the code reaches only +K-1")
    # Fan-out far beyond the reference: every node reaches every place of the next frame.
    c = rng.uniform(1.0, 10.0, size=(8, 10)).astype(np.float32)
    out["wide_fanout"] = dict(cost=c, fan_out=50, non_matching_cost=3.0,
                              note="fan-out 50 over 8 places: the path is each column's minimum")
    # A path through (query 0, reference 0): node index 0, which the code's read-back drops.
    c, places = planted(rng, 15, 12, 0, [1])
    out["origin"] = dict(cost=c, fan_out=2, non_matching_cost=3.0, planted=places,
                         note="path starts at node 0 = (query 0, reference 0)")
    # Integer costs: many ties, which the code breaks by the first parent and the first end.
    c = rng.integers(1, 4, size=(10, 12)).astype(np.float32)
    c[0, 0] = np.float32(9.0)
    out["ties"] = dict(cost=c, fan_out=2, non_matching_cost=2.0,
                       note="costs in {1, 2, 3}: ties everywhere")
    # A wall of +inf: at query 4 only place 9 is usable, so nodes of query 5 far from it keep
    # no parent and stay at +inf.
    c = rng.uniform(1.0, 5.0, size=(12, 10)).astype(np.float32)
    c[:, 4] = np.inf
    c[9, 4] = np.float32(2.0)
    c[0, 0] = np.float32(9.0)
    out["wall"] = dict(cost=c, fan_out=2, non_matching_cost=3.0,
                       note="column 4 is +inf except place 9: unreachable nodes after it")
    # A whole query frame at +inf: no path at all.
    c = rng.uniform(1.0, 5.0, size=(6, 5)).astype(np.float32)
    c[:, 2] = np.inf
    out["blocked"] = dict(cost=c, fan_out=2, non_matching_cost=3.0,
                          note="query 2 is +inf everywhere: no path")
    # One query frame: the path is that column's minimum.
    c = rng.uniform(1.0, 5.0, size=(9, 1)).astype(np.float32)
    c[0, 0] = np.float32(6.0)
    out["single_query"] = dict(cost=c, fan_out=5, non_matching_cost=3.0,
                               note="one query frame")
    # One reference place: every query matches it (node 0 again for query 0).
    c = rng.uniform(1.0, 5.0, size=(1, 6)).astype(np.float32)
    out["single_reference"] = dict(cost=c, fan_out=5, non_matching_cost=3.0,
                                   note="one reference place; the path starts at node 0")
    # Descriptors: costs 1 / max(cosine, 1e-9) of float32 descriptors, computed in float64.
    n_ref, dim = 32, 16
    reference = rng.standard_normal((n_ref, dim)).astype(np.float32)
    steps = [1, 1, 2, 0, 1, 3, 1, -1, 1, 2]
    places = [2]
    for q in range(1, 20):
        places.append(places[-1] + steps[(q - 1) % len(steps)])
    query = (reference[places] + 0.4 * rng.standard_normal((len(places), dim))).astype(np.float32)
    r64 = reference.astype(np.float64)
    q64 = query.astype(np.float64)
    cos = (r64 / np.linalg.norm(r64, axis=1, keepdims=True)) @ (
        q64 / np.linalg.norm(q64, axis=1, keepdims=True)).T
    similarity = cos.astype(np.float32)
    cost64 = 1.0 / np.maximum(similarity.astype(np.float64), 1e-9)
    out["descriptors"] = dict(cost=cost64, fan_out=5, non_matching_cost=6.0, planted=places,
                              reference=reference, query=query, similarity=similarity,
                              note="costs 1/max(s, 1e-9) in float64 of the float32 cosine "
                                   "similarity s of the descriptors")
    # A crop of the reference repository's own example (data/example_cost_matrix.txt, demo.sh's
    # fan-out 5 and non-matching cost 6.0): its first 30 query images x first 30 reference images.
    example = np.loadtxt(os.path.join(checkout, "data", "example_cost_matrix.txt"))
    out["example_crop"] = dict(cost=example[:30, :30].T.astype(np.float32), fan_out=5,
                               non_matching_cost=6.0,
                               note="data/example_cost_matrix.txt rows 0-29 (queries), "
                                    "columns 0-29 (references), rounded to float32")
    return out


def write_fixtures(checkout, out_dir):
    ref = load_reference(checkout)
    rng = np.random.default_rng(20150526)
    os.makedirs(out_dir, exist_ok=True)
    index = {}
    for name, case in cases(rng, checkout).items():
        cost = case["cost"]
        if cost.dtype == np.float32:
            np.save(os.path.join(out_dir, f"{name}_cost.npy"), np.ascontiguousarray(cost))
            given = cost.astype(np.float64)
        else:
            given = cost  # descriptors: float64 costs, not stored (Rust recomputes them)
        outputs, dist, parent = run_reference(ref, given, case["fan_out"],
                                              case["non_matching_cost"])
        np.save(os.path.join(out_dir, f"{name}_dist.npy"), np.ascontiguousarray(dist))
        for side in ("reference", "query", "similarity"):
            if side in case:
                np.save(os.path.join(out_dir, f"{name}_{side}.npy"), case[side])
        record = {
            "case": name,
            "note": case["note"],
            "shape": [int(given.shape[0]), int(given.shape[1])],
            "fan_out": case["fan_out"],
            "non_matching_cost": case["non_matching_cost"],
            "planted": case.get("planted"),
            "reference_output": outputs,
            "parent": parent,
        }
        with open(os.path.join(out_dir, f"{name}.json"), "w") as f:
            json.dump(record, f, separators=(",", ":"))
            f.write("\n")
        index[name] = len(outputs["correspondences"])
    print(f"python {platform.python_version()}, numpy {np.__version__}")
    for name, n in index.items():
        print(f"{name}: {n} correspondences (target included)")


def time_reference(checkout, sizes):
    Graph, _, _ = load_reference(checkout)
    rng = np.random.default_rng(7)
    print(f"python {platform.python_version()}, numpy {np.__version__}")
    for n in sizes:
        cost = rng.uniform(1.0, 10.0, size=(n, n))
        with contextlib.redirect_stdout(io.StringIO()):
            t0, c0 = time.perf_counter(), time.process_time()
            graph = Graph()
            graph.initFromMatrix(cost, 5)
            t1 = time.perf_counter()
            graph.computePath()
            graph.getImageCorrespodences()
            t2, c2 = time.perf_counter(), time.process_time()
        print(f"n={n}: build {t1 - t0:.2f} s, path {t2 - t1:.2f} s, total {t2 - t0:.2f} s wall, "
              f"{c2 - c0:.2f} s CPU", flush=True)
        del graph


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args:
        sys.exit(__doc__)
    if len(args) >= 2 and args[1] == "--time":
        time_reference(args[0], [int(a) for a in args[2:]])
    else:
        here = os.path.dirname(os.path.abspath(__file__))
        default = os.path.join(here, "..", "..", "crates", "spl-baselines", "tests", "fixtures",
                               "ism")
        write_fixtures(args[0], os.path.normpath(args[1] if len(args) > 1 else default))
