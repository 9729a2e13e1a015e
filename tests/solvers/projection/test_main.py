"""``python -m posture.solvers.projection``: the install step (build, check, or the JIT)."""

from __future__ import annotations

import os

import pytest

from posture import aot, jit
from posture.solvers.projection import __main__ as install


def test_a_failed_build_warms_the_jit(monkeypatch):
    warmed = []
    monkeypatch.setenv("POSTURE_KERNELS", "auto")
    monkeypatch.setattr(aot, "main", lambda argv: 1)
    monkeypatch.setattr(install, "warm", lambda: warmed.append(os.environ["POSTURE_KERNELS"]))
    assert install.main([]) == 0
    assert warmed == ["jit"]


def test_an_extension_that_is_not_used_warms_the_jit(monkeypatch):
    warmed = []
    monkeypatch.setenv("POSTURE_KERNELS", "auto")
    monkeypatch.setattr(aot, "main", lambda argv: 0)
    monkeypatch.setattr(install, "check_extension", lambda: "jit stale True")
    monkeypatch.setattr(install, "warm", lambda: warmed.append(True))
    assert install.main([]) == 0
    assert warmed == [True]


def test_jit_only_builds_nothing(monkeypatch):
    monkeypatch.setenv("POSTURE_KERNELS", "auto")
    monkeypatch.setattr(aot, "main", lambda argv: pytest.fail("built"))
    monkeypatch.setattr(install, "warm", lambda: None)
    assert install.main(["--jit"]) == 0


@pytest.mark.skipif(jit.backend() != "aot", reason=f"AOT extension {jit.status().reason}")
def test_the_check_solves_on_the_extension():
    assert install.check_extension() == "aot built True"
