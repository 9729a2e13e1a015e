"""Fixtures of the viewer tests: one app per test module and model, a study, a motion."""

from __future__ import annotations

import pytest

from posture.task import Task
from posture.viewer.app import ViewerApp
from tests.viewer import make_study, make_trajectory


@pytest.fixture(scope="module")
def full_app():
    app = ViewerApp(Task.from_toml("reach_right_hand"), port=0)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def iowa_app():
    app = ViewerApp(Task.from_toml("mi2004_point01"), port=0)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    return make_study(tmp_path_factory.mktemp("study"))


@pytest.fixture(scope="module")
def trajectory_file(tmp_path_factory):
    return make_trajectory(tmp_path_factory.mktemp("motion"))
