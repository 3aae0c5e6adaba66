#!/usr/bin/env python3
"""Similarity matrix of the public Python port of MCN (Neubert, Schubert & Protzel,
RA-L 2019) by Rick0514/VPR_SMCN, on real descriptors, for an AUC comparison with
spl-baselines' MCN.

usage: mcn_reference_auc.py VPR_SMCN REF.npy QUERY.npy OUT.npy [--seed S]
           [--normalise columns|none] [--min-col-activity A] [--query-without-predictions]

VPR_SMCN is a checkout or a bare git directory of Rick0514/VPR_SMCN (read with
`checkout` of mcn_fixture.py; this script fetches nothing). Written against commit
7a00dc8e4de0c21438474c05a4a7be18d05367fa (the fixture's snapshot).

What runs -- the port's own code, called unmodified:
- `main/MCN.py:runMCN(params, dbFeat, qFeat, gt)` (MCN.py:251-283), which itself
  draws the projection `P = np.random.rand(dim, 8192 // 2)` (uniform [0, 1), not
  centred) with unit rows, `P /= norm(P, axis=1)` (MCN.py:255-257); encodes both
  traversals with `main/utils.py:getLSBH(x, P, 0.25)` (utils.py:24-44: `y = x @ P`,
  bits of the round(0.25·4096) = 1024 smallest `y`, then of the 1024 largest:
  8192-bit codes, 2048 set); learns `MCN.compute(code, False)` on every reference
  frame, calls `resetPredP`, infers `MCN.compute(code, True)` on every query frame;
  and returns `S_mcn[k_ref, k_query] = getSim(query winners, ref winners)`
  (Jaccard index of the winner-cell sets, MCN.py:239-248, 274-277), i.e. already
  [reference × query]: no transpose. `gt` is unused by runMCN (None is passed).
- Before runMCN, the port's experiment scripts scale every descriptor dimension to
  unit L2 norm over the frames of its own traversal, `D = Feat / norm(Feat, axis=0)`
  (experiments/cp3_4/ex_3_4.py:70-71, ex3_1.py:19-20, cp4/ex4_1.py:15-16); this is
  done here by default (`--normalise columns`; `none` passes the descriptors as
  given). Nothing else (no PCA) is applied.
- Parameters: `MCNParams(probAddCon=0.05, nCellPerCol=32, nConPerCol=200,
  minColActivity=0.75, nColPerPattern=50, kActiveCol=100)` as in main/check_MCN.py:57-62
  (the port's MATLAB-consistency check on Gardens Point NetVLAD). ex_3_4.py:113-120
  uses minColActivity 0.65 instead, with the comment "in paper if NetVLAD
  minColActivity=0.65, if AlexNet minColActivity=0.75"; `--min-col-activity` sets it.
  Code size (8192 bits) and s = 0.25 are fixed inside runMCN.
- Randomness: the port uses numpy's legacy global generator (`np.random.rand`,
  `np.random.randint`); this script only calls `np.random.seed(S)` (default 0)
  before runMCN, which then draws the projection first and the network's
  connections / tie breaks / extra connections after. numpy's default (unstable)
  argsort is left as is: ties at the k-th column activity are decided by it.

Compatibility shims only (no change of logic): `np.int = int` (removed in numpy 2);
`matplotlib`, `matplotlib.pyplot` and, when missing, `PIL`/`PIL.Image` are stubbed
(imported by MCN.py / utils.py, unused by runMCN); `main` is registered as a package
so that MCN.py's `import main.utils as utils` finds the checkout's utils.py.
The MCN class is subclassed only to remember the network instance (to report its
number of columns); its methods are the port's.

Non-default option `--query-without-predictions`: also zero `P` in `resetPredP`. The
port's `resetPredP` (MCN.py:55-56) sets `prevP`, which `prepareNewIteration`
(MCN.py:46-47) overwrites with `P` at once, so in the port the first query frame
sees the last reference frame's predictions; spl's MCN (and the fixture harness)
start the query with none. Off by default (the port's behaviour).

No part of the pipeline is re-implemented: getLSBH is vectorised enough (one
matrix product, one argsort) to run as is.

Output: OUT.npy float32 [reference frames × query frames], and OUT.json beside it
(commit, parameters, seed, options, timings, number of columns, versions).

Run for the Gardens Point comparison (seed 0) as
  nice -n 19 env OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python \
      scripts/reference/mcn_reference_auc.py /work/.mirror/Rick0514+VPR_SMCN/repo \
      /tmp/gpd/day_right.npy /tmp/gpd/day_left.npy /tmp/mcnref/dr-dl.npy --seed 0
(and dl-nr, dr-nr likewise).
"""
import argparse
import importlib.util
import json
import os
import sys
import tempfile
import time
import types

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mcn_fixture as fx  # noqa: E402

PARAMS = dict(probAddCon=0.05, nCellPerCol=32, nConPerCol=200, minColActivity=0.75,
              nColPerPattern=50, kActiveCol=100)


def load_port(root):
    """The port's main/MCN.py as a module, with main.utils from the same checkout."""
    if not hasattr(np, "int"):
        np.int = int
    if not hasattr(np, "bool"):
        np.bool = np.bool_
    for stub in ["matplotlib", "matplotlib.pyplot"]:
        sys.modules.setdefault(stub, types.ModuleType(stub))
    if importlib.util.find_spec("PIL") is None:
        pil = types.ModuleType("PIL")
        pil.Image = types.ModuleType("PIL.Image")
        sys.modules["PIL"], sys.modules["PIL.Image"] = pil, pil.Image
    pkg = types.ModuleType("main")
    pkg.__path__ = [os.path.join(root, "main")]
    sys.modules["main"] = pkg
    utils = fx.load("main.utils", os.path.join(root, "main", "utils.py"))
    sys.modules["main.utils"] = utils
    pkg.utils = utils
    mcn = fx.load("main.MCN", os.path.join(root, "main", "MCN.py"))
    sys.modules["main.MCN"] = mcn
    return mcn


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("vpr_smcn")
    ap.add_argument("ref")
    ap.add_argument("query")
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--normalise", choices=["columns", "none"], default="columns")
    ap.add_argument("--min-col-activity", type=float, default=PARAMS["minColActivity"])
    ap.add_argument("--query-without-predictions", action="store_true")
    args = ap.parse_args()

    t0 = time.perf_counter()
    ref = np.load(args.ref)
    qry = np.load(args.query)
    assert ref.ndim == qry.ndim == 2 and ref.shape[1] == qry.shape[1], (ref.shape, qry.shape)
    if args.normalise == "columns":
        # as experiments/cp3_4/ex_3_4.py:70-71
        ref = ref / np.linalg.norm(ref, axis=0)
        qry = qry / np.linalg.norm(qry, axis=0)
    assert np.isfinite(ref).all() and np.isfinite(qry).all(), "a zero descriptor dimension"

    with tempfile.TemporaryDirectory() as tmp:
        root, commit = fx.checkout(args.vpr_smcn, ["main/MCN.py", "main/utils.py"], tmp)
        port = load_port(root)

        nets = []

        class RecordedMCN(port.MCN):
            def __init__(self, params):
                super().__init__(params)
                nets.append(self)

            if args.query_without_predictions:
                def resetPredP(self):
                    super().resetPredP()
                    self.P = np.zeros_like(self.P)

        port.MCN = RecordedMCN  # runMCN looks `MCN` up in its module at call time
        params = dict(PARAMS, minColActivity=args.min_col_activity)
        np.random.seed(args.seed)
        t1 = time.perf_counter()
        sim = port.runMCN(port.MCNParams(**params), ref, qry, None)
        t2 = time.perf_counter()

    assert sim.shape == (ref.shape[0], qry.shape[0]), sim.shape
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    np.save(args.out, sim.astype(np.float32))
    meta = {
        "vpr_smcn_commit": commit,
        "entry": "main/MCN.py:runMCN",
        "reference": os.path.abspath(args.ref),
        "query": os.path.abspath(args.query),
        "shape": list(sim.shape),
        "orientation": "[reference x query]",
        "seed": args.seed,
        "normalise": args.normalise,
        "query_without_predictions": args.query_without_predictions,
        "params": params,
        "code_bits": 8192,
        "sparsity": 0.25,
        "columns": int(nets[0].nCols) if nets else None,
        "runmcn_seconds": round(t2 - t1, 2),
        "total_seconds": round(time.perf_counter() - t0, 2),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
    }
    with open(os.path.splitext(args.out)[0] + ".json", "w") as fh:
        json.dump(meta, fh, indent=1)
        fh.write("\n")
    off = sim[~np.eye(*sim.shape, dtype=bool)] if sim.shape[0] == sim.shape[1] else sim
    print(f"wrote {args.out} {sim.shape}: {meta['columns']} columns, runMCN {t2 - t1:.1f} s, "
          f"diag mean {np.diag(sim).mean():.4f}, off-diag mean {off.mean():.4f}")


if __name__ == "__main__":
    main()
