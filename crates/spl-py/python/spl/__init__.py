"""spl from Python: the sequence matchers, fusion filter, evaluator and
query perturbations of spl (a Rust implementation of Sequential Place
Learning), on numpy arrays.

Every function runs the same Rust code as the command-line tools: one
function per ``spl-match`` subcommand, with its options as keyword
arguments (``--r-window`` is ``r_window``) and the same defaults;
``evaluate`` as ``spl-eval evaluate``; ``perturb`` as ``spl-perturb``.
Errors are ``spl.SplError`` (a ``ValueError``) with the CLI's message.
The work runs with the GIL released, on all cores.

    import numpy as np, spl
    ref, qry = np.load("reference.npy"), np.load("query.npy")   # [frames x dim]
    m = spl.seqslam(ref, qry, difference="cosine")
    print(spl.evaluate(m, tolerance=2).auc)
"""

from ._spl import (
    FusionFilter,
    Matches,
    Metrics,
    Perturbed,
    SplError,
    __version__,
    able,
    delta,
    evaluate,
    fusion,
    hmm,
    ism,
    mcn,
    opr,
    pairwise,
    perturb,
    pixels,
    seqslam,
    threads,
    vpr,
)

__all__ = [
    "FusionFilter",
    "Matches",
    "Metrics",
    "Perturbed",
    "SplError",
    "__version__",
    "able",
    "delta",
    "evaluate",
    "fusion",
    "hmm",
    "ism",
    "mcn",
    "opr",
    "pairwise",
    "perturb",
    "pixels",
    "seqslam",
    "threads",
    "vpr",
]
