"""The type stubs say what the functions do: every function, class and
keyword of the native module is in `_spl.pyi`, and the defaults the stubs
print give the same validated parameters as leaving the options out (the
library's defaults, which `spl-match` prints in its --help)."""

import ast
import inspect
import pathlib
import warnings

import numpy as np
import pytest
import spl
import spl._spl as native

from conftest import route

STUB = pathlib.Path(spl.__file__).with_name("_spl.pyi")
MATCHERS = ["pairwise", "seqslam", "delta", "hmm", "able", "opr", "vpr", "ism", "mcn", "fusion"]
# Options that choose inputs or the pixel front-end, not the method's parameters.
NOT_PARAMS = {"matrix", "matrix_kind", "resize", "patch", "no_patch_norm", "reference_positions",
              "query_positions"}


def stub_functions():
    tree = ast.parse(STUB.read_text())
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}


def defaults(fn):
    args = fn.args
    out = {}
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        if d is not None:
            out[a.arg] = ast.literal_eval(d)
    return out


def test_every_public_name_has_a_stub():
    text = STUB.read_text()
    for name in spl.__all__:
        if name != "__version__":
            assert f"def {name}(" in text or f"class {name}" in text, name
    assert set(spl.__all__) <= set(dir(native))


@pytest.mark.parametrize("method", MATCHERS)
def test_the_stub_defaults_are_the_defaults(method):
    reference, query = route(60, 16, seed=2)
    fn = stub_functions()[method]
    given = {k: v for k, v in defaults(fn).items() if k not in NOT_PARAMS}
    if method in ("seqslam", "hmm"):
        given["difference"] = "sad"
    if method == "mcn":
        given["projection_dim"] = 64
    f = getattr(spl, method)
    with warnings.catch_warnings():
        # SeqSLAM's and HMM's note on the default difference, fusion's on calibration.
        warnings.simplefilter("ignore")
        left_out = f(reference, query, **({"projection_dim": 64} if method == "mcn" else {}))
        explicit = f(reference, query, **given)
    assert explicit.params == left_out.params
    np.testing.assert_array_equal(explicit.best, left_out.best)
    # The stub names every keyword the function takes.
    sig = inspect.signature(getattr(native, method))
    stub_names = {a.arg for a in fn.args.args + fn.args.kwonlyargs}
    assert set(sig.parameters) == stub_names, set(sig.parameters) ^ stub_names
