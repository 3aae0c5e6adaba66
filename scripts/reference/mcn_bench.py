#!/usr/bin/env python3
"""Times the reference ports of MCN (the same two as mcn_fixture.py) on N reference and
N query frames of 4,096-d i.i.d. Gaussian descriptors with the default parameters
(projection 4,096 → 8,192-bit codes, s = 0.25; nCellPerCol 32, nConPerCol 200,
minColActivity 0.75, nColPerPattern 50, kActiveCol 100, probAddCon 0.05), and saves the
inputs so that `spl-match mcn` can run on the same files.

usage: mcn_bench.py MCN_IN_PYTHON VPR_SMCN OUT_DIR N
"""
import os
import sys
import tempfile
import time
import types

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mcn_fixture as fx  # noqa: E402


def main():
    a, b, out, n = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    dim, m = 4096, 4096
    rng = np.random.default_rng(0)
    ref = rng.standard_normal((n, dim)).astype(np.float32)
    qry = rng.standard_normal((n, dim)).astype(np.float32)
    os.makedirs(out, exist_ok=True)
    np.save(os.path.join(out, "reference.npy"), ref)
    np.save(os.path.join(out, "query.npy"), qry)
    with tempfile.TemporaryDirectory() as tmp:
        a_dir, _ = fx.checkout(a, ["sLSBH.py"], tmp)
        b_dir, _ = fx.checkout(b, ["main/MCN.py"], tmp)
        slsbh = fx.load("sLSBH", os.path.join(a_dir, "sLSBH.py"))
        t0 = time.perf_counter()
        rp = slsbh.randomProject(hash_size=m, inp_dimensions=dim, s=25)
        codes = [np.array([rp.generate_sparsified_binary(x) for x in d]) for d in (ref, qry)]
        t1 = time.perf_counter()
        if not hasattr(np, "int"):
            np.int = int
        for stub in ["matplotlib", "matplotlib.pyplot", "main", "main.utils"]:
            sys.modules.setdefault(stub, types.ModuleType(stub))
        mcn = fx.load("MCN", os.path.join(b_dir, "main", "MCN.py"))
        net = mcn.MCN(mcn.MCNParams(probAddCon=0.05, nCellPerCol=32, nConPerCol=200,
                                    minColActivity=0.75, nColPerPattern=50, kActiveCol=100))
        tr = [net.compute(c, False) for c in codes[0]]
        net.resetPredP()
        va = [net.compute(c, True) for c in codes[1]]
        sim = np.array([[mcn.getSim(w, v) for w in va] for v in tr])
        t2 = time.perf_counter()
    print(f"N={n}: sLSBH (MCN-in-Python) {t1 - t0:.1f} s, MCN + Jaccard (VPR_SMCN) {t2 - t1:.1f} s, "
          f"total {t2 - t0:.1f} s, {net.nCols} columns, sim {sim.shape}")


if __name__ == "__main__":
    main()
