"""``POST /v1/simulations``: a JSON scenario in, the recording it simulates out (bounded)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from diagnostics.errors import InputError
from service.http import jobs
from service.http.dependencies import PoolDep, SettingsDep, client_address, require_api_key
from service.http.errors import SCENARIO_SUPPLY, RouteInputError
from service.http.routes.common import error_responses, read_scenario_body
from service.http.uploads import remove_spool, request_spool

router = APIRouter(tags=["simulations"], dependencies=[Depends(require_api_key)])

#: Media types of the two recording formats (MCAP: IANA ``application/vnd.mcap``).
MEDIA_TYPES = {"mcap": "application/vnd.mcap", "csv": "text/csv"}
SCENARIO_BODY = {"requestBody": {"required": True, "content": {"application/json": {
    "schema": {"$ref": "#/components/schemas/Scenario"}}},
    "description": "The scenario file's tables as JSON (contract: \"Scenario file\"); a TOML "
                   "text is accepted too."}}


@router.post(
    "/v1/simulations", summary="Simulate a recording", response_class=FileResponse,
    responses={200: {"description": "The recording, as `sidebands simulate` writes it (MCAP "
                                    "with the scenario and ground truth in its metadata).",
                     "content": {t: {"schema": {"type": "string", "format": "binary"}}
                                 for t in MEDIA_TYPES.values()}},
               **error_responses(400, 401, 408, 413, 422, 429, 500, 503, 504)},
    openapi_extra=SCENARIO_BODY)
async def create_simulation(
        request: Request, pool: PoolDep, settings: SettingsDep,
        format: Annotated[Literal["mcap", "csv"], Query(
            description="Recording format of the answer.")] = "mcap",
        duration_s: Annotated[float | None, Query(
            gt=0, description="Kept record length (s), overriding sensor.duration_s.")] = None,
        mesh_forces: Annotated[bool, Query(
            description="Also record the mesh forces (contract: --mesh-forces).")] = False,
) -> FileResponse:
    """Run the dynamic model of the scenario and return its fixed-sensor recording.

    Bounded: a kept record longer than SIDEBANDS_MAX_SIMULATION_S, more samples than
    SIDEBANDS_MAX_SIMULATION_SAMPLES (all channels) or more integrator steps than
    SIDEBANDS_MAX_SIMULATION_STEPS (start-up transient included) is refused 422 before any
    integration. Feasibility warnings come back in `X-Sidebands-Warning` headers.
    """
    with pool.admission(client_address(request)):
        scenario = await read_scenario_body(request)
        bounds = jobs.SimulationBounds(settings.max_simulation_s,
                                       settings.max_simulation_samples,
                                       settings.max_simulation_steps)
        directory = request_spool(request.app.state.spool_root)
        try:
            out = await pool.run(jobs.simulate_job, scenario, format, str(directory), bounds,
                                 duration_s=duration_s, mesh_forces=mesh_forces)
        except InputError as exc:
            remove_spool(directory)
            raise RouteInputError(exc, SCENARIO_SUPPLY) from None
        except BaseException:
            remove_spool(directory)
            raise
    headers = {"X-Sidebands-Samples": str(out.samples)}
    response = FileResponse(out.path, media_type=MEDIA_TYPES[format],
                            filename=f"simulation.{format}", headers=headers,
                            background=BackgroundTask(remove_spool, directory))
    for warning in out.warnings:
        response.headers.append("X-Sidebands-Warning", _header_text(warning))
    return response


def _header_text(text: str) -> str:
    """A header-safe one-line version of a message (latin-1, no control characters)."""
    cleaned = "".join(c if " " <= c <= "~" else "?" for c in text)
    return cleaned[:500]
