"""Dependencies of the routes: the settings, the worker pool, and the API key."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import APIKeyHeader

from service.http.pool import WorkerPool
from service.http.settings import ServiceSettings

#: The header that carries the key (``SIDEBANDS_API_KEYS``); documented as a security scheme.
api_key_header = APIKeyHeader(name="X-API-Key", auto_error=False,
                              description="One of the keys in SIDEBANDS_API_KEYS; not needed "
                                          "when the service runs without keys.")


# The dependencies are ``async def`` although they never await: FastAPI runs a plain ``def``
# dependency in its thread pool, and that hop (a thread handoff and the GIL, shared with the
# upload and pool threads) cost health probes tens of milliseconds under load.
async def get_settings(request: Request) -> ServiceSettings:
    """The settings the application was created with."""
    return request.app.state.settings


async def get_pool(request: Request) -> WorkerPool:
    """The worker pool started with the application."""
    return request.app.state.pool


def client_address(request: Request) -> str | None:
    """Who sends the request, for the per-client limit: the peer's address.

    The TCP peer, never a header a client writes (``X-Forwarded-For``): behind a reverse proxy
    every request comes from the proxy, so there the proxy is the place to limit clients.
    """
    return request.client.host if request.client is not None else None


def key_matches(given: str, keys: tuple[str, ...]) -> bool:
    """Whether ``given`` is one of ``keys``, in time independent of where they differ.

    Every key is compared (no early exit on a match) with :func:`hmac.compare_digest`, so the
    answer time says neither which key matched nor how much of one did.
    """
    given_b = given.encode("utf-8", "surrogateescape")
    match = False
    for key in keys:
        match |= hmac.compare_digest(given_b, key.encode("utf-8", "surrogateescape"))
    return match


async def require_api_key(settings: Annotated[ServiceSettings, Depends(get_settings)],
                    key: Annotated[str | None, Depends(api_key_header)]) -> None:
    """401 unless the request carries a configured key (no check when none is configured)."""
    if not settings.api_keys:
        return
    if key is None:
        raise HTTPException(401, "this service needs an API key: send the header "
                                 "X-API-Key: <key> (keys are set by SIDEBANDS_API_KEYS)",
                            headers={"WWW-Authenticate": "X-API-Key"})
    if not key_matches(key, settings.api_keys):
        raise HTTPException(401, "the X-API-Key header holds no key this service accepts; "
                                 "send one of the keys in SIDEBANDS_API_KEYS",
                            headers={"WWW-Authenticate": "X-API-Key"})


SettingsDep = Annotated[ServiceSettings, Depends(get_settings)]
PoolDep = Annotated[WorkerPool, Depends(get_pool)]
