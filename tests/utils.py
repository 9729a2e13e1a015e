"""Test helpers."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def finite_difference(
    fun: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float = 1e-6
) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``q``, shape (k, n) (or (n,) for scalars)."""
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        cols.append((np.asarray(fun(q + e)) - np.asarray(fun(q - e))) / (2.0 * h))
    return np.stack(cols, axis=-1)


def one_dof_chain():  # noqa: ANN201 - a pin.Model; pinocchio stays out of the helpers' imports
    """Every one-DOF joint type of Pinocchio in one chain, with masses, offsets and a frame.

    Joint placements are seeded random rotations and offsets; each joint carries a body
    and a joint frame; ``tip`` is a rotated operational frame on the last joint.
    """
    import pinocchio as pin

    model = pin.Model()
    rng = np.random.default_rng(7)
    joints = [
        pin.JointModelPX(),
        pin.JointModelRY(),
        pin.JointModelPrismaticUnaligned(np.array([1.0, 2.0, -2.0]) / 3.0),
        pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
        pin.JointModelPZ(),
        pin.JointModelRX(),
        pin.JointModelPY(),
        pin.JointModelRZ(),
    ]
    parent = 0
    for i, joint in enumerate(joints):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.normal(size=3)), rng.normal(size=3) * 0.2)
        parent = model.addJoint(parent, joint, placement, f"j{i}")
        model.addJointFrame(parent)
        inertia = pin.Inertia(1.0 + i, rng.normal(size=3) * 0.1, np.eye(3) * 0.01)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    tip = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.1), np.array([0.1, 0.0, 0.05]))
    model.addFrame(pin.Frame("tip", parent, 0, tip, pin.OP_FRAME))
    return model


def outcomes_in_threads(
    count: int, outcome: Callable[[int], object], workers: int = 4, rounds: int = 1
) -> dict[tuple[int, int, int], object]:
    """``outcome(k)`` for k in range(count) from ``workers`` threads started together.

    Each thread runs every k ``rounds`` times, in an order of its own (rotated by its
    index, reversed on odd rounds), so that threads overlap on different jobs.

    Returns:
        ``{(worker, round, k): outcome(k)}``; an exception in any thread is raised here.
    """
    import threading

    found: dict[tuple[int, int, int], object] = {}
    errors: list[BaseException] = []
    barrier = threading.Barrier(workers)

    def work(worker: int) -> None:
        try:
            barrier.wait()
            for r in range(rounds):
                order = list(range(count))
                order = order[worker % count :] + order[: worker % count]
                for k in order if (worker + r) % 2 == 0 else order[::-1]:
                    found[(worker, r, k)] = outcome(k)
        except BaseException as exc:  # noqa: BLE001 - raised below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(w,)) for w in range(workers)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]
    assert len(found) == workers * rounds * count
    return found
