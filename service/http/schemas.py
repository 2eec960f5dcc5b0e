"""The pydantic models of the HTTP API: what ``/openapi.json`` publishes for every route.

The diagnosis report is the library's own :class:`~diagnostics.report.DiagnosisReport` (the
contract's report, the same object ``sidebands diagnose --json`` prints); the scenario body of
``/v1/simulations`` and ``/v1/modes`` is :class:`simulator.scenario.Scenario` (the contract's
scenario file as JSON). This module adds the service's own objects: health, the error object
every 4xx/5xx carries, the optional order spectrum, and the multipart form of a diagnosis.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from diagnostics.recordings.formats import format_titles
from diagnostics.report import DiagnosisReport


class ErrorResponse(BaseModel):
    """Every error answer (400, 401, 408, 413, 415, 422, 429, 500, 503, 504)."""

    detail: str = Field(description="One line: what is wrong (naming the form field, key or "
                                    "value at fault) and what to send instead.")
    request_id: str | None = Field(default=None, description="The id of this request, as in "
                                                             "the X-Request-ID header and the "
                                                             "access log.")


class Health(BaseModel):
    """``GET /v1/health``: ``starting`` (503) until every worker has warmed up, then ``ok`` (200)."""

    status: Literal["starting", "ok"]
    version: str = Field(description="Version of the sidebands package.")
    workers: int = Field(description="Worker processes configured (SIDEBANDS_WORKERS).")
    workers_ready: int = Field(description="Workers warmed up and serving.")
    workers_busy: int = Field(default=0, description="Workers running a request now.")
    queued: int = Field(default=0, description="Requests waiting for a worker.")
    requests: int = Field(default=0, description="Requests in the service (uploading, waiting "
                                                 "or running): at most SIDEBANDS_WORKERS + "
                                                 "SIDEBANDS_QUEUE_LIMIT.")
    detail: str | None = Field(default=None, description="Why the service is not ready yet, "
                                                         "when it is stuck (a failed warm-up).")


class SpectrumLine(BaseModel):
    """One candidate sideband line of a member's family and what the fit found there."""

    order: float = Field(description="Order of the reference shaft.")
    label: str = Field(description="The line's name, e.g. 'H_m - H_p/c - 2'.")
    harmonic: int = Field(description="Mesh harmonic l.")
    n: int = Field(description="Sideband order n (1: first-order, the detecting lines).")
    amplitude: float | None = Field(description="Fitted peak amplitude, m/s^2.")
    snr_db: float | None = Field(description="Against the local noise floor, dB.")
    shared: bool = Field(description="Another member has a line within half a bin.")


class FamilyLines(BaseModel):
    """A member's sideband family within the spectrum's band."""

    member: Literal["sun", "ring", "planet"]
    order: float = Field(description="The member's characteristic order H_x/c.")
    judgeable: bool = Field(description="Its family moves lines off the healthy grid.")
    detected: bool
    lines: list[SpectrumLine]


class SpectrumView(BaseModel):
    """The order spectrum within 25 orders of the mesh order, for drawing (``include=spectrum``)."""

    reference_shaft: str
    window: str
    amplitude_kind: Literal["peak", "rms"]
    mesh_order: float
    orders: list[float] = Field(description="Bin orders, ascending.")
    amplitudes: list[float] = Field(description="Amplitude of each bin, m/s^2.")
    families: list[FamilyLines]


class DiagnosisResult(DiagnosisReport):
    """The contract's diagnosis report; with ``include=spectrum`` also ``spectrum``."""

    spectrum: SpectrumView | None = Field(default=None, description="Only with "
                                                                    "include=spectrum.")


def diagnosis_form_schema() -> dict[str, Any]:
    """The OpenAPI schema of the ``POST /v1/diagnoses`` multipart form.

    Written by hand because the route streams the form itself (:func:`service.http.uploads.read_form`)
    instead of letting FastAPI parse it into memory.
    """
    return {
        "type": "object",
        "required": ["file"],
        "additionalProperties": False,
        "properties": {
            "file": {"type": "string", "format": "binary",
                     "description": f"The recording: {format_titles()} (the format is "
                                    "read from the bytes, not the name or content type)."},
            "gearset": {"type": "string",
                        "description": "JSON object with the [gearset] and [operating] tables "
                                       "and, for facts the record lacks, [sensor] (e.g. "
                                       "planet1_offset_deg); a scenario works. A TOML text is "
                                       "accepted too. Optional when the MCAP carries its "
                                       "scenario."},
            "baseline": {"type": "string", "format": "binary",
                         "description": "A healthy record of the same gearbox (any format "
                                        "`file` takes): needed to judge the held member."},
            "topic": {"type": "string", "description": "MCAP channel to read (default /accel, "
                                                       "else the first ROS 2 Imu channel)."},
            "axis": {"type": "string", "enum": ["x", "y", "z"],
                     "description": "ROS 2 Imu linear_acceleration axis (default z)."},
            "sample_rate_hz": {"type": "string", "pattern": r"^\s*[0-9.eE+-]+\s*$",
                               "description": "Sample rate (Hz) of a MAT, WAV, TDMS or text "
                                              "file that does not store it (as `--sample-rate`)."},
            "channel": {"type": "string",
                        "description": "The acceleration channel of a MAT, TDMS or text file "
                                       "with several: a variable, group/channel or column, by "
                                       "name or 0-based index (as `--channel`)."},
            "tachometer_channel": {"type": "string",
                                   "description": "The tachometer channel likewise (as "
                                                  "`--tachometer-channel`)."},
            "units": {"type": "string",
                      "description": "Units of the acceleration channel when the file does not "
                                     "say: m/s^2, g, mm/s^2 ... (as `--units`)."},
        },
    }
