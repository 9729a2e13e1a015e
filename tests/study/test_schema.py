"""The study-file schema: target points read from a CSV file."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import TaskFileError
from posture.study.spec import Study


def test_points_csv_with_and_without_header(tmp_path):
    (tmp_path / "a.csv").write_text("# targets\nz,x,y,label\n0.3,0.4,-0.2,a\n0.2,0.5,-0.1,b\n")
    (tmp_path / "b.csv").write_text("0.4,-0.2,0.3\n\n0.5,-0.1,0.2\n")
    for name in ("a.csv", "b.csv"):
        (tmp_path / "s.toml").write_text(
            f'task = "reach_right_hand"\n[grid]\nkind = "points"\nfile = "{name}"\n'
        )
        s = Study.from_toml(tmp_path / "s.toml")
        np.testing.assert_allclose(s.grid.points, [[0.4, -0.2, 0.3], [0.5, -0.1, 0.2]])
    (tmp_path / "c.csv").write_text("0.4,-0.2,0.3\n0.5,oops,0.2\n")
    (tmp_path / "s.toml").write_text(
        'task = "reach_right_hand"\n[grid]\nkind = "points"\nfile = "c.csv"\n'
    )
    with pytest.raises(TaskFileError, match=r"c\.csv:2: expected numbers") as err:
        Study.from_toml(tmp_path / "s.toml")
    assert err.value.field == "grid.file"
