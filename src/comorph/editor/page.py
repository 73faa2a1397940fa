"""The editor's browser page: a thin viser layer over an EditSession (editor/session.py).

It is the viewer (view/viewer.py: the same scene, time slider and load colours) with the current
design drawn over a faint ghost of the starting one, and panels:

- Why: the peak force, which actuator at which time; what limits the design now (the tightest
  constraint, in words); what the last request did; d peak / d p for every design parameter.
- History: the peak and each design parameter over the accepted steps, and the force of the
  critical actuator over time (now and at the start).
- Lower the peak force: play / pause of force-driven steps, their rate, one step, motion only.
- Undo, redo, save (a normal run directory).
- Design parameters: per parameter its value and bounds, -step / +step buttons (length-driven mode,
  step size set above them) and a pin.

Every button only enqueues on the worker (editor/worker.py), so the page never waits for a step;
the worker calls `refresh` after each one. The GUI state lives in the server: a closed tab loses
nothing, and a new tab shows the session as it is.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser.uplot as uplot

from comorph.editor.session import EditSession
from comorph.editor.worker import Done, EditWorker
from comorph.errors import ComorphError
from comorph.record.run_directory import default_run_directory
from comorph.view.local_origin import HOST
from comorph.view.scene import Scene, build_scene, motion_scene
from comorph.view.viewer import Viewer, serve_until_interrupted

GHOST, CURRENT = "start", "current"
GHOST_OPACITY = 0.25
NUMBERED = {"x": uplot.Scale(time=False)}  # steps and seconds, not dates
_SERIES_COLOURS = ["#d62728", "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def editor_scenes(session: EditSession, x: np.ndarray) -> dict[str, Scene]:
    """One scene per task: the starting point (the ghost) under the point x, on one load scale."""
    tasks = session.problem.task_problems
    name = session.problem.robot.name
    return {task: build_scene(p, {GHOST: session.start, CURRENT: x}, name if len(tasks) == 1 else f"{name}: {task}", side_by_side=False) for task, p in tasks.items()}


def mm(value: float) -> str:
    return f"{1000 * value:.1f}"


class EditorPage(Viewer):
    """The editor on a viser server (127.0.0.1 unless `host` says otherwise)."""

    def __init__(self, session: EditSession, port: int = 8080, host: str = HOST, save_parent: Path = Path("runs")):
        self.session = session
        self.save_parent = save_parent
        self.scene_updates = 0  # accepted points drawn so far (tests and the benchmark wait on it)
        self.on_scene_updated: Callable[[], None] | None = None  # called once the scene shows a new point
        self.last_message = session.last_step  # what the last request did, for the Why panel
        self._drawn = threading.Condition()
        super().__init__(editor_scenes(session, session.x), port, host=host, opacities=[GHOST_OPACITY, 1.0])
        for nodes in self.nodes.values():  # one title, the current design's (the ghost's would sit on it)
            nodes[0].title.visible = False
        self.worker = EditWorker(session, self._finished)
        self._refresh_panels()

    # The panels.
    def _build_gui(self) -> None:
        super()._build_gui()  # header, time slider, play, speed, contact forces, frame status
        gui, session = self.server.gui, self.session
        gui.configure_theme(control_width="large", show_share_button=False)  # room for the tables and plots
        with gui.add_folder("Why"):
            self.why = gui.add_markdown("")
            self.sensitivity_table = gui.add_markdown("")
        with gui.add_folder("History"):
            names = session.parameter_names
            self.peak_plot = gui.add_uplot(
                (np.zeros(1), np.zeros(1)), (uplot.Series(label="step"), uplot.Series(label="peak", stroke="#d62728", width=2)), title="peak force over the accepted steps", aspect=1.6, scales=NUMBERED
            )
            self.design_plot = gui.add_uplot(
                tuple(np.zeros(1) for _ in range(len(names) + 1)),
                (uplot.Series(label="step"), *(uplot.Series(label=n, stroke=_SERIES_COLOURS[k % len(_SERIES_COLOURS)], width=1.5) for k, n in enumerate(names))),
                title="design parameters (mm) over the accepted steps",
                aspect=1.2,
                scales=NUMBERED,
            )
            self.profile_plot = gui.add_uplot(
                (np.zeros(1), np.zeros(1), np.zeros(1)),
                (uplot.Series(label="t (s)"), uplot.Series(label="now", stroke="#d62728", width=2), uplot.Series(label="start", stroke="#999999", width=1.5, dash=(4, 4))),
                title="the critical actuator over time",
                aspect=1.6,
                scales=NUMBERED,
            )
        with gui.add_folder("Lower the peak force"):
            self.rate = gui.add_slider("rate (% per step)", min=0.1, max=10.0, step=0.1, initial_value=100 * session.options.rate)
            self.motion_only = gui.add_checkbox("motion only (design pinned)", initial_value=False)
            self.play_force = gui.add_button("Lower the peak force", icon="player-play")
            self.play_force.on_click(lambda _: self.toggle_force_play())
            self.one_step = gui.add_button("One step")
            self.one_step.on_click(lambda _: self.lower_peak_once())
        with gui.add_folder("Undo, redo, save"):
            self.undo_button = gui.add_button("Undo", icon="arrow-back-up")
            self.undo_button.on_click(lambda _: self.undo())
            self.redo_button = gui.add_button("Redo", icon="arrow-forward-up")
            self.redo_button.on_click(lambda _: self.redo())
            self.save_path = gui.add_text("save to", initial_value=str(default_run_directory(self.save_parent, f"{session.run.spec.name}-edit")))
            self.save_button = gui.add_button("Save", icon="device-floppy")
            self.save_button.on_click(lambda _: self.save())
            self.save_status = gui.add_markdown("")
        with gui.add_folder("Design parameters"):
            self.step_mm = gui.add_number("step (mm)", initial_value=1.0, min=0.01, max=100.0, step=0.01)
            self.step_mm.on_update(lambda _: self._relabel_steps())
            self.parameter_rows = {}
            for name in session.parameter_names:
                with gui.add_folder(name, expand_by_default=True):
                    value = gui.add_markdown("")
                    buttons = gui.add_button_group("change", self._step_labels())
                    buttons.on_click(lambda event, name=name: self._step_clicked(name, event.target.value))
                    pin = gui.add_checkbox("pin", initial_value=False)
                    pin.on_update(lambda event, name=name: self._pin(name, event.target.value))
                    self.parameter_rows[name] = (value, buttons, pin)

    def _header_text(self) -> str:
        return f"**{self.scene.name}**: editing; the faint robot is the starting design"

    def _step_labels(self) -> tuple[str, str]:
        step = f"{float(self.step_mm.value):g} mm"
        return (f"\u2212{step}", f"+{step}")

    def _relabel_steps(self) -> None:
        labels = self._step_labels()
        for _, buttons, _ in self.parameter_rows.values():
            buttons.options = labels

    # What the controls ask for (each only enqueues; tests and the benchmark call these too).
    def change_parameter(self, name: str, delta: float) -> None:
        self.worker.submit("step", lambda: self.session.change_parameter(name, delta))
        self._say("solving\u2026")

    def _step_clicked(self, name: str, label: str) -> None:
        sign = -1.0 if label.startswith("\u2212") else 1.0
        self.change_parameter(name, sign * float(self.step_mm.value) / 1000.0)

    def _pin(self, name: str, pinned: bool) -> None:
        self.session.pin(name, pinned)
        self._refresh_panels()

    def lower_peak_once(self) -> None:
        rate, motion_only = float(self.rate.value) / 100.0, bool(self.motion_only.value)
        self.worker.submit("step", lambda: self.session.lower_peak(rate, motion_only))
        self._say("solving\u2026")

    def toggle_force_play(self) -> None:
        if self.worker.playing:
            self.worker.pause()
        else:
            self.worker.play(float(self.rate.value) / 100.0, bool(self.motion_only.value))
        self._show_play_state()

    def undo(self) -> None:
        self.worker.submit("undo", self.session.undo)

    def redo(self) -> None:
        self.worker.submit("redo", self.session.redo)

    def save(self) -> None:
        directory = Path(str(self.save_path.value).strip())
        self.save_status.content = f"saving to `{directory}` (with its verification and report)\u2026"

        def save() -> str:
            saved = self.session.save(directory)
            self.save_path.value = str(default_run_directory(self.save_parent, f"{self.session.run.spec.name}-edit"))  # the next save keeps this one
            return f"saved: `{saved}` (`comorph show {saved}`)"

        self.worker.submit("save", save)

    # The worker reports here (on its own thread).
    def _finished(self, done: Done) -> None:
        if done.what == "save":
            self.save_status.content = done.message
            return
        if done.accepted:
            self._draw_point()
        self.last_message = done.message
        self._refresh_panels()
        self._show_play_state()

    def _draw_point(self) -> None:
        """The scene of the current point: only its own nodes move, and the ghost's only when the load
        scale they share changes (the current peak passing the starting one). Contact arrows keep the
        scale they opened with, so forces compare across steps."""
        x, frame = self.session.x, int(self.slider.value)
        with self._lock, self.server.atomic():
            for task, problem in self.session.problem.task_problems.items():
                ghost, current = self.nodes[task]
                scene = self.scenes[task]
                load_scale = max(problem.peak_actuator_force(self.session.start), problem.peak_actuator_force(x))
                current.replace(motion_scene(problem, x, CURRENT, scene.force_scale, load_scale))
                if load_scale != ghost.motion.load_scale:
                    ghost.replace(motion_scene(problem, self.session.start, GHOST, scene.force_scale, load_scale))
                    ghost.show(frame, self.show_forces.value)
                self.scenes[task] = dataclasses.replace(scene, motions=[ghost.motion, current.motion])
                if task == self.task:
                    current.show(frame, self.show_forces.value)
            self.status.content = self._status_text(frame)
        with self._drawn:
            self.scene_updates += 1
            self._drawn.notify_all()
        if self.on_scene_updated is not None:
            self.on_scene_updated()

    def wait_for_scene_updates(self, count: int, timeout: float) -> bool:
        """Block until `count` accepted points have been drawn in all (tests)."""
        with self._drawn:
            return self._drawn.wait_for(lambda: self.scene_updates >= count, timeout)

    def _say(self, text: str) -> None:
        self.why.content = self._why_text(text)

    def _show_play_state(self) -> None:
        playing = self.worker.playing
        self.play_force.label = "Pause" if playing else "Lower the peak force"
        self.play_force.icon = "player-pause" if playing else "player-play"

    def _refresh_panels(self) -> None:
        session = self.session
        self.why.content = self._why_text(self.last_message)
        design = session.design()
        for name, (value, buttons, _) in self.parameter_rows.items():
            lower, upper = session.bounds(name)
            pinned = name in session.pinned
            value.content = f"**{mm(design[name])} mm** (bounds {mm(lower)} to {mm(upper)} mm){'; pinned' if pinned else ''}"
            buttons.visible = not pinned  # (viser's button groups cannot be disabled)
        self.undo_button.disabled, self.redo_button.disabled = not session.can_undo, not session.can_redo
        self._plot_history()
        self.sensitivity_table.content = self._sensitivity_text()

    def _why_text(self, last: str) -> str:
        explanation = self.session.explanation()
        steps = len(self.session.history()) - 1
        busy = " (solving\u2026)" if self.worker.busy else ""
        return "\n".join(
            [
                f"**peak** {explanation.peak_text}",
                "",
                f"**tightest limit now**: {explanation.tightest}",
                "",
                f"**last request**{busy}: {last}",
                "",
                f"{steps} accepted step{'s' if steps != 1 else ''} from the start",
            ]
        )

    def _sensitivity_text(self) -> str:
        session = self.session
        try:
            sensitivities = session.sensitivities()
        except (ComorphError, np.linalg.LinAlgError, RuntimeError, ValueError) as error:  # a singular point: say so, keep editing
            return f"d peak / d p could not be computed here ({type(error).__name__})"
        unit = session.explanation().unit
        rows = sorted(sensitivities.items(), key=lambda item: -abs(item[1]))
        lines = [f"**d peak / d p** ({unit} per mm, the other parameters held; + means longer costs more)", "", "| parameter | per mm |", "|---|---|"]
        lines += [f"| {name} | {value / 1000:+.3g} |" for name, value in rows]
        return "\n".join(lines)

    def _plot_history(self) -> None:
        session = self.session
        path = session.history()
        problem = session.problem
        steps = np.arange(len(path), dtype=float)
        peaks = np.array([problem.peak_actuator_force(p.x) for p in path])
        self.peak_plot.data = (steps, peaks)
        designs = np.array([problem.layout.design(p.x) for p in path]) * 1000.0
        self.design_plot.data = (steps, *designs.T)
        peak = problem.peak(session.x)
        task = problem.task_problems[problem.task_frame(peak.frame)[0]] if hasattr(problem, "task_frame") else problem  # the peak's task
        now = np.abs(task.layout.tau(session.x)[:, peak.actuator])
        start = np.abs(task.layout.tau(session.start)[:, peak.actuator])
        self.profile_plot.data = (np.asarray(task.node_times, float), now, start)

    def stop(self) -> None:
        self.worker.stop()
        super().stop()


def serve(page: EditorPage, open_browser: bool = True, say: Callable[[str], object] = print) -> None:
    """Serve the editor until Ctrl-C, opening a browser on it unless told not to."""
    serve_until_interrupted(page, "editor", open_browser, say)
