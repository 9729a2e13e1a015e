"""The kernels' back-ends: the AOT extension when built from these sources, the JIT otherwise."""

from __future__ import annotations

import ast
import copy
import os
import shutil
import subprocess
import sys
import threading
import types
from pathlib import Path

import numpy as np
import pytest

import posture
from posture import jit
from posture.jit import B2, F1, I1, B, F, I, Kernel

ROOT = Path(jit.__file__).resolve().parent


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("POSTURE_KERNELS", None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT.parent), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


def _run(code: str, **extra: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], env=_env(**extra), capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


# ------------------------------------------------------------------- argument checks


def test_checker_accepts_exactly_the_exported_types():
    check = jit.checker((F1, (I1, B2), F, I, B))
    f1, i1, b2 = np.zeros(3), np.zeros(2, dtype=np.int64), np.zeros((2, 2), dtype=bool)
    assert check(f1, (i1, b2), 1.0, 2, True)
    assert check(f1[::2], (i1, b2), 1, np.int64(2), np.bool_(False))  # strides, NumPy scalars
    assert not check(f1, (i1, b2), 1.0, 2.0, True)  # a float for an int
    assert not check(f1, (i1, b2), 1.0, 2, 1)  # an int for a bool
    assert not check(f1.astype(np.float32), (i1, b2), 1.0, 2, True)  # dtype
    assert not check(f1[None], (i1, b2), 1.0, 2, True)  # dimensions
    assert not check(f1, (i1, b2, b2), 1.0, 2, True)  # tuple length
    assert not check(f1, [i1, b2], 1.0, 2, True)  # a list for a tuple
    assert not check(f1, (i1, b2.astype(np.int64)), 1.0, 2, True)  # nested dtype
    assert not check([0.0, 0.0, 0.0], (i1, b2), 1.0, 2, True)  # not an array
    with pytest.raises(TypeError):  # arity (Kernel.__call__ takes it as a mismatch)
        check(f1, (i1, b2), 1.0, 2)


def test_checker_refuses_an_unknown_type():
    with pytest.raises(ValueError, match="float32"):
        jit.checker(("float32[:]",))
    with pytest.raises(ValueError, match="::1"):
        jit.checker(("float64[::1]",))


def _add(a, out):  # noqa: ANN001, ANN202
    for i in range(a.shape[0]):
        out[i] = a[i] + 1.0
    return out[0]


def test_a_call_off_the_exported_signatures_runs_on_the_jit():
    kernel = Kernel(_add, [(F1, F1)])
    calls = []

    def extension_function(a, out):  # noqa: ANN001, ANN202 - stands for the extension's
        calls.append(a)
        return -1.0

    kernel._aot = [(jit.checker(kernel.exported[0]), extension_function)]
    a = np.arange(3.0)
    assert kernel(a, np.zeros(3)) == -1.0 and len(calls) == 1
    out = np.zeros(3, dtype=np.float32)  # not the exported signature
    assert kernel(a, out) == 1.0 and list(out) == [1.0, 2.0, 3.0]
    assert len(calls) == 1 and kernel.jit_calls == 1


def test_kernels_keep_their_python_functions():
    from posture.solvers.projection import kernels

    assert isinstance(kernels.solve, Kernel)
    assert kernels.solve.py_func.__name__ == "solve" and kernels.solve.__doc__
    assert kernels.solve.key == "posture.solvers.projection.kernels:solve"


# ------------------------------------------------------------------ staleness, sources


def test_an_extension_of_other_sources_is_stale():
    digest = jit.source_digest()
    assert (
        jit.check_extension(types.SimpleNamespace(source_digest=lambda: digest), digest).backend
        == "aot"
    )
    stale = jit.check_extension(types.SimpleNamespace(source_digest=lambda: "0" * 64), digest)
    assert (stale.backend, stale.reason, stale.extension) == ("jit", "stale", None)
    assert jit.check_extension(types.SimpleNamespace(), digest).reason == "stale"


def test_the_digest_follows_every_kernel_source(tmp_path):
    for name in jit.SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / name, tmp_path / name)
    assert jit.source_digest(tmp_path) == jit.source_digest()
    seen = {jit.source_digest()}
    for name in jit.SOURCES:
        path = tmp_path / name
        text = path.read_bytes()
        path.write_bytes(text + b"\n")
        seen.add(jit.source_digest(tmp_path))
        path.write_bytes(text)
    assert len(seen) == len(jit.SOURCES) + 1


def _decorated_with_jit(path: Path) -> bool:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                target = dec.func if isinstance(dec, ast.Call) else dec
                if isinstance(target, ast.Name) and target.id in ("jit", "_jit"):
                    return True
    return False


def test_every_module_with_a_kernel_is_hashed_and_built():
    from posture import aot

    with_kernels = {str(p.relative_to(ROOT)) for p in ROOT.rglob("*.py") if _decorated_with_jit(p)}
    assert with_kernels and with_kernels <= set(jit.SOURCES)
    modules = {k.split(":")[0] for k in jit.KERNELS} | set(aot.MODULES)
    assert modules == set(aot.MODULES)


def test_the_jit_is_forced_by_the_environment():
    code = "import posture.jit as j; s = j.status(); print(s.backend, s.reason)"
    assert _run(code, POSTURE_KERNELS="jit") == "jit forced by POSTURE_KERNELS=jit"


def test_import_posture_does_not_import_numba():
    code = "import sys, posture; print('numba' in sys.modules)"
    assert _run(code) == "False"


# --------------------------------------------------------------------- the extension

needs_extension = pytest.mark.skipif(
    jit.backend() != "aot",
    reason=f"AOT extension {jit.status().reason} (make install builds it)",
)
AOT_TASKS = (
    "reach_right_hand",
    "reach_two_hands",
    "look_and_reach",
    "hold_box",
    "mi2004_point03",
    "reach_past_shelf_edge",
)


@needs_extension
def test_the_extension_serves_the_catalogue_without_numba():
    code = (
        "import sys, posture, posture.jit as j\n"
        f"for name in {AOT_TASKS!r}:\n"
        "    posture.solve(posture.Task.from_toml(name))\n"
        "posture.solve(posture.Task.from_toml('reach_past_shelf_edge'), method='ipopt')\n"
        "late = [k for k, v in j.KERNELS.items() if v.jit_calls]\n"
        "print(j.backend(), 'numba' in sys.modules, late)\n"
    )
    assert _run(code) == "aot False []"


@needs_extension
def test_a_stale_or_missing_extension_is_not_used(tmp_path):
    """A copy of the package: the extension as built, then a kernel edited, then removed."""
    copy_root = tmp_path / "posture"
    shutil.copytree(ROOT, copy_root, ignore=shutil.ignore_patterns("__pycache__"))
    code = (
        "import posture, posture.jit as j; s = j.status(); "
        f"print(s.backend, s.reason, posture.__file__.startswith({str(tmp_path)!r}))"
    )

    def run() -> str:
        out = subprocess.run(
            [sys.executable, "-c", code],
            env={**_env(), "PYTHONPATH": str(tmp_path)},
            cwd=tmp_path,
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()

    assert run() == "aot built True"
    kernels = copy_root / "solvers" / "projection" / "kernels.py"
    kernels.write_text(kernels.read_text() + "\n# edited\n")
    assert run() == "jit stale True"
    for built in copy_root.glob("_kernels.*"):
        built.unlink()
    assert run() == "jit not built True"


def _same(a, b) -> bool:  # noqa: ANN001
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    return a == b or (a != a and b != b)


@needs_extension
def test_the_extension_and_the_jit_agree_bitwise(monkeypatch):
    calls = []
    call = Kernel.__call__

    def record(self, *args):  # noqa: ANN001, ANN202
        calls.append((self, copy.deepcopy(args)))
        return call(self, *args)

    monkeypatch.setattr(Kernel, "__call__", record)
    for name in AOT_TASKS:
        posture.solve(posture.Task.from_toml(name))
    monkeypatch.undo()
    compared = set()
    for kernel, args in calls:
        fns = [fn for check, fn in kernel.aot_functions() if check(*args)]
        assert fns, kernel.key
        on_aot, on_jit = copy.deepcopy(args), copy.deepcopy(args)
        out_aot, out_jit = fns[0](*on_aot), kernel.dispatcher(*on_jit)
        assert _same(out_aot, out_jit) and _same(on_aot, on_jit), kernel.key
        compared.add(kernel.key.split(":")[1])
    assert {"solve", "segment_rows", "link_points", "pair_gradients"} <= compared


def _seen_running(factor) -> bool:  # noqa: ANN001
    """Whether this thread ran while ``factor`` was inside one Cholesky call in another."""
    n = 1000
    rng = np.random.default_rng(0)
    m = rng.normal(size=(n, n))
    a = m @ m.T + n * np.eye(n)
    for _ in range(3):
        low, done = np.zeros((n, n)), threading.Event()
        thread = threading.Thread(target=lambda: (factor(a, low), done.set()))  # noqa: B023
        thread.start()
        midway = False
        while not done.is_set():  # a partial factor is visible only during the call
            midway = midway or (low[0, 0] != 0.0 and low[n - 1, n - 1] == 0.0)
        thread.join()
        assert np.allclose(low @ low.T, a)
        if midway:
            return True
    return False


@needs_extension
def test_the_extension_releases_the_gil():
    from posture.solvers.projection.kernels import cholesky

    check, function = cholesky.aot_functions()[0]
    assert _seen_running(function)


def test_the_jit_releases_the_gil():
    from posture.solvers.projection.kernels import cholesky

    assert _seen_running(cholesky.dispatcher)


def test_a_kernel_holding_the_gil_is_not_seen_running():
    import numba

    from posture.solvers.projection.kernels import cholesky

    assert not _seen_running(numba.njit(nogil=False)(cholesky.py_func))


def test_the_makefile_rebuilds_on_every_kernel_source():
    makefile = (ROOT.parent / "Makefile").read_text()
    block = makefile.split("KERNEL_SOURCES :=", 1)[1].split("\n\n", 1)[0]
    listed = {w for w in block.replace("\\", " ").split() if w.endswith(".py")}
    assert listed == {f"posture/{name}" for name in jit.SOURCES}
