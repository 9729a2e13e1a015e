"""``posture humans`` and ``posture tasks``."""

from __future__ import annotations

import pytest

from posture.cli import main


def test_listings(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["humans"]) == 0
    out = capsys.readouterr().out
    assert "full_body" in out and "female_p5" in out
    assert main(["tasks"]) == 0
    assert "reach_right_hand" in capsys.readouterr().out
