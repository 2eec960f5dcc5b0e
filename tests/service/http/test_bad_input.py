"""Bad input over HTTP: each gets its status and a ``detail`` that says what to fix, and the
service stays healthy afterwards (the ``client`` fixture checks ``/v1/health`` after each test).
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

from diagnostics.recordings.file_io import write_recording
from diagnostics.recordings.formats import READ_FORMAT_TABLE
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict
from tests.service.http.conftest import (
    API_KEYS,
    GEARSETS,
    MAX_UPLOAD_MB,
    Recorded,
    Server,
    running_server,
    scenario_data,
    wait_until_ok,
)

GEARSET_FIELD = json.dumps(GEARSETS["paper"])  # a copy: tests change theirs freely
CSV_ROWS = ["time_s,acceleration_m_s2"] + [f"{i / 12000:.9f},{(i % 7) * 0.1:.3f}"
                                           for i in range(36_000)]


def csv_with(row: int, line: str) -> bytes:
    """A 3 s, 12 kHz CSV with data row ``row`` (1-based, as the messages count) replaced."""
    rows = list(CSV_ROWS)
    rows[row] = line
    return ("\n".join(rows) + "\n").encode()


def post(client: httpx.Client, content: bytes, name: str = "record.csv",
         gearset: str | None = GEARSET_FIELD) -> httpx.Response:
    data = {"gearset": gearset} if gearset is not None else {}
    return client.post("/v1/diagnoses", files={"file": (name, content)}, data=data)


def detail(r: httpx.Response) -> str:
    body = r.json()
    assert set(body) == {"detail", "request_id"} and body["request_id"]
    return body["detail"]


def test_empty_file_is_refused_422(client: httpx.Client) -> None:
    r = post(client, b"", "empty.csv")
    assert r.status_code == 422
    assert "'empty.csv' is empty" in detail(r)
    assert all(f.title in detail(r) for f in READ_FORMAT_TABLE), detail(r)


def test_text_file_is_refused_415(client: httpx.Client) -> None:
    """Neither the MCAP magic nor a time_s header: not a recording format, whatever its name
    or content type says."""
    r = client.post("/v1/diagnoses", files={"file": ("notes.csv", b"hello, world\n", "text/csv")})
    assert r.status_code == 415
    assert all(f"{f.title}: {f.told_by}" in detail(r) for f in READ_FORMAT_TABLE), detail(r)


def test_truncated_mcap_is_refused_422(client: httpx.Client,
                                       recordings: dict[str, Recorded]) -> None:
    whole = recordings["sun"].mcap.read_bytes()
    r = post(client, whole[: len(whole) // 2], "cut.mcap", gearset=None)
    assert r.status_code == 422
    assert "file 'cut.mcap'" in detail(r) and "truncated" in detail(r)


def test_text_in_a_number_column_is_refused_422(client: httpx.Client) -> None:
    r = post(client, csv_with(10, "0.000750000,abc"))
    assert r.status_code == 422
    assert "row 10" in detail(r) and "acceleration_m_s2" in detail(r) and "'abc'" in detail(r)


@pytest.mark.parametrize(("cell", "word"), [("nan", "NaN"), ("inf", "infinite")])
def test_non_finite_samples_are_refused_422(client: httpx.Client, cell: str, word: str) -> None:
    r = post(client, csv_with(10, f"0.000750000,{cell}"))
    assert r.status_code == 422
    assert word in detail(r) and "row 10" in detail(r) and "finite" in detail(r)


def test_single_sample_is_refused_422(client: httpx.Client) -> None:
    """One sample has no sample rate."""
    r = post(client, b"time_s,acceleration_m_s2\n0.0,1.0\n")
    assert r.status_code == 422
    assert "one data row" in detail(r) and "at least 2" in detail(r)


def test_non_uniform_time_is_refused_422(client: httpx.Client) -> None:
    r = post(client, csv_with(10, "0.000800000,0.3"))
    assert r.status_code == 422
    assert "not uniform" in detail(r) and "row 10" in detail(r)


def test_missing_gear_set_names_the_form_field(client: httpx.Client) -> None:
    """A CSV carries no scenario: the answer asks for the form field `gearset`."""
    r = post(client, csv_with(10, CSV_ROWS[10]), gearset=None)
    assert r.status_code == 422
    assert "gear set" in detail(r) and "`gearset`" in detail(r)


def test_planet_off_the_assembly_grid_is_refused_422(client: httpx.Client) -> None:
    tables = json.loads(GEARSET_FIELD)
    tables["gearset"].pop("n_planets")
    tables["gearset"]["planet_angles_deg"] = [0, 91.5, 180, 270]
    r = post(client, csv_with(10, CSV_ROWS[10]), gearset=json.dumps(tables))
    assert r.status_code == 422
    d = detail(r)
    assert "gearset.planet_angles_deg" in d and "`gearset`" in d
    assert "91.5" in d and "nearest allowed angles" in d


def test_unknown_fixed_member_is_refused_422(client: httpx.Client) -> None:
    tables = json.loads(GEARSET_FIELD)
    tables["gearset"]["fixed"] = "planet"
    r = post(client, csv_with(10, CSV_ROWS[10]), gearset=json.dumps(tables))
    assert r.status_code == 422
    d = detail(r)
    assert "gearset.fixed" in d and "'planet'" in d and "'ring'" in d


def test_gear_set_that_is_not_json_is_refused_422(client: httpx.Client) -> None:
    r = post(client, csv_with(10, CSV_ROWS[10]), gearset='{"gearset": ')
    assert r.status_code == 422
    assert detail(r).startswith("gearset: not valid JSON")


def test_record_too_short_for_the_resolution_is_refused_422(client: httpx.Client,
                                                             tmp_path: Path) -> None:
    """Two carrier revolutions resolve no family from the healthy grid (the sun's lies 1/4
    order from it, the planet's 1/3): the record judges nothing, and the answer says how long a
    record is needed. (Ten revolutions are diagnosed: the sun and planet families, 1/12 order
    apart, then coincide in the record.)"""
    record = simulate_recording(scenario_from_dict(scenario_data("paper", [], duration_s=0.2)))
    path = tmp_path / "short.mcap"
    write_recording(record, path)
    r = post(client, path.read_bytes(), "short.mcap", gearset=None)
    assert r.status_code == 422
    d = detail(r)
    assert "file 'short.mcap'" in d and "revolutions" in d


def test_missing_file_field_is_refused_422(client: httpx.Client) -> None:
    r = client.post("/v1/diagnoses", files={"baseline": ("b.csv", b"time_s\n")})
    assert r.status_code == 422 and "`file` is missing" in detail(r)


def _multipart(boundary: bytes, size: int) -> bytes:
    """A one-file multipart body of exactly ``size`` bytes (the file padded with zeros)."""
    head = (b"--" + boundary + b'\r\nContent-Disposition: form-data; name="file"; '
            b'filename="pad.bin"\r\nContent-Type: application/octet-stream\r\n\r\n')
    tail = b"\r\n--" + boundary + b"--\r\n"
    return head + b"\0" * (size - len(head) - len(tail)) + tail


def _chunks(body: bytes, step: int = 1 << 20) -> Iterator[bytes]:
    for i in range(0, len(body), step):
        yield body[i:i + step]


def test_upload_one_byte_over_the_limit_is_refused_413(client: httpx.Client) -> None:
    """A chunked body (no Content-Length) is counted as it arrives: at the limit it is read
    (and refused 415 for its content), one byte over it is refused 413."""
    limit = MAX_UPLOAD_MB * 2**20
    headers = {"Content-Type": "multipart/form-data; boundary=BOUNDARY"}
    at = client.post("/v1/diagnoses", content=_chunks(_multipart(b"BOUNDARY", limit)),
                     headers=headers)
    assert at.status_code == 415
    over = client.post("/v1/diagnoses", content=_chunks(_multipart(b"BOUNDARY", limit + 1)),
                       headers=headers)
    assert over.status_code == 413
    assert f"{limit} bytes" in detail(over) and "SIDEBANDS_MAX_UPLOAD_MB" in detail(over)


def _raw_request(server: Server, head: str, body: bytes = b"") -> tuple[bytes, float]:
    """Send a request by hand and read the answer until the server closes; (answer, seconds)."""
    url = urlsplit(server.url)
    start = time.monotonic()
    with socket.create_connection((url.hostname, url.port), timeout=10) as s:
        s.sendall(head.encode() + body)
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    return answer, time.monotonic() - start


def test_huge_content_length_is_refused_before_the_body_is_read(server: Server) -> None:
    """A declared terabyte is answered 413 on its headers alone, and the connection closed:
    the server does not wait for (or read) a byte of the body."""
    head = (f"POST /v1/diagnoses HTTP/1.1\r\nHost: x\r\nX-API-Key: {API_KEYS[0]}\r\n"
            "Content-Type: multipart/form-data; boundary=B\r\nContent-Length: 1000000000000\r\n"
            "X-Request-ID: huge-length\r\n\r\n")
    answer, seconds = _raw_request(server, head)
    assert answer.startswith(b"HTTP/1.1 413 ") and seconds < 5
    assert b"SIDEBANDS_MAX_UPLOAD_MB" in answer
    line = next(json.loads(x) for x in server.log().splitlines() if '"huge-length"' in x)
    assert line["status"] == 413 and line["bytes_in"] == 0


def test_content_length_one_byte_over_is_refused_without_the_body(server: Server) -> None:
    """curl's way: Expect: 100-continue; the 413 comes instead of the 100, no body sent."""
    limit = MAX_UPLOAD_MB * 2**20
    head = (f"POST /v1/diagnoses HTTP/1.1\r\nHost: x\r\nX-API-Key: {API_KEYS[0]}\r\n"
            "Content-Type: multipart/form-data; boundary=B\r\n"
            f"Content-Length: {limit + 1}\r\nExpect: 100-continue\r\n\r\n")
    answer, _ = _raw_request(server, head)
    assert answer.startswith(b"HTTP/1.1 413 ")


@pytest.mark.parametrize(("body", "words"), [
    (b"complete garbage", "malformed multipart"),
    (b'--B\r\nContent-Disposition: form-data; name="file"\r\n\r\nabc', "closing boundary"),
    (b"--B\r\nContent-Type: text/plain\r\n\r\nabc\r\n--B--\r\n", "Content-Disposition"),
    (b'--B\r\nContent-Disposition: form-data; name="recording"\r\n\r\nabc\r\n--B--\r\n',
     "unknown form field 'recording'"),
], ids=["garbage", "truncated", "no-disposition", "unknown-field"])
def test_malformed_multipart_is_refused_400(client: httpx.Client, body: bytes,
                                            words: str) -> None:
    r = client.post("/v1/diagnoses", content=body,
                    headers={"Content-Type": "multipart/form-data; boundary=B"})
    assert r.status_code == 400
    assert words in detail(r)


def test_body_that_is_not_multipart_is_refused_400(client: httpx.Client) -> None:
    r = client.post("/v1/diagnoses", json={"file": "x"})
    assert r.status_code == 400 and "multipart/form-data" in detail(r)


def test_scenario_that_is_not_json_is_refused_400(client: httpx.Client) -> None:
    r = client.post("/v1/modes", content=b'{"gearset": ',
                    headers={"Content-Type": "application/json"})
    assert r.status_code == 400 and "not valid JSON" in detail(r)


def test_invalid_scenario_names_its_key_422(client: httpx.Client) -> None:
    scenario = scenario_data("paper", [])
    scenario["gearset"]["sun_teeth"] = -3
    r = client.post("/v1/simulations", json=scenario)
    assert r.status_code == 422 and "gearset.sun_teeth" in detail(r)


@pytest.mark.parametrize("headers", [{}, {"X-API-Key": "not-a-key"}, {"X-API-Key": ""}],
                         ids=["missing", "wrong", "empty"])
def test_missing_or_wrong_api_key_is_refused_401(server: Server,
                                                 recordings: dict[str, Recorded],
                                                 headers: dict[str, str]) -> None:
    """Keys are set on this server: without one of them no route but health answers."""
    path = recordings["sun"].mcap
    r = httpx.post(f"{server.url}/v1/diagnoses", headers=headers,
                   files={"file": (path.name, path.read_bytes())})
    assert r.status_code == 401 and "X-API-Key" in detail(r)
    r = httpx.post(f"{server.url}/v1/modes", headers=headers, json=GEARSETS["paper"])
    assert r.status_code == 401
    assert httpx.get(f"{server.url}/v1/health").status_code == 200


@pytest.fixture(scope="module")
def impatient_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One worker, no queue and a 1 s body idle limit: one stalled upload would hold the only
    place in the service."""
    with running_server(tmp_path_factory.mktemp("impatient"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_QUEUE_LIMIT="0", SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S="1",
                        SIDEBANDS_WARMUP="0") as s:
        wait_until_ok(s)
        yield s


def test_a_stalled_upload_is_refused_408_and_frees_its_place(impatient_server: Server) -> None:
    """A client that announces 1000 bytes and sends 10 (a stalled network, a slow-loris attack)
    holds a place while its body is awaited: after the idle limit it is answered 408, naming the
    setting's figure, and the next upload gets the place (its own answer, not 503)."""
    head = ("POST /v1/diagnoses HTTP/1.1\r\nHost: x\r\n"
            "Content-Type: multipart/form-data; boundary=B\r\nContent-Length: 1000\r\n\r\n")
    answer, seconds = _raw_request(impatient_server, head, b"--B\r\nContent")
    assert answer.startswith(b"HTTP/1.1 408 ") and 0.9 < seconds < 10
    assert b"no part of the body arrived for 1 s" in answer
    with httpx.Client(base_url=impatient_server.url, timeout=30) as c:
        r = c.post("/v1/diagnoses", files={"file": ("empty.csv", b"")})
    assert r.status_code == 422
