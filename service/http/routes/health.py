"""``GET /v1/health``: ``starting`` (503) while the workers warm up, then ``ok`` (200)."""

from __future__ import annotations

import functools
from importlib import metadata

from fastapi import APIRouter, Response

from service.http.dependencies import PoolDep
from service.http.schemas import Health

router = APIRouter(tags=["health"])


@functools.cache
def package_version() -> str:
    """The installed sidebands version (``0+unknown`` when run from a bare source tree).

    Looked up once: :func:`importlib.metadata.version` scans every ``sys.path`` entry on each
    call (milliseconds, more under load), and health is polled."""
    try:
        return metadata.version("sidebands")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@router.get(
    "/v1/health", response_model=Health, summary="Readiness of the service",
    responses={200: {"description": "`ok`: every worker has its numba kernels loaded."},
               503: {"model": Health, "description": "`starting`: workers still warming up "
                                                     "(compiling or loading numba kernels)."}})
async def health(pool: PoolDep, response: Response) -> Health:
    """Answered on the event loop without touching a worker, so it stays fast under load; no
    API key needed."""
    stats = pool.stats()
    ready = pool.ready
    if not ready:
        response.status_code = 503
        response.headers["Retry-After"] = "2"
    return Health(status="ok" if ready else "starting", version=package_version(),
                  workers=stats.size, workers_ready=stats.ready,
                  workers_busy=stats.ready - stats.idle, queued=stats.waiting,
                  requests=stats.admitted,
                  detail=None if ready or pool.warmup_error is None
                  else f"warm-up failed: {pool.warmup_error}")
