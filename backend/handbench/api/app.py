"""The application: routers, access token, CORS, storage; the bundled sample session imported on
first start."""

from __future__ import annotations

import gc
import hmac
import json
import logging
import threading
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse

from handbench import __version__
from handbench.api.errors import ErrorBody, install_error_handlers
from handbench.api.jobs import Jobs
from handbench.api.routes import exports, filters, imports, optimisations, runs, sessions, studies, tune, viewer
from handbench.api.security import Guard, allowed_hosts
from handbench.api.settings import Settings, check_exposure
from handbench.api.storage import Store
from handbench.api.viewers import Viewers
from handbench.resources import FRONTEND_DIST, SAMPLE_SESSION

__all__ = ["create_app", "write_openapi", "SAMPLE_SESSION"]

log = logging.getLogger("handbench.api")
SAMPLE_NAME = "sample session"  # the name the bundled sample is stored under on first start


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    check_exposure(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # serving: compile the live path's kernels beside the first requests (health says when)
        threading.Thread(target=warm_up, name="handbench-warm-up", daemon=True).start()
        stop = threading.Event()
        threading.Thread(target=sweep_staged, args=(stop,), name="handbench-staged-imports", daemon=True).start()
        yield
        stop.set()
        app.state.viewers.close_all()  # stop every viser server with the service

    app = FastAPI(title="handbench", version=__version__, lifespan=lifespan,
                  description="IMU sensing-glove hand pose reconstruction: sessions, processing runs, live tuning, "
                              "3D viewer.")
    app.state.settings = settings
    app.state.store = Store(settings.data_dir)
    app.state.jobs = Jobs(app.state.store, settings.scheduler, settings.max_evaluators)
    app.state.viewers = Viewers(app.state.jobs)
    app.state.import_progress = {}  # import id → {step, progress} while its session is written (routes/imports.py)
    install_error_handlers(app)
    for r in (sessions.router, runs.router, tune.router, studies.router, optimisations.router, viewer.router,
              filters.router, exports.router, imports.router):
        app.include_router(r)

    warm = threading.Event()  # the live path's kernels compiled (or loaded): the first move is as fast

    def warm_up() -> None:
        import time

        from handbench.warmup import compile_live_kernels

        try:
            # after the runs under way (the sample's on first start): compiling beside them would
            # slow them (numba's compiler holds the interpreter); a tune call meanwhile compiles its own
            t0 = time.monotonic()
            while app.state.jobs.running and time.monotonic() - t0 < 900:
                time.sleep(0.5)
            compile_live_kernels()
        except Exception:  # a kernel that fails here fails on first use too, with its own message
            log.exception("compiling the live path's kernels at start-up failed")
        finally:
            # start-up's objects (modules, the app, numba's dispatchers: ≈ 250,000) left out of the
            # collector's full passes, which stop every thread: over them a pass took 60–100 ms here,
            # every tune call in flight waiting (bench/api.py's p95)
            gc.collect()
            gc.freeze()
            warm.set()

    app.state.warm = warm

    def sweep_staged(stop: threading.Event) -> None:
        """Uploads waiting for their import bounded when the service starts and every 10 minutes
        (:func:`handbench.api.routes.imports.drop_staged`)."""
        from handbench.api.routes.imports import drop_staged

        while True:
            try:
                drop_staged(app.state.store, settings, busy=set(app.state.import_progress))
            except Exception:  # a sweep that fails is tried again at the next
                log.exception("removing old staged imports failed")
            if stop.wait(600.0):
                return

    @app.get("/api/health", tags=["meta"])
    def health() -> dict:
        """Alive (always 200); ``ready``: the live tuning kernels are compiled, so a gain change
        is answered at its usual speed."""
        return {"status": "ok", "version": __version__, "ready": warm.is_set()}

    if settings.access_token:  # an empty token is no token (and refused beyond loopback)
        token = settings.access_token.encode()

        def matches(given: str) -> bool:
            return bool(given) and hmac.compare_digest(given.encode(), token)

        @app.middleware("http")
        async def require_token(request: Request, call_next):
            # The API takes the header only (so another page cannot ride a cookie into it).  The
            # pages — the dashboard and the viewer (an iframe: no headers) — take ?token= once and
            # then an HttpOnly cookie, which the viewer's websocket carries too.
            path = request.url.path
            api = path.startswith("/api/")
            given = request.headers.get("authorization", "")
            ok = given.startswith("Bearer ") and matches(given[7:])
            via_query = not api and request.method == "GET" and matches(request.query_params.get("token", ""))
            ok = ok or via_query or (not api and matches(request.cookies.get("handbench_token", "")))
            if not ok and path != "/api/health" and request.method != "OPTIONS":
                return JSONResponse(status_code=401, content=ErrorBody(
                    code="unauthorized", message="missing or wrong access token (Authorization: Bearer …)").model_dump())
            response = await call_next(request)
            if via_query and response.status_code < 400:
                response.set_cookie("handbench_token", settings.access_token, httponly=True, samesite="strict",
                                    path="/")
            return response

    if settings.cors_origin:
        app.add_middleware(CORSMiddleware, allow_origins=[settings.cors_origin], allow_methods=["*"],
                           allow_headers=["*"])
    # outermost: Host allow-list, cross-site refusal, body limits, security headers
    app.add_middleware(Guard, hosts=allowed_hosts(settings.allowed_hosts, settings.host),
                       trusted_origins=(settings.cors_origin,) if settings.cors_origin else (),
                       max_upload_bytes=settings.max_upload_mb * 1024 * 1024, max_body_bytes=settings.max_body_kb * 1024,
                       upload_paths=("/api/sessions", "/api/imports"))
    dist = settings.frontend_dir or FRONTEND_DIST
    if (dist / "index.html").is_file():  # the dashboard, after every API route
        from handbench.api.static import DashboardFiles

        app.mount("/", DashboardFiles(directory=dist, html=True), name="dashboard")
    sample = settings.sample_dir or SAMPLE_SESSION
    if settings.import_sample and not app.state.store.sessions() and sample.is_dir():
        # first start: the sample session, processed in the background, so the dashboard works at once
        from handbench.api.models import RunRequest

        sid = sessions.import_session(app.state.store, sample)
        app.state.store.update_session(sid, name=SAMPLE_NAME)  # the first page's "open the sample session"
        app.state.jobs.start(sid, RunRequest().model_dump())
    return app


def write_openapi(path: str | Path) -> Path:
    """The schema the frontend's client is generated from (``shared/openapi.json``), and beside it
    ``algorithms.json`` (the filters' order, labels and colours, :func:`algorithms_document`) and
    ``metrics.json`` (Table II's rows, :func:`metrics_document`); ``hand_model.json`` beside it is
    copied into the package (:mod:`handbench.data`)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        schema = create_app(Settings(data_dir=Path(tmp), import_sample=False)).openapi()
    path = Path(path)
    path.write_text(json.dumps(schema, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    path.with_name("algorithms.json").write_text(json.dumps(algorithms_document(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    path.with_name("metrics.json").write_text(json.dumps(metrics_document(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    # the package's copy of the hand model (handbench.data), so that an installed wheel has it
    model = path.with_name("hand_model.json")
    if model.is_file():
        (Path(__file__).resolve().parents[1] / "data" / "hand_model.json").write_bytes(model.read_bytes())
    return path


def metrics_document() -> list[dict]:
    """Table II's metrics for the frontend's build (``shared/metrics.json``): ``/api/metrics``."""
    from handbench.api.routes.filters import metric_infos

    return [m.model_dump() for m in metric_infos()]


def algorithms_document() -> dict:
    """The filter registry's presentation, for the frontend's build (``shared/algorithms.json``)."""
    from handbench.filters.registry import colors, labels, registry

    return {"description": "Generated from handbench's filter registry (handbench.api.app.write_openapi): one colour "
                           "and label per algorithm; the dashboard adds what /api/filters reports at run time.",
            "order": list(registry()), "labels": labels(), "colors": colors(),
            "beyond_paper": [n for n, s in registry().items() if s.beyond_paper]}
