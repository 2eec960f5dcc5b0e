"""The routes end to end against a real uvicorn process: right answers, same as the CLI.

Each fault is simulated in the test process (ground truth known), uploaded over loopback and
must come back attributed to the member simulated; CSV uploads carry no scenario, so they send
the gear set in the form field, as the CLI's ``--gearset`` does.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tomllib

import httpx
import pytest

from service.http.pool import THREAD_VARIABLES
from tests.service.http.conftest import REPO, Recorded, Server, scenario_data

PAPER_EXAMPLE = REPO / "examples" / "paper" / "fig04-05-planet-am.toml"


def diagnose(client: httpx.Client, record: Recorded, fmt: str, *, baseline: Recorded | None = None,
             **params: str) -> httpx.Response:
    path = getattr(record, fmt)
    files = {"file": (path.name, path.read_bytes(), "application/octet-stream")}
    data = {}
    if fmt == "csv":
        data["gearset"] = json.dumps(record.gearset)
    if baseline is not None:
        base = getattr(baseline, fmt)
        files["baseline"] = (base.name, base.read_bytes(), "application/octet-stream")
    return client.post("/v1/diagnoses", files=files, data=data, params=params)


@pytest.mark.parametrize("fmt", ["mcap", "csv"])
@pytest.mark.parametrize(("case", "member", "planet"), [
    ("sun", "sun", None), ("planet2", "planet", 2), ("ring-sun-fixed", "ring", None)])
def test_each_members_fault_is_attributed_to_it(client: httpx.Client,
                                                recordings: dict[str, Recorded], fmt: str,
                                                case: str, member: str,
                                                planet: int | None) -> None:
    """A 20 um run-out's family H_m +/- H_x/c + k stands ~30 dB over the noise: the upload is
    attributed to the member simulated (and planet 2 named by its planet-pass window)."""
    r = diagnose(client, recordings[case], fmt)
    assert r.status_code == 200, r.text
    report = r.json()
    assert [a["source"] for a in report["attributions"]] == [member]
    top = report["attributions"][0]
    assert top["confidence"] > 0.9 and top["evidence"]
    if planet is not None:
        assert top["planet"] == planet
    assert report["record"]["format"] == fmt
    assert "spectrum" not in report


@pytest.mark.parametrize("fmt", ["mcap", "csv"])
def test_held_ring_fault_is_found_against_the_baseline(client: httpx.Client,
                                                       recordings: dict[str, Recorded],
                                                       fmt: str) -> None:
    """The held ring's run-out moves no line (H_r/c = 1); against a healthy baseline of the same
    gearbox its grid lines changed, so it is attributed by the baseline change."""
    r = diagnose(client, recordings["ring"], fmt, baseline=recordings["healthy"])
    assert r.status_code == 200, r.text
    top = r.json()["attributions"][0]
    assert top["source"] == "ring" and top["method"] == "baseline-change"


def test_report_is_the_cli_report(client: httpx.Client, recordings: dict[str, Recorded]) -> None:
    """Over HTTP the report is `sidebands diagnose --json`'s, field for field (the source is
    the uploaded file's name instead of a path)."""
    record = recordings["planet2"]
    r = diagnose(client, record, "mcap")
    cli = subprocess.run([sys.executable, "-m", "service.cli", "diagnose", str(record.mcap),
                          "--json"], capture_output=True, text=True, check=True, cwd=REPO,
                         env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin",
                              # as in the service's workers: BLAS on one thread sums in one
                              # order, so the floats agree to the last bit
                              **dict.fromkeys(THREAD_VARIABLES, "1")})
    expected = json.loads(cli.stdout)
    expected["record"]["source"] = record.mcap.name
    assert r.json() == expected


def test_spectrum_comes_only_when_asked(client: httpx.Client,
                                        recordings: dict[str, Recorded]) -> None:
    """include=spectrum adds the order spectrum about H_m = 140 (within 25 orders) and each
    family's candidate lines; planet 2's attributed lines are among the planet family's."""
    r = diagnose(client, recordings["planet2"], "mcap", include="spectrum")
    assert r.status_code == 200, r.text
    report = r.json()
    spectrum = report["spectrum"]
    assert spectrum["mesh_order"] == 140.0
    orders = spectrum["orders"]
    assert len(orders) == len(spectrum["amplitudes"]) > 100
    assert 115 < orders[0] < orders[-1] < 165
    families = {f["member"]: f for f in spectrum["families"]}
    assert set(families) == {"sun", "ring", "planet"}
    planet_lines = {round(line["order"], 4) for line in families["planet"]["lines"]}
    evidence = report["attributions"][0]["evidence"]
    assert all(round(e["order"], 4) in planet_lines for e in evidence
               if abs(e["order"] - 140) < 25)


@pytest.mark.parametrize("fmt", ["mcap", "csv"])
def test_simulated_recording_diagnoses_as_the_fault_simulated(client: httpx.Client,
                                                              fmt: str) -> None:
    """POST /v1/simulations of a sun run-out, its output uploaded to POST /v1/diagnoses: the
    sun is found (MCAP carries its scenario; CSV gets the gear set in the form)."""
    scenario = scenario_data("paper", [{"member": "sun", "runout_um": 20.0, "modulation": "am"}],
                             seed=7)
    sim = client.post("/v1/simulations", params={"format": fmt}, json=scenario)
    assert sim.status_code == 200, sim.text
    assert sim.headers["content-type"].startswith(
        {"mcap": "application/vnd.mcap", "csv": "text/csv"}[fmt])
    assert int(sim.headers["x-sidebands-samples"]) == 36_000
    data = {"gearset": json.dumps({k: scenario[k] for k in ("gearset", "operating")})} \
        if fmt == "csv" else {}
    r = client.post("/v1/diagnoses", files={"file": (f"sim.{fmt}", sim.content)}, data=data)
    assert r.status_code == 200, r.text
    assert [a["source"] for a in r.json()["attributions"]] == ["sun"]


def test_simulation_past_the_bounds_is_refused(client: httpx.Client) -> None:
    """The service simulates at most 10 s here (SIDEBANDS_MAX_SIMULATION_S): 11 s is refused
    422 before any integration, naming the key, the limit and what to ask for."""
    scenario = scenario_data("paper", [], duration_s=11.0)
    r = client.post("/v1/simulations", json=scenario)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "sensor.duration_s" in detail and "10 s" in detail and "shorter" in detail


def test_modes_are_the_cli_modes(client: httpx.Client) -> None:
    """POST /v1/modes of the paper example (as JSON) is what `sidebands modes --json` prints."""
    scenario = tomllib.loads(PAPER_EXAMPLE.read_text())
    r = client.post("/v1/modes", json=scenario)
    assert r.status_code == 200, r.text
    cli = subprocess.run([sys.executable, "-m", "service.cli", "modes", str(PAPER_EXAMPLE),
                          "--json"], capture_output=True, text=True, check=True, cwd=REPO,
                         env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin",
                              # as in the service's workers: BLAS on one thread sums in one
                              # order, so the floats agree to the last bit
                              **dict.fromkeys(THREAD_VARIABLES, "1")})
    assert r.json() == json.loads(cli.stdout)


def test_scenario_may_be_sent_as_toml(client: httpx.Client) -> None:
    """A scenario file posted as it is (curl --data-binary @file.toml) reads like its JSON."""
    r = client.post("/v1/modes", content=PAPER_EXAMPLE.read_bytes(),
                    headers={"Content-Type": "application/toml"})
    j = client.post("/v1/modes", json=tomllib.loads(PAPER_EXAMPLE.read_text()))
    assert r.status_code == 200 and r.json() == j.json()


def _access_line(server: Server, needle: str, timeout_s: float = 10.0) -> dict:
    """The access-log line holding ``needle``: it is written once the response has gone out,
    so under load it may land a moment after the client has read the response."""
    start = time.monotonic()
    while True:
        lines = [x for x in server.log().splitlines() if x.startswith("{") and needle in x]
        if lines or time.monotonic() - start > timeout_s:
            assert lines, f"no access-log line with {needle} in {timeout_s} s"
            return json.loads(lines[0])
        time.sleep(0.05)


def test_request_id_is_returned_and_logged(client: httpx.Client, server: Server,
                                           recordings: dict[str, Recorded]) -> None:
    """A sane client X-Request-ID comes back and names the request's one JSON access-log line
    (route template, status, bytes in and out, duration); an insane one is replaced."""
    path = recordings["sun"].mcap
    r = client.post("/v1/diagnoses", files={"file": (path.name, path.read_bytes())},
                    headers={"X-Request-ID": "trace-42.a"})
    assert r.headers["x-request-id"] == "trace-42.a"
    line = _access_line(server, '"trace-42.a"')
    assert line["route"] == "/v1/diagnoses" and line["method"] == "POST"
    assert line["status"] == 200 and line["bytes_in"] > path.stat().st_size
    assert line["bytes_out"] == len(r.content) and line["duration_ms"] > 0
    bad = client.get("/v1/health", headers={"X-Request-ID": "no spaces\tor tabs"})
    assert len(bad.headers["x-request-id"]) == 32


def test_health_needs_no_key(server: Server) -> None:
    """Load balancers probe health without credentials: 200 ok with the version."""
    r = httpx.get(f"{server.url}/v1/health")
    assert r.status_code == 200 and r.json()["status"] == "ok" and r.json()["version"]


def test_openapi_describes_every_route_and_error(server: Server) -> None:
    """/openapi.json lists the contract's routes, the form fields of a diagnosis, and the
    shared error object for 400/401/413/415/422/503; /docs serves the interactive page."""
    doc = httpx.get(f"{server.url}/openapi.json").json()
    paths = doc["paths"]
    assert {"/v1/health", "/v1/diagnoses", "/v1/simulations", "/v1/modes", "/"} <= set(paths)
    form = paths["/v1/diagnoses"]["post"]["requestBody"]["content"]["multipart/form-data"]
    assert {"file", "gearset", "baseline"} <= set(form["schema"]["properties"])
    responses = paths["/v1/diagnoses"]["post"]["responses"]
    for code in ("400", "401", "413", "415", "422", "503"):
        ref = responses[code]["content"]["application/json"]["schema"]["$ref"]
        assert ref.endswith("/ErrorResponse")
    assert "503" in paths["/v1/health"]["get"]["responses"]
    assert "Scenario" in doc["components"]["schemas"]
    assert httpx.get(f"{server.url}/docs").status_code == 200
