"""Property-based fuzzing of every route from the service's own OpenAPI document (schemathesis).

Requests are generated from ``/openapi.json`` (valid ones and ones that break the schema) and
sent to the real server; every answer must be documented for its route, match its schema and
content type, and never be a 5xx. A request can follow the schema and still carry content the
schema cannot describe (random bytes as a recording, tooth counts off the assembly grid), so
valid requests may also be answered 415/422; requests that break the schema must be refused
with a 4xx. Bounded: 15 generated examples per route and phase, no shrinking, the stateful
phase off, and at most two minutes per route.
"""

from __future__ import annotations

import json
import os

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis.config import SchemathesisConfig

from service.http import create_app
from service.http.settings import ServiceSettings
from tests.service.http.conftest import API_KEYS, Server, scenario_data

#: Examples per route and phase (``SIDEBANDS_FUZZ_EXAMPLES`` for a longer run).
MAX_EXAMPLES = int(os.environ.get("SIDEBANDS_FUZZ_EXAMPLES", "15"))
#: Each route's whole fuzzing run must end within this (pytest-timeout): two minutes, or 2 s a
#: case for a longer run.
FUZZ_TIMEOUT_S = max(120, 2 * MAX_EXAMPLES)

CONFIG = {
    "generation": {"mode": "all", "max-examples": MAX_EXAMPLES,
                   "no-shrink": True, "deterministic": True},
    "phases": {"stateful": {"enabled": False}},
    "checks": {
        "positive_data_acceptance": {"expected-statuses": ["2xx", "404", "415", "422"]},
        "negative_data_rejection": {"expected-statuses": ["400", "401", "404", "413", "415",
                                                          "422"]},
    },
}


# The document the server publishes, built in-process (it depends on the code, not on the
# settings): schemathesis' lazy loader does not work with this pytest, so the schema is loaded
# at import and the requests aimed at the running server.
DOCUMENT = create_app(ServiceSettings(warmup=False)).openapi()
schema = schemathesis.openapi.from_dict(DOCUMENT, config=SchemathesisConfig.from_dict(CONFIG))


def test_the_fuzzed_document_is_the_one_served(server: Server) -> None:
    assert httpx.get(f"{server.url}/openapi.json").json() == DOCUMENT


@schema.parametrize()
@pytest.mark.timeout(FUZZ_TIMEOUT_S)
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_every_route_answers_as_documented(case: schemathesis.Case, server: Server) -> None:
    """No 5xx; status, content type, headers and body as the OpenAPI document says."""
    case.call_and_validate(base_url=server.url, headers={"X-API-Key": API_KEYS[0]}, timeout=60)


# -- deeper bodies ------------------------------------------------------------------------------
# schemathesis draws bodies from the document's schemas, which are shallow: a scenario nests 3
# deep. These cases nest JSON (and TOML) anywhere from 1 to 120 000 levels, around the depth
# bound of 64, put numbers of up to 10 000 digits where tooth counts go, and hang random JSON
# values under every key of a valid scenario; sent as the /v1/modes and /v1/simulations bodies
# and as the gearset field of /v1/diagnoses, each must get a documented answer below 500.

DEEP_EXAMPLES = int(os.environ.get("SIDEBANDS_FUZZ_DEEP_EXAMPLES", "300"))
_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                  max_size=3),
    max_leaves=30)
_CSV = ("time_s,acceleration_m_s2\n" + "".join(f"{i / 1000:.3f},0.5\n" for i in range(200))
        ).encode()


@st.composite
def deep_texts(draw: st.DrawFn) -> str:
    """JSON or TOML text that nests, numbers or mixes past (or just within) the bounds."""
    scenario = scenario_data("paper", [], duration_s=0.05)
    kind = draw(st.sampled_from(["arrays", "objects", "digits", "toml", "toml-digits",
                                 "grafted"]))
    depth = draw(st.one_of(st.integers(1, 80), st.integers(80, 120_000)))
    if kind == "arrays":
        return '{"gearset": ' + "[" * depth + "]" * depth + "}"
    if kind == "objects":
        return '{"gearset": ' + '{"a": ' * depth + "1" + "}" * depth + "}"
    if kind == "digits":
        digits = draw(st.integers(1, 10_000))
        return json.dumps({**scenario, "gearset": {**scenario["gearset"], "sun_teeth": 0}}
                          ).replace('"sun_teeth": 0', '"sun_teeth": ' + "7" * digits)
    if kind == "toml":
        return "[gearset]\nsun_teeth = " + "[" * depth + "]" * depth + "\n"
    if kind == "toml-digits":
        return "[gearset]\nsun_teeth = " + "7" * draw(st.integers(1, 10_000)) + "\n"
    table = draw(st.sampled_from(sorted(scenario)))
    if isinstance(scenario[table], dict) and scenario[table]:
        key = draw(st.sampled_from(sorted(scenario[table])))
        scenario[table][key] = draw(_VALUES)
    else:
        scenario[table] = draw(_VALUES)
    return json.dumps(scenario)


@pytest.mark.slow
@pytest.mark.timeout(900)
@settings(max_examples=DEEP_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(text=deep_texts(), route=st.sampled_from(["/v1/modes", "/v1/simulations", "gearset"]))
def test_deep_and_long_bodies_get_a_documented_4xx_never_a_5xx(server: Server, text: str,
                                                               route: str) -> None:
    headers = {"X-API-Key": API_KEYS[0]}
    if route == "gearset":
        r = httpx.post(f"{server.url}/v1/diagnoses", files={"file": ("r.csv", _CSV)},
                       data={"gearset": text}, headers=headers, timeout=120)
    else:
        r = httpx.post(f"{server.url}{route}", content=text.encode(), timeout=120,
                       headers={**headers, "content-type": "application/json"})
    assert r.status_code < 500, (r.status_code, r.text[:300])
    if r.status_code >= 400:
        assert r.json()["detail"], r.text
