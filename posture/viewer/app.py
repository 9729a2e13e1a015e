"""The viser app: inspect and steer a task's posture live in the browser.

:class:`ViewerApp` serves one task. The scene shows the human, its goals (by kind) and the
task's obstacles; every goal has a transform control, and dragging it re-solves the task with
the current posture as the warm start (``posture.solve(task, method, q0=q)``). Drag events
arrive faster than a solve on a slow machine, so they are coalesced: a solver thread always
takes the latest pose of each dragged goal, solves once and redraws (latest wins, nothing
queues up). The GUI panels show the solver status and achieved re-solve rate, the method, the
cost weights, the human and its anthropometry, each cost term, each goal's error and reach
status, RULA/REBA/OWAS scores and the joint table against the limits (joints within 5 % of
their range from a limit are highlighted), with reset, JSON export and screenshot buttons.

The methods of :class:`ViewerApp` (``move_goal``, ``set_method``, ``set_cost_weight``,
``set_human``, ``show_posture``, ``reset``, ``export``, ``screenshot``) are the server API:
the GUI calls them, and so can scripts and tests. They are thread-safe.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import io
import json
import socket
import threading
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from posture.exceptions import InvalidInput, PostureError
from posture.humans import Human, load_human, scale_human
from posture.result import Result
from posture.task import METHODS, Evaluation, Task
from posture.viewer.scene import (
    GoalVisual,
    HumanVisual,
    ObstacleVisual,
    clearances,
    goal_from_gizmo,
    goal_gizmo,
    human_visual,
    obstacles_of,
    rotation_from_wxyz,
    task_links,
)

#: Share of a joint's range within which it counts as close to a limit.
NEAR_LIMIT = 0.05
#: Shortest time between two panel refreshes while dragging [s].
PANEL_PERIOD = 0.1
_CUSTOM = "custom"


class PortInUse(InvalidInput):
    """The viewer's port is taken by another program."""


class ViewerNotAvailable(PostureError):
    """viser, which the viewer needs, is not installed."""


@dataclasses.dataclass(frozen=True)
class JointRow:
    """One row of the joint table.

    Attributes:
        name: Joint name.
        value: Joint value [rad or m].
        lower: Lower limit.
        upper: Upper limit.
        active: Whether the task moves the joint.
        near_limit: Whether the value is within :data:`NEAR_LIMIT` of the range from a limit.
        prismatic: Whether the joint is prismatic (values in metres, else radians).
    """

    name: str
    value: float
    lower: float
    upper: float
    active: bool
    near_limit: bool
    prismatic: bool = False


def joint_rows(human: Human, q: np.ndarray, active: npt.ArrayLike = ()) -> list[JointRow]:
    """The joint table: each joint against its limits.

    A joint is near a limit when its distance to the limit is at most 5 % of its range
    (joints without range never are).
    """
    moving = {int(i) for i in np.asarray(active, dtype=int).reshape(-1)}
    rows = []
    for i, name in enumerate(human.joint_names):
        lo, hi, v = float(human.lower[i]), float(human.upper[i]), float(q[i])
        span = hi - lo
        # The relative slack keeps a joint exactly at 5 % near despite rounding.
        near = (
            span > 0.0
            and np.isfinite(span)
            and min(v - lo, hi - v) <= NEAR_LIMIT * span * (1 + 1e-12)
        )
        kind = human.model.joints[i + 1].shortname()
        prismatic = kind.startswith("JointModelP")
        rows.append(JointRow(name, v, lo, hi, i in moving, bool(near), prismatic))
    return rows


def check_bind(host: str, port: int) -> None:
    """Fail early, with one line, if the viewer cannot listen on ``host:port``.

    viser would silently move to the next free port; the viewer refuses instead, so the URL
    it prints is the one asked for.

    Raises:
        InvalidInput: Bad port number or a host that is not an address of this machine.
        PortInUse: Another program listens on the port.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InvalidInput(f"--port: {port!r} is not a port number (0-65535)")
    # Port 0 is probed too: it checks that the host is an address of this machine (viser
    # would otherwise retry forever).
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InvalidInput(f"--host: cannot resolve '{host}': {exc.strerror}") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        # Like the server itself: a port left in TIME_WAIT by a previous run is free.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise PortInUse(
                    f"--port: port {port} on {host} is already in use; stop the program "
                    "using it or give another --port"
                ) from None
            raise InvalidInput(
                f"--host: cannot listen on {host}:{port}: {exc.strerror or exc}"
            ) from None


class ViewerApp:
    """A viser server showing one task, steerable from the browser.

    Args:
        task: The task.
        host: Address to listen on (``127.0.0.1``: this machine only).
        port: Port (0: any free port).
        method: Solver method (default: the task's).
        solve: Solve the task on start (otherwise show its initial posture).

    Raises:
        PortInUse: The port is taken.
        InvalidInput: Bad host, port or method.

    Attributes:
        server: The ``viser.ViserServer``.
        task: The current task (goals moved, weights changed, human replaced).
        q: The current posture, (nq,).
        result: The last solver result, or ``None`` when the posture was not solved for
            (a study row or a motion frame is shown).
        evaluation: The task's evaluation of ``q``.
        message: The last error (an unsolvable request), ``""`` when none.
        note: Where a shown (not solved) posture comes from, ``""`` otherwise.
        scores: The RULA/REBA/OWAS scores of ``q`` (``score_all``), or a ``not scored``
            message.
        study: The :class:`~posture.viewer.study_view.StudyView`, when one is shown.
        motion: The :class:`~posture.viewer.motion_view.MotionView`, when one is shown.
    """

    def __init__(
        self,
        task: Task,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        method: str | None = None,
        solve: bool = True,
    ):
        try:
            import viser
        except ImportError:
            raise ViewerNotAvailable(
                "the viewer needs viser; install it with: pip install 'posture[viewer]'"
            ) from None
        if method is not None and method not in METHODS:
            raise InvalidInput(f"method: '{method}' is not one of {', '.join(METHODS)}")
        check_bind(host, port)
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: we print the URL
            server = viser.ViserServer(
                host=host, port=port, label=f"posture: {task.name or 'task'}", verbose=False
            )
        if port and server.get_port() != port:
            server.stop()
            raise PortInUse(f"--port: port {port} on {host} is already in use; give another")
        self.server = server
        self.host = host
        self._lock = threading.RLock()
        self._cond = threading.Condition()
        self._pending: dict[int, tuple[np.ndarray | None, np.ndarray | None, bool]] = {}
        self._dragging: set[int] = set()
        self._stopped = False
        self._tls = threading.local()  # per thread: "setting GUI values, skip callbacks"
        self._solve_times: deque[float] = deque(maxlen=240)
        self._last_panels = 0.0
        self._initial_task = task
        self._initial_method = method or task.method
        self.task = task
        self.method = self._initial_method
        self.q = task.initial.copy()
        self.result: Result | None = None
        self.evaluation: Evaluation = task.evaluate(self.q)
        self.message = ""
        self.note = ""
        self.scores: dict[str, Any] = {}
        self.visual: HumanVisual | None = None
        self.goal_visuals: list[GoalVisual] = []
        self.obstacle_visual: ObstacleVisual | None = None
        self.panels: dict[str, Any] = {}
        self._weight_sliders: list[Any] = []
        self._fk: Any = None
        self._busy = False
        self._same_joints = True
        self._link_set: Any = None
        self.study: Any = None
        self.motion: Any = None
        server.scene.set_up_direction("+z")
        try:
            with self._lock:
                self._build_scene()
                self._build_gui()
                if solve:
                    self._solve()
                self._render(panels=True)
        except BaseException:
            with contextlib.redirect_stdout(io.StringIO()):
                server.stop()
            raise
        self._worker = threading.Thread(target=self._loop, name="posture-viewer", daemon=True)
        self._worker.start()

    # Server facts ------------------------------------------------------------------------

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The address to open in a browser (this machine's name when bound to every address)."""
        host = socket.gethostname() if self.host in ("0.0.0.0", "::", "") else self.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.port}"

    @property
    def local_only(self) -> bool:
        """Whether only this machine can connect (a loopback address)."""
        return self.host in ("localhost",) or self.host.startswith("127.") or self.host == "::1"

    @property
    def human(self) -> Human:
        """The human shown."""
        return self.task.human

    # Scene -------------------------------------------------------------------------------

    def _build_scene(self) -> None:
        scene = self.server.scene
        human = self.task.human
        self._fk = human.model.createData()
        if self.visual is not None:
            self.visual.remove()
        self.visual = human_visual(scene, human)
        floor = min(self.visual.lowest_point(), 0.0)
        scene.add_grid(
            "/floor",
            width=4.0,
            height=4.0,
            cell_size=0.25,
            section_size=1.0,
            position=(0.0, 0.0, floor),
        )
        self._place_camera(floor)
        self._build_goals()
        if self.obstacle_visual is not None:
            self.obstacle_visual.remove()
            self.obstacle_visual = None
        obstacles = obstacles_of(self.task)
        self._link_set = task_links(self.task) if obstacles else None
        if obstacles:
            self.obstacle_visual = ObstacleVisual(scene, obstacles)

    def _place_camera(self, floor: float) -> None:
        human = self.task.human
        data = human.model.createData()
        pin.framesForwardKinematics(human.model, data, human.neutral)
        points = np.array([m.translation for m in data.oMf] + [[0.0, 0.0, floor]])
        low, high = points.min(axis=0), points.max(axis=0)
        centre = 0.5 * (low + high) + np.array([0.15, 0.0, 0.0])
        size = max(float(np.max(high - low)), 0.8)
        camera = self.server.initial_camera
        camera.look_at = tuple(centre)
        camera.position = tuple(centre + size * np.array([1.0, -0.8, 0.35]))

    def _frame_pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        placement = self._fk.oMf[self.task.human.frame_id(frame)]
        return placement.translation.copy(), placement.rotation.copy()

    def _build_goals(self) -> None:
        for visual in self.goal_visuals:
            visual.remove()
        self.goal_visuals = []
        human = self.task.human
        pin.framesForwardKinematics(human.model, self._fk, self.q)
        for i, goal in enumerate(self.task.goals):
            pos, rot = self._frame_pose(goal.frame)
            visual = GoalVisual(self.server.scene, i, goal, pos, rot, scale=0.1)
            visual.control.on_update(self._drag_callback(i))
            self.goal_visuals.append(visual)

    def _drag_callback(self, index: int) -> Any:
        def on_update(event: Any) -> None:
            handle = event.target
            phase = getattr(event, "phase", "update")
            if phase == "start":
                self._dragging.add(index)
            final = phase == "end"
            if final:
                self._dragging.discard(index)
            self.request_goal_pose(
                index, np.array(handle.position), rotation_from_wxyz(handle.wxyz), final
            )

        return on_update

    def _render(self, panels: bool = True) -> None:
        """Pose the scene at ``q`` (and refresh the panels)."""
        human = self.task.human
        q = self.q
        pin.framesForwardKinematics(human.model, self._fk, q)
        with self.server.atomic():
            self.visual.update(q)
            details = self.evaluation.goal_details
            for visual, goal, detail in zip(
                self.goal_visuals, self.task.goals, details, strict=True
            ):
                pos, rot = self._frame_pose(goal.frame)
                visual.update(goal, pos, rot, bool(detail["reached"]))
                # An orientation goal's control rides on the end effector, except while
                # the user holds it.
                if goal.kind == "orientation" and visual.index not in self._dragging:
                    visual.control.position = pos
            if self.obstacle_visual is not None:
                close = clearances(self.task, q, self._link_set)
                segments = np.array([c["segment"] for c in close]).reshape(-1, 2, 3)
                self.obstacle_visual.show_clearance(segments)
        if panels:
            self._update_panels()

    # GUI ---------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        from posture.humans import catalogue
        from posture.humans.anthropometry import preset_names

        gui = self.server.gui
        task = self.task
        with gui.add_folder("Posture"):
            self.panels["status"] = gui.add_markdown("")
            self._method = gui.add_dropdown("Method", METHODS, initial_value=self.method)
            self._method.on_update(self._guarded(lambda _: self.set_method(self._method.value)))
            reset = gui.add_button("Reset", icon=None)
            reset.on_click(self._guarded(lambda _: self.reset()))
            export = gui.add_button("Export posture (JSON)")
            export.on_click(self._guarded(self._on_export))
            shot = gui.add_button("Screenshot (PNG)")
            shot.on_click(self._guarded(self._on_screenshot))
        with gui.add_folder("Cost weights"):
            self._weight_sliders = []
            for i, term in enumerate(task.costs):
                w = float(term.weight)
                top = max(10.0, 4.0 * w)
                slider = gui.add_slider(
                    f"{i}: {term.kind}", min=0.0, max=top, step=top / 1000.0, initial_value=w
                )
                slider.on_update(self._weight_callback(i, slider))
                self._weight_sliders.append(slider)
            if not task.costs:
                gui.add_markdown("*The task has no cost terms.*")
        with gui.add_folder("Cost terms"):
            self.panels["costs"] = gui.add_markdown("")
        with gui.add_folder("Goals"):
            self.panels["goals"] = gui.add_markdown("")
        with gui.add_folder("Ergonomics"):
            self.panels["ergonomics"] = gui.add_markdown("")
        with gui.add_folder("Human", expand_by_default=False):
            names = list(catalogue())
            current = self.task.human.name
            if current not in names:
                names.insert(0, current)
            body = self.task.human.body
            self._model = gui.add_dropdown("Model", tuple(names), initial_value=current)
            self._preset = gui.add_dropdown(
                "Preset", (_CUSTOM, *preset_names()), initial_value=_CUSTOM
            )
            self._stature = gui.add_slider(
                "Stature [m]",
                min=1.30,
                max=2.10,
                step=0.005,
                initial_value=float(np.clip(getattr(body, "stature", 1.75), 1.30, 2.10)),
            )
            self._mass = gui.add_slider(
                "Mass [kg]",
                min=35.0,
                max=150.0,
                step=0.5,
                initial_value=float(np.clip(getattr(body, "mass", 75.0), 35.0, 150.0)),
            )
            self._sex = gui.add_dropdown(
                "Sex", ("male", "female"), initial_value=getattr(body, "sex", "male") or "male"
            )
            self._preset.on_update(self._guarded(self._on_preset))
            apply = gui.add_button("Apply human")
            apply.on_click(self._guarded(self._on_apply_human))
        with gui.add_folder("Joints", expand_by_default=False):
            self.panels["joints"] = gui.add_html("")

    def _guarded(self, fn: Any) -> Any:
        """A GUI callback that ignores programmatic updates and reports errors in the panel."""

        def callback(event: Any) -> None:
            if getattr(self._tls, "syncing", False):
                return
            try:
                fn(event)
            except PostureError as exc:
                with self._lock:
                    self.message = str(exc)
                    self._update_panels()

        return callback

    def _weight_callback(self, index: int, slider: Any) -> Any:
        return self._guarded(lambda _: self.set_cost_weight(index, float(slider.value)))

    @contextlib.contextmanager
    def _sync(self) -> Any:
        """Set GUI values without running their callbacks (viser runs them in this thread)."""
        previous = getattr(self._tls, "syncing", False)
        self._tls.syncing = True
        try:
            yield
        finally:
            self._tls.syncing = previous

    def _on_preset(self, _: Any) -> None:
        from posture.humans.anthropometry import preset

        name = self._preset.value
        if name == _CUSTOM:
            return
        body = preset(name)
        with self._sync():
            self._stature.value = float(np.clip(body.stature, 1.30, 2.10))
            self._mass.value = float(np.clip(body.mass, 35.0, 150.0))
            self._sex.value = body.sex

    def _on_apply_human(self, _: Any) -> None:
        name = self._preset.value
        if name != _CUSTOM:
            self.set_human(self._model.value, preset=name)
        else:
            self.set_human(
                self._model.value,
                stature=float(self._stature.value),
                mass=float(self._mass.value),
                sex=str(self._sex.value),
            )

    def _on_export(self, event: Any) -> None:
        payload = json.dumps(self.export(), indent=2).encode()
        name = f"{self.task.name or 'posture'}-posture.json"
        if event.client is not None:
            event.client.send_file_download(name, payload)

    def _on_screenshot(self, event: Any) -> None:
        png = self.screenshot(event.client)
        event.client.send_file_download(f"{self.task.name or 'posture'}.png", png)

    # Panels ------------------------------------------------------------------------------

    def _update_panels(self) -> None:
        self._last_panels = time.perf_counter()
        ev = self.evaluation
        self.scores = self._scores()
        self.panels["status"].content = self._status_text()
        self.panels["costs"].content = self._costs_text(ev)
        self.panels["goals"].content = self._goals_text(ev)
        self.panels["ergonomics"].content = self._ergonomics_text()
        self.panels["joints"].content = self._joints_html()

    def _status_text(self) -> str:
        human = self.task.human
        body = human.body
        who = human.name
        if body is not None:
            who += f" ({body.sex}, {body.stature:.3f} m, {body.mass:.1f} kg)"
        lines = [f"**{self.task.name or 'task'}** on {who}"]
        reached = "**reached**" if self.evaluation.reached else "**not reached**"
        if self.result is not None:
            r = self.result
            lines.append(
                f"{r.method}: {r.status}, {r.iterations} iterations, "
                f"{r.time_s * 1000:.1f} ms; goals {reached}"
            )
        else:
            lines.append(f"shown posture (not solved): goals {reached}")
        rate = self.solve_rate()
        if rate > 0.0:
            lines.append(f"re-solve rate while dragging: {rate:.0f} Hz")
        if self.note:
            lines.append(self.note)
        if self.message:
            lines.append(f"**error:** {self.message}")
        return "  \n".join(lines)

    def _costs_text(self, ev: Evaluation) -> str:
        if not self.task.bound_costs:
            return "*no cost terms*"
        rows = ["| term | value | weight | weighted |", "|---|---:|---:|---:|"]
        # bound_costs: the task's terms, then the obstacles' FIRAS potential if any.
        for (key, value), term in zip(ev.terms.items(), self.task.bound_costs, strict=True):
            w = float(term.weight)
            rows.append(f"| {key} | {value:.4g} | {w:.3g} | {w * value:.4g} |")
        rows.append(f"| **weighted cost** | | | **{ev.cost:.4g}** |")
        rows.append(f"| objective | | | {ev.objective:.4g} |")
        return "\n".join(rows)

    def _goals_text(self, ev: Evaluation) -> str:
        if not self.task.goals:
            return "*no goals*"
        rows = ["| # | goal | error | tolerance | reached |", "|---|---|---:|---:|:---:|"]
        for i, d in enumerate(ev.goal_details):
            err = ", ".join(_fmt_error(k, v) for k, v in d["errors"].items())
            tol = ", ".join(_fmt_error(k, v) for k, v in d["tolerances"].items())
            kind = "hard" if d["hard"] else "soft"
            mark = "yes" if d["reached"] else "**no**"
            rows.append(f"| {i} | {d['label']} ({kind}) | {err} | {tol} | {mark} |")
        rows.append(f"\nall goals reached: **{'yes' if ev.reached else 'no'}**")
        if ev.clearances:
            parts = [f"{name} {1000.0 * d:.1f} mm" for name, d in ev.clearances.items()]
            clear = "clear" if ev.clear else "**not clear**"
            rows.append(f"  \nhard obstacles ({clear}): " + ", ".join(parts))
        return "\n".join(rows)

    def _scores(self) -> dict[str, Any]:
        from posture.ergonomics import score_all, task_load_kg

        try:
            return score_all(self.task.human, self.q, load_kg=task_load_kg(self.task))
        except PostureError as exc:  # a model without a body-segment mapping
            return {"ergonomics": f"not scored: {exc}"}

    def _ergonomics_text(self) -> str:
        s = self.scores
        if "rula" not in s:
            return str(s.get("ergonomics", ""))
        rula, reba, owas = s["rula"], s["reba"], s["owas"]
        return "\n".join(
            [
                "| method | score | level |",
                "|---|---:|---|",
                f"| RULA | {rula.get('grand_score')} | action level {rula.get('action_level')} |",
                f"| REBA | {reba.get('score')} | {reba.get('risk')} |",
                f"| OWAS | {owas.get('code')} | action category {owas.get('action_category')} |",
            ]
        )

    def _joints_html(self) -> str:
        rows = joint_rows(self.task.human, self.q, self.task.active)
        near = [r.name for r in rows if r.near_limit]
        cells = []
        for r in rows:
            style = ' style="background:#ffd5cc;font-weight:bold"' if r.near_limit else ""
            span = r.upper - r.lower
            share = 100.0 * (r.value - r.lower) / span if span > 0 and np.isfinite(span) else 50.0
            bar = (
                '<div style="background:#ddd;width:60px;height:6px;position:relative">'
                f'<div style="position:absolute;left:{np.clip(share, 0, 100):.0f}%;width:3px;'
                'height:6px;background:#333"></div></div>'
            )
            mark = "" if r.active else " <span style='color:#999'>(fixed)</span>"
            cells.append(
                f"<tr{style}><td>{r.name}{mark}</td><td align=right>{_fmt_joint(r, r.value)}"
                f"</td><td align=right>{_fmt_joint(r, r.lower)}</td><td align=right>"
                f"{_fmt_joint(r, r.upper)}</td><td>{bar}</td></tr>"
            )
        head = (
            f"<div style='font-size:0.8em'>{len(near)} joint(s) within "
            f"{NEAR_LIMIT:.0%} of a limit{': ' + ', '.join(near) if near else ''}</div>"
        )
        return (
            f"{head}<table style='font-size:0.75em;border-collapse:collapse' "
            "data-panel='joints'><tr><th>joint</th><th>value</th><th>lower</th><th>upper</th>"
            f"<th>range</th></tr>{''.join(cells)}</table>"
        )

    def panel_text(self) -> dict[str, str]:
        """The text of each panel (``status``, ``costs``, ``goals``, ``ergonomics``, ``joints``)."""
        with self._lock:
            return {name: handle.content for name, handle in self.panels.items()}

    def solve_rate(self, window: float = 1.0) -> float:
        """Drag re-solves per second over the last ``window`` seconds (0 when idle) [Hz]."""
        now = time.perf_counter()
        recent = [t for t in self._solve_times if now - t <= window]
        if len(recent) < 3:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)

    # Solving -----------------------------------------------------------------------------

    def _solve(self, cold: bool = False) -> None:
        from posture import solve

        try:
            result = solve(self.task, method=self.method, q0=None if cold else self.q)
        except PostureError as exc:
            self.message = f"{self.method}: {exc}"
            self.evaluation = self.task.evaluate(self.q)
            return
        self.message = ""
        self.note = ""
        self.result = result
        self.q = result.q.copy()
        self.evaluation = self.task.evaluate(self.q)

    def _apply_goal(
        self, index: int, position: np.ndarray | None, rotation: np.ndarray | None
    ) -> None:
        if not 0 <= index < len(self.task.goals):
            raise InvalidInput(
                f"goal index {index} is out of range; the task has {len(self.task.goals)} goals"
            )
        goal = self.task.goals[index]
        pos, _ = self._frame_pose(goal.frame)
        gizmo = goal_gizmo(goal, pos)
        moved = goal_from_gizmo(
            goal,
            position if gizmo.translate else None,
            rotation if gizmo.rotate else None,
        )
        goals = list(self.task.goals)
        goals[index] = moved
        self.task = self.task.replace(goals=tuple(goals))

    def move_goal(
        self,
        index: int,
        position: npt.ArrayLike | None = None,
        rotation: npt.ArrayLike | None = None,
    ) -> Evaluation:
        """Move goal ``index`` as its transform control would, re-solve (warm) and redraw.

        Args:
            index: Goal index in the task.
            position: New control position, (3,) [m] (a target, a region centre, a line
                or plane point), or ``None``.
            rotation: New control orientation, (3, 3) (an orientation or pose target; a
                line's direction or a plane's normal is its z axis), or ``None``.

        Returns:
            The evaluation of the new posture.

        Raises:
            InvalidInput: Bad index or values.
        """
        pos = None if position is None else np.asarray(position, dtype=float).reshape(3)
        rot = None if rotation is None else np.asarray(rotation, dtype=float).reshape(3, 3)
        with self._lock:
            self._apply_goal(index, pos, rot)
            self._solve()
            self._render(panels=True)
            goal = self.task.goals[index]
            self.goal_visuals[index].place_control(goal, self._frame_pose(goal.frame)[0])
            return self.evaluation

    def set_goal_target(self, index: int, target: npt.ArrayLike) -> Evaluation:
        """Move the target point of goal ``index`` (see :meth:`move_goal`)."""
        return self.move_goal(index, position=target)

    def request_goal_pose(
        self,
        index: int,
        position: np.ndarray | None,
        rotation: np.ndarray | None,
        final: bool = False,
    ) -> None:
        """Queue a goal move for the solver thread (a drag event); the latest pose wins."""
        with self._cond:
            previous = self._pending.get(index)
            self._pending[index] = (
                position,
                rotation,
                final or (previous is not None and previous[2]),
            )
            self._cond.notify()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until queued drag requests are solved; whether that happened in time."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._cond:
                idle = not self._pending and not getattr(self, "_busy", False)
            if idle:
                return True
            time.sleep(0.005)
        return False

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._pending and not self._stopped:
                    self._cond.wait(0.5)
                if self._stopped:
                    return
                pending, self._pending = self._pending, {}
                self._busy = True
            try:
                with self._lock:
                    final = False
                    for index, (position, rotation, end) in pending.items():
                        final = final or end
                        try:
                            self._apply_goal(index, position, rotation)
                        except PostureError as exc:
                            self.message = str(exc)
                    self._solve()
                    self._solve_times.append(time.perf_counter())
                    with self._cond:
                        more = bool(self._pending)
                    late = time.perf_counter() - self._last_panels > PANEL_PERIOD
                    self._render(panels=final or not more or late)
                    if final:
                        for index in pending:
                            goal = self.task.goals[index]
                            pos = self._frame_pose(goal.frame)[0]
                            self.goal_visuals[index].place_control(goal, pos)
            except Exception as exc:  # noqa: BLE001 - keep serving; show what went wrong
                with self._lock:
                    self.message = f"internal error: {type(exc).__name__}: {exc}"
            finally:
                with self._cond:
                    self._busy = False

    def set_method(self, method: str) -> Evaluation:
        """Re-solve (warm) with another solver method.

        Raises:
            InvalidInput: Unknown method.
        """
        if method not in METHODS:
            raise InvalidInput(f"method: '{method}' is not one of {', '.join(METHODS)}")
        with self._lock:
            self.method = method
            with self._sync():
                self._method.value = method
            self._solve()
            self._render(panels=True)
            return self.evaluation

    def set_cost_weight(self, index: int, weight: float) -> Evaluation:
        """Change the weight of cost term ``index`` and re-solve (warm).

        Raises:
            InvalidInput: Bad index or a negative weight.
        """
        with self._lock:
            costs = list(self.task.costs)
            if not 0 <= index < len(costs):
                raise InvalidInput(
                    f"cost index {index} is out of range; the task has {len(costs)} cost terms"
                )
            if not np.isfinite(weight) or weight < 0.0:
                raise InvalidInput(f"weight: must be >= 0, got {weight}")
            costs[index] = dataclasses.replace(costs[index], weight=float(weight))
            self.task = self.task.replace(costs=tuple(costs))
            with self._sync():
                self._weight_sliders[index].value = float(weight)
            self._solve()
            self._render(panels=True)
            return self.evaluation

    def set_human(
        self,
        human: Human | str,
        *,
        stature: float | None = None,
        mass: float | None = None,
        sex: str | None = None,
        preset: str | None = None,
    ) -> Evaluation:
        """Replace the human (another model, or the same scaled to a body) and re-solve.

        Args:
            human: A :class:`Human`, or a model name for :func:`posture.load_human` (the
                task's own model when it is not in the catalogue).
            stature: Body height [m].
            mass: Body mass [kg].
            sex: ``"male"`` or ``"female"``.
            preset: A population preset instead of stature/mass/sex.

        Raises:
            PostureError: The human cannot be built, or the task's goals or costs do not
                fit it (the previous human stays).
        """
        with self._lock:
            if isinstance(human, Human):
                new = human
            else:
                body = {"stature": stature, "mass": mass, "sex": sex, "preset": preset}
                base = self._initial_task.human
                if human == base.name and base.segment_map is not None:
                    scaled = any(v is not None for v in body.values())
                    new = scale_human(base, **body) if scaled else base
                else:
                    new = load_human(human, **body)
            self._replace_human(new)
            self._solve(cold=not self._same_joints)
            self._render(panels=True)
            return self.evaluation

    def _replace_human(self, human: Human) -> None:
        old = self.task
        same = human.joint_names == old.human.joint_names
        try:
            task = old.replace(human=human) if same else old.replace(human=human, initial=None)
        except PostureError as exc:
            raise type(exc)(f"human '{human.name}' does not fit the task: {exc}") from None
        self._same_joints = same
        self.task = task
        if not same:
            self.q = task.initial.copy()
        else:
            self.q = np.clip(self.q, human.lower, human.upper)
        self.evaluation = task.evaluate(self.q)
        with self.server.atomic():
            self._build_scene()
        body = human.body
        with self._sync():
            if human.name in self._model.options:
                self._model.value = human.name
            if body is not None:
                self._stature.value = float(np.clip(body.stature, 1.30, 2.10))
                self._mass.value = float(np.clip(body.mass, 35.0, 150.0))
                self._sex.value = body.sex

    def show_posture(
        self,
        q: npt.ArrayLike,
        *,
        human: Human | None = None,
        goal_targets: Mapping[int, npt.ArrayLike] | None = None,
        note: str = "",
        panels: bool = True,
    ) -> Evaluation:
        """Show a given posture without solving (a study row, a motion frame).

        Args:
            q: The posture, (nq,) or a table by joint name.
            human: The human it belongs to, when not the task's (replaces it).
            goal_targets: New control positions of some goals (index -> (3,) [m]).
            note: A line for the status panel (where the posture comes from).
            panels: Refresh the panels too (playback refreshes them at a lower rate).

        Returns:
            The task's evaluation of the posture.
        """
        with self._lock:
            if human is not None and human is not self.task.human:
                self._replace_human(human)
            for index, target in (goal_targets or {}).items():
                self._apply_goal(int(index), np.asarray(target, dtype=float), None)
            self.q = self.task.human.posture(q if not isinstance(q, np.ndarray) else q.copy())
            self.result = None
            self.message = ""
            self.note = note
            self.evaluation = self.task.evaluate(self.q)
            pin.framesForwardKinematics(self.task.human.model, self._fk, self.q)
            for index in goal_targets or {}:
                goal = self.task.goals[int(index)]
                pos = self._frame_pose(goal.frame)[0]
                self.goal_visuals[int(index)].place_control(goal, pos)
            late = time.perf_counter() - self._last_panels > PANEL_PERIOD
            self._render(panels=panels or late)
            return self.evaluation

    def reset(self) -> Evaluation:
        """Back to the task as it was loaded: goals, weights, human, method; solve again."""
        with self._lock:
            rebuild = self._initial_task.human is not self.task.human
            self.task = self._initial_task
            self.method = self._initial_method
            self.q = self.task.initial.copy()
            self.evaluation = self.task.evaluate(self.q)
            if rebuild:
                with self.server.atomic():
                    self._build_scene()
            with self._sync():
                self._method.value = self.method
                self._preset.value = _CUSTOM
                for slider, term in zip(self._weight_sliders, self.task.costs, strict=True):
                    slider.value = float(term.weight)
            pin.framesForwardKinematics(self.task.human.model, self._fk, self.q)
            for visual, goal in zip(self.goal_visuals, self.task.goals, strict=True):
                visual.place_control(goal, self._frame_pose(goal.frame)[0])
            self._solve(cold=True)
            self._render(panels=True)
            return self.evaluation

    # Output ------------------------------------------------------------------------------

    def export(self) -> dict[str, Any]:
        """The current posture and what it achieves, as a JSON-ready mapping.

        The keys of ``posture solve --json`` (``joint_names``, ``q``, ``reached``,
        ``goal_errors``, ``cost``, ``objective``, ``terms``, ``limits_held``, ``goals``) plus
        ``format``, ``task``, ``human``, ``method``, ``solver`` (status, iterations, time;
        ``null`` for a shown posture), ``goal_specs`` (the goals as moved) and the ergonomic
        scores.
        """
        with self._lock:
            ev = self.evaluation
            human = self.task.human
            body = human.body
            payload: dict[str, Any] = {
                "format": "posture.viewer/1",
                "task": self.task.name,
                "human": {
                    "name": human.name,
                    "body": None
                    if body is None
                    else {"stature": body.stature, "mass": body.mass, "sex": body.sex},
                },
                "method": self.method,
                "joint_names": list(human.joint_names),
                "q": [float(v) for v in self.q],
                "reached": bool(ev.reached),
                "goal_errors": [float(e) for e in ev.goal_errors],
                "cost": float(ev.cost),
                "objective": float(ev.objective),
                "terms": {k: float(v) for k, v in ev.terms.items()},
                "limits_held": bool(ev.limits_held),
                "goals": [_jsonable(d) for d in ev.goal_details],
                "goal_specs": [_goal_spec(g) for g in self.task.goals],
                "solver": None
                if self.result is None
                else {
                    "status": self.result.status,
                    "iterations": int(self.result.iterations),
                    "time_s": float(self.result.time_s),
                },
                "near_limits": [
                    r.name for r in joint_rows(human, self.q, self.task.active) if r.near_limit
                ],
            }
            payload.update(_jsonable(self.scores))
            return payload

    def screenshot(self, client: Any = None, height: int = 720, width: int = 1280) -> bytes:
        """A PNG of what a connected browser renders (the first one when not given).

        Raises:
            InvalidInput: No browser is connected.
        """
        import imageio.v3 as iio

        if client is None:
            clients = list(self.server.get_clients().values())
            if not clients:
                raise InvalidInput("screenshot: no browser is connected to the viewer")
            client = clients[0]
        image = client.get_render(height=height, width=width, transport_format="png", timeout=60)
        return bytes(iio.imwrite("<bytes>", image, extension=".png"))

    # Life cycle --------------------------------------------------------------------------

    def wait(self) -> None:
        """Serve until Ctrl-C (KeyboardInterrupt propagates after the server stops)."""
        try:
            while not self._stopped:
                time.sleep(0.2)
        finally:
            self.stop()

    def stop(self) -> None:
        """Stop the solver thread and the server."""
        with self._cond:
            if self._stopped:
                return
            self._stopped = True
            self._cond.notify_all()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()

    def __enter__(self) -> ViewerApp:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _fmt_error(key: str, value: float) -> str:
    if key == "angle":
        return f"{np.degrees(value):.2f} deg"
    return f"{value * 1000.0:.2f} mm"


def _fmt_joint(row: JointRow, value: float) -> str:
    if not np.isfinite(value):
        return "inf" if value > 0 else "-inf"
    if row.prismatic:
        return f"{value * 1000.0:.0f} mm"
    return f"{np.degrees(value):.1f}&deg;"


def _goal_spec(goal: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {"kind": goal.kind, "frame": goal.frame}
    for field in dataclasses.fields(goal):
        if field.name in ("kind", "frame") or not field.init:
            continue
        spec[field.name] = _jsonable(getattr(goal, field.name))
    return spec


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value
