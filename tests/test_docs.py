"""The examples of docs/extending.md run as written, in a fresh process."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
LINE = re.compile(r"^(projection|ipopt): reached=(\w+).* cost=([-\d.]+)$")


def _run(code: str, tmp_path: Path) -> list[str]:
    script = tmp_path / "example.py"
    script.write_text(code)
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_the_page_has_a_cost_and_a_goal_example() -> None:
    assert len(BLOCKS) >= 2
    assert "(CostTerm)" in BLOCKS[0] and "(Goal)" in BLOCKS[1]
    assert len(BLOCKS[0].splitlines()) < 80  # the class itself is under 60 lines


@pytest.mark.parametrize("index", [0, 1], ids=["cost", "goal"])
def test_example_runs_and_both_methods_agree(index: int, tmp_path: Path) -> None:
    pytest.importorskip("casadi")
    lines = _run(BLOCKS[index], tmp_path)
    found = {m.group(1): m for line in lines if (m := LINE.match(line))}
    assert set(found) == {"projection", "ipopt"}, lines
    assert all(m.group(2) == "True" for m in found.values()), lines
    costs = [float(m.group(3)) for m in found.values()]
    assert abs(costs[0] - costs[1]) <= 1e-3 * max(1.0, abs(costs[0])), lines
    if index == 0:  # the cost gives a compiled form: projection runs on the fused kernels
        assert "path=compiled" in found["projection"].group(0), lines


def test_task_file_docs_list_every_builtin_kind() -> None:
    from posture.terms import cost_kinds, goal_kinds, is_builtin

    text = (DOC.parent / "task-files.md").read_text()
    for table in (goal_kinds(task_files=True), cost_kinds(task_files=True)):
        for kind, cls in table.items():
            if is_builtin(cls):
                assert f"| `{kind}` |" in text, kind
