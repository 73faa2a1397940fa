"""Where a run lives and who owns it: a run directory's name (always inside its parent), refusing
or clearing an existing run, and the lock that tells a live run from a killed one.

The process writing a run holds an exclusive `flock` on `run.lock` in its directory for as long as
it runs. The kernel drops that lock when the process dies, however it dies (kill -9 included), so a
reader that finds the lock free while result.json still says `running` knows the writer is gone.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import time
from pathlib import Path

from comorph.errors import ComorphError

try:  # POSIX. Without it (Windows) a run with a run.lock always reads as running: never repaired
    import fcntl  # behind a live writer's back, but a killed run can then be neither repaired nor resumed.
except ImportError:  # pragma: no cover - not on the platforms comorph is tested on
    fcntl = None

LOCK_FILE = "run.lock"
# A directory holding any of these holds a run (the lock is written first, result.json soon after).
RUN_MARKERS = ("result.json", "history.jsonl", LOCK_FILE)
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_run_name(name: str) -> str:
    """A spec name as one harmless path component: no separators, no `..`, no leading dot, at most
    80 characters of [A-Za-z0-9._-]; `run` when nothing is left."""
    return _SAFE.sub("_", str(name)).strip("._-")[:80].strip("._-") or "run"


def default_run_directory(parent: Path, name: str) -> Path:
    """parent/<safe name>, or <safe name>-2, -3, ... so an earlier run (or anything else) is kept."""
    base = safe_run_name(name)
    candidate, k = parent / base, 1
    while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
        k += 1
        candidate = parent / f"{base}-{k}"
    if candidate.resolve().parent != parent.resolve():  # cannot happen after safe_run_name; never write outside
        raise ComorphError(f"run name {name!r}: leaves {parent}; rename the spec")
    return candidate


def holds_run(directory: Path) -> bool:
    return any((directory / name).exists() for name in RUN_MARKERS)


def check_run_directory(directory: Path, overwrite: bool = False, command_line: bool = False) -> None:
    """Refuse a directory a new run may not use: a file, a directory holding other files and no run,
    one holding a run (unless `overwrite`), or a run still running. The errors name the command
    line's options, or (from Python) the arguments of Run.optimize."""
    field, replace, resume = ("--out", "--overwrite", f"--resume {directory}") if command_line else ("directory", "overwrite=True", f"Run.load({str(directory)!r}).resume()")
    if directory.exists() and not directory.is_dir():
        raise ComorphError(f"{field}: {directory} is a file; give a directory")
    if not directory.exists() or not any(directory.iterdir()):
        return
    if not holds_run(directory):
        raise ComorphError(f"{field}: {directory} holds other files and no run; give a new or empty directory")
    if not overwrite:
        raise ComorphError(f"{field}: {directory} already holds a run; give {replace} to replace it, {resume} to continue it, or another {field}")
    owner = lock_owner(directory)
    if owner is not None:
        raise ComorphError(f"{field}: {directory} is a run still running ({owner}); stop it before replacing it")


def prepare_run_directory(directory: Path, overwrite: bool = False, command_line: bool = False) -> None:
    """Make `directory` ready for a new run (check_run_directory's refusals first): create it, or
    with `overwrite` delete the run it holds and start empty."""
    directory = Path(directory)
    check_run_directory(directory, overwrite, command_line)
    if directory.is_dir() and any(directory.iterdir()):
        lock = RunLock(directory)
        if not lock.acquire(wait=0.0, identify=False):  # it started since the check
            raise ComorphError(f"{'--out' if command_line else 'directory'}: {directory} is a run still running ({lock_owner(directory) or 'another process'}); stop it before replacing it")
        shutil.rmtree(directory)  # run.lock goes with it
        lock.release(remove=False)
    directory.mkdir(parents=True, exist_ok=True)


class RunLock:
    """A claim on a run directory: an exclusive flock on run.lock. The writing process holds it for
    the whole run, with its pid and host written into the file for the messages of anyone who finds
    it taken; a reader repairing a killed run holds it while it repairs. (A study's folder has its
    own, `name` study.lock, held by the sweep writing it.)"""

    def __init__(self, directory: Path, name: str = LOCK_FILE):
        self.path = Path(directory) / name
        self.handle = None

    def acquire(self, wait: float = 2.0, identify: bool = True) -> bool:
        """Take the lock, waiting up to `wait` s (a reader's probe holds it for microseconds);
        False when another process keeps it."""
        handle = open(self.path, "a+")
        deadline = time.monotonic() + wait
        while fcntl is not None:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    handle.close()
                    return False
                time.sleep(0.05)
        if identify:
            handle.seek(0)
            handle.truncate()
            handle.write(json.dumps(process_identity()))
            handle.flush()
        self.handle = handle
        return True

    def claim(self) -> RunLock:
        """Take the lock for a writing process, or a one-line error naming the process that has it."""
        if not self.acquire():
            raise ComorphError(f"{self.path.parent}: the run is still running ({lock_owner(self.path.parent) or 'another process'}); wait for it or stop it first")
        return self

    def release(self, remove: bool = True) -> None:
        """Give the run up (its final status is already written): unlock, and remove run.lock."""
        if self.handle is not None:
            if remove:
                self.path.unlink(missing_ok=True)
            self.handle.close()
            self.handle = None


def process_identity() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname()}


def lock_owner(directory: Path) -> str | None:
    """'pid N on HOST' while a live process holds the run's lock; None when nobody does (or the
    run has no lock file: it finished, or predates locks)."""
    path = Path(directory) / LOCK_FILE
    try:
        handle = open(path)
    except OSError:
        return None
    if fcntl is None:
        handle.close()
        return "a process this system cannot check for"
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                owner = json.loads(handle.read() or "{}")
            except json.JSONDecodeError:
                owner = {}
            return f"pid {owner.get('pid', '?')} on {owner.get('host', '?')}"
        fcntl.flock(handle, fcntl.LOCK_UN)
        return None
