"""Hostile clients and captured workers, against real uvicorn processes over loopback.

The tests build each hostile client themselves: slow-loris connections that send a byte now and
then (each from its own loopback address, 127.0.0.2 and up, so the per-client limit does not stop
them first: the body's minimum rate must), one address that opens more requests than its share,
a record whose analysis needs more memory than a worker may have, and a worker left large by a
job. The deadline settings are small here so that each test runs in seconds; ``bench/hostile.py``
shows the same at the default settings.
"""

from __future__ import annotations

import dataclasses
import json
import select
import socket
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest

from diagnostics.recordings import read_recording, write_recording
from service.http.jobs import EXAMPLE_RECORDING
from tests.service.http.conftest import Server, running_server

#: The places of the slow-loris server: one worker and a queue of 33, the default's 34.
PLACES = 34
#: Its body pace: after a 3 s grace a body must average 1 kB/s; the dribblers send 2 B/s.
GRACE_S = 3.0
MIN_RATE_KB_S = 1.0
DRIBBLE_INTERVAL_S = 0.5
#: The head of every dribbled request: a multipart upload that announces 100 kB.
BOUNDARY = "B0undary"
DRIBBLE_BODY = (f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"file\"; "
                "filename=\"slow.csv\"\r\n\r\ntime_s,acceleration_m_s2\r\n").encode() + b"0" * 4096


def request_head(url: str, length: int = 100_000) -> bytes:
    host = urlsplit(url).netloc
    return (f"POST /v1/diagnoses HTTP/1.1\r\nHost: {host}\r\n"
            f"Content-Type: multipart/form-data; boundary={BOUNDARY}\r\n"
            f"Content-Length: {length}\r\n\r\n").encode()


def connect_from(url: str, source: str) -> socket.socket:
    """A TCP connection to the service from the loopback address ``source``."""
    parts = urlsplit(url)
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind((source, 0))
    s.connect((parts.hostname, parts.port))
    return s


@dataclasses.dataclass
class Answer:
    status: int
    detail: str
    seconds: float


def read_answer(s: socket.socket, started: float) -> Answer:
    """Read an HTTP answer until the server closes (or its whole body is in)."""
    data = b""
    while True:
        chunk = s.recv(65536)
        data += chunk
        head, sep, body = data.partition(b"\r\n\r\n")
        if sep:
            length = next((int(line.split(b":")[1]) for line in head.split(b"\r\n")
                           if line.lower().startswith(b"content-length:")), None)
            if not chunk or (length is not None and len(body) >= length):
                break
        elif not chunk:
            break
    seconds = time.monotonic() - started
    status = int(data.split(b" ", 2)[1]) if data else 0
    try:
        detail = json.loads(data.partition(b"\r\n\r\n")[2])["detail"]
    except (ValueError, KeyError):
        detail = data.decode(errors="replace")
    return Answer(status, detail, seconds)


def dribble(url: str, source: str, interval_s: float, give_up_s: float) -> Answer:
    """A slow-loris upload: the head at once, then one body byte every ``interval_s`` until the
    service answers (or ``give_up_s``); the answer and the seconds from connecting to it."""
    with connect_from(url, source) as s:
        started = time.monotonic()
        s.sendall(request_head(url))
        sent = 0
        while time.monotonic() - started < give_up_s:
            s.sendall(DRIBBLE_BODY[sent:sent + 1])
            sent += 1
            readable, _, _ = select.select([s], [], [], interval_s)
            if readable:
                return read_answer(s, started)
        return Answer(0, "no answer", time.monotonic() - started)


def health(server: Server) -> dict:
    return httpx.get(f"{server.url}/v1/health", timeout=10).json()


def wait_for(server: Server, key: str, value: int, timeout_s: float = 20.0) -> None:
    start = time.monotonic()
    while health(server)[key] != value:
        assert time.monotonic() - start < timeout_s, health(server)
        time.sleep(0.05)


def diagnose_example(server: Server, source: str = "127.0.0.1") -> httpx.Response:
    transport = httpx.HTTPTransport(local_address=source)
    with httpx.Client(transport=transport, timeout=120) as c:
        return c.post(f"{server.url}/v1/diagnoses",
                      files={"file": (EXAMPLE_RECORDING.name, EXAMPLE_RECORDING.read_bytes())})


def worker_pids(server: Server) -> set[int]:
    """The pids of the server's worker processes (spawned children, not the resource tracker)."""
    pids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == server.process.pid and b"spawn_main" in cmdline:
            pids.add(int(stat.parent.name))
    return pids


# -- slow-loris -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paced_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """34 places (1 worker, a queue of 33), a 3 s grace and a 1 kB/s minimum body rate."""
    with running_server(tmp_path_factory.mktemp("paced"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_QUEUE_LIMIT=str(PLACES - 1),
                        SIDEBANDS_UPLOAD_GRACE_S=str(GRACE_S),
                        SIDEBANDS_UPLOAD_MIN_RATE_KB_S=str(MIN_RATE_KB_S)) as s:
        yield s


@pytest.mark.slow
def test_dribbling_clients_are_cut_at_the_rate_deadline_and_a_real_upload_is_served(
        paced_server: Server) -> None:
    """34 slow-loris uploads from 34 addresses fill every place (a 35th request gets 503), each
    sending a byte every 0.5 s, often enough that the idle timeout (30 s) never fires. At the
    rate deadline (grace + received / rate: 3 s + a few ms) each is answered 408 naming the
    minimum rate, and an upload sent after them is served 200."""
    dribblers = PLACES
    with ThreadPoolExecutor(dribblers) as pool:
        futures = [pool.submit(dribble, paced_server.url, f"127.0.0.{2 + i}",
                               DRIBBLE_INTERVAL_S, 60.0) for i in range(dribblers)]
        wait_for(paced_server, "requests", PLACES)
        full = diagnose_example(paced_server)
        assert full.status_code == 503 and "queue is full" in full.json()["detail"]
        answers = [f.result() for f in futures]
    for answer in answers:
        assert answer.status == 408, answer
        assert "SIDEBANDS_UPLOAD_MIN_RATE_KB_S" in answer.detail, answer
        # Not before the grace, and well before the idle timeout would have cut it.
        assert GRACE_S <= answer.seconds < GRACE_S + 10.0, answer
    assert health(paced_server)["requests"] == 0
    served = diagnose_example(paced_server)
    assert served.status_code == 200, served.text
    assert served.json()["record"]["sample_rate_hz"] == 20_000.0


def test_a_body_at_the_minimum_rate_is_not_cut(paced_server: Server) -> None:
    """The rate is an average: a body sent in bursts, each ahead of the rate line, past the grace
    and in all longer than it, is read whole (here: 4 kB every 2 s, twice the 1 kB/s minimum,
    for 4 s), and the route answers it for what it is (a CSV without a gear set: 422)."""
    body = DRIBBLE_BODY[:-4096] + b"0,0\r\n" * 2000 + f"\r\n--{BOUNDARY}--\r\n".encode()
    with connect_from(paced_server.url, "127.0.0.1") as s:
        started = time.monotonic()
        s.sendall(request_head(paced_server.url, len(body)))
        step = 4096
        for start in range(0, len(body), step):
            s.sendall(body[start:start + step])
            if start + step < len(body):
                time.sleep(2.0)
        answer = read_answer(s, started)
    assert answer.seconds > GRACE_S
    assert answer.status == 422, answer


# -- one client's share ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def shared_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """8 places (1 worker, a queue of 7), 2 per client, the last 2 for clients holding none; a
    60 s grace, so that the requests the test holds open keep their places while it runs."""
    with running_server(tmp_path_factory.mktemp("shared"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_QUEUE_LIMIT="7", SIDEBANDS_MAX_REQUESTS_PER_CLIENT="2",
                        SIDEBANDS_RESERVED_PLACES="2", SIDEBANDS_WARMUP="0",
                        SIDEBANDS_UPLOAD_GRACE_S="60") as s:
        yield s


def hold_place(url: str, source: str) -> socket.socket:
    """A request that holds a place: its head and the first bytes of its body, then nothing."""
    s = connect_from(url, source)
    s.sendall(request_head(url) + DRIBBLE_BODY[:10])
    return s


def test_one_client_holds_at_most_its_share_and_newcomers_get_the_reserve(
        shared_server: Server) -> None:
    """Three addresses hold two places each (6 of 8); a third request from one of them is 429
    naming SIDEBANDS_MAX_REQUESTS_PER_CLIENT. A fourth address gets place 7 (it holds none), but
    its second request is 429 naming SIDEBANDS_RESERVED_PLACES: the last places are for clients
    that hold none, and a fifth address gets the last one. Then the service is full (503), and
    when the held requests go away it serves again."""
    url = shared_server.url
    held = [hold_place(url, f"127.0.0.{a}") for a in (1, 1, 2, 2, 3, 3)]
    try:
        wait_for(shared_server, "requests", 6)
        over = diagnose_example(shared_server, "127.0.0.3")
        assert over.status_code == 429, over.text
        assert "SIDEBANDS_MAX_REQUESTS_PER_CLIENT = 2" in over.json()["detail"]
        assert int(over.headers["retry-after"]) >= 1
        held.append(hold_place(url, "127.0.0.4"))
        wait_for(shared_server, "requests", 7)
        reserved = diagnose_example(shared_server, "127.0.0.4")
        assert reserved.status_code == 429, reserved.text
        assert "SIDEBANDS_RESERVED_PLACES" in reserved.json()["detail"]
        held.append(hold_place(url, "127.0.0.5"))
        wait_for(shared_server, "requests", 8)
        full = diagnose_example(shared_server, "127.0.0.6")
        assert full.status_code == 503, full.text
    finally:
        for s in held:
            s.close()
    wait_for(shared_server, "requests", 0)
    r = httpx.post(f"{url}/v1/modes", json={"gearset": {"sun_teeth": -1}}, timeout=60)
    assert r.status_code == 422  # admitted and answered for what it is


# -- workers that cannot be captured --------------------------------------------------------

#: The worker cap of the memory tests: a warm worker holds 270-400 MB of data; the 200 s record
#: below needs about 800 MB more for its analysis, the bundled 10 s example a few MB.
MEMORY_CAP_MB = 600
#: Past this after a job a worker is recycled: above a warm worker, below the cap.
RECYCLE_MB = 550


@pytest.fixture(scope="module")
def capped_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One worker under a 600 MB cap (recycled past 550 MB), bodies up to 32 MB."""
    with running_server(tmp_path_factory.mktemp("capped"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_WORKER_MEMORY_MB=str(MEMORY_CAP_MB),
                        SIDEBANDS_WORKER_RECYCLE_MB=str(RECYCLE_MB),
                        SIDEBANDS_MAX_UPLOAD_MB="32") as s:
        yield s


@pytest.fixture(scope="module")
def long_record(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A valid 200 s, 20 kHz MCAP (4 M samples, 21 MB): the bundled example 20 times over."""
    record = read_recording(EXAMPLE_RECORDING)
    tach = record.tachometer_v
    long = dataclasses.replace(record, acceleration_m_s2=np.tile(record.acceleration_m_s2, 20),
                               tachometer_v=None if tach is None else np.tile(tach, 20))
    path = tmp_path_factory.mktemp("long") / "long.mcap"
    write_recording(long, path)
    path.with_suffix(".json").unlink(missing_ok=True)
    return path


@pytest.mark.slow
def test_a_job_over_the_memory_cap_is_413_its_worker_replaced_and_the_next_served(
        capped_server: Server, long_record: Path) -> None:
    """The 200 s record is valid, but its analysis needs more than the 600 MB a worker may use:
    the allocation fails in the worker (RLIMIT_DATA), the answer is 413 naming the cap and its
    setting, the worker process is replaced (a new pid), and the next request is served."""
    before = worker_pids(capped_server)
    assert len(before) == 1
    r = httpx.post(f"{capped_server.url}/v1/diagnoses", timeout=120,
                   files={"file": (long_record.name, long_record.read_bytes())})
    assert r.status_code == 413, r.text
    assert f"{MEMORY_CAP_MB} MB, SIDEBANDS_WORKER_MEMORY_MB" in r.json()["detail"]
    assert "ran out of memory in a job; replacing it" in capped_server.log()
    wait_for(capped_server, "workers_ready", 1, timeout_s=120)
    after = worker_pids(capped_server)
    assert len(after) == 1 and after.isdisjoint(before)
    served = diagnose_example(capped_server)
    assert served.status_code == 200, served.text


def test_a_worker_within_the_recycling_threshold_keeps_serving(capped_server: Server) -> None:
    """The control of the recycling test: a warm worker stays under 550 MB after the example's
    diagnosis, so the same process serves the next request."""
    wait_for(capped_server, "workers_ready", 1, timeout_s=120)
    before = worker_pids(capped_server)
    assert diagnose_example(capped_server).status_code == 200
    assert worker_pids(capped_server) == before


@pytest.fixture(scope="module")
def recycling_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One worker recycled past 1 MB resident after a job: every job leaves it over."""
    with running_server(tmp_path_factory.mktemp("recycling"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_WORKER_RECYCLE_MB="1") as s:
        yield s


@pytest.mark.slow
def test_a_worker_left_large_by_a_job_is_replaced_before_the_next(
        recycling_server: Server) -> None:
    """Resident past the threshold after a job (after garbage collection and malloc_trim), the
    worker is replaced: its answer still goes out (200), and the next job runs in a new process."""
    before = worker_pids(recycling_server)
    assert diagnose_example(recycling_server).status_code == 200
    assert "past the recycling threshold of 1 MB; replacing it" in recycling_server.log()
    wait_for(recycling_server, "workers_ready", 1, timeout_s=120)
    after = worker_pids(recycling_server)
    assert len(after) == 1 and after.isdisjoint(before)
    assert diagnose_example(recycling_server).status_code == 200
