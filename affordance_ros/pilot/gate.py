"""
The console's front door: one port for the pilot, a token check, a relay to the Foxglove server.

foxglove-sdk's server has no hook to refuse a connection, so it listens on
127.0.0.1 at a free port only, and this gate (``websockets``, asyncio, in its
own thread) listens where the pilot connects:

* every HTTP request, WebSocket upgrade or not, must present the token when one
  is configured (``?token=``, ``Authorization: Bearer``, or the ``pilot_token``
  cookie the page sets); without it the answer is HTTP 401 and nothing is
  relayed. The token is never logged (nor the request path that carries it);
* WebSocket upgrades offering ``foxglove.sdk.v1`` or ``foxglove.websocket.v1``
  (the same protocol under its old name, what Lichtblick and
  ``@foxglove/ws-protocol`` offer) are relayed frame by frame to the server as
  ``foxglove.sdk.v1``;
* other GET requests are answered from ``static_dir`` (the pilot page), if any.

ROS-free.
"""

from __future__ import annotations

import asyncio
import http
import logging
import mimetypes
import threading
import urllib.parse
from pathlib import Path
from typing import Callable

from .console import presented_token, token_ok

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
UPSTREAM_SUBPROTOCOL = "foxglove.sdk.v1"
COOKIE = "pilot_token"


def default_page_dir() -> Path | None:
    """
    Return the built pilot page (web/dist, made by scripts/setup_env.sh.

    share/affordance_ros/web/dist when installed).
    """
    from ..paths import share_dir

    d = share_dir() / "web" / "dist"
    return d if (d / "index.html").is_file() else None


def _cookie_token(headers) -> str | None:
    for raw in headers.get_all("Cookie"):
        for part in raw.split(";"):
            k, _, v = part.strip().partition("=")
            if k == COOKIE:
                return urllib.parse.unquote(v)
    return None


def offered_subprotocols(headers) -> list[str]:
    return [
        p.strip()
        for raw in headers.get_all("Sec-WebSocket-Protocol")
        for p in raw.split(",")
        if p.strip()
    ]


class Gate:
    """Token check + HTTP for the page + WebSocket relay to ``ws://127.0.0.1:<upstream_port>``."""

    def __init__(
        self,
        host: str,
        port: int,
        upstream_port: int,
        token: str = "",
        *,
        static_dir: str | None = None,
        on_event: Callable[[str, str], None] | None = None,
        max_client_message: int = 1 << 20,
    ):
        self.host, self.requested_port, self.upstream_port = host, int(port), int(upstream_port)
        self._token = token
        self.static_dir = Path(static_dir).resolve() if static_dir else None
        self.on_event = on_event or (lambda level, text: None)
        self.max_client_message = max_client_message
        self.port: int | None = None
        self.refused = 0
        self.relayed = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        # websockets logs failed handshakes with the request line (which may carry the token): keep
        # it quiet.
        for name in ("websockets", "websockets.server", "websockets.client"):
            logging.getLogger(name).setLevel(logging.CRITICAL)

    # -- life cycle -------------------------------------------------------------------------------
    def start(self, timeout: float = 10.0) -> int:
        self._thread = threading.Thread(target=self._run, name="pilot-gate", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise RuntimeError("the pilot console's gate did not start")
        if self._error is not None:
            raise self._error
        return self.port

    def stop(self, timeout: float = 5.0) -> None:
        if self._loop is not None and self._server is not None:
            self._loop.call_soon_threadsafe(self._server.close)
        if self._thread is not None:
            self._thread.join(timeout)

    def _run(self) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._main())
        except BaseException as exc:  # bind errors end up here before ready is set
            self._error = exc
            self._ready.set()
        finally:
            self._loop.close()

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        async with serve(
            self._relay,
            self.host,
            self.requested_port,
            process_request=self._process_request,
            select_subprotocol=self._select_subprotocol,
            compression=None,
            max_size=self.max_client_message,
            ping_interval=None,
        ) as server:
            self._server = server
            self.port = next(iter(server.sockets)).getsockname()[1]
            self._ready.set()
            await server.wait_closed()

    # -- HTTP -------------------------------------------------------------------------------------
    def _presented(self, request) -> str | None:
        tok = presented_token(request.path, request.headers)
        return tok if tok is not None else _cookie_token(request.headers)

    def _process_request(self, connection, request):
        if not token_ok(self._token, self._presented(request)):
            self.refused += 1
            peer = connection.remote_address[0] if connection.remote_address else "?"
            self.on_event("warning", f"refused a connection from {peer}: missing or wrong token")
            return connection.respond(
                http.HTTPStatus.UNAUTHORIZED, "401: this console needs its token\n"
            )
        if request.headers.get("Upgrade", "").lower() == "websocket":
            if not any(p in SUBPROTOCOLS for p in offered_subprotocols(request.headers)):
                return connection.respond(
                    http.HTTPStatus.BAD_REQUEST,
                    f"400: offer one of the subprotocols {', '.join(SUBPROTOCOLS)}\n",
                )
            return None
        return self._static(connection, request)

    def _static(self, connection, request):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path = urllib.parse.urlsplit(request.path).path
        if self.static_dir is None:
            return connection.respond(
                http.HTTPStatus.NOT_FOUND, "404: no page is served (static_dir is empty)\n"
            )
        rel = "index.html" if path in ("", "/") else urllib.parse.unquote(path).lstrip("/")
        target = (self.static_dir / rel).resolve()
        if self.static_dir not in target.parents or not target.is_file():
            return connection.respond(http.HTTPStatus.NOT_FOUND, "404\n")
        body = target.read_bytes()
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        if target.suffix in (".js", ".mjs"):
            ctype = "text/javascript"
        headers = Headers([
            ("Content-Type", ctype),
            ("Content-Length", str(len(body))),
            ("Cache-Control", "no-store"),
        ])
        if self._token:
            headers["Set-Cookie"] = (
                f"{COOKIE}={urllib.parse.quote(self._token)}; HttpOnly; SameSite=Strict; Path=/"
            )
        return Response(200, "OK", headers, body)

    @staticmethod
    def _select_subprotocol(connection, subprotocols):
        for p in subprotocols:
            if p in SUBPROTOCOLS:
                return p
        return None

    # -- WebSocket relay --------------------------------------------------------------------------
    async def _relay(self, client) -> None:
        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        self.relayed += 1
        try:
            async with connect(
                f"ws://127.0.0.1:{self.upstream_port}",
                subprotocols=[UPSTREAM_SUBPROTOCOL],
                max_size=None,
                compression=None,
                ping_interval=None,
                open_timeout=5,
            ) as server:

                async def pump(src, dst):
                    try:
                        async for frame in src:
                            await dst.send(frame)
                    except ConnectionClosed:
                        pass

                tasks = [
                    asyncio.create_task(pump(client, server)),
                    asyncio.create_task(pump(server, client)),
                ]
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
                for t in tasks:
                    t.cancel()
        except (OSError, asyncio.TimeoutError) as exc:
            self.on_event(
                "error", f"the Foxglove server cannot be reached: {exc.__class__.__name__}"
            )
