#!/usr/bin/env python3
"""An independent model of VPR as `PRBonn/vpr_relocalization` implements it, to check a reading of it.

Written from the description in `crates/spl-baselines/tests/fixtures/vpr/README.md` (not from the
C++), it replays every fixture case and compares the final path, the best hypothesis after each
query, and each relocalisation (query and candidate set) with what the compiled reference produced.

Usage: vpr_model.py [FIXTURE_DIR]   (numpy only; prints one line per case, exits 1 on a mismatch)
"""
import heapq
import json
import math
import os
import sys

import numpy as np

SOURCE = (-1, 0)


def binarize(x):
    """CnnFeature::binarize: mid-range threshold after a min-max stretch to 0..255."""
    x = x.astype(np.float64)
    lo, hi = x.min(), x.max()
    tmp = 255.0 / (hi - lo)
    return np.trunc((x - lo) * tmp) >= 127  # int conversion truncates; thresh = 255 / 2 = 127


class Hashing:
    """DimensionsHashing: inverted index over set bits, idf weights, 70 % vote cut."""

    def __init__(self, ref):
        self.n = len(ref)
        self.index = {}
        for f, b in enumerate(binarize(r) for r in ref):
            for d in np.flatnonzero(b):
                self.index.setdefault(int(d), []).append(f)
        self.w = {d: math.log(self.n / len(v)) for d, v in self.index.items()}

    def candidates(self, q):
        occ = {}
        for d in np.flatnonzero(binarize(q)):
            for f in self.index.get(int(d), ()):
                prev = occ.get(f)
                # float featureOcc += double weight
                occ[f] = np.float32(self.w[d]) if prev is None else np.float32(float(prev) + self.w[d])
        if not occ:
            return []
        mx = max(occ.values(), default=np.float32(0))
        mx = max(mx, np.float32(0))
        mn = min(occ.values())
        acc = np.float32(0.7 * float(np.float32(mx - mn)) + float(mn))
        return sorted(f for f, o in occ.items() if o >= acc)


def vpr(ref, qu, fan_out, rate, non_match):
    nr = len(ref)
    rn = ref.astype(np.float64)
    qn = qu.astype(np.float64)
    sim = (qn @ rn.T) / np.outer(np.linalg.norm(qn, axis=1), np.linalg.norm(rn, axis=1))
    cost = np.where(sim < 1e-9, sys.float_info.max, 1.0 / np.maximum(sim, 1e-300))
    hashing = Hashing(ref)

    pred = {SOURCE: None}
    acc = {SOURCE: 0.0}
    idv = {SOURCE: 0.0}
    best = SOURCE
    best_acc_field = 0.0  # the accCost field of the code's current-best Node copy (see README)
    frontier = []
    seq = 0
    need_reloc = False
    online = []
    relocs = []

    def path_from(node, limit=None):
        out = []
        while node != SOURCE and (limit is None or len(out) < limit):
            out.append(node)
            node = pred[node]
        return out

    def mean_cost():
        p = path_from(best)
        return sum(idv[n] for n in p) / len(p)

    for q in range(len(qu)):
        if q == 0:
            need_reloc = True
        if need_reloc:
            frontier = []
            row = best[0] + 1
            cands = hashing.candidates(qu[row])
            relocs.append({"query": q, "candidates": cands})
            if not cands:
                cands = [best[1]]
            r = min(cands, key=lambda c: cost[row, c])
            node = (row, r)
            pred[node] = best
            idv[node] = cost[row, r]
            acc[node] = cost[row, r] + best_acc_field
            best = node
            best_acc_field = -1.0
            seq += 1
            heapq.heappush(frontier, (acc[node], seq, node))
        else:
            while frontier:
                a, _, node = heapq.heappop(frontier)
                if node != best:
                    pot = a + (best[0] - node[0]) * mean_cost() * rate
                    if not pot < acc[best]:
                        continue
                row = node[0] + 1
                lo, hi = max(node[1] - fan_out, 0), min(node[1] + fan_out, nr - 1)
                kids = [(row, r) for r in range(lo, hi + 1)]
                for k in kids:
                    if k not in pred:
                        pred[k] = node
                        idv[k] = cost[k]
                        acc[k] = cost[k] + a
                        seq += 1
                        heapq.heappush(frontier, (acc[k], seq, k))
                prom = min(kids, key=lambda k: cost[k])
                if prom[0] > best[0] or (prom[0] == best[0] and acc[prom] <= acc[best]):
                    best = prom
                    best_acc_field = -1.0
                if node[0] == q - 1:
                    break
        online.append([best[0], best[1], int(idv[best] <= non_match)])
        last = path_from(best, 5)
        hidden = sum(idv[n] > non_match for n in last)
        need_reloc = len(last) >= 5 and hidden / len(last) > 0.8
    path = sorted([n[0], n[1], int(idv[n] <= non_match)] for n in path_from(best))
    return path, online, relocs


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    fx = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        here, "..", "..", "..", "crates", "spl-baselines", "tests", "fixtures", "vpr")
    ref = np.load(os.path.join(fx, "reference.npy"))
    bad = 0
    for name in ("follow", "gap_jump", "loop_back"):
        doc = json.load(open(os.path.join(fx, name + ".json")))
        qu = np.load(os.path.join(fx, name + "_query.npy"))
        p = doc["params"]
        path, online, relocs = vpr(ref, qu, p["fan_out"], p["expansion_rate"], p["non_match_cost"])
        want = [{"query": r["query"], "candidates": r["candidates"]} for r in doc["relocalizations"]]
        ok = (path == doc["path"], online == doc["online"], relocs == want)
        print(name, "path/online/relocalizations match:", ok)
        bad += not all(ok)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
