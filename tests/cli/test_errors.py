"""Bad input exits 2 with one line on stderr."""

from __future__ import annotations

import pytest

from posture.cli import main


@pytest.mark.parametrize(
    ("argv", "text"),
    [
        (["solve", "no_such_task"], "does not exist"),
        (["solve", "reach_right_hand", "--method", "newton"], "method"),
        (["evaluate", "reach_right_hand", "--q", "1,2,3"], "expected 36 values"),
        (["evaluate", "reach_right_hand", "--q", "a,b"], "comma-separated"),
        (["solve"], "Missing argument"),
        (["frobnicate"], "No such command"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    argv: list[str], text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and text in err
    assert "\n" not in err and "Traceback" not in err


def test_bad_task_file_exits_2(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[[goals]]\nkind = "position"\nframe = "right_grip"\ntarget = [0, nan, 0]\n')
    assert main(["solve", str(path)]) == 2
    err = capsys.readouterr().err
    assert "goals.0.target" in err and err.count("\n") == 1
