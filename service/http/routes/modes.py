"""``POST /v1/modes``: a JSON scenario in, its natural modes out (as ``sidebands modes --json``)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request, Response

from diagnostics.errors import InputError
from service.http import jobs
from service.http.dependencies import PoolDep, client_address, require_api_key
from service.http.errors import SCENARIO_SUPPLY, RouteInputError
from service.http.routes.common import error_responses, read_scenario_body
from service.http.routes.simulations import SCENARIO_BODY
from service.usecases import ModesReport

router = APIRouter(tags=["modes"], dependencies=[Depends(require_api_key)])


@router.post(
    "/v1/modes", response_model=ModesReport, summary="Natural modes of a scenario",
    responses={200: {"description": "Ascending distinct natural frequencies with their type "
                                    "and multiplicity, rigid-body modes at 0 Hz."},
               **error_responses(400, 401, 408, 413, 422, 429, 500, 503, 504)},
    openapi_extra=SCENARIO_BODY)
async def create_modes(request: Request, pool: PoolDep) -> Response:
    """Natural frequencies and mode types of the scenario's linear time-invariant model: the
    object `sidebands modes --json` prints."""
    with pool.admission(client_address(request)):
        scenario = await read_scenario_body(request)
        try:
            body = await pool.run(jobs.modes_job, scenario)
        except InputError as exc:
            raise RouteInputError(exc, SCENARIO_SUPPLY) from None
    return Response(body, media_type="application/json")
