"""``POST /v1/diagnoses``: a recording (and optionally a baseline) in, the attribution out."""

from __future__ import annotations

import asyncio
import math
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Query, Request, Response

from diagnostics.errors import InputError
from diagnostics.recordings import sniff_format
from diagnostics.recordings.formats import format_signatures, format_titles
from diagnostics.recordings.text_format import looks_like_numbers
from service.http import jobs
from service.http.dependencies import PoolDep, client_address, require_api_key
from service.http.errors import DIAGNOSIS_SUPPLY, RouteInputError
from service.http.routes.common import error_responses, parse_tables
from service.http.schemas import DiagnosisResult, diagnosis_form_schema
from service.http.uploads import (
    BodyPace,
    Form,
    FormError,
    UploadedFile,
    read_form,
    remove_spool,
    request_spool,
)

router = APIRouter(tags=["diagnoses"], dependencies=[Depends(require_api_key)])

FILE_FIELDS = ("file", "baseline")
#: Read options of the formats that do not store everything (as the CLI's flags).
OPTION_FIELDS = ("sample_rate_hz", "channel", "tachometer_channel", "units")
TEXT_FIELDS = ("gearset", "topic", "axis", *OPTION_FIELDS)


@router.post(
    "/v1/diagnoses", response_model=DiagnosisResult, summary="Diagnose a recording",
    responses={200: {"description": "The contract's diagnosis report (with `spectrum` only "
                                    "when include=spectrum)."},
               **error_responses(400, 401, 408, 413, 415, 422, 429, 500, 503, 504)},
    openapi_extra={"requestBody": {"required": True, "content": {"multipart/form-data": {
        "schema": diagnosis_form_schema(),
        "encoding": {"file": {"contentType": "application/octet-stream"},
                     "baseline": {"contentType": "application/octet-stream"}}}}}})
async def create_diagnosis(
        request: Request, pool: PoolDep,
        include: Annotated[Literal["spectrum"] | None, Query(
            description="`spectrum`: add the order spectrum near the mesh order and every "
                        "family's candidate lines (for drawing); machine clients leave it out "
                        "and get the contract's report only.")] = None) -> Response:
    """Order analysis and fault attribution of an uploaded recording, as `sidebands diagnose
    --json` does it: the same report, the same messages for bad input (in HTTP terms).

    The form is streamed to a spool file as it arrives; the format is read from the bytes
    (MCAP magic, CSV header); reading and analysis run in a worker process.
    """
    # A place is taken before the body is read: a full service sheds load without reading it.
    with pool.admission(client_address(request)):
        directory = request_spool(request.app.state.spool_root)
        try:
            form = await read_form(request, directory, file_fields=FILE_FIELDS,
                                   text_fields=TEXT_FIELDS,
                                   pace=BodyPace.of(request.app.state.settings))
            arguments = _job_arguments(form, include_spectrum=include == "spectrum")
            try:
                body = await pool.run(jobs.diagnose_job, **arguments)
            except InputError as exc:
                raise RouteInputError(exc, DIAGNOSIS_SUPPLY) from None
        finally:
            # In a thread, not awaited: removing the spool must not hold up the event loop
            # (a busy disk), nor be skipped when the request is cancelled.
            asyncio.get_running_loop().run_in_executor(None, remove_spool, directory)
    return Response(body, media_type="application/json")


def _job_arguments(form: Form, *, include_spectrum: bool) -> dict[str, Any]:
    """The arguments of :func:`service.http.jobs.diagnose_job` from a parsed form.

    Raises
    ------
    FormError
        No ``file`` (422), an empty upload (422), one in none of the formats read (415), a bad ``axis``.
    RouteInputError
        A ``gearset`` field that is neither JSON nor TOML tables.
    """
    record = form.files.get("file")
    if record is None:
        raise FormError(422, "the form field `file` is missing: send the recording as the "
                             "multipart file field `file` (curl -F file=@RECORD.mcap)")
    baseline = form.files.get("baseline")
    text = form.fields.get("gearset", "")
    try:
        tables = parse_tables(text, "gearset") if text.strip() else None
    except InputError as exc:
        raise RouteInputError(exc, DIAGNOSIS_SUPPLY) from None
    axis = form.fields.get("axis") or None
    if axis is not None and axis not in ("x", "y", "z"):
        raise FormError(422, f"the form field `axis` is {axis[:20]!r}; give x, y or z")
    return {"record_path": _checked(record), "gear_tables": tables, **_read_options(form),
            "baseline_path": _checked(baseline) if baseline is not None else None,
            "record_name": record.label,
            "baseline_name": baseline.label if baseline is not None else "baseline",
            "source": record.filename or "file", "topic": form.fields.get("topic") or None,
            "axis": axis, "include_spectrum": include_spectrum}


def _read_options(form: Form) -> dict[str, Any]:
    """The read options given as form fields: a channel by name, or by index when it is a whole
    number (as the CLI's ``--channel``); the sample rate a positive number.

    Raises
    ------
    FormError
        422: a sample rate that is not a positive finite number.
    """
    options: dict[str, Any] = {}
    for name in ("channel", "tachometer_channel"):
        value = form.fields.get(name, "").strip()
        if value:
            options[name] = int(value) if value.isdigit() else value
    units = form.fields.get("units", "").strip()
    if units:
        options["units"] = units
    rate = form.fields.get("sample_rate_hz", "").strip()
    if rate:
        try:
            hz = float(rate)
        except ValueError:
            hz = math.nan
        if not (math.isfinite(hz) and hz > 0):
            raise FormError(422, f"the form field `sample_rate_hz` is {rate[:40]!r}; give the "
                                 "sample rate in Hz as a positive number, e.g. 12000")
        options["sample_rate_hz"] = hz
    return options


def _checked(upload: UploadedFile) -> str:
    """The spool path of an upload that has content in a format read (told by its bytes)."""
    if upload.size == 0:
        raise FormError(422, f"{upload.label} is empty (0 bytes): send a recording in one of "
                             f"the formats read ({format_titles()})")
    if sniff_format(upload.head) is None and not looks_like_numbers(upload.head):
        raise FormError(415, f"{upload.label} is in none of the formats read, told by their "
                             f"first bytes ({format_signatures()}); send a recording as "
                             "`sidebands simulate` writes it, an MCAP file with ROS 2 Imu "
                             "messages, or a file in one of those formats")
    return str(upload.path)
