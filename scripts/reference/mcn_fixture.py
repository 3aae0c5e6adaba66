#!/usr/bin/env python3
"""Reference fixture for spl-baselines' MCN (crates/spl-baselines/src/mcn/).

Runs two public Python ports, from local checkouts given on the command line
(this script fetches nothing):

  --mcn-in-python  cappizzino/MCN-in-Python: its sLSBH (`sLSBH.py`,
                   `randomProject.generate_sparsified_binary`) encodes the
                   descriptors under a saved projection matrix;
  --vpr-smcn       Rick0514/VPR_SMCN: its re-implementation of the RA-L 2019
                   MCN (`main/MCN.py`: `MCN.compute` learning on the reference,
                   inference on the query, `getSim` Jaccard similarity) runs on
                   those codes.

Each path may be a work tree or a bare git directory (then HEAD's files are
read with `git show`). Writes into --out (default
crates/spl-baselines/tests/fixtures/mcn): projection.npy, reference.npy,
query.npy (float32 inputs), reference_codes.npy, query_codes.npy (0/1 as
float32), similarity.npy (float64, [reference × query]) and mcn.json (the
parameters, the winner cells of every frame, the number of columns, the
versions and commits).

Determinism, without changing the ports' logic (see the fixture README):
- every random draw of the MCN port (`np.random.randint`, `np.random.rand`)
  is served from SplitMix64 seeded with `seed ^ 0x6D636E5F6E657477`, mapped
  as spl's `McnRng` does (`below(n) = (x·n) >> 64`, `unit = (x >> 11)·2⁻⁵³`);
- `np.argsort` is made stable (the port's default quicksort leaves the order
  of equal activities unspecified; stable puts them by increasing index);
- before the query the harness clears `P` as well as calling `resetPredP`
  (whose `prevP` is overwritten by `P` in the next `compute`), so the query
  starts without predictions;
- aliases that numpy 2 removed (`np.int`) are restored, and the port's
  imports that the MCN does not use (`matplotlib.pyplot`, `main.utils`) are
  stubbed.
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import types

import numpy as np

MASK = (1 << 64) - 1
NETWORK_STREAM = 0x6D636E5F6E657477


class SplitMix64:
    def __init__(self, seed):
        self.state = seed & MASK

    def next_u64(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def below(self, n):
        return (self.next_u64() * n) >> 64

    def unit(self):
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))


def checkout(path, files, tmp):
    """Directory holding `files` of the checkout at `path`, and its commit."""
    git_dir = path if os.path.isfile(os.path.join(path, "HEAD")) and not os.path.isdir(
        os.path.join(path, ".git")) else os.path.join(path, ".git")
    commit = subprocess.run(["git", "--git-dir", git_dir, "rev-parse", "HEAD"],
                            capture_output=True, text=True, check=True).stdout.strip()
    if all(os.path.isfile(os.path.join(path, f)) for f in files):
        return path, commit
    out = os.path.join(tmp, os.path.basename(os.path.normpath(path)) or "repo")
    for f in files:
        text = subprocess.run(["git", "--git-dir", git_dir, "show", f"HEAD:{f}"],
                              capture_output=True, check=True).stdout
        os.makedirs(os.path.dirname(os.path.join(out, f)), exist_ok=True)
        with open(os.path.join(out, f), "wb") as fh:
            fh.write(text)
    return out, commit


def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def inputs(rng, n, dim):
    """A route of n frames (AR(1) walk) whose frames 25…34 revisit 5…14, and a
    noisy query of it: repeated places in two contexts exercise the predictions."""
    r = np.zeros((n, dim))
    x = rng.standard_normal(dim)
    for t in range(n):
        x = 0.7 * x + 0.7 * rng.standard_normal(dim)
        r[t] = x
    r[25:35] = r[5:15] + 0.15 * rng.standard_normal((10, dim))
    q = r + 0.35 * rng.standard_normal((n, dim))
    return r.astype(np.float32), q.astype(np.float32)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mcn-in-python", required=True)
    ap.add_argument("--vpr-smcn", required=True)
    ap.add_argument("--out", default="crates/spl-baselines/tests/fixtures/mcn")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()

    n, dim, m, s_percent = 40, 32, 64, 25
    params = dict(probAddCon=0.2, nCellPerCol=8, nConPerCol=12, minColActivity=0.75,
                  nColPerPattern=6, kActiveCol=10)

    with tempfile.TemporaryDirectory() as tmp:
        a_dir, a_commit = checkout(args.mcn_in_python, ["sLSBH.py"], tmp)
        b_dir, b_commit = checkout(args.vpr_smcn, ["main/MCN.py"], tmp)

        rng = np.random.default_rng(args.seed)
        ref, qry = inputs(rng, n, dim)
        proj = rng.standard_normal((m, dim)).astype(np.float32)

        # --- sLSBH (cappizzino/MCN-in-Python) -----------------------------
        slsbh = load("sLSBH", os.path.join(a_dir, "sLSBH.py"))
        rp = slsbh.randomProject(hash_size=m, inp_dimensions=dim, s=s_percent)
        rp.projections = proj.astype(np.float64)
        codes = []
        min_gap = np.inf
        k = int((s_percent / 100) * m)
        for d in (ref, qry):
            c = np.array([rp.generate_sparsified_binary(x.astype(np.float64)) for x in d])
            assert (c.sum(axis=1) == 2 * k).all(), "ties in the projection"
            y = np.sort(d.astype(np.float64) @ proj.astype(np.float64).T, axis=1)
            min_gap = min(min_gap, (y[:, -k] - y[:, -k - 1]).min(), (y[:, k] - y[:, k - 1]).min())
            codes.append(c)
        # The selection must not hinge on rounding (Rust projects in float32).
        assert min_gap > 1e-4, min_gap

        # --- MCN (Rick0514/VPR_SMCN) --------------------------------------
        if not hasattr(np, "int"):
            np.int = int
        if not hasattr(np, "bool"):
            np.bool = bool
        for stub in ["matplotlib", "matplotlib.pyplot", "main", "main.utils"]:
            sys.modules.setdefault(stub, types.ModuleType(stub))
        stream = SplitMix64(args.seed ^ NETWORK_STREAM)

        def randint(low, high=None, size=None):
            if high is None:
                low, high = 0, low
            if size is None:
                return low + stream.below(high - low)
            return np.array([low + stream.below(high - low) for _ in range(int(np.prod(size)))],
                            dtype=np.int64).reshape(size)

        def rand(*shape):
            assert not shape
            return stream.unit()

        np.random.randint = randint
        np.random.rand = rand
        argsort = np.argsort
        np.argsort = lambda a, *x, **kw: argsort(a, kind="stable")

        mcn_mod = load("MCN", os.path.join(b_dir, "main", "MCN.py"))
        net = mcn_mod.MCN(mcn_mod.MCNParams(**params))
        train = [list(map(int, net.compute(c, False))) for c in codes[0]]
        net.resetPredP()
        net.P = np.zeros_like(net.P)
        valid = [list(map(int, net.compute(c, True))) for c in codes[1]]
        sim = np.zeros((n, n))
        for j, w in enumerate(valid):
            for i, v in enumerate(train):
                sim[i, j] = mcn_mod.getSim(w, v)
        np.argsort = argsort

    os.makedirs(args.out, exist_ok=True)
    np.save(os.path.join(args.out, "projection.npy"), proj)
    np.save(os.path.join(args.out, "reference.npy"), ref)
    np.save(os.path.join(args.out, "query.npy"), qry)
    np.save(os.path.join(args.out, "reference_codes.npy"), codes[0].astype(np.float32))
    np.save(os.path.join(args.out, "query_codes.npy"), codes[1].astype(np.float32))
    np.save(os.path.join(args.out, "similarity.npy"), sim)
    meta = {
        "seed": args.seed,
        "sparsity": s_percent / 100,
        "params": params,
        "columns": int(net.nCols),
        "reference_winners": train,
        "query_winners": valid,
        "min_selection_gap": float(min_gap),
        "mcn_in_python_commit": a_commit,
        "vpr_smcn_commit": b_commit,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
    }
    with open(os.path.join(args.out, "mcn.json"), "w") as fh:
        json.dump(meta, fh, separators=(",", ":"))
        fh.write("\n")
    print(f"wrote {args.out}: {net.nCols} columns, min gap {min_gap:.3g}, "
          f"diagonal mean {np.diag(sim).mean():.3f}, off-diagonal {sim[~np.eye(n, dtype=bool)].mean():.3f}")


if __name__ == "__main__":
    main()
