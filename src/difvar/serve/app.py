"""The FastAPI app of ``difvar serve``: the API, the three pages, and the uvicorn runner.

Pages are plain HTML/JS/CSS files in ``static/`` (no build step): ``/teach``, ``/finetune``,
``/try``. Errors of the API come back as ``{"detail": "<one plain sentence>"}`` with a 4xx
status; request bodies over the upload limit are refused before they are read.
"""

from __future__ import annotations

import socket
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from difvar.serve.api import build_router
from difvar.serve.jobs import JobError
from difvar.serve.settings import ServeConfig
from difvar.serve.state import ServeState
from difvar.serve.uploads import UploadError

STATIC = Path(__file__).parent / "static"
PAGES = ("teach", "finetune", "try")
MULTIPART_SLACK = 64 * 1024  # headers and boundaries around the file parts of a request
PARTS_PER_REQUEST = 2  # a pair: one image and one recording
SERVABLE_METHODS = ("difvar-flat",)  # a policy on [I_t, M_t, v^I_t, v^S_g] with rep.pt


def create_app(state: ServeState) -> FastAPI:
    """The app over one :class:`ServeState` (its job supervisor runs while the app lives)."""

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> Any:
        state.jobs.start()
        try:
            yield
        finally:
            state.close()

    app = FastAPI(
        title="difvar serve",
        summary="Teach, fine-tune and try a voice-controlled robot (Dif-VAR); the robot's API.",
        version="1",
        lifespan=lifespan,
    )
    max_body = state.cfg.max_upload_bytes * PARTS_PER_REQUEST + MULTIPART_SLACK

    @app.middleware("http")
    async def limit_body(request: Request, call_next: Any) -> Any:
        size = request.headers.get("content-length")
        if size is not None and size.isdigit() and int(size) > max_body:
            mb = state.cfg.max_upload_bytes / 1e6
            return JSONResponse(
                {"detail": f"the upload is too large; each file must be under {mb:.0f} MB"},
                status_code=413,
            )
        return await call_next(request)

    @app.exception_handler(UploadError)
    async def upload_error(_: Request, exc: UploadError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=exc.status)

    @app.exception_handler(JobError)
    async def job_error(_: Request, exc: JobError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    async def bad_request(_: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("body", "query"))
        msg = f"{where}: {first.get('msg', 'invalid request')}" if where else first.get("msg", "")
        return JSONResponse({"detail": msg or "invalid request"}, status_code=422)

    app.include_router(build_router(state))
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/", include_in_schema=False)
    def root() -> RedirectResponse:
        return RedirectResponse("/teach")

    for page in PAGES:

        def serve_page(page: str = page) -> FileResponse:
            return FileResponse(STATIC / f"{page}.html", headers={"Cache-Control": "no-store"})

        app.add_api_route(f"/{page}", serve_page, include_in_schema=False, methods=["GET"])
    return app


def port_free(host: str, port: int) -> bool:
    """True when ``host:port`` can be bound now."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class ServeSetupError(ValueError):
    """``difvar serve`` cannot start: one line saying what and what to do."""


def check_setup(run: Path, host: str, port: int) -> None:
    """Refuse a run folder the server cannot use, or a port that is taken."""
    from difvar.methods.base import run_config

    for f in ("config.yaml", "rep.pt", "policy.zip"):
        if not (run / f).is_file():
            raise ServeSetupError(
                f"--run {run}: no {f}; give a run folder from `difvar train-rl` "
                "(e.g. checkpoints/row-wordset)"
            )
    try:
        method = run_config(run).method
    except Exception as exc:
        raise ServeSetupError(f"--run {run}: config.yaml cannot be read ({exc})") from exc
    if method not in SERVABLE_METHODS:
        raise ServeSetupError(
            f"--run {run}: a {method} run; difvar serve drives {', '.join(SERVABLE_METHODS)} runs"
        )
    if not 0 < port < 65536:
        raise ServeSetupError(f"--port {port}: give a port between 1 and 65535")
    if not port_free(host, port):
        raise ServeSetupError(
            f"--host {host} --port {port}: cannot listen there (in use, or not an address of "
            "this computer); pick another --port"
        )


def serve(
    run: Path,
    host: str,
    port: int,
    pairs: Path,
    state_dir: Path,
    cfg: ServeConfig | None = None,
) -> None:
    """Run the server until interrupted (the CLI's ``difvar serve``)."""
    import uvicorn

    from difvar.audio import ensure_corpus
    from difvar.methods.base import run_config

    check_setup(run, host, port)
    sounds = run_config(run).sounds
    print(f"sound set {sounds!r}: checking (built on first use, about 15 s)")
    ensure_corpus(sounds)
    state = ServeState(run, pairs, state_dir, cfg or ServeConfig())
    for name in state.recovered:
        print(f"removed an unfinished upload: {state.store.root / name}")
    app = create_app(state)
    where = (
        "only this computer can open it (use --host 0.0.0.0 to let others on your network in)"
        if host in ("127.0.0.1", "localhost", "::1")
        else f"listening on {host}: other computers can reach it"
    )
    print(f"difvar serve: robot {state.run} ({state.rl.env}, {state.rl.method})")
    print(f"pairs folder: {state.store.root} ({len(state.store.list())} pairs)")
    print(f"open http://{host}:{port}/teach  ({where})")
    print(f"API documentation: http://{host}:{port}/docs")
    uvicorn.run(app, host=host, port=port, log_level="warning", access_log=False)
