"""Click-to-update latency of the design editor (`comorph edit`): scripted "+1 mm" edits.

    python benchmarks/editor_latency.py [--spec examples/manipulator_linear/spec.yaml] [--edits 100] [--no-browser]

Each edit is what the "+1 mm" button does (EditorPage._step_clicked, the button group's callback),
on the link lengths in turn; it is timed from that call to the moment the 3-D scene's nodes show
the new point (the server-side handles set, their messages queued to the browser), with the parts:
the edit step (QP, retraction and the driver's re-check; the Jacobian at the current point is
computed while the page shows it, for the sensitivities, and reused), and drawing (the scene of
the new point, its nodes moved). Besides the wall-clock it prints the worker thread's CPU time
over the same span, which does not count the time other processes take the cores away. With a browser (headless Chromium, unless --no-browser)
the page is open during the edits, so every update is also serialised and sent to it.
Prints the median and the 95th percentile.
"""

from __future__ import annotations

# isort: off
import common  # first, before numpy: pins BLAS to one thread
# isort: on

import argparse
import os
import platform
import threading
import time
from pathlib import Path

import numpy as np

from comorph.editor import EditorPage, EditSession
from comorph.examples import bundled_spec

CHROMIUM = Path("/usr/bin/chromium")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=str(bundled_spec("manipulator_linear")))
    parser.add_argument("--edits", type=int, default=100)
    parser.add_argument("--no-browser", action="store_true", help="no page open during the edits")
    args = parser.parse_args()

    t0 = time.perf_counter()
    session = EditSession.open(args.spec)
    page = EditorPage(session, port=0)
    print(f"{session.run.spec.name}: {session.problem.layout.size} variables, editor ready in {time.perf_counter() - t0:.2f} s ({page.url})")
    browser = None if args.no_browser or not CHROMIUM.exists() else open_browser(page.url)
    lengths = [n for n in session.parameter_names if "length" in n or "thigh" in n or "shin" in n or "foot" in n] or session.parameter_names
    # Wall-clock (what the user waits, with whatever else this machine runs) and the worker thread's
    # own CPU time from the step's start to the drawn scene (what it costs: the wall-clock on an idle core).
    drawn_at: list[tuple[float, float]] = []
    page.on_scene_updated = lambda: drawn_at.append((time.perf_counter(), time.thread_time()))
    started_cpu: list[float] = []
    change = session.change_parameter

    def timed_change(name: str, delta: float):
        started_cpu.append(time.thread_time())  # on the worker thread
        return change(name, delta)

    session.change_parameter = timed_change
    latencies, cpu, steps, rejected = [], [], [], 0
    try:
        for k in range(args.edits):
            name = lengths[k % len(lengths)]
            drawn_at.clear()
            started_cpu.clear()
            t0 = time.perf_counter()
            page._step_clicked(name, "+1 mm")  # what a click on "+1 mm" calls
            page.worker.wait_idle(60.0)  # the panels too (sensitivities, plots), before the next click
            if not drawn_at:  # not accepted (a bound): nothing to draw
                rejected += 1
                continue
            latencies.append(drawn_at[0][0] - t0)
            cpu.append(drawn_at[0][1] - started_cpu[0])
            record = session.history()[-1].record
            steps.append(sum(record.timings.values()))
    finally:
        if browser is not None:
            browser()
        page.stop()
    latencies, cpu, steps = np.array(latencies) * 1000, np.array(cpu) * 1000, np.array(steps) * 1000
    load = os.getloadavg()[0]
    print(f"machine: {common.cpu_model()}, {platform.python_version()}")
    print(f"{len(latencies)} accepted edits ({rejected} not accepted), browser {'open' if browser is not None else 'not open'}, load average {load:.1f} on {os.cpu_count()} cores")
    print(f"click to updated scene: median {np.median(latencies):.1f} ms, 95th percentile {np.percentile(latencies, 95):.1f} ms, max {latencies.max():.1f} ms")
    print(f"  its CPU time on the worker thread: median {np.median(cpu):.1f} ms, 95th percentile {np.percentile(cpu, 95):.1f} ms")
    print(f"  of which the edit step's QP and retraction (the Jacobian is warm): median {np.median(steps):.1f} ms, 95th percentile {np.percentile(steps, 95):.1f} ms")
    rest = latencies - steps
    print(f"  and the rest (the re-check and record, the new point's scene, the nodes): median {np.median(rest):.1f} ms, 95th percentile {np.percentile(rest, 95):.1f} ms")


def open_browser(url: str):
    """Headless Chromium on the page, in its own thread; returns the function that closes it."""
    from playwright.sync_api import sync_playwright

    ready, done = threading.Event(), threading.Event()

    def run() -> None:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox"])
            page = browser.new_page()
            page.goto(url)
            page.get_by_text("+1 mm").first.wait_for(timeout=120_000)
            ready.set()
            done.wait()
            browser.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    ready.wait(180.0)

    def close() -> None:
        done.set()
        thread.join(30.0)

    return close


if __name__ == "__main__":
    main()
