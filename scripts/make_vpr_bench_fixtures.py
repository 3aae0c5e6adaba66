#!/usr/bin/env python3
"""Write the VPR-Bench ground-truth fixtures of spl-eval's tests, and what numpy reads from them.

VPR-Bench ships each dataset's ground truth as ground_truth_new.npy: an object array saved with
allow_pickle=True whose rows are [query index, list of correct reference indices]. Files in the
wild differ in how they were made (Python 2 or 3, lists or numpy arrays, numpy scalars, row
order), so this writes one small file per variant, and beside each the table numpy's own loader
reads from it (expected.json: file -> per query index its sorted correct references), which the
Rust reader (spl_eval::pickle::read_vpr_bench) must reproduce. Only numpy is needed.

Run once, from the repository root:
    python3 scripts/make_vpr_bench_fixtures.py crates/spl-eval/tests/fixtures/vpr_bench
"""
import json
import os
import pickle
import sys

import numpy as np


def vpr_rows(n):
    # VPR-Bench's own example builder: query q matches references q-1..q+1 (clipped).
    return [(q, list(range(max(0, q - 1), min(n, q + 2)))) for q in range(n)]


def object_table(rows):
    t = np.empty((len(rows), 2), dtype=object)
    for i, (q, refs) in enumerate(rows):
        t[i, 0] = q
        t[i, 1] = refs
    return t


def save_with_protocol(path, array, protocol):
    # np.save pickles with its own protocol; write the header and pickle by hand for another.
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, np.lib.format.header_data_from_array_1_0(array))
        pickle.dump(array, f, protocol=protocol)


def main(out):
    os.makedirs(out, exist_ok=True)
    files = {}

    files["lists.npy"] = object_table(vpr_rows(12))
    np.save(os.path.join(out, "lists.npy"), files["lists.npy"], allow_pickle=True)

    # numpy scalars as queries, int64 / int32 arrays and a bare int as references, rows out of
    # order, query 5 missing, query 7 with no correct reference.
    rows = []
    for q in [3, 0, 1, 2, 4, 6, 7, 8, 9]:
        if q == 7:
            refs = np.array([], dtype=np.int64)
        elif q == 4:
            refs = np.int64(4)
        elif q % 2:
            refs = np.arange(q, q + 3, dtype=np.int32)
        else:
            refs = np.arange(max(0, q - 2), q + 1, dtype=np.int64)
        rows.append((np.int64(q), refs))
    files["numpy_values.npy"] = object_table(rows)
    np.save(os.path.join(out, "numpy_values.npy"), files["numpy_values.npy"], allow_pickle=True)

    # Protocol 2 (what Python 2's cPickle wrote): globals by GLOBAL, bytes via _codecs.encode.
    files["protocol2.npy"] = files["numpy_values.npy"]
    save_with_protocol(os.path.join(out, "protocol2.npy"), files["protocol2.npy"], 2)

    # Protocol 5 (pickle.dump(..., protocol=5)): numpy arrays inside pickle as
    # numpy._core.numeric._frombuffer(bytearray, dtype, shape, order).
    files["protocol5.npy"] = files["numpy_values.npy"]
    save_with_protocol(os.path.join(out, "protocol5.npy"), files["protocol5.npy"], 5)

    # The same table in Fortran order, and as a 1-D array of [query, references] lists.
    files["fortran.npy"] = np.asfortranarray(object_table(vpr_rows(7)))
    np.save(os.path.join(out, "fortran.npy"), files["fortran.npy"], allow_pickle=True)
    flat = np.empty(5, dtype=object)
    for q, refs in vpr_rows(5):
        flat[q] = [q, refs]
    files["one_dimensional.npy"] = flat
    np.save(os.path.join(out, "one_dimensional.npy"), flat, allow_pickle=True)

    expected = {}
    for name in files:
        table = np.load(os.path.join(out, name), allow_pickle=True)
        by_query = {}
        for row in table:
            q, refs = row[0], row[1]
            by_query[int(q)] = sorted({int(r) for r in np.atleast_1d(refs)})
        n = max(by_query) + 1
        expected[name] = [by_query.get(q, []) for q in range(n)]
    with open(os.path.join(out, "expected.json"), "w") as f:
        lines = [f' "{name}": {json.dumps(v)}' for name, v in expected.items()]
        f.write('{"numpy": "%s", "files": {\n%s\n}}\n' % (np.__version__, ",\n".join(lines)))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "crates/spl-eval/tests/fixtures/vpr_bench")
