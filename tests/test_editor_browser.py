"""The editor in a real browser: headless Chromium (Debian's `chromium`, driven by Playwright's
Python client, no browser download) clicks "+1 mm" on a length and sees the design value, the 3-D
scene and the history change; plays "Lower the peak force" for a few steps and sees the peak fall;
reopens the page (a closed tab loses nothing); saves, and `comorph show` reads the run directory.

Locally the test is skipped when the browser is missing; in CI (the environment variable CI set)
it fails instead, so a CI machine without it cannot pass silently (.ci/run installs it)."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import comorph
from comorph.editor import EditorPage, EditSession
from conftest import MANIPULATOR

CHROMIUM = Path("/usr/bin/chromium")
TIMEOUT_MS = 120_000  # software WebGL on a loaded 2-core machine is slow to start


def need(available: bool, what: str) -> None:
    if not available:
        (pytest.fail if os.environ.get("CI") else pytest.skip)(f"{what} (in CI this fails: .ci/run installs it)")


@pytest.fixture(scope="module")
def browser():
    need(CHROMIUM.exists(), f"{CHROMIUM} is missing: apt-get install chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        need(False, "Playwright's Python client is missing: pip install '.[test]'")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox"])
        yield browser
        browser.close()


@pytest.fixture
def editor():
    page = EditorPage(EditSession.open(MANIPULATOR), port=0)
    yield page
    page.stop()


def open_page(browser, url: str):
    tab = browser.new_page(viewport={"width": 1000, "height": 700})
    tab.set_default_timeout(TIMEOUT_MS)
    tab.goto(url)
    tab.get_by_role("button", name="+1 mm").first.wait_for()
    return tab


def parameter_folder(tab, name: str):
    """The folder of one design parameter: the innermost bordered panel holding its name and a "+1 mm" button."""
    panels = tab.locator("div[data-with-border='true']").filter(has=tab.get_by_text(name, exact=True)).filter(has=tab.get_by_role("button", name="+1 mm"))
    return panels.last


def scene_pixels(tab) -> np.ndarray:
    """The 3-D view left of the panel and below the corner where notices appear, as pixels (the robot stands there)."""
    from matplotlib.image import imread

    return imread(io.BytesIO(tab.screenshot(clip={"x": 0, "y": 150, "width": 650, "height": 550})), format="png")


def stable_scene(tab) -> np.ndarray:
    """The 3-D view once two screenshots half a second apart agree (it renders the same scene the same way)."""
    previous = scene_pixels(tab)
    for _ in range(60):
        tab.wait_for_timeout(500)
        now = scene_pixels(tab)
        if np.array_equal(now, previous):
            return now
        previous = now
    raise AssertionError("the 3-D view never stopped changing")


def peak_shown(tab) -> float:
    text = tab.locator("div[data-with-border='true']").filter(has=tab.get_by_text("tightest limit now")).last.inner_text()
    return float(re.search(r"^peak ([\d.]+) N", text, re.M).group(1))


@pytest.mark.slow
def test_the_editor_in_chromium_edits_lowers_the_peak_and_saves(browser, editor, tmp_path):
    from playwright.sync_api import expect

    expect.set_options(timeout=TIMEOUT_MS)
    tab = open_page(browser, editor.url)
    folder = parameter_folder(tab, "link1_length")
    expect(folder.get_by_role("button", name="+1 mm")).to_have_count(1)
    expect(folder.get_by_text("200.0 mm")).to_be_visible()
    link_box = editor.nodes["task"][1].boxes[0]  # the current design's link1 box, server side
    length_before = float(link_box.dimensions[0])
    before = stable_scene(tab)

    # "+1 mm" on link 1: the value, the scene (in the server and on the screen) and the history follow.
    folder.get_by_role("button", name="+1 mm").click()
    expect(folder.get_by_text("201.0 mm")).to_be_visible()
    assert editor.wait_for_scene_updates(1, 60)
    assert float(link_box.dimensions[0]) == pytest.approx(length_before + 0.001, abs=1e-9)
    expect(tab.get_by_text("1 accepted step from the start")).to_be_visible()
    expect(tab.get_by_text("link1_length 1 mm longer: full step")).to_be_visible()
    assert len(editor.peak_plot.data[0]) == 2 and editor.session.design()["link1_length"] == pytest.approx(0.201, abs=1e-12)
    after = stable_scene(tab)
    assert before.shape == after.shape and np.abs(after - before).max() > 0.05, "the 3-D view did not change"

    # "Lower the peak force" plays force-driven steps until "Pause"; the peak shown falls.
    peak_before = peak_shown(tab)
    tab.get_by_role("button", name="Lower the peak force").click()
    assert editor.wait_for_scene_updates(4, 120)
    tab.get_by_role("button", name="Pause").click()  # the page answers while steps solve
    expect(tab.get_by_role("button", name="Lower the peak force")).to_be_visible()
    assert editor.worker.wait_idle(60)
    steps = len(editor.session.history()) - 1
    assert steps >= 4
    expect(tab.get_by_text(f"{steps} accepted steps from the start")).to_be_visible()
    assert peak_shown(tab) < peak_before
    assert editor.session.problem.peak_actuator_force(editor.session.x) < editor.session.problem.peak_actuator_force(editor.session.start)

    # A closed tab loses nothing: a new one shows the session as it is.
    tab.close()
    tab = open_page(browser, editor.url)
    value = f"{1000 * editor.session.design()['link1_length']:.1f} mm"  # the force steps moved it too
    expect(parameter_folder(tab, "link1_length").get_by_text(value)).to_be_visible()
    expect(tab.get_by_text(f"{steps} accepted steps from the start")).to_be_visible()

    # Save: a normal run directory, which `comorph show` reads.
    directory = tmp_path / "edited"
    save_to = tab.locator("xpath=//label[text()='save to']/ancestor::div[.//input][1]//input")  # (viser's label points elsewhere)
    save_to.fill(str(directory))
    save_to.press("Enter")
    for _ in range(100):  # the typed path reaches the server
        if editor.save_path.value == str(directory):
            break
        tab.wait_for_timeout(100)
    assert editor.save_path.value == str(directory)
    tab.get_by_role("button", name="Save").click()
    expect(tab.get_by_text(re.compile(r"^saved: "))).to_be_visible(timeout=300_000)
    assert (directory / "result.json").is_file() and (directory / "verification.json").is_file()
    shown = subprocess.run([sys.executable, "-m", "comorph", "show", str(directory)], capture_output=True, text=True, timeout=120, check=False)
    assert shown.returncode == 0 and value.split()[0] in shown.stdout and "link1_length" in shown.stdout, shown.stderr
    assert comorph.Run.load(directory).design == editor.session.design()
    tab.close()
