"""The application factory: settings in, a FastAPI application with its pool's life cycle out."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import shutil
import tempfile
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.staticfiles import StaticFiles

from service.http import jobs
from service.http.access_log import AccessLogMiddleware
from service.http.docs_pages import mount_offline_docs
from service.http.errors import install_error_handlers
from service.http.pool import WorkerPool
from service.http.routes import diagnoses, health, modes, page, simulations
from service.http.routes.health import package_version
from service.http.settings import ServiceSettings
from service.http.uploads import BodyLimitMiddleware

log = logging.getLogger("sidebands.service")

DESCRIPTION = """\
Order analysis and fault attribution of planetary-gearbox vibration recordings, simulation of
such recordings, and the natural modes of a gear set (the `sidebands` command line over HTTP).

Every error answer is `{"detail": "...", "request_id": "..."}`; `detail` names the form field,
key or value at fault and what would work. With `SIDEBANDS_API_KEYS` set, every route except
`/v1/health` and the page needs the header `X-API-Key`. Each answer carries `X-Request-ID`.
"""


def create_app(settings: ServiceSettings | None = None, *,
               on_ready: Callable[[], None] | None = None) -> FastAPI:
    """Build the service.

    Parameters
    ----------
    settings : ServiceSettings, optional
        Default: read from the ``SIDEBANDS_*`` environment variables.
    on_ready : callable, optional
        Called once, on the event loop, when every worker has warmed up.

    Returns
    -------
    FastAPI
        An ASGI application. Its lifespan makes the spool directory and starts the worker pool
        (the workers warm up in the background: ``/v1/health`` says ``starting`` meanwhile),
        and at shutdown stops the workers and removes the spool directory.
    """
    settings = settings if settings is not None else ServiceSettings.from_env()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        parent = settings.spool_dir
        if parent is not None:
            parent.mkdir(parents=True, exist_ok=True)
        spool_root = Path(tempfile.mkdtemp(prefix="sidebands-spool-", dir=parent))
        pool = WorkerPool(settings.workers, queue_limit=settings.queue_limit,
                          timeout_s=settings.request_timeout_s,
                          warmup=jobs.warm_up if settings.warmup else None,
                          nice=settings.worker_nice, client_limit=settings.client_limit,
                          reserved=settings.places_reserved,
                          memory_limit=settings.worker_memory_bytes,
                          recycle_bytes=settings.worker_recycle_bytes)
        app.state.pool = pool
        app.state.spool_root = spool_root
        await pool.start()
        announcer = asyncio.create_task(_announce(pool, on_ready))
        try:
            yield
        finally:
            announcer.cancel()
            await pool.close()
            shutil.rmtree(spool_root, ignore_errors=True)

    app = FastAPI(title="sidebands", version=package_version(), description=DESCRIPTION,
                  lifespan=lifespan, docs_url=None, redoc_url=None)
    mount_offline_docs(app)  # /docs and /redoc from the installation, not a CDN
    app.state.settings = settings
    for module in (health, diagnoses, simulations, modes, page):
        app.include_router(module.router)
    if page.STATIC_DIR.is_dir():  # the page's CSS and script, once the page exists
        app.mount("/static", StaticFiles(directory=page.STATIC_DIR), name="static")
    install_error_handlers(app)
    # Added last = outermost: the access log sees (and logs) the body limit's refusals too.
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_upload_bytes)
    app.add_middleware(AccessLogMiddleware)

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _openapi(app)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


async def _announce(pool: WorkerPool, on_ready: Callable[[], None] | None) -> None:
    started = time.monotonic()
    await pool.wait_ready()
    log.info("all %d workers ready %.1f s after start-up", pool.size, time.monotonic() - started)
    if on_ready is not None:
        on_ready()


def _openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's document plus the scenario schema the JSON-scenario routes read by hand."""
    from simulator.scenario import Scenario

    doc = get_openapi(title=app.title, version=app.version, description=app.description,
                      routes=app.routes)
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    scenario = Scenario.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, schema in scenario.pop("$defs", {}).items():
        if name in schemas and schemas[name] != schema:
            raise RuntimeError(f"OpenAPI component {name!r} defined twice, differently")
        schemas[name] = schema
    schemas["Scenario"] = scenario
    gearset = schemas.get("GearSet")
    if gearset is not None:
        # GearSet accepts n_planets (equally spaced) instead of planet_angles_deg, through a
        # before-validator pydantic cannot express in the schema.
        gearset["properties"]["n_planets"] = {
            "type": "integer", "minimum": 1, "title": "N Planets",
            "description": "Equally spaced planets, instead of planet_angles_deg."}
        gearset["required"] = [r for r in gearset.get("required", [])
                               if r != "planet_angles_deg"]
    return doc
