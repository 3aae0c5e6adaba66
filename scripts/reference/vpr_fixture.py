#!/usr/bin/env python3
"""Fixtures for a VPR baseline (Vysotska & Stachniss, IROS 2017 PPNIV workshop) from the authors' C++.

Runs the authors' code `PRBonn/vpr_relocalization` (online lazy graph search with relocalisation by
"dimensions hashing"), compiled unmodified with the small driver `scripts/reference/vpr/vpr_driver.cpp`
(see `crates/spl-baselines/tests/fixtures/vpr/README.md` for the exact build command), on small
synthetic descriptor sequences, and writes, per case, into OUT (default
`crates/spl-baselines/tests/fixtures/vpr/`):

  reference.npy       float32 [reference frames x dim], non-negative descriptors (all cases)
  CASE_query.npy      float32 [query frames x dim]
  CASE.json           parameters, the planted ground truth and the code's outputs (see README.md)

The descriptors are handed to the code as OverFeat-style text files (`1 1 DIM` then the values),
one per frame, each value printed as the exact decimal of its float32 (`%.17g` of the float64
conversion) and with no trailing whitespace: the code's `CnnFeature::loadFromFile` loops on
`!in.eof()` and appends an extra (uninitialised) value when a file ends in whitespace.

Usage: vpr_fixture.py DRIVER_BINARY [OUT]
The random inputs come from `numpy.random.default_rng(20171001)` (reference, follow's speeds) and
`default_rng(20171001 + 1 + case number)` (each case's query): the command rewrites the same files.
"""
import json
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

DIM = 64
N_REF = 60
N_QUERY = 50
FAN_OUT = 5  # examples/config_file.yaml: fanOut: 5
EXPANSION_RATE = 0.7  # expansionRate: 0.7
NON_MATCH_COST = 3.7  # nonMatchCost: 3.7
SEED = 20171001

# Descriptor model: an AR(1) walk z along the reference route (neighbouring places look alike),
# made sparse and non-negative like a ReLU layer, plus a floor so no two descriptors are orthogonal
# (the code gives cost DBL_MAX below similarity 1e-9; these fixtures stay clear of that).
AR = 0.85
THRESH = 1.2
FLOOR = 0.01
NOISE = 0.4  # appearance change between the traversals
# The reference route never activates the last NEW_DIMS dimensions (they stay at the floor, so they
# are never set in the binarised reference and are absent from the inverted index); the "new
# places" of a query activate mostly those dimensions, like things never seen on the route.
NEW_DIMS = 16


def sparse(z):
    return np.maximum(z - THRESH, 0.0) + FLOOR


def route(rng, n):
    z = np.empty((n, DIM))
    z[0] = rng.standard_normal(DIM)
    for i in range(1, n):
        z[i] = AR * z[i - 1] + np.sqrt(1 - AR * AR) * rng.standard_normal(DIM)
    z[:, DIM - NEW_DIMS:] = -10.0
    return z


def new_place(rng, weak):
    """A place off the route: route dimensions pushed down by `weak`, new dimensions up."""
    z = rng.standard_normal(DIM)
    z[: DIM - NEW_DIMS] -= weak
    z[DIM - NEW_DIMS:] = 1.3 * z[DIM - NEW_DIMS:] + 0.5
    return z


def make_case(rng, z_ref, truth):
    """Query descriptors for a planted path: truth[q] = reference place, or None (a new place)."""
    q = np.empty((len(truth), DIM))
    k = 0
    for i, r in enumerate(truth):
        if r is None:
            # alternately weakly and strongly off the route (some share binarised dimensions
            # with the reference, some share none: the hashing then returns no candidate)
            base = new_place(rng, 0.8 if k % 2 == 0 else 2.0)
            k += 1
        else:
            base = z_ref[r]
        q[i] = sparse(base + NOISE * rng.standard_normal(DIM)) * rng.uniform(0.5, 2.0)
    return q.astype(np.float32)


def write_features(folder, x):
    os.makedirs(folder)
    for i, row in enumerate(x):
        vals = " ".join("%.17g" % float(v) for v in row)
        with open(os.path.join(folder, "frame_%04d.txt" % i), "w") as f:
            f.write("1 1 %d\n%s" % (x.shape[1], vals))  # no trailing newline (see docstring)


def read_path(fname):
    rows = []
    with open(fname) as f:
        for line in f:
            if line.strip():
                q, r, s = (int(t) for t in line.split())
                rows.append([q, r, s])
    return rows


def parse_log(text):
    """Relocalisations (and their candidates) and LOST decisions from the code's own prints."""
    reloc = []
    lost_after = []
    current = None
    for line in text.splitlines():
        m = re.match(r"\[DEBUG\]\[OnlineLocalizer\] Checking image (\d+)", line)
        if m:
            current = int(m.group(1))
            continue
        if line.startswith("[INFO][OnlineLocalizer] RELOCALIZATION"):
            reloc.append({"query": current, "candidates": [], "costs": [], "none_found": False})
            continue
        m = re.match(r"\[INFO\]\[Node\] qu: (-?\d+); ref: (-?\d+); cost: (\S+)", line)
        if m and reloc and reloc[-1]["query"] == current:
            assert int(m.group(1)) == current
            reloc[-1]["candidates"].append(int(m.group(2)))
            reloc[-1]["costs"].append(float(m.group(3)))
            continue
        if line.startswith("[DEBUG] No similar images found"):
            reloc[-1]["none_found"] = True
            continue
        if line == "LOST":
            lost_after.append(current)
    for r in reloc:  # the code prints them in unordered_set order
        order = np.argsort(r["candidates"], kind="stable")
        r["candidates"] = [r["candidates"][i] for i in order]
        r["costs"] = [r["costs"][i] for i in order]
    return reloc, lost_after


def run_driver(driver, work, index, n_query):
    path_out = os.path.join(work, "path_%s.txt" % os.path.basename(index))
    online_out = os.path.join(work, "online_%s.txt" % os.path.basename(index))
    cmd = [driver, "match", os.path.join(work, "ref") + "/", os.path.join(work, "qu") + "/", index,
           str(FAN_OUT), repr(EXPANSION_RATE), repr(NON_MATCH_COST), str(n_query),
           os.path.join(work, "no_similar_places.txt"), path_out, online_out]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    path = sorted(read_path(path_out))
    online = read_path(online_out)
    reloc, lost = parse_log(res.stdout)
    return path, online, reloc, lost


def run_case(driver, name, ref, query, truth, out):
    with tempfile.TemporaryDirectory() as work:
        write_features(os.path.join(work, "ref"), ref)
        write_features(os.path.join(work, "qu"), query)
        hash_txt = os.path.join(work, "hash.txt")
        subprocess.run([driver, "hash", os.path.join(work, "ref") + "/", hash_txt],
                       capture_output=True, check=True)
        path, online, reloc, lost = run_driver(driver, work, "memory", len(query))
        fpath, fonline, freloc, flost = run_driver(driver, work, hash_txt, len(query))
    assert [p[0] for p in path] == list(range(len(query)))
    np.save(os.path.join(out, name + "_query.npy"), query)
    doc = {
        "params": {"fan_out": FAN_OUT, "expansion_rate": EXPANSION_RATE,
                   "non_match_cost": NON_MATCH_COST, "lost_window": 5, "lost_ratio": 0.8,
                   "candidate_fraction": 0.7, "similar_places": None},
        "truth": truth,
        "path": path,
        "online": online,
        "relocalizations": reloc,
        "lost_after": lost,
        "app_index_roundtrip": {
            "same_as_in_memory": fpath == path and fonline == online and freloc == reloc,
            "path": fpath,
            "relocalizations": [{"query": r["query"], "candidates": r["candidates"]}
                                for r in freloc],
        },
    }
    with open(os.path.join(out, name + ".json"), "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    hit = sum(1 for (q, r, s) in path if truth[q] is not None and abs(r - truth[q]) <= 1 and s)
    print("%-10s relocs at %s; path within 1 of truth & real: %d/%d; roundtrip same: %s"
          % (name, [r["query"] for r in reloc], hit, sum(t is not None for t in truth),
             doc["app_index_roundtrip"]["same_as_in_memory"]))


def main():
    driver = os.path.abspath(sys.argv[1])
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(
        here, "..", "..", "crates", "spl-baselines", "tests", "fixtures", "vpr")
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(SEED)
    z_ref = route(rng, N_REF)
    ref = sparse(z_ref).astype(np.float32)
    np.save(os.path.join(out, "reference.npy"), ref)  # shared by all cases

    # follow: varying speed (stops, +1, +2), never leaves the reference.
    steps = rng.choice([0, 1, 1, 1, 2], size=N_QUERY - 1)
    follow = list(np.concatenate([[4], 4 + np.cumsum(steps)]).clip(0, N_REF - 1).astype(int))
    follow = [int(r) for r in follow]

    # gap_jump: follows 5..22, then 10 frames of new places, then resumes at 38.
    gap = list(range(5, 23)) + [None] * 10 + list(range(38, 60))

    # loop_back: follows 20..44, then jumps back to 2 and follows 2..26 (no new places).
    loop = list(range(20, 45)) + list(range(2, 27))

    for i, (name, truth) in enumerate((("follow", follow), ("gap_jump", gap), ("loop_back", loop))):
        assert len(truth) == N_QUERY
        query = make_case(np.random.default_rng(SEED + 1 + i), z_ref, truth)
        run_case(driver, name, ref, query, truth, out)


if __name__ == "__main__":
    main()
