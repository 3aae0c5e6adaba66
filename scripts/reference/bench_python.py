"""Benchmark of the Python package `spl` (issue 32's goals), both sides in one run.

1. Overhead: SeqSLAM (difference="cosine") and the evaluator through Python
   (`spl.seqslam`, `spl.evaluate`) beside the same work in the CLI
   (`spl-match seqslam` on .npy files, `spl-eval evaluate` on its output folder).
   CLI: the whole command (process start, reading and hashing the .npy files,
   writing the outputs), and the matching / evaluation time it records
   (run.json `timings_s.match`, `--timings`). Python: from arrays in memory, and
   from `np.load` of the same files (for the evaluator: the CLI's output folder).
2. Each function beside a straightforward numpy implementation of the Python
   code it replaces (written for this benchmark; the semantics follow the
   originals): VPR_Tutorial's `createPR` (single best match, 100 thresholds) and
   `recallAtK` against `spl.evaluate(..., thresholds="vpr-tutorial-linspace-100",
   recall_k=...)`; Delta Descriptors' delta descriptors + cosine matching against
   `spl.delta`; OpenSeqSLAM's difference matrix, contrast enhancement and
   trajectory search against `spl.seqslam`. Every numpy result is checked against
   spl's before any time is reported.

Rounds are interleaved (A B A B ...); the tables give the best (minimum) and the
median of the rounds. Sizes and repeats come from the environment:

  N=3576            frames of reference and query (the paper's Nordland set)
  DIM=4096          descriptor dimension
  ROUNDS=5          interleaved rounds of the goal-1 comparisons and of 2(a), 2(b)
  EVAL_ROUNDS=10    rounds of the evaluator comparisons (they are short)
  SEQ_N=0           frames of the numpy-vs-spl SeqSLAM comparison (0: N)
  SEQ_ROUNDS=2      its rounds
  LOOP_N=1000       frames of the comparison with the start-by-start numpy
                    SeqSLAM (a Python loop per start, as pySeqSLAM; 0: leave out)
  LOOP_ROUNDS=1     its rounds
  NOISE=20          query noise (per dimension, against a unit-variance route)
  SPL_BIN           folder of spl-match and spl-eval (default target/release)
  WORK              scratch folder (default a temporary one, removed at the end)

Inputs are synthetic (no real 4,096-d descriptors are on disk here): an AR(1)
route x_t = 0.9 x_{t-1} + sqrt(1 - 0.81) e_t (unit variance, neighbouring frames
correlated 0.9), float32, and the query = the route + NOISE * N(0, 1).
Prints a Markdown report on stdout.
"""

import csv
import json
import os
import pathlib
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import spl

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(os.environ.get("SPL_BIN", ROOT / "target" / "release"))
N = int(os.environ.get("N", 3576))
DIM = int(os.environ.get("DIM", 4096))
ROUNDS = int(os.environ.get("ROUNDS", 5))
EVAL_ROUNDS = int(os.environ.get("EVAL_ROUNDS", 10))
SEQ_N = int(os.environ.get("SEQ_N", 0)) or N
SEQ_ROUNDS = int(os.environ.get("SEQ_ROUNDS", 2))
LOOP_N = int(os.environ.get("LOOP_N", 1000))
LOOP_ROUNDS = int(os.environ.get("LOOP_ROUNDS", 1))
NOISE = float(os.environ.get("NOISE", 20.0))
TOL = 2
KS = [1, 5, 10, 20]
trapz = getattr(np, "trapezoid", None) or np.trapz
STAGES = []  # the stage times of each np_seqslam call


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- inputs


def make_route(n, dim, noise, seed=3576):
    rng = np.random.default_rng(seed)
    x = np.empty((n, dim), dtype=np.float32)
    x[0] = rng.standard_normal(dim, dtype=np.float32)
    a, b = np.float32(0.9), np.float32(np.sqrt(1 - 0.81))
    for t in range(1, n):
        x[t] = a * x[t - 1] + b * rng.standard_normal(dim, dtype=np.float32)
    q = x + np.float32(noise) * rng.standard_normal((n, dim), dtype=np.float32)
    return x, q


# --------------------------------------------------------------------------- numpy side


def np_create_pr(S_in, GT, n_thresh=100):
    """VPR_Tutorial's createPR, single best match per query (column), no soft GT:
    precision and recall at n_thresh thresholds linspace(max, min) of the
    best-match similarities; recall over queries that have a true match."""
    S = S_in.copy()
    positives = np.count_nonzero(GT.any(axis=0))
    cols = np.arange(S.shape[1])
    best = np.argmax(S, axis=0)
    correct = GT[best, cols]
    s = S[best, cols]
    P, R = [1.0], [0.0]
    for t in np.linspace(s.max(), s.min(), n_thresh):
        accepted = s >= t
        tp = np.count_nonzero(correct & accepted)
        fp = np.count_nonzero(~correct & accepted)
        P.append(tp / (tp + fp))
        R.append(tp / positives)
    return np.array(P), np.array(R)


def np_recall_at_k(S, GT, ks):
    """VPR_Tutorial's recallAtK for several K: a query with a true match counts
    when one of its K most similar references is correct (one sort for all K)."""
    has = GT.any(axis=0)
    Sq, Gq = S[:, has], GT[:, has]
    order = np.argsort(Sq, axis=0)
    out = {}
    for k in ks:
        top = order[-k:, :]
        out[k] = float(np.take_along_axis(Gq, top, axis=0).any(axis=0).mean())
    return out


def np_delta_descriptors(X, L):
    """Delta Descriptors (src/ops.py, "delta"): per dimension, np.convolve with
    the kernel [+2/L]*(L/2) ++ [-2/L]*(L/2) in "same" mode, i.e. the mean of
    frames t..t+L/2-1 minus the mean of t-L/2..t-1, zeros outside; a row that
    sums to zero falls back to the raw descriptor."""
    kernel = np.full(L, -1.0 / (L / 2))
    kernel[: L // 2] *= -1
    out = np.empty(X.shape, dtype=np.float64)
    for d in range(X.shape[1]):
        out[:, d] = np.convolve(X[:, d].astype(np.float64), kernel, "same")
    flat = out.sum(axis=1) == 0
    out[flat] = X[flat]
    return out


def np_cosine(R, Q):
    """[reference x query] cosine similarity, one float32 matrix product."""
    Rn = (R / np.linalg.norm(R, axis=1, keepdims=True)).astype(np.float32)
    Qn = (Q / np.linalg.norm(Q, axis=1, keepdims=True)).astype(np.float32)
    return Rn @ Qn.T


def np_delta(R, Q, L=16):
    return np_cosine(np_delta_descriptors(R, L), np_delta_descriptors(Q, L))


def np_seqslam(R, Q, ds=10, vmin=0.8, vmax=1.2, r_window=10, contrast_r=10, loop_starts=False):
    """OpenSeqSLAM (doDifferenceMatrix, doContrastEnhancement, doFindMatches) in
    numpy, with the cosine distance as the difference. Returns (best, confidence,
    scores) in spl's conventions: best = s* + ds/2, confidence = 1 - ratio,
    scores row s + ds/2 = -score(s), -inf where unreachable, NaN border columns.
    The trajectory search is vectorised over starts and velocities per query;
    with loop_starts, a Python loop visits the starts one by one (vectorised over
    velocities), as doFindMatches.m and its Python port pySeqSLAM do."""
    t0 = time.perf_counter()
    # Difference matrix [reference x query]: cosine distance.
    D = (1.0 - np_cosine(R, Q)).astype(np.float64)
    t1 = time.perf_counter()
    n, m = D.shape
    # Local contrast enhancement: z-score against rows i-R/2 .. i+R/2 of the column.
    half = contrast_r // 2
    DD = np.empty_like(D)
    for i in range(n):
        w = D[max(0, i - half) : min(n - 1, i + half) + 1]
        DD[i] = (D[i] - w.mean(axis=0)) / w.std(axis=0, ddof=1)
    DD -= np.nanmin(DD)
    t2 = time.perf_counter()
    # Trajectories: integer moves vmin*ds .. vmax*ds (MATLAB's colon), offsets floor(k*v).
    lo, hi = vmin * ds, vmax * ds
    moves = lo + np.arange(int(np.floor(hi - lo + 1e-10)) + 1)
    offsets = np.floor(np.arange(ds + 1)[None, :] * (moves[:, None] / ds)).astype(np.intp)
    # A row of inf below DD: a trajectory that runs off the end is impossible.
    DDp = np.vstack([DD, np.full((1, m), np.inf)])
    rows = np.minimum(np.arange(n + 1)[:, None, None] + offsets[None, :, :], n)
    ks = np.arange(ds + 1)
    h = ds // 2
    best = np.full(m, -1, dtype=np.int64)
    conf = np.full(m, np.nan)
    scores = np.full((n, m), np.nan, dtype=np.float32)
    for nq in range(h, m - h):
        block = DDp[:, nq - h : nq + h + 1]  # the ds + 1 query columns
        if loop_starts:
            score = np.empty(n + 1)
            for s in range(n + 1):
                score[s] = block[np.minimum(s + offsets, n), ks].sum(axis=1).min()
        else:
            score = block[rows, ks].sum(axis=2).min(axis=1)  # per start s, best velocity
        s = int(np.argmin(score))
        a, b = max(0, s - r_window // 2), min(n, s + r_window // 2)
        second = np.concatenate([score[:a], score[b + 1 :]]).min()
        best[nq] = s + h
        conf[nq] = 1.0 - score[s] / second
        col = np.full(n, -np.inf, dtype=np.float32)
        col[h:] = np.where(np.isfinite(score[: n - h]), -score[: n - h], -np.inf)
        scores[:, nq] = col
    STAGES.append({"difference": t1 - t0, "contrast": t2 - t1, "search": time.perf_counter() - t2})
    return best, conf, scores


# --------------------------------------------------------------------------- timing


def interleaved(sides, rounds):
    """Runs each side once per round, in turn; returns {name: [seconds...]}, and
    the last result of each side. A side returns (result, extra) where extra is a
    dict of other times it measured (e.g. the CLI's own timings)."""
    times = {name: [] for name, _ in sides}
    extra = {name: [] for name, _ in sides}
    last = {}
    for r in range(rounds):
        for name, fn in sides:
            t0 = time.perf_counter()
            res, ex = fn()
            times[name].append(time.perf_counter() - t0)
            extra[name].append(ex)
            last[name] = res
        log(f"  round {r + 1}/{rounds}: " + ", ".join(f"{n} {times[n][-1]:.3f} s" for n, _ in sides))
    return times, extra, last


def fmt(ts):
    return f"{min(ts):.3f} s ({statistics.median(ts):.3f})"


def tool(name, *args):
    p = subprocess.run([str(BIN / name), *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{name} {' '.join(map(str, args))} failed:\n{p.stderr}")
    return p


def read_matches(path):
    best, conf = [], []
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    for q, r, s in rows[1:]:
        best.append(int(r) if r else -1)
        conf.append(float(s) if s else np.nan)
    return np.array(best, dtype=np.int64), np.array(conf, dtype=np.float64)


def check(ok, what):
    log(("  check ok: " if ok else "  CHECK FAILED: ") + what)
    if not ok:
        sys.exit(f"check failed: {what}")
    return what


# --------------------------------------------------------------------------- main


def main():
    work = pathlib.Path(os.environ.get("WORK") or tempfile.mkdtemp(prefix="spl-bench-python."))
    keep = "WORK" in os.environ
    work.mkdir(parents=True, exist_ok=True)
    checks, notes = [], []
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    t_start = time.perf_counter()
    load_before = open("/proc/loadavg").read().split()[:3]
    try:
        log(f"inputs: AR(1) route {N} x {DIM} float32, query noise {NOISE}")
        ref, qry = make_route(N, DIM, NOISE)
        rpath, qpath = work / "reference.npy", work / "query.npy"
        np.save(rpath, ref)
        np.save(qpath, qry)

        # ---------------------------------------------------------------- goal 1: SeqSLAM
        log("goal 1: spl.seqslam vs spl-match seqslam")
        counter = iter(range(10**6))

        def cli_seqslam():
            out = work / f"cli-seqslam-{next(counter)}"
            tool("spl-match", "seqslam", "--difference", "cosine", "--reference", rpath,
                 "--query", qpath, "--out", out, "--quiet")
            t = json.loads((out / "run.json").read_text())["timings_s"]
            return out, t

        def py_seqslam_mem():
            return spl.seqslam(ref, qry, difference="cosine"), {}

        def py_seqslam_load():
            return spl.seqslam(np.load(rpath), np.load(qpath), difference="cosine"), {}

        t1, ex1, last1 = interleaved(
            [("cli", cli_seqslam), ("py-mem", py_seqslam_mem), ("py-load", py_seqslam_load)], ROUNDS)
        cli_out = last1["cli"]
        for d in work.glob("cli-seqslam-*"):
            if d != cli_out:
                shutil.rmtree(d)
        m_py = last1["py-mem"]
        b_cli, c_cli = read_matches(cli_out / "matches.csv")
        s_cli = np.load(cli_out / "scores.npy")
        checks.append(check(
            np.array_equal(m_py.best, b_cli)
            and np.allclose(m_py.confidence, c_cli, rtol=1e-6, atol=0, equal_nan=True)
            and np.allclose(m_py.scores, s_cli, rtol=1e-6, atol=0, equal_nan=True),
            f"spl.seqslam = spl-match seqslam at {N} x {N} (best equal, confidence and scores within 1e-6)"))
        cli_commit = json.loads((cli_out / "run.json").read_text())["record"].get("git_commit", "?")
        match_s = [e["match"] for e in ex1["cli"]]
        load_s = [e["load"] for e in ex1["cli"]]
        write_s = [e["write"] for e in ex1["cli"]]

        # Side costs of the Python objects (not part of the call above).
        acc = []
        for _ in range(ROUNDS):
            t0 = time.perf_counter()
            _ = m_py.scores
            acc.append(time.perf_counter() - t0)
        scores_access = acc

        # ---------------------------------------------------------------- goal 1: evaluator
        log("goal 1: spl.evaluate vs spl-eval evaluate")
        ev_out = work / "cli-eval"

        def cli_eval():
            p = tool("spl-eval", "evaluate", "--method", f"S={cli_out}", "--tolerance", TOL,
                     "--no-figures", "--timings", "--out", ev_out, "--force")
            t = {}
            for line in p.stderr.splitlines():
                if line.startswith("timing: evaluate"):
                    t["evaluate"] = float(line.split(":")[-1].strip().split()[0])
                if line.startswith("timing: load inputs"):
                    t["load"] = float(line.split(":")[-1].strip().split()[0])
            return None, t

        def py_eval_mem():
            return spl.evaluate(m_py, tolerance=TOL), {}

        def py_eval_load():
            b, c = read_matches(cli_out / "matches.csv")
            m = spl.Matches(b, c, np.load(cli_out / "scores.npy"), method="seqslam")
            return spl.evaluate(m, tolerance=TOL), {}

        t2, ex2, last2 = interleaved(
            [("cli", cli_eval), ("py-mem", py_eval_mem), ("py-load", py_eval_load)], EVAL_ROUNDS)
        mj = json.loads((ev_out / "metrics.json").read_text())["evaluation"]["methods"][0]
        mp = last2["py-mem"]
        checks.append(check(
            abs(mp.auc - mj["auc"]) <= 1e-12 and abs(mp.r_at_100p - mj["recall_at_100_precision"]) <= 1e-12
            and abs(last2["py-load"].auc - mj["auc"]) <= 1e-12,
            f"spl.evaluate = spl-eval evaluate (AUC {mp.auc:.4f}, R@100P {mp.r_at_100p:.4f} at ±{TOL})"))
        eval_s = [e["evaluate"] for e in ex2["cli"]]

        # Where spl.evaluate's time beyond the CLI's evaluate step goes: the same
        # Matches with its scores in C order (as the CLI reads scores.npy), without
        # scores (no recall@K), and what building a Matches and copying the matrix cost.
        log("goal 1: the parts of spl.evaluate")
        S_c = np.ascontiguousarray(m_py.scores)
        m_c = spl.Matches(m_py.best, m_py.confidence, S_c, method="seqslam")
        m_none = spl.Matches(m_py.best, m_py.confidence, None, method="seqslam")
        t2b, _, _ = interleaved([
            ("seqslam-matches", lambda: (spl.evaluate(m_py, tolerance=TOL), {})),
            ("c-order", lambda: (spl.evaluate(m_c, tolerance=TOL), {})),
            ("no-scores", lambda: (spl.evaluate(m_none, tolerance=TOL), {})),
            ("matches-new", lambda: (spl.Matches(m_py.best, m_py.confidence, S_c, method="seqslam"), {})),
            ("np-copy", lambda: (np.array(S_c, copy=True), {})),
        ], EVAL_ROUNDS)
        score_layout = ("F (column-major)" if m_py.scores.flags["F_CONTIGUOUS"] else
                  "C (row-major)" if m_py.scores.flags["C_CONTIGUOUS"] else "strided")

        # ---------------------------------------------------------------- goal 2(a): createPR, recallAtK
        log("goal 2(a): spl.evaluate (vpr-tutorial-linspace-100, recall_k) vs numpy createPR + recallAtK")
        pw = spl.pairwise(ref, qry)  # cosine; best = column arg-max, confidence = its similarity
        S = pw.scores
        i = np.arange(N)
        GT = np.abs(i[:, None] - i[None, :]) <= TOL  # [reference x query], the ±TOL frames spl uses

        def spl_pr():
            return spl.evaluate(pw, tolerance=TOL, thresholds="vpr-tutorial-linspace-100", recall_k=KS), {}

        def np_pr():
            P, R = np_create_pr(S, GT)
            return (P, R, np_recall_at_k(S, GT, KS)), {}

        t3, _, last3 = interleaved([("spl", spl_pr), ("numpy", np_pr)], ROUNDS)
        ms = last3["spl"]
        P, R, rk = last3["numpy"]
        auc_np = float(trapz(P, R))
        r100_np = float(R[P == 1].max())
        ok = (len(ms.precision) == len(P) and np.allclose(ms.precision, P, rtol=0, atol=1e-12)
              and np.allclose(ms.recall, R, rtol=0, atol=1e-12) and abs(ms.auc - auc_np) <= 1e-12
              and abs(ms.r_at_100p - r100_np) <= 1e-12
              and all(abs(ms.recall_at_n[k] - rk[k]) <= 1e-12 for k in KS))
        checks.append(check(ok, f"createPR: the same {len(P)} (precision, recall) points, AUC {auc_np:.4f} = {ms.auc:.4f}, "
                                f"R@100P {r100_np:.4f}; recallAtK {', '.join(f'@{k} {rk[k]:.4f}' for k in KS)} = spl's"))

        # ---------------------------------------------------------------- goal 2(b): delta
        log("goal 2(b): spl.delta vs numpy Delta Descriptors")

        def spl_delta():
            return spl.delta(ref, qry, l=16), {}

        def numpy_delta():
            return np_delta(ref, qry, 16), {}

        t4, _, last4 = interleaved([("spl", spl_delta), ("numpy", numpy_delta)], ROUNDS)
        Sd = last4["numpy"]
        bd = np.argmax(Sd, axis=0)
        same = float(np.mean(bd == last4["spl"].best))
        sdiff = float(np.nanmax(np.abs(Sd - last4["spl"].scores)))
        checks.append(check(same >= 0.99, f"delta: same best match for {same:.2%} of queries; "
                                          f"max |Δ score| {sdiff:.1e}"))

        # ---------------------------------------------------------------- goal 2(c): seqslam
        log(f"goal 2(c): spl.seqslam vs numpy SeqSLAM at {SEQ_N} x {SEQ_N}")
        rs, qs = ref[:SEQ_N].copy(), qry[:SEQ_N].copy()

        def spl_seq():
            return spl.seqslam(rs, qs, difference="cosine"), {}

        def numpy_seq():
            return np_seqslam(rs, qs), {}

        STAGES.clear()
        t5, _, last5 = interleaved([
            ("spl", spl_seq), ("numpy", numpy_seq),
            # The matrix product both spend most of their time in: spl's (pairwise
            # cosine matching: the product and a column arg-max) and numpy's.
            ("spl-product", lambda: (spl.pairwise(rs, qs), {})),
            ("numpy-product", lambda: (np_cosine(rs, qs), {})),
        ], SEQ_ROUNDS)
        stages = {k: [st[k] for st in STAGES] for k in ("difference", "contrast", "search")}
        bn, cn, sn = last5["numpy"]
        msq = last5["spl"]
        scored = msq.best >= 0
        same = float(np.mean(bn[scored] == msq.best[scored]))
        border = bool(np.array_equal(bn < 0, ~scored))
        cdiff = float(np.nanmax(np.abs(cn - msq.confidence)))
        fin = np.isfinite(sn) & np.isfinite(msq.scores)
        layout = bool(np.array_equal(np.isfinite(sn), np.isfinite(msq.scores))
                      and np.array_equal(np.isnan(sn), np.isnan(msq.scores)))
        rel = float(np.max(np.abs(sn[fin] - msq.scores[fin]) / np.maximum(1.0, np.abs(msq.scores[fin]))))
        checks.append(check(same >= 0.99 and border and layout,
                            f"seqslam: same best match for {same:.2%} of the {int(scored.sum())} matched queries, "
                            f"same unmatched borders and -inf/NaN layout; max |Δ confidence| {cdiff:.1e}, "
                            f"max relative |Δ score| {rel:.1e}"))
        if LOOP_N:
            log(f"goal 2(c): spl.seqslam vs the start-by-start numpy SeqSLAM at {LOOP_N} x {LOOP_N}")
            rl, ql = ref[:LOOP_N].copy(), qry[:LOOP_N].copy()
            t6, _, last6 = interleaved([
                ("spl", lambda: (spl.seqslam(rl, ql, difference="cosine"), {})),
                ("numpy", lambda: (np_seqslam(rl, ql, loop_starts=True), {})),
            ], LOOP_ROUNDS)
            bl = last6["numpy"][0]
            ml = last6["spl"]
            ok = ml.best >= 0
            same = float(np.mean(bl[ok] == ml.best[ok]))
            checks.append(check(same >= 0.99 and np.array_equal(bl < 0, ~ok),
                                f"seqslam, start by start at {LOOP_N} x {LOOP_N}: same best match for {same:.2%} "
                                f"of the {int(ok.sum())} matched queries"))
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)

    # -------------------------------------------------------------------- report
    secs = time.perf_counter() - t_start
    load_after = open("/proc/loadavg").read().split()[:3]
    model = "?"
    flags = ""
    for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
        if line.startswith("Model name:"):
            model = line.split(":", 1)[1].strip()
        if line.startswith("Flags:"):
            f = line.split(":", 1)[1].split()
            flags = ", ".join(x for x in ["avx2", "fma", "avx512f", "avx512bw", "avx512vl", "avx512_bf16", "amx_tile"] if x in f)
    cli_ver = tool("spl-match", "--version").stdout.strip() + f" (built at {str(cli_commit)[:7]})"
    med = statistics.median

    def ratio(a, b):
        # best / best, and (in brackets) the median of the per-round ratios: the
        # sides of one round ran back to back, so a slow spell of the machine
        # weighs on both.
        return f"{min(a) / min(b):.3f} ({med([x / y for x, y in zip(a, b)]):.3f})"

    p = print
    p(f"Recorded {started} ({secs:.0f} s in all) on {model}, {os.cpu_count()} cores ({flags}); "
      f"load average {' '.join(load_before)} before, {' '.join(load_after)} after.")
    p(f"spl {spl.__version__} ({spl.threads()} threads), {cli_ver}; Python {platform.python_version()}, "
      f"numpy {np.__version__}.")
    p(f"Inputs: synthetic, {N} × {DIM} float32 reference (AR(1) route, neighbours correlated 0.9) and query "
      f"(route + {NOISE:g}·N(0, 1)); tolerance ±{TOL} frames. Times: best of {ROUNDS} interleaved rounds "
      f"({EVAL_ROUNDS} for the evaluator) "
      f"(median in brackets); ratios: best / best (median of the per-round ratios).")
    p()
    p(f"**Goal 1: overhead of Python against the CLI, {N} × {N}.**")
    p()
    p("| work | CLI: whole command | CLI: its own timing | Python: arrays in memory | Python: np.load + call | "
      "in memory / CLI own timing | np.load + call / CLI whole |")
    p("|---|---:|---:|---:|---:|---:|---:|")
    p(f"| SeqSLAM, cosine | {fmt(t1['cli'])} | {fmt(match_s)} (`timings_s.match`) | {fmt(t1['py-mem'])} | "
      f"{fmt(t1['py-load'])} | {ratio(t1['py-mem'], match_s)} | {ratio(t1['py-load'], t1['cli'])} |")
    p(f"| evaluator (every metric, ±{TOL}) | {fmt(t2['cli'])} | {fmt(eval_s)} (`--timings` evaluate) | "
      f"{fmt(t2['py-mem'])} | {fmt(t2['py-load'])} (read matches.csv + np.load scores.npy + `spl.Matches`) | "
      f"{ratio(t2['py-mem'], eval_s)} | {ratio(t2['py-load'], t2['cli'])} |")
    p()
    p(f"The parts of `spl.evaluate` (same {N} × {N} SeqSLAM matches, best of {EVAL_ROUNDS} interleaved rounds): "
      f"on the Matches `spl.seqslam` returned (scores {score_layout}) {fmt(t2b['seqslam-matches'])}; "
      f"on a Matches of the same scores in C order {fmt(t2b['c-order'])}; without scores (no recall@K) "
      f"{fmt(t2b['no-scores'])}; the CLI's evaluate step {fmt(eval_s)}. Building a `spl.Matches` from the "
      f"C-order matrix: {fmt(t2b['matches-new'])}; `np.array(scores, copy=True)`: {fmt(t2b['np-copy'])}.")
    p()
    p(f"The CLI's SeqSLAM command besides `match`: `load` (read and SHA-256 the two .npy files) {fmt(load_s)}, "
      f"`write` (scores.npy, matches.csv, run.json) {fmt(write_s)}. "
      f"Reading `Matches.scores` ({N} × {N} float32) once: {fmt(scores_access)}.")
    p()
    p("**Goal 2: each function against a straightforward numpy implementation of the code it replaces.**")
    p()
    p("| function | spl | numpy | numpy / spl | size |")
    p("|---|---:|---:|---:|---|")
    p(f"| VPR_Tutorial `createPR` (single, 100 thresholds) + `recallAtK` (K = {', '.join(map(str, KS))}) vs "
      f"`spl.evaluate(thresholds=\"vpr-tutorial-linspace-100\", recall_k=…)` | {fmt(t3['spl'])} | {fmt(t3['numpy'])} | "
      f"{ratio(t3['numpy'], t3['spl'])} | {N} × {N} cosine similarity |")
    p(f"| Delta Descriptors (L = 16) + cosine matching vs `spl.delta` | {fmt(t4['spl'])} | {fmt(t4['numpy'])} | "
      f"{ratio(t4['numpy'], t4['spl'])} | {N} × {N}, {DIM}-d |")
    p(f"| OpenSeqSLAM (cosine difference, contrast enhancement, trajectory search, ds 10) vs `spl.seqslam` | "
      f"{fmt(t5['spl'])} | {fmt(t5['numpy'])} | {ratio(t5['numpy'], t5['spl'])} | {SEQ_N} × {SEQ_N}, {DIM}-d, "
      f"best of {SEQ_ROUNDS} |")
    p(f"| of which the difference matrix: `spl.pairwise` (cosine product + arg-max) vs numpy's float32 product "
      f"(OpenBLAS) | {fmt(t5['spl-product'])} | {fmt(t5['numpy-product'])} | "
      f"{ratio(t5['numpy-product'], t5['spl-product'])} | {SEQ_N} × {SEQ_N}, {DIM}-d |")
    if LOOP_N:
        p(f"| the same, the trajectory search start by start (a Python loop per start, as `doFindMatches.m` and "
          f"pySeqSLAM) vs `spl.seqslam` | {fmt(t6['spl'])} | {fmt(t6['numpy'])} | {ratio(t6['numpy'], t6['spl'])} | "
          f"{LOOP_N} × {LOOP_N}, {DIM}-d, best of {LOOP_ROUNDS} |")
    p()
    p(f"numpy SeqSLAM's stages at {SEQ_N} × {SEQ_N} (best of {SEQ_ROUNDS}): difference matrix {fmt(stages['difference'])}, "
      f"contrast enhancement (a loop over rows) {fmt(stages['contrast'])}, trajectory search (a loop over queries, "
      f"vectorised over starts and velocities) {fmt(stages['search'])}.")
    p()
    p("Checks (each numpy result against spl's, each Python result against the CLI's):")
    p()
    for c in checks:
        p(f"- {c}")


if __name__ == "__main__":
    main()
