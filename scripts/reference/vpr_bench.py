#!/usr/bin/env python3
"""VPR's reference C++ (PRBonn/vpr_relocalization, via scripts/reference/vpr/vpr_driver.cpp) on
real descriptors, beside `spl-match vpr`: the time of each and how often their final paths agree.

Usage: vpr_bench.py DRIVER SPL_MATCH REFERENCE.npy QUERY.npy WORKDIR
(build the driver as tests/fixtures/vpr/README.md says). Writes WORKDIR/{ref,qu}/ (the descriptors
as the code's text feature files), WORKDIR/cpp_path.txt, WORKDIR/rust/ (spl-match's outputs) and
prints one line: frames, seconds of each (the C++ time includes reading its text features, its
only input format), and the share of queries whose final-path place is the same.
"""
import csv
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vpr_fixture import read_path, write_features  # noqa: E402


def main():
    driver, spl_match, ref_npy, qu_npy, work = sys.argv[1:6]
    ref, qu = np.load(ref_npy), np.load(qu_npy)
    os.makedirs(work, exist_ok=True)
    for name, x in (("ref", ref), ("qu", qu)):
        if not os.path.isdir(os.path.join(work, name)):
            write_features(os.path.join(work, name), x)
    path_out, online_out = os.path.join(work, "cpp_path.txt"), os.path.join(work, "cpp_online.txt")
    t0 = time.time()
    subprocess.run([driver, "match", os.path.join(work, "ref") + "/", os.path.join(work, "qu") + "/",
                    "memory", "5", "0.7", "3.7", str(len(qu)), os.path.join(work, "none.txt"),
                    path_out, online_out], check=True, stdout=subprocess.DEVNULL)
    t_cpp = time.time() - t0
    cpp = {q: r for q, r, _ in read_path(path_out)}
    t0 = time.time()
    subprocess.run([spl_match, "vpr", "--reference", ref_npy, "--query", qu_npy, "--out",
                    os.path.join(work, "rust"), "--force", "--quiet"], check=True)
    t_rust = time.time() - t0
    with open(os.path.join(work, "rust", "matches.csv")) as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#"))][1:]
    rust = {int(r[0]): int(r[1]) for r in rows if r[1] != ""}
    same = sum(cpp.get(q) == r for q, r in rust.items())
    print("%d x %d: C++ %.2f s, spl-match %.2f s, same final-path place %d/%d"
          % (len(ref), len(qu), t_cpp, t_rust, same, len(qu)))


if __name__ == "__main__":
    main()
