"""The fusion filter's per-place bias correction and fast similarities
(issue 33), measured through the spl Python package.

Descriptors only, every query also cut into pieces played out of order
(spl.perturb, the report's seeds), AUC at +-2 frames and the frames to
relocalise after each jump; then the same queries with the similarities in a
subspace fitted on the reference.

Usage (after `make python` and `make data-gardens_point data-nordland_64x32`):

    for t in day_left day_right night_right; do
      target/release/spl-extract --weights models/built/offline-imagenet-vgg16-netvlad8-gp-dayright.json \\
        --images data/cache/gardens_point/$t --out DIR/$t.npy
    done
    .cache/python/env/bin/python scripts/experiments/fusion_hubs.py --gp DIR

Nordland: the 64x32 mirror's pixel descriptors (centred, L2-normalised, as
the report's), SeqSLAM and HMM on the raw pixel front-end. Gardens Point:
the descriptors in DIR (the offline weights, NOT the paper's).
"""

import argparse
import json
import warnings

import numpy as np
import spl

warnings.simplefilter("ignore")


def unit(x):
    return (x / np.linalg.norm(x, axis=1, keepdims=True)).astype(np.float32)


def pairs(gp):
    raw_r = spl.pixels("data/cache/nordland_64x32/summer")
    raw_q = spl.pixels("data/cache/nordland_64x32/winter")
    yield "Nordland summer->winter (pixels)", unit(raw_r - 127), unit(raw_q - 127), (raw_r, raw_q), [1, 4, 8]
    if gp:
        for r, q in [("day_left", "night_right"), ("day_right", "day_left"), ("day_right", "night_right")]:
            yield (f"Gardens Point {r}->{q}", unit(np.load(f"{gp}/{r}.npy")),
                   unit(np.load(f"{gp}/{q}.npy")), None, [1, 2, 4, 8])


def evaluate(m, p, n_ref, pieces):
    r = spl.evaluate(m, 2, ground_truth=[[int(f)] for f in p.frames], n_reference=n_ref,
                     jumps=p.jumps if pieces > 1 else None)
    return r.auc, r.relocalisation


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--gp", help="folder of Gardens Point descriptors (day_left.npy, ...)")
    ap.add_argument("--dims", default="256,512", help="subspace dimensions to try")
    args = ap.parse_args()
    dims = [int(k) for k in args.dims.split(",")]
    for name, ref, qry, raw, levels in pairs(args.gp):
        print(f"## {name}: {ref.shape[0]} places x {ref.shape[1]}-d")
        pos = np.stack([np.arange(len(qry), dtype=float), np.zeros(len(qry))], 1)
        for pieces in levels:
            p = spl.perturb(qry, pos, pieces=pieces, seed=4)
            runs = {f"hub_frames={h}": spl.fusion(ref, p.descriptors, hub_frames=h) for h in (0, 10)}
            for k in dims:
                for m in (64, 256):
                    runs[f"similarity_dim={k} rescore={m}"] = spl.fusion(
                        ref, p.descriptors, similarity_dim=k, rescore=m)
            if raw is not None:
                pr = spl.perturb(raw[1], pos, pieces=pieces, seed=4)
                runs["SeqSLAM (SAD pixels)"] = spl.seqslam(raw[0], pr.descriptors)
                runs["HMM (SAD pixels)"] = spl.hmm(raw[0], pr.descriptors)
            for label, m in runs.items():
                auc, rl = evaluate(m, p, len(ref), pieces)
                frames = json.dumps(rl["frames"]) if rl else ""
                print(f"pieces={pieces} | {label} | AUC {100 * auc:.1f} | relocalise {frames}", flush=True)


if __name__ == "__main__":
    main()
