"""Compiled evaluation of CasADi functions: C code generated, built once, cached on disk.

IPOPT's NLP functions and their derivatives are generated as C by CasADi and compiled with
the system's C compiler (``compile = true``); libraries are cached by a fingerprint of the
model and the task structure.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from posture.exceptions import SolverError, SolverNotAvailable
from posture.humans.symbolic import require_casadi

if TYPE_CHECKING:  # pragma: no cover
    import casadi

__all__ = [
    "cache_directory",
    "compile_function",
    "compile_nlpsol",
    "compiler_available",
    "model_fingerprint",
]

_WORKING_DIRECTORY = threading.Lock()


def model_fingerprint(model: pin.Model) -> str:
    """A digest of everything the symbolic expressions of a model depend on.

    Joint types, axes, parents and placements, masses and centres of mass, frames (names,
    parents, placements), gravity and joint limits. Two models with the same fingerprint
    give identical CasADi expressions, so NLPs built for one serve the other (a human
    loaded twice from the same file, for instance).
    """
    digest = hashlib.sha256()

    def add(*values: Any) -> None:
        for value in values:
            if isinstance(value, str):
                digest.update(value.encode())
            else:
                digest.update(np.ascontiguousarray(value, dtype=float).tobytes())

    add(np.array([model.nq, model.nv, model.njoints, model.nframes]))
    for jid in range(model.njoints):
        joint = model.joints[jid]
        name = joint.shortname()
        add(name, model.names[jid], np.array([model.parents[jid], joint.idx_q]))
        if "Unaligned" in name:
            add(np.array(joint.extract().axis))
        add(model.jointPlacements[jid].homogeneous)
        inertia = model.inertias[jid]
        add(np.array([inertia.mass]), np.array(inertia.lever))
    for frame in model.frames:
        add(frame.name, np.array([frame.parentJoint]), frame.placement.homogeneous)
    add(np.array(model.gravity.linear), model.lowerPositionLimit, model.upperPositionLimit)
    return digest.hexdigest()


# Compiled evaluation ---------------------------------------------------------------------


def compiler_available() -> str | None:
    """The C compiler CasADi code can be built with (``$CC``, gcc, cc, clang), or ``None``."""
    for candidate in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def cache_directory() -> Path:
    """Where compiled NLPs are kept: ``$POSTURE_CACHE_DIR`` or ``~/.cache/posture/casadi``."""
    root = os.environ.get("POSTURE_CACHE_DIR")
    base = Path(root) if root else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return (base if root else base / "posture") / "casadi"


def compile_nlpsol(
    name: str,
    nlp: dict[str, Any],
    options: dict[str, Any],
    *,
    flags: Sequence[str] = ("-O1",),
    directory: Path | None = None,
) -> casadi.Function:
    """An IPOPT solver whose NLP functions are compiled C, cached on disk by content.

    CasADi generates C for the objective, constraints, their derivatives and the Hessian of
    the Lagrangian; the source is hashed, compiled once into a shared library with the
    system compiler (``-O1`` by default: most of the speed, a fraction of ``-O3``'s build
    time) and loaded by ``nlpsol`` from then on, in this and later processes. Identical
    models and task structures therefore compile once per machine.

    Args:
        name: Solver name.
        nlp: The NLP ``{"x", "p", "f", "g"}`` of SX expressions.
        options: ``nlpsol`` options.
        flags: Compiler flags.
        directory: Cache directory (default :func:`cache_directory`).

    Returns:
        The solver (same interface as ``casadi.nlpsol``).

    Raises:
        SolverNotAvailable: If no C compiler is found.
        SolverError: If the compiler fails.
    """
    ca = require_casadi()
    _require_compiler()
    plain = ca.nlpsol(name, "ipopt", nlp, options)
    library = _compiled_library(name, plain.generate_dependencies, flags, directory)
    return ca.nlpsol(name, "ipopt", str(library), options)


def compile_function(
    function: casadi.Function,
    *,
    flags: Sequence[str] = ("-O1",),
    directory: Path | None = None,
) -> casadi.Function:
    """A CasADi function as compiled C (``casadi.external``), cached on disk by content.

    As :func:`compile_nlpsol`, for a plain function (no derivatives are generated: use it
    for functions that are only evaluated).

    Raises:
        SolverNotAvailable: If no C compiler is found.
        SolverError: If the compiler fails.
    """
    ca = require_casadi()
    _require_compiler()
    name = function.name()
    library = _compiled_library(name, function.generate, flags, directory)
    return ca.external(name, str(library))


def _require_compiler() -> str:
    compiler = compiler_available()
    if compiler is None:
        raise SolverNotAvailable(
            "compiled evaluation needs a C compiler (gcc, cc or clang, or $CC); set "
            "compile = false to evaluate the NLP in CasADi's virtual machine"
        )
    return compiler


def _compiled_library(
    name: str, generate: Any, flags: Sequence[str], directory: Path | None
) -> Path:
    """Generate C with ``generate(file_name)``, compile it once, return the library's path."""
    ca = require_casadi()
    compiler = _require_compiler()
    folder = Path(directory) if directory is not None else cache_directory()
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        source = Path(tmp) / f"{name}.c"
        with _WORKING_DIRECTORY:
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                generate(source.name)
            finally:
                os.chdir(cwd)
        text = source.read_bytes()
        digest = hashlib.sha256(text + " ".join(flags).encode() + ca.__version__.encode())
        library = folder / f"{name}_{digest.hexdigest()[:20]}.so"
        if not library.is_file():
            partial = Path(tmp) / library.name
            cmd = [compiler, "-shared", "-fPIC", *flags, str(source), "-o", str(partial), "-lm"]
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise SolverError(
                    f"compiling {name} with {compiler} failed: {done.stderr.strip()[:500]}"
                )
            # Atomic, so that concurrent processes never load a half-written library.
            os.replace(partial, library)
    return library
