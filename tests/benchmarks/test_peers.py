"""The benchmarks' peer set-ups (benchmarks/peers.py) and run tables (benchmarks/tables.py)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pink", reason="pin-pink (a dev dependency) is not installed")
pytest.importorskip("daqp", reason="daqp (a dev dependency) is not installed")

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str, module: str):
    if module in sys.modules:
        return sys.modules[module]
    spec = importlib.util.spec_from_file_location(module, BENCHMARKS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[module] = mod
    spec.loader.exec_module(mod)
    return mod


peers = _load("peers", "peers")  # tables.py imports it as ``peers``
tables = _load("tables", "benchmark_tables")


@pytest.fixture(scope="module")
def task(full_body):
    return peers.reach_task(full_body)


@pytest.fixture(scope="module")
def pink_peer(task):
    return peers.PinkPeer(task)


def test_reduced_model_holds_the_task_joints_only(task, pink_peer):
    human = task.human
    assert pink_peer.model.nq == task.active.size == 13
    assert sorted(pink_peer.index.tolist()) == task.active.tolist()
    assert tuple(pink_peer.model.names[1:]) == tuple(human.joint_names[i] for i in task.active)
    # The locked joints sit at the task's start: the grip is where the full model has it.
    rng = np.random.default_rng(3)
    lo, hi = human.lower[pink_peer.index], human.upper[pink_peer.index]
    q_reduced = lo + rng.random(lo.size) * (hi - lo)
    pink_peer.configuration.update(q_reduced)
    grip = pink_peer.configuration.data.oMf[pink_peer.fid].translation
    np.testing.assert_allclose(
        grip, human.frame_position(pink_peer.full(q_reduced), peers.FRAME), atol=1e-12
    )


def test_three_targets_share_one_configuration_and_judge_with_the_task(task, pink_peer):
    configuration = pink_peer.configuration
    targets = peers.random_targets(task, 3, seed=5)
    for target in targets:
        t = task.with_goal_target(0, target)
        out = pink_peer.run(t)
        assert pink_peer.configuration is configuration
        assert out.extra["stop"] in ("reached", "stalled", "max_steps")
        assert 0 <= out.extra["steps"] <= pink_peer.stop.max_steps
        # pink's own verdict and posture's judgement of its final posture agree.
        assert out.extra["pink_reached"] == (out.distance <= peers.TOLERANCE + 1e-9)
        assert out.extra["pink_reached"] == out.reached
        assert out.objective == pytest.approx(t.evaluate(out.q).objective)
        # The locked joints never move.
        locked = np.setdiff1d(np.arange(task.human.nq), task.active)
        np.testing.assert_array_equal(out.q[locked], task.initial[locked])
    # A solve starts from its q0, not from where the last one ended.
    again = [pink_peer.run(task.with_goal_target(0, targets[0])) for _ in range(2)]
    np.testing.assert_array_equal(again[0].q, again[1].q)


def test_stall_stop_ends_the_loop_on_an_unreachable_target(task):
    far = task.with_goal_target(0, [3.0, 0.0, 0.0])  # 3 m ahead: out of reach
    peer = peers.PinkPeer(task)
    out = peer.run(far)
    assert out.extra["stop"] == "stalled"
    assert peer.stop.window <= out.extra["steps"] < peer.stop.max_steps
    assert not out.reached
    capped = peers.PinkPeer(task, stop=peers.StallStop(window=10_000, max_steps=25))
    out = capped.run(far)
    assert (out.extra["stop"], out.extra["steps"]) == ("max_steps", 25)


def _record(directory: Path, median_ms: float, seed: int = 0) -> dict:
    record = peers.RunRecord("reach_suite", {"targets": 10, "seed": seed, "no_record": False})
    rows = [
        {"solver": "posture projection", "n": 10, "median_ms": median_ms, "ratio_pink": 0.5},
        {"solver": "pink + daqp", "n": 10, "median_ms": 2 * median_ms, "ratio_pink": 1.0},
    ]
    record.add_table(
        "random", "Reach suite", rows, ("posture projection", "median_ms"), spread=("median_ms",)
    )
    return json.loads(record.save(directory).read_text())


def test_tables_pick_the_median_run_not_the_best(tmp_path):
    for ms in (1.0, 3.0, 2.0, 9.0):  # the lower middle of four: 2.0; the best: 1.0
        _record(tmp_path, ms)
    _record(tmp_path, 5.0, seed=1)  # other arguments: its own group
    runs = tables.load_runs(tmp_path)
    commit = runs[0]["commit"]
    text = "\n".join(tables.tables(runs, commit, include_dirty=True))
    first, second = text.split("#### Reach suite")[1:]
    assert "the median of 4 run(s)" in first
    assert "| posture projection | 10 | 2.00 |" in first
    assert "| pink + daqp | 10 | 4.00 |" in first
    assert "1.00-9.00" in first and "2.00-18.00" in first  # the spread of the run medians
    assert "the median of 1 run(s)" in second and "| posture projection | 10 | 5.00 |" in second
    assert tables.median_index([1.0, 3.0, 2.0]) == 2


def test_tables_leave_out_runs_of_a_dirty_tree(tmp_path):
    for ms, dirty in ((1.0, True), (4.0, False)):
        path = tmp_path / f"run{ms}.json"
        record = _record(tmp_path, ms)
        record["dirty"] = dirty
        for old in tmp_path.glob("2*.json"):
            old.unlink()
        path.write_text(json.dumps(record))
    runs = tables.load_runs(tmp_path)
    text = "\n".join(tables.tables(runs, runs[0]["commit"]))
    assert "the median of 1 run(s)" in text and "| posture projection | 10 | 4.00 |" in text
    assert tables.tables(runs, "0000000") == []
