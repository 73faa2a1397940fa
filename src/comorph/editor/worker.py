"""The editor's worker thread: edit steps run here, one at a time and in the order asked, never on
the UI thread, so the page stays responsive while a step solves.

The UI only enqueues (`submit`, `play`, `pause`). While playing, the worker repeats the
force-driven step whenever nothing else is queued; a request that is not accepted pauses it, and
says why. Whatever an action raises becomes a message: the worker never dies, and the session
keeps its last accepted point (a rejected step never replaces it, editor/session.py).
"""

from __future__ import annotations

import queue
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass

from comorph.editor.session import EditSession, StepReport
from comorph.errors import ComorphError


@dataclass(frozen=True)
class Done:
    """What a finished action reports to the page."""

    what: str  # "step", "undo", "redo", "save", ...
    accepted: bool  # the current point changed
    message: str
    played: bool = False  # a step of the force-driven play


class EditWorker:
    def __init__(self, session: EditSession, on_done: Callable[[Done], None] = lambda done: None):
        self.session = session
        self.on_done = on_done
        self._jobs: queue.Queue = queue.Queue()
        self._play: tuple[float, bool] | None = None  # (rate, motion only) while playing
        self._stop = threading.Event()
        self._idle = threading.Condition()
        self._pending = 0  # submitted and not finished
        self.busy = False
        self._thread = threading.Thread(target=self._loop, name="comorph-edit-worker", daemon=True)
        self._thread.start()

    @property
    def playing(self) -> bool:
        return self._play is not None

    def submit(self, what: str, action: Callable[[], StepReport | bool | str]) -> None:
        """Run action() on the worker: a StepReport (a step), a bool (undo/redo: whether the point
        moved) or a str (a message, e.g. where a save went)."""
        with self._idle:
            self._pending += 1
        self._jobs.put((what, action))

    def play(self, rate: float, motion_only: bool) -> None:
        """Lower the peak force step after step (with `rate`, design pinned if motion_only) until paused."""
        self._play = (rate, motion_only)
        self._jobs.put(None)  # wake the loop

    def pause(self) -> None:
        self._play = None

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until every submitted action has finished (not the play loop); False on timeout."""
        with self._idle:
            return self._idle.wait_for(lambda: self._pending == 0, timeout)

    def stop(self) -> None:
        self._play = None
        self._stop.set()
        self._jobs.put(None)
        self._thread.join(timeout=30.0)

    def _loop(self) -> None:
        while not self._stop.is_set():
            played = False
            try:
                job = self._jobs.get(timeout=None if self._play is None else 0.0)
            except queue.Empty:
                job = None
            if job is None:
                play = self._play
                if play is None or self._stop.is_set():
                    continue
                job, played = ("step", lambda play=play: self.session.lower_peak(*play)), True
            what, action = job
            self.busy = True
            done = self._run(what, action, played)
            self.busy = False
            if played and not done.accepted:
                self._play = None  # a play stops at the first step it cannot take
            try:
                self.on_done(done)
            except Exception:  # the page's update failed: keep the session and the worker alive
                traceback.print_exc()
            if not played:
                with self._idle:
                    self._pending -= 1
                    self._idle.notify_all()

    @staticmethod
    def _run(what: str, action, played: bool) -> Done:
        try:
            result = action()
        except ComorphError as error:
            return Done(what, False, str(error), played)
        except Exception as error:  # a bug, not the user's input: say it, keep the last point
            traceback.print_exc()
            return Done(what, False, f"internal error ({type(error).__name__}: {error}); the last accepted point is kept", played)
        if isinstance(result, StepReport):
            return Done(what, result.accepted, f"{result.request}: {result.message}" if result.accepted else f"not taken: {result.request}: {result.message}", played)
        if isinstance(result, bool):
            return Done(what, result, f"{what} done" if result else f"nothing to {what}", played)
        return Done(what, False, str(result), played)
