"""The viewer answers only its own loopback origin: a page elsewhere in the browser (another Origin,
or a foreign Host name resolved to 127.0.0.1) is refused with 403, on HTTP and on the websocket."""

from __future__ import annotations

import urllib.error
import urllib.request

import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

import comorph
from comorph.view.local_origin import loopback_viser_server, refusal
from comorph.view.scene import build_scene
from comorph.view.viewer import Viewer
from conftest import MANIPULATOR

FOREIGN = ("http://evil.example", "http://127.0.0.1:1", "null", "https://127.0.0.1:{port}", "http://127.0.0.1.evil.example:{port}")


@pytest.fixture(scope="module")
def server():
    server = loopback_viser_server(0, verbose=False)  # any free port
    yield server
    server.stop()


def http_status(port: int, headers: dict) -> int:
    request = urllib.request.Request(f"http://127.0.0.1:{port}/", headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status
    except urllib.error.HTTPError as error:
        return error.code


def websocket(port: int, origin: str | None) -> bytes | int:
    """The first message the server sends on a websocket from `origin`, or the status refusing it."""
    try:
        with connect(f"ws://127.0.0.1:{port}", origin=origin, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=10) as ws:
            return ws.recv(timeout=10)
    except InvalidStatus as error:
        return error.response.status_code


def test_refusal_accepts_only_this_servers_own_origin_and_host():
    own = {"Host": "127.0.0.1:8080", "Origin": "http://127.0.0.1:8080"}
    assert refusal(own, 8080) is None
    assert refusal({"Host": "localhost:8080", "Origin": "http://localhost:8080", "Upgrade": "websocket"}, 8080) is None
    assert refusal({"Host": "127.0.0.1:8080"}, 8080) is None  # a page opened by typing its URL sends no Origin
    assert "Origin" in refusal({"Host": "127.0.0.1:8080", "Upgrade": "websocket"}, 8080)  # browsers always send one here
    for origin in FOREIGN:
        assert "is not this server's" in refusal({"Host": "127.0.0.1:8080", "Origin": origin.format(port=8080)}, 8080)
    assert "Host" in refusal({"Host": "evil.example:8080", "Origin": "http://evil.example:8080"}, 8080)  # DNS rebinding
    assert "Host" in refusal({"Host": "127.0.0.1:9090"}, 8080) and "Host" in refusal({}, 8080)


def test_http_requests_from_another_origin_or_host_are_refused(server):
    port = server.get_port()
    assert http_status(port, {}) == 200
    assert http_status(port, {"Origin": f"http://127.0.0.1:{port}"}) == 200
    for origin in FOREIGN:
        assert http_status(port, {"Origin": origin.format(port=port)}) == 403, origin
    assert http_status(port, {"Host": f"evil.example:{port}"}) == 403


def test_websockets_from_another_origin_are_refused_and_from_its_own_accepted(server):
    port = server.get_port()
    for origin in FOREIGN:
        assert websocket(port, origin.format(port=port)) == 403, origin
    assert websocket(port, None) == 403
    for own in (f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
        message = websocket(port, own)
        assert isinstance(message, bytes) and len(message) > 0  # the scene's state, as a browser gets it


def test_the_viewer_serves_through_the_origin_check():
    problem = comorph.problem_from_spec(comorph.load_spec(MANIPULATOR))
    x = problem.initial_guess()
    viewer = Viewer({"task": build_scene(problem, {"initial": x, "optimised": x})}, port=0)
    try:
        port = viewer.server.get_port()
        assert websocket(port, "http://evil.example") == 403 and http_status(port, {"Origin": "http://evil.example"}) == 403
        assert isinstance(websocket(port, f"http://127.0.0.1:{port}"), bytes) and http_status(port, {}) == 200
    finally:
        viewer.stop()
