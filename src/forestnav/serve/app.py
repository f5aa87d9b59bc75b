"""The web layer of ``forestnav serve``: a Starlette app over one :class:`MapSession`.

Routes
------
``GET /``                 the planning page (``static/index.html``)
``GET /static/...``       its script and style sheet, shipped in the package
``GET /api/map``          :meth:`MapSession.map_document`
``GET /api/planners``     :func:`forestnav.serialize.registry_json`
``GET /api/margin``       :meth:`MapSession.margin_document` (``?clearance_m=&corner_cutting=``)
``GET /api/distance``     :meth:`MapSession.distance_document`
``POST /api/plan``        :meth:`MapSession.plan`
``POST /api/expanded``    :meth:`MapSession.expanded_document` (the search's expanded cells)
``GET /api/mission``      :meth:`MapSession.mission_options`
``POST /api/mission``     :meth:`MapSession.mission` (a file download)

Every error is JSON ``{"error": "<one line>"}`` (and ``"field"`` when the
message is about one parameter) with a 4xx status; an unexpected exception is a
500 with the same shape, and the server goes on. Plans run in the thread pool,
so slow queries do not block the others.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from forestnav.errors import ForestnavError, ResourceLimitError
from forestnav.serialize import registry_json
from forestnav.serve.session import MapSession, RequestError

__all__ = ["MAX_BODY_BYTES", "STATIC", "BackgroundServer", "create_app"]

STATIC = Path(__file__).parent / "static"
#: largest request body accepted
MAX_BODY_BYTES = 1 << 20


def _error(status: int, message: str, field: str | None = None) -> JSONResponse:
    doc: dict[str, Any] = {"error": " ".join(str(message).split()) or "error"}
    if field:
        doc["field"] = field
    return JSONResponse(doc, status_code=status)


async def _json_body(request: Request) -> Any:
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise RequestError(f"request body over {MAX_BODY_BYTES} bytes", status=413)
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise RequestError(f"request body over {MAX_BODY_BYTES} bytes", status=413)
        chunks.append(chunk)
    try:
        return json.loads(b"".join(chunks) or b"null")
    except (ValueError, RecursionError) as exc:
        raise RequestError(f"request body is not valid JSON: {exc}") from None


def create_app(session: MapSession) -> Starlette:
    """The ASGI app serving ``session``'s map."""
    planners = registry_json()

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    async def get_map(request: Request) -> Response:
        return JSONResponse(await run_in_threadpool(session.map_document))

    async def get_planners(request: Request) -> Response:
        return JSONResponse(planners)

    async def get_margin(request: Request) -> Response:
        query = dict(request.query_params)
        return JSONResponse(await run_in_threadpool(session.margin_document, query))

    async def get_distance(request: Request) -> Response:
        return JSONResponse(await run_in_threadpool(session.distance_document))

    async def post_plan(request: Request) -> Response:
        body = await _json_body(request)
        return JSONResponse(await run_in_threadpool(session.plan, body))

    async def post_expanded(request: Request) -> Response:
        body = await _json_body(request)
        return JSONResponse(await run_in_threadpool(session.expanded_document, body))

    async def get_mission(request: Request) -> Response:
        return JSONResponse(session.mission_options())

    async def post_mission(request: Request) -> Response:
        body = await _json_body(request)
        content, media, name = await run_in_threadpool(session.mission, body)
        return Response(
            content,
            media_type=media,
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    async def post_mission_preview(request: Request) -> Response:
        body = await _json_body(request)
        return JSONResponse(await run_in_threadpool(session.mission_preview, body))

    async def on_request_error(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, RequestError)
        return _error(exc.status, str(exc), exc.field)

    async def on_forestnav_error(request: Request, exc: Exception) -> Response:
        status = 413 if isinstance(exc, ResourceLimitError) else 400
        return _error(status, str(exc), getattr(exc, "field", None))

    async def on_http_error(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, HTTPException)
        return _error(exc.status_code, exc.detail)

    async def on_crash(request: Request, exc: Exception) -> Response:
        return _error(500, f"internal error ({type(exc).__name__}: {exc})")

    routes = [
        Route("/", index),
        Route("/api/map", get_map),
        Route("/api/planners", get_planners),
        Route("/api/margin", get_margin),
        Route("/api/distance", get_distance),
        Route("/api/plan", post_plan, methods=["POST"]),
        Route("/api/expanded", post_expanded, methods=["POST"]),
        Route("/api/mission", get_mission, methods=["GET"]),
        Route("/api/mission", post_mission, methods=["POST"]),
        Route("/api/mission/preview", post_mission_preview, methods=["POST"]),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    return Starlette(
        routes=routes,
        exception_handlers={
            RequestError: on_request_error,
            ForestnavError: on_forestnav_error,
            HTTPException: on_http_error,
            Exception: on_crash,
        },
    )


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (port 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def make_server(app: Starlette) -> Any:
    """A quiet uvicorn server for ``app`` (warnings and errors only, no access log)."""
    import uvicorn

    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off")
    return uvicorn.Server(config)


class BackgroundServer:
    """Run ``app`` with uvicorn in a thread on ``host`` and a free port; a context manager.

    The server is up when ``__enter__`` returns (bounded wait) and stopped on
    exit. ``url`` is its base URL. For tests and scripts.
    """

    def __init__(self, app: Starlette, host: str = "127.0.0.1", timeout_s: float = 20.0) -> None:
        self.sock = bind(host, 0)
        self.port = int(self.sock.getsockname()[1])
        self.url = f"http://{host}:{self.port}"
        self.server = make_server(app)
        self.timeout_s = timeout_s
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )

    def __enter__(self) -> BackgroundServer:
        self.thread.start()
        deadline = time.monotonic() + self.timeout_s
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the server on {self.url} did not start")
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        """Ask the server to exit and wait for it (bounded)."""
        self.server.should_exit = True
        if self.thread.is_alive():
            self.thread.join(self.timeout_s)
        self.sock.close()

    def __exit__(self, *exc: object) -> None:
        self.stop()
