"""The editor's page without a browser: its controls enqueue on the worker and the 3-D scene, the
panels and the plots follow each accepted step; it answers only its own loopback origin; and the
command line and `comorph.edit` serve it."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np
import psutil
import pytest

import comorph
from comorph.editor import EditorPage, EditSession
from comorph.errors import ComorphError
from comorph.view.local_origin import LOOPBACK_NAMES, refusal, server_names
from conftest import MANIPULATOR
from test_local_origin import FOREIGN, http_status, websocket
from test_view import _listening_addresses


@pytest.fixture(scope="module")
def start():
    return comorph.Run.from_spec(MANIPULATOR)


@pytest.fixture
def page(start):
    page = EditorPage(EditSession(comorph.Run(start.spec, start.problem, start.x)), port=0)
    yield page
    page.stop()


def link_box(page: EditorPage, motion: int, link: str = "link1"):
    """The viser node of a link's box in the scene (motion 0 the ghost, 1 the current design)."""
    nodes = page.nodes["task"][motion]
    k = [b.name for b in nodes.motion.frames[0].boxes].index(f"link:{link}")
    return nodes.boxes[k]


def test_a_plus_step_click_moves_the_current_design_not_the_ghost_and_updates_the_panels(page):
    current, ghost = link_box(page, 1, "link2"), link_box(page, 0, "link2")
    before_current, before_ghost = np.array(current.position), np.array(ghost.position)
    length_before = float(link_box(page, 1).dimensions[0])
    page._step_clicked("link1_length", "+1 mm")  # what the "+1 mm" button of link1_length calls
    assert page.wait_for_scene_updates(1, 120) and page.worker.wait_idle(120)
    assert float(link_box(page, 1).dimensions[0]) == pytest.approx(length_before + 0.001, abs=1e-9)
    assert np.linalg.norm(np.array(current.position) - before_current) > 1e-4  # link 2 starts 1 mm further out
    assert np.array_equal(np.array(ghost.position), before_ghost)
    value, buttons, _ = page.parameter_rows["link1_length"]
    assert value.content.startswith("**201.0 mm**") and "bounds 100.0 to 300.0 mm" in value.content
    assert "link1_length 1 mm longer: full step" in page.why.content and "1 accepted step from the start" in page.why.content
    assert "**tightest limit now**" in page.why.content and "margin" in page.why.content
    assert "| link1_length |" in page.sensitivity_table.content
    steps, peaks = page.peak_plot.data
    assert list(steps) == [0.0, 1.0] and len(peaks) == 2
    design = page.design_plot.data
    assert design[1][1] - design[1][0] == pytest.approx(1.0, abs=1e-9)  # link1_length, in mm
    assert not page.undo_button.disabled and page.redo_button.disabled
    page.undo()
    assert page.wait_for_scene_updates(2, 120) and page.worker.wait_idle(60)
    assert float(link_box(page, 1).dimensions[0]) == pytest.approx(length_before, abs=1e-12)
    assert page.undo_button.disabled and not page.redo_button.disabled


def test_the_step_size_relabels_the_buttons_and_a_minus_click_shortens(page):
    page.step_mm.value = 2.5
    page._relabel_steps()
    _, buttons, _ = page.parameter_rows["link3_length"]
    assert tuple(buttons.options) == ("\u22122.5 mm", "+2.5 mm")
    before = page.session.design()["link3_length"]
    page._step_clicked("link3_length", "\u22122.5 mm")
    assert page.worker.wait_idle(120)
    assert page.session.design()["link3_length"] == pytest.approx(before - 0.0025, abs=1e-12)


def test_lower_the_peak_force_plays_until_paused_and_a_pin_disables_that_parameters_buttons(page):
    page._pin("link4_length", True)  # what its pin checkbox calls
    assert not page.parameter_rows["link4_length"][1].visible and page.parameter_rows["link1_length"][1].visible
    assert page.parameter_rows["link4_length"][0].content.endswith("; pinned")
    peak = page.session.problem.peak_actuator_force(page.session.x)
    page.toggle_force_play()
    assert page.play_force.label == "Pause"
    assert page.wait_for_scene_updates(3, 120)
    page.toggle_force_play()
    assert page.worker.wait_idle(60) and page.play_force.label == "Lower the peak force"
    time.sleep(0.5)  # a step that was in flight at the pause ends
    assert page.session.problem.peak_actuator_force(page.session.x) < peak
    assert page.session.design()["link4_length"] == page.session.start[page.session.problem.layout.design_index][3]


def test_the_editor_refuses_other_origins_and_hosts_and_serves_its_own(page):
    port = page.server.get_port()
    assert page.url == f"http://127.0.0.1:{port}"
    assert _listening_addresses(port) == {"127.0.0.1"}
    assert http_status(port, {}) == 200
    for origin in FOREIGN:
        assert http_status(port, {"Origin": origin.format(port=port)}) == 403, origin
        assert websocket(port, origin.format(port=port)) == 403, origin
    assert http_status(port, {"Host": f"evil.example:{port}"}) == 403  # DNS rebinding
    assert websocket(port, None) == 403
    assert isinstance(websocket(port, f"http://127.0.0.1:{port}"), bytes)


def test_an_explicit_host_is_accepted_as_a_name_and_a_wildcard_is_refused():
    assert server_names("127.0.0.1") == LOOPBACK_NAMES
    names = server_names("192.168.1.5")
    assert names == (*LOOPBACK_NAMES, "192.168.1.5")
    assert refusal({"Host": "192.168.1.5:8080", "Origin": "http://192.168.1.5:8080"}, 8080, names) is None
    assert refusal({"Host": "192.168.1.5:8080", "Origin": "http://evil.example"}, 8080, names) is not None
    assert refusal({"Host": "192.168.1.5:8080"}, 8080) is not None  # not a name of a loopback server
    assert server_names("::1") == LOOPBACK_NAMES and server_names("fe80::1")[-1] == "[fe80::1]"
    for wildcard in ("0.0.0.0", "::", ""):
        with pytest.raises(ComorphError, match="^--host: .* listens on every interface"):
            server_names(wildcard)


def test_comorph_edit_from_python_prints_its_url_and_stops(start, capsys):
    editor = comorph.edit(comorph.Run(start.spec, start.problem, start.x), port=0)
    try:
        url = re.search(r"comorph editor: (http://127\.0\.0\.1:\d+)", capsys.readouterr().out).group(1)
        assert url == editor.url
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        assert editor.session.design()["link1_length"] == pytest.approx(0.2)
    finally:
        editor.stop()
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=5)


def test_cli_edit_of_a_missing_source_is_one_line(tmp_path):
    failed = subprocess.run([sys.executable, "-m", "comorph", "edit", str(tmp_path / "nothing.yaml"), "--no-open"], capture_output=True, text=True, timeout=60, check=False)
    assert failed.returncode == 2 and failed.stderr.startswith("error: SPEC_OR_RUN:") and len(failed.stderr.strip().splitlines()) == 1, failed.stderr
    failed = subprocess.run([sys.executable, "-m", "comorph", "edit", str(MANIPULATOR), "--no-open", "--host", "0.0.0.0"], capture_output=True, text=True, timeout=120, check=False)
    assert failed.returncode == 2 and "--host: '0.0.0.0' listens on every interface" in failed.stderr, failed.stderr


def serve_cli(*options: str) -> tuple[subprocess.Popen, str, list[str]]:
    """`comorph edit MANIPULATOR --no-open --port 0 *options`, its URL once it serves, and the lines before."""
    # SIGINT as a terminal's Ctrl-C gives it: a job started in the background of a script (CI
    # launched with &) inherits SIGINT ignored, and Python then installs no KeyboardInterrupt.
    process = subprocess.Popen(
        [sys.executable, "-m", "comorph", "edit", str(MANIPULATOR), "--no-open", "--port", "0", *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    lines = []
    for line in process.stdout:
        lines.append(line)
        match = re.search(r"editor: (http://\S+)", line)
        if match:
            return process, match.group(1), lines
    raise AssertionError(process.stderr.read())


@pytest.mark.slow
def test_cli_edit_serves_on_127_0_0_1_until_interrupted():
    process, url, _ = serve_cli()
    try:
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        assert _listening_addresses(int(url.rsplit(":", 1)[1]), psutil.Process(process.pid)) == {"127.0.0.1"}
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=60) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="127.0.0.2 is a loopback address on Linux only")
def test_cli_edit_on_an_explicit_host_warns_and_still_checks_the_origin():
    process, url, lines = serve_cli("--host", "127.0.0.2")
    try:
        warning = "".join(lines)
        assert "warning:" in warning and "--host 127.0.0.2" in warning and "network you trust" in warning
        port = int(url.rsplit(":", 1)[1])
        assert url == f"http://127.0.0.2:{port}"
        request = urllib.request.Request(url, headers={"Host": f"127.0.0.2:{port}", "Origin": f"http://127.0.0.2:{port}"})
        with urllib.request.urlopen(request, timeout=10) as response:
            assert response.status == 200
        refused = urllib.request.Request(url, headers={"Origin": "http://evil.example"})
        with pytest.raises(urllib.error.HTTPError) as error:
            urllib.request.urlopen(refused, timeout=10)
        assert error.value.code == 403
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=60)
        finally:  # a server that outlived its interrupt (a loaded machine) is not left running
            if process.poll() is None:
                process.kill()
                process.wait()


def test_a_multi_task_spec_gets_a_scene_per_task_and_the_profile_of_the_peaks_task():
    page = EditorPage(EditSession.open(comorph.bundled_spec("tetrabot", "both.yaml")), port=0)
    try:
        assert sorted(page.nodes) == ["rolling", "walking"] and page.task_choice.options == ("rolling", "walking")
        page.change_parameter("thigh", 0.001)
        assert page.wait_for_scene_updates(1, 120) and page.worker.wait_idle(120)
        problem, x = page.session.problem, page.session.x
        task, _ = problem.task_frame(problem.peak(x).frame)
        assert page.why.content.startswith("**peak**") and f" in {task})" in page.why.content
        times, now, start = page.profile_plot.data
        assert np.array_equal(times, problem.tasks[task].node_times) and not np.array_equal(now, start)
        for nodes in page.nodes.values():  # every task's current design is redrawn with the longer thigh
            sizes = [np.array([b.size for b in n.motion.frames[0].boxes]) for n in nodes]
            assert not np.allclose(sizes[1], sizes[0])
    finally:
        page.stop()
