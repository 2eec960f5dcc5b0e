"""What the routers share: the declared error answers, and parsing JSON (or TOML) tables."""

from __future__ import annotations

from typing import Any

from fastapi import Request
from starlette.requests import ClientDisconnect

from diagnostics.bounded_parse import loads_json, loads_toml
from diagnostics.errors import InputError
from diagnostics.recordings.formats import format_signatures
from service.http.schemas import ErrorResponse
from service.http.uploads import MAX_TEXT_FIELD_BYTES, BodyPace, FormError, body_chunks

_WHY = {
    400: "Malformed request: not the body type the route takes, a broken multipart or JSON "
         "body, an unknown or repeated field, or a bad query parameter.",
    401: "Missing or wrong X-API-Key (only when SIDEBANDS_API_KEYS is set).",
    408: "The request body stalled for SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S, or arrived slower than "
         "SIDEBANDS_UPLOAD_MIN_RATE_KB_S after SIDEBANDS_UPLOAD_GRACE_S; its place is freed.",
    413: "Request body over SIDEBANDS_MAX_UPLOAD_MB (refused on its Content-Length before it is "
         "read, or as soon as a chunked body crosses the limit), or work that needs more memory "
         "than a worker may use (SIDEBANDS_WORKER_MEMORY_MB; the worker is replaced).",
    415: f"The uploaded file is in none of the formats read, told by their first bytes "
         f"({format_signatures()}).",
    422: "Unreadable or unusable content: the detail names the file, field, key or value and what "
         "would work (the command line's message).",
    429: "This client (its address) already has SIDEBANDS_MAX_REQUESTS_PER_CLIENT requests in the "
         "service, or holds some and only the places kept for other clients are left "
         "(SIDEBANDS_RESERVED_PLACES); Retry-After says when to retry.",
    500: "A bug; the detail carries the request id to report.",
    503: "Every worker busy and the queue full (Retry-After says when to retry), or the service "
         "still starting or shutting down.",
    504: "The work ran past SIDEBANDS_REQUEST_TIMEOUT_S and was stopped (its worker replaced).",
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries for the given error statuses, all with the error object."""
    out: dict[int | str, dict[str, Any]] = {}
    for code in codes:
        entry: dict[str, Any] = {"model": ErrorResponse, "description": _WHY[code]}
        if code in (429, 503):
            entry["headers"] = {"Retry-After": {"description": "Seconds to wait before retrying.",
                                                "schema": {"type": "integer"}}}
        out[code] = entry
    return out


def parse_tables(text: str, where: str) -> dict[str, Any]:
    """A JSON object of tables, or the same as TOML text (a scenario file pasted as it is).

    Raises
    ------
    InputError
        Neither parses, or the value is not an object of tables; ``where`` names the field.
    """
    stripped = text.strip()
    if stripped.startswith("{"):
        data = loads_json(stripped, where)  # depth and digits bounded before parsing
    else:
        try:
            data = loads_toml(text, where)
        except InputError as exc:
            if not exc.reason.startswith("not valid TOML"):
                raise  # too deep, too many digits: the bound's own message
            raise InputError("neither a JSON object nor TOML tables "
                             f"(TOML says: {exc.reason[len('not valid TOML: '):]}); send JSON "
                             'such as {"gearset": {...}, "operating": {...}}', where) from None
    if not isinstance(data, dict):
        raise InputError(f"a JSON object of tables is needed, not {type(data).__name__}", where)
    return data


async def read_scenario_body(request: Request) -> dict[str, Any]:
    """The JSON scenario of a request body (TOML accepted too), read with a size bound.

    Raises
    ------
    FormError
        400 for an empty or unparsable body or one that is not an object (a malformed
        request), 413 past the bound.
    """
    chunks = bytearray()
    try:
        async for chunk in body_chunks(request, BodyPace.of(request.app.state.settings)):
            chunks += chunk
            if len(chunks) > MAX_TEXT_FIELD_BYTES:
                raise FormError(413, f"a scenario is a few kB; this body is over "
                                     f"{MAX_TEXT_FIELD_BYTES} bytes")
    except ClientDisconnect:
        raise FormError(400, "the client went away before sending the whole body") from None
    if not chunks.strip():
        raise FormError(400, "the body is empty; send the scenario as JSON (Content-Type: "
                             "application/json): {\"gearset\": {...}, \"operating\": {...}, ...}")
    try:
        text = bytes(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise FormError(400, "the body is not UTF-8 text; send the scenario as JSON") from None
    try:
        return parse_tables(text, "body")
    except InputError as exc:  # a body that is not an object of tables: malformed
        raise FormError(400, str(exc)) from None
