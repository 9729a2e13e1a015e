"""The ahead-of-time build: signatures in numba's types, and a build checked against the JIT."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from posture import aot, jit
from posture.jit import B1, F1, F2, I1, B, F, I


def test_argument_types_become_numba_types():
    from numba import types

    args = aot.numba_signature((F1, (I1, F2, B1), F, I, B))
    assert args[0] == types.Array(types.float64, 1, "A")
    assert args[1] == types.Tuple(
        (
            types.Array(types.int64, 1, "A"),
            types.Array(types.float64, 2, "A"),
            types.Array(types.boolean, 1, "A"),
        )
    )
    assert args[2:] == (types.float64, types.int64, types.boolean)


def test_the_entry_points_are_exported():
    keys = {k.key.split(":")[1] for k in aot.exported()}
    assert {"solve", "predict", "cholesky", "segment_rows", "distance_curvature"} <= keys
    assert "_merit" not in keys  # called from kernels only


def test_symbols_are_distinct():
    names = [jit.symbol(k.key, i) for k in aot.exported() for i in range(len(k.exported))]
    assert len(set(names)) == len(names)


def _load(path):  # noqa: ANN001, ANN202
    spec = importlib.util.spec_from_file_location(jit.EXTENSION, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_build_runs_like_the_jit(tmp_path):
    """Two small kernels built into a directory (the real build: ``make install``)."""
    keys = [
        "posture.solvers.projection.kernels:cholesky",
        "posture.solvers.projection.kernels:cholesky_apply",
    ]
    path = aot.build(tmp_path, verbose=False, keys=keys)
    assert path.name == aot.extension_filename() and path.parent == tmp_path
    ext = _load(path)
    assert jit.check_extension(ext, jit.source_digest()).backend == "aot"
    from posture.solvers.projection.kernels import cholesky, cholesky_apply

    rng = np.random.default_rng(1)
    m = rng.normal(size=(9, 9))
    a = m @ m.T + np.eye(9)
    low_aot, low_jit = np.zeros((9, 9)), np.zeros((9, 9))
    assert getattr(ext, jit.symbol(cholesky.key, 0))(a, low_aot)
    assert cholesky.dispatcher(a, low_jit)
    assert np.array_equal(low_aot, low_jit)
    b = rng.normal(size=9)
    x_aot, x_jit = np.zeros(9), np.zeros(9)
    getattr(ext, jit.symbol(cholesky_apply.key, 0))(low_aot, b, x_aot)
    cholesky_apply.dispatcher(low_jit, b, x_jit)
    assert np.array_equal(x_aot, x_jit)
    assert not hasattr(ext, jit.symbol("posture.solvers.projection.kernels:solve", 0))


def test_a_failed_build_says_so(monkeypatch, capsys):
    def fail(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise RuntimeError("no compiler")

    monkeypatch.setattr(aot, "build", fail)
    assert aot.main([]) == 1
    assert "AOT build failed (RuntimeError: no compiler)" in capsys.readouterr().err


@pytest.mark.skipif(sys.platform == "win32", reason="file names")
def test_the_extension_file_name_is_the_interpreter_s():
    assert aot.extension_filename().startswith("_kernels.")
    assert aot.extension_filename().endswith(".so")
