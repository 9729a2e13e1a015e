"""Build the kernels ahead of time: the extension module ``posture._kernels``.

``python -m posture.aot`` (run by ``make install``, through
``python -m posture.solvers.projection``) compiles every exported signature of every kernel
(``@jit(export=...)``, :mod:`posture.jit`) with ``numba.pycc`` into one extension module in
the package, with the digest of the kernel sources (:func:`posture.jit.source_digest`): at
run time the kernels load without numba, and only while the sources are unchanged.

The flags are the JIT's: ``error_model="numpy"``, no fastmath, and the Python wrappers
release the GIL (``nogil``); code for the host CPU (the JIT's target too). Timings and the
rationale: ``docs/design/start.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import shutil
import sys
import sysconfig
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from posture.jit import EXTENSION, KERNELS, SOURCES, Kernel, Signature, source_digest, symbol

#: The kernel modules (imported by the build; their kernels register themselves).
MODULES = tuple(
    "posture." + name.removesuffix(".py").replace("/", ".")
    for name in SOURCES
    if name not in ("jit.py", "aot.py")
)
PACKAGE = Path(__file__).resolve().parent


def exported() -> list[Kernel]:
    """The kernels with an exported signature, their modules imported."""
    for name in MODULES:
        importlib.import_module(name)
    return [k for k in KERNELS.values() if k.exported]


def numba_type(spec: Any) -> Any:
    """The numba type of an argument type (:data:`posture.jit.F1` ..., or a tuple of them)."""
    from numba import types
    from numba.core import sigutils

    if isinstance(spec, tuple):
        return types.Tuple(tuple(numba_type(s) for s in spec))
    return sigutils._parse_signature_string(spec)


def numba_signature(signature: Signature) -> tuple:
    """The numba argument types of a signature (the return type is inferred)."""
    return tuple(numba_type(spec) for spec in signature)


@contextlib.contextmanager
def _jit_flags() -> Iterator[None]:
    """numba.pycc's compiler with the JIT's flags (error model, GIL released)."""
    from numba.core.compiler import Flags

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import compiler

    class JitFlags(Flags):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.error_model = "numpy"
            self.release_gil = True
            self.fastmath = False

    saved = compiler.Flags
    compiler.Flags = JitFlags
    try:
        yield
    finally:
        compiler.Flags = saved


def _digest_function(digest: str) -> Any:
    scope: dict[str, Any] = {}
    exec(f"def source_digest():\n    return {digest!r}\n", scope)  # noqa: S102 - a constant
    return scope["source_digest"]


def extension_filename() -> str:
    """The extension's file name for this interpreter (``_kernels.cpython-311-...so``)."""
    return EXTENSION.rsplit(".", 1)[1] + sysconfig.get_config_var("EXT_SUFFIX")


def build(
    output_dir: Path = PACKAGE, verbose: bool = True, keys: Sequence[str] | None = None
) -> Path:
    """Compile the exported kernels into the extension in output_dir; returns its path.

    Built in a temporary directory and moved into place, so a running process keeps the
    file it loaded. Takes minutes (every exported kernel compiled from scratch).

    Args:
        output_dir: Where the extension goes (the package: where ``posture._kernels`` is).
        verbose: Print what is built and how long it took.
        keys: Only these kernels (``"module:name"``); default every exported one.
    """
    from numba import types

    with warnings.catch_warnings():  # pending deprecation since numba 0.57 (start.md)
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    kernels = [k for k in exported() if keys is None or k.key in keys]
    digest = source_digest()
    cc = CC(EXTENSION.rsplit(".", 1)[1])
    cc.target_cpu = "host"
    cc.verbose = False
    count = 0
    for kernel in kernels:
        for i, signature in enumerate(kernel.exported):
            cc.export(symbol(kernel.key, i), numba_signature(signature))(kernel.py_func)
            count += 1
    cc.export("source_digest", types.unicode_type())(_digest_function(digest))
    t0 = time.perf_counter()
    if verbose:
        print(f"compiling {count} kernel entry points ahead of time (numba.pycc)...", flush=True)
    with tempfile.TemporaryDirectory(prefix="posture-aot-") as tmp:
        cc.output_dir = tmp
        with _jit_flags():
            cc.compile()
        built = Path(tmp) / extension_filename()
        target = Path(output_dir) / built.name
        staged = target.with_suffix(".tmp")
        shutil.copyfile(built, staged)
        os.replace(staged, target)
    if verbose:
        print(f"built {target} in {time.perf_counter() - t0:.0f} s", flush=True)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m posture.aot [--output DIR]``: build the extension; 1 if the build failed."""
    parser = argparse.ArgumentParser(description="Build posture's kernels ahead of time.")
    parser.add_argument("--output", type=Path, default=PACKAGE)
    args = parser.parse_args(argv)
    try:
        build(args.output)
    except Exception as exc:  # noqa: BLE001 - any build failure leaves the JIT in charge
        print(f"AOT build failed ({type(exc).__name__}: {exc}); the JIT runs", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "MODULES",
    "PACKAGE",
    "build",
    "exported",
    "extension_filename",
    "main",
    "numba_signature",
    "numba_type",
]
