"""The README's pictures of the editor (docs/editor_manipulator.png, docs/editor_quadruped.png),
taken with headless Chromium (Debian's `chromium`, through Playwright) after a few edits.

    python benchmarks/editor_screenshots.py [--out docs]

Each editor gets one "+1 mm" on its first length, then force-driven steps (the same calls the
buttons make), and is shown at the frame of its peak with a folder of the panel folded
so that the rest fits (the manipulator shows its parameters' buttons, the quadruped the history).
"""

from __future__ import annotations

# isort: off
import common  # first, before numpy: pins BLAS to one thread
# isort: on

import argparse
from pathlib import Path

from comorph.editor import EditorPage, EditSession
from comorph.examples import bundled_spec

CHROMIUM = "/usr/bin/chromium"
# name: (example, force steps, the panel's folders folded so that the rest fits, window height)
ROBOTS = {"manipulator": ("manipulator_linear", 30, ["History", "Lower the peak force", "Undo, redo, save"], 1400), "quadruped": ("quadruped_servo", 15, [], 1100)}


def edited_page(example: str, force_steps: int) -> EditorPage:
    page = EditorPage(EditSession.open(bundled_spec(example)), port=0)
    page._step_clicked(page.session.parameter_names[0], "+1 mm")
    for _ in range(force_steps):
        page.lower_peak_once()
    page.worker.wait_idle(600)
    peak = page.session.problem.peak(page.session.x)
    problem = page.session.problem
    page.slider.value = problem.nearest_frame(peak.frame)
    return page


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=common.BENCHMARKS.parent / "docs")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        for name, (example, steps, folded, height) in ROBOTS.items():
            page = edited_page(example, steps)
            try:
                tab = browser.new_page(viewport={"width": 1500, "height": height})
                tab.set_default_timeout(180_000)
                tab.goto(page.url)
                tab.get_by_role("button", name="+1 mm").first.wait_for()
                for folder in folded:
                    tab.get_by_text(folder, exact=True).first.click()  # the folder's title comes before any button of that name
                notice = tab.get_by_text("Software WebGL rendering detected")
                if notice.count():  # software rendering's notice would cover the robot
                    notice.locator("xpath=ancestor::div[@role='alert'][1]//button").click()
                tab.evaluate("for (const e of document.querySelectorAll('*')) e.scrollTop = 0")  # the panel from its top
                tab.wait_for_timeout(8000)  # the scene fades in
                out = args.out / f"editor_{name}.png"
                tab.screenshot(path=str(out))
                print(f"wrote {out}: {page.session.explanation().peak_text} after {len(page.session.history()) - 1} steps")
                tab.close()
            finally:
                page.stop()
        browser.close()


if __name__ == "__main__":
    main()
