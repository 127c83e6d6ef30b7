"""The FastAPI application: routers by domain under ``/api/v1``, one error handler, size limit."""
from __future__ import annotations

import threading
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, RedirectResponse
from fastapi_offline import FastAPIOffline

from backend.db import make_engine, make_session_factory
from backend.errors import install_error_handler, validation_body
from backend.jobs.dispatch import Dispatcher
from backend.limits import BodySizeLimit
from backend.settings import Settings, get_settings
from backend.web.pages import install as install_pages

API_PREFIX = "/api/v1"
DOCS_URL = f"{API_PREFIX}/docs"


def _routers() -> list[APIRouter]:
    from backend.annotations.endpoints import router as annotations
    from backend.artifacts.endpoints import router as checkpoints
    from backend.auth.endpoints import router as auth
    from backend.campaigns.endpoints import router as campaigns
    from backend.compare.endpoints import router as compare
    from backend.events.endpoints import router as events
    from backend.experiments.endpoints import router as experiments
    from backend.jobs.endpoints import router as jobs
    from backend.lineage.endpoints import router as lineage
    from backend.meta.endpoints import router as meta
    from backend.results.endpoints import router as results
    from backend.runfolder.endpoints import router as runfolder
    from backend.trials.endpoints import router as trials

    return [meta, auth, experiments, jobs, checkpoints, trials, lineage, runfolder, annotations, results, compare, events,
            campaigns]


def _openapi(app: FastAPI) -> dict:
    """FastAPI's schema, plus what it cannot know: every operation's error answers are ``ErrorOut`` (also
    the 422, which FastAPI would document as its own shape), and /events is a text/event-stream."""
    if app.openapi_schema:
        return app.openapi_schema
    from fastapi.openapi.utils import get_openapi

    from backend.bodies import add_components
    from backend.errors import ERROR_STATUSES, ErrorOut

    schema = get_openapi(title=app.title, version=app.version, routes=app.routes, description=app.description)
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components["ErrorOut"] = ErrorOut.model_json_schema(ref_template="#/components/schemas/{model}")
    add_components(components)  # the bodies parsed off the event loop (backend.bodies)
    error = {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorOut"}}}}
    for path, ops in schema["paths"].items():
        for method, op in ops.items():
            if path == f"{API_PREFIX}/health":
                continue
            responses = op.setdefault("responses", {})
            for code, what in ERROR_STATUSES.items():
                if code == "413" and method not in ("post", "put", "patch"):
                    continue
                responses[code] = {"description": what, **error}
            if path.endswith("/checkpoints/{checkpoint_id}/file"):
                responses["410"] = {"description": "the file is missing from the artifact store", **error}
                responses["200"] = {"description": "the checkpoint file",
                                    "content": {"application/octet-stream": {"schema": {"type": "string",
                                                                                        "format": "binary"}}}}
            if path == f"{API_PREFIX}/events":
                responses["200"] = {"description": "server-sent events (event: job | trial | error)",
                                    "content": {"text/event-stream": {"schema": {"type": "string"}}}}
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)
    app.openapi_schema = schema
    return schema


def create_app(settings: Settings | None = None, dispatcher=None, run_reaper: bool | None = None) -> FastAPI:
    settings = settings or get_settings()
    engine = make_engine(settings.resolved_database_url, settings.sqlite_busy_timeout_ms)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        stop = threading.Event()
        thread = None
        if run_reaper if run_reaper is not None else True:
            from backend.worker.reaper import reaper_loop

            thread = threading.Thread(target=reaper_loop, args=(app.state.session_factory, settings,
                                                                app.state.dispatcher, stop),
                                      name="fardp-reaper", daemon=True)
            thread.start()
        yield
        stop.set()
        if thread:
            thread.join(timeout=5)
        engine.dispose()

    # Swagger UI and ReDoc from the fastapi-offline package's own copies (no CDN: the lab may be offline).
    # persistAuthorization keeps the token pasted into Authorize across reloads of the docs page.
    app = FastAPIOffline(title="fardp lab", version="1", lifespan=lifespan,
                         openapi_url=f"{API_PREFIX}/openapi.json", docs_url=DOCS_URL, redoc_url=f"{API_PREFIX}/redoc",
                         static_url=f"{API_PREFIX}/docs-assets",
                         swagger_ui_oauth2_redirect_url=f"{DOCS_URL}/oauth2-redirect",
                         swagger_ui_parameters={"persistAuthorization": True})
    app.state.settings = settings
    app.state.engine = engine
    app.state.session_factory = make_session_factory(engine)
    app.state.dispatcher = dispatcher or Dispatcher(settings)
    install_error_handler(app)

    @app.exception_handler(RequestValidationError)
    async def _validation(_request: Request, exc: RequestValidationError):
        return JSONResponse(validation_body(exc.errors()), status_code=422)  # fields named in words

    api = APIRouter(prefix=API_PREFIX)
    for r in _routers():
        api.include_router(r)

    @api.get("/health", tags=["meta"])
    def health():
        return {"status": "ok"}

    app.include_router(api)

    @app.get("/docs", include_in_schema=False)
    def docs_redirect():
        return RedirectResponse(DOCS_URL, status_code=307)

    install_pages(app)
    app.openapi = lambda: _openapi(app)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_request_bytes,
                       session_factory=app.state.session_factory, prefix=API_PREFIX, settings=settings)
    return app
