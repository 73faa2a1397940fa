"""The guard of a browser UI served on this machine (the viewer, the editor): it answers only
requests from its own loopback origin.

Binding to 127.0.0.1 keeps other machines out, but not other web pages: any page open in the user's
browser may open a websocket to 127.0.0.1 (browsers apply no same-origin rule to websockets) or
send it requests. So every HTTP request and every websocket handshake is checked before viser sees
it (`refusal`):

- `Host` must name this server (127.0.0.1, localhost or [::1] with its port), which also defeats
  DNS rebinding (a foreign name resolved to 127.0.0.1);
- `Origin`, when present, must be this server's own origin (`http://127.0.0.1:PORT`, or the same
  with localhost or [::1]); a websocket handshake must carry one (browsers always send it).

Anything else gets 403 Forbidden. viser (1.x) passes its HTTP handler to websockets'
`serve(process_request=...)` inside its server thread and offers no hook of its own, so
`loopback_viser_server` puts the check in front of that handler while it constructs the server, and
refuses to serve at all if viser did not take it.
"""

from __future__ import annotations

import http
import inspect
import threading
from collections.abc import Mapping

from comorph.errors import ComorphError

HOST = "127.0.0.1"  # never 0.0.0.0: these servers are for this machine only
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


WILDCARDS = ("", "0.0.0.0", "::", "[::]")


def own_origins(port: int, names: tuple[str, ...] = LOOPBACK_NAMES) -> set[str]:
    """The origins of a page this server served itself."""
    return {f"http://{name}:{port}" for name in names}


def refusal(headers: Mapping[str, str], port: int, names: tuple[str, ...] = LOOPBACK_NAMES) -> str | None:
    """Why a request with these headers is refused by the server on `port`, known by `names`; None when it is accepted."""
    host = headers.get("Host")
    hosts = {f"{name}:{port}" for name in names} | (set(names) if port == 80 else set())
    if host not in hosts:
        return f"Host {str(host)[:80]!r} is not this server's"
    origin = headers.get("Origin")
    if origin is None:
        return "a websocket handshake without an Origin" if str(headers.get("Upgrade", "")).lower() == "websocket" else None
    if origin not in own_origins(port, names):
        return f"Origin {origin[:80]!r} is not this server's"
    return None


def guard_request(connection, request, names: tuple[str, ...] = LOOPBACK_NAMES):
    """A websockets `process_request` step: 403 for a refused request, None to let it through."""
    reason = refusal(request.headers, connection.local_address[1], names)
    if reason is None:
        return None
    return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {reason}; open the URL the command printed\n")


def guarded(process_request, names: tuple[str, ...] = LOOPBACK_NAMES):
    """`process_request` (websockets' hook, a function or coroutine function, or None) behind guard_request."""

    async def checked(connection, request):
        response = guard_request(connection, request, names)
        if response is not None or process_request is None:
            return response
        response = process_request(connection, request)
        return await response if inspect.isawaitable(response) else response

    return checked


_constructing = threading.Lock()  # one guarded construction at a time (the patch below is module-wide)


def server_names(host: str) -> tuple[str, ...]:
    """The names a page of a server bound to `host` may use: the loopback ones, and an explicit
    other address itself. A wildcard (0.0.0.0, ::) is refused: it has no one name to check."""
    if host in WILDCARDS:
        raise ComorphError(f"--host: {host or '(empty)'!r} listens on every interface with no name to check requests against; give this machine's address on one interface (e.g. 192.168.1.5)")
    name = f"[{host}]" if ":" in host and not host.startswith("[") else host
    return LOOPBACK_NAMES if name in LOOPBACK_NAMES else (*LOOPBACK_NAMES, name)


def loopback_viser_server(port: int, host: str = HOST, **kwargs):
    """A viser.ViserServer on 127.0.0.1:`port` (the next free port if taken, any with 0) that answers
    only its own loopback origin (module docstring); kwargs go to ViserServer. Another `host` (an
    explicit choice of the user, who is warned) is bound instead and accepted as a name too."""
    import viser
    import websockets.asyncio.server as ws_server

    names = server_names(host)
    original = ws_server.serve
    installed = []

    def serve(*args, process_request=None, **options):
        installed.append(True)
        return original(*args, process_request=guarded(process_request, names), **options)

    with _constructing:
        ws_server.serve = serve  # viser calls it while the constructor waits for the bound port
        try:
            server = viser.ViserServer(host=host.strip("[]"), port=port, **kwargs)
        finally:
            ws_server.serve = original
    if not installed:
        server.stop()
        raise ComorphError("the viewer could not install its Origin check (this viser starts its server differently); install the viser version in pyproject.toml")
    return server
