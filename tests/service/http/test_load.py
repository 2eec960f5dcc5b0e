"""Behaviour under load, against real uvicorn processes: concurrency, load shedding, deadlines.

The CPU-bound work runs in worker processes, so the event loop keeps answering health while 16
diagnoses are in flight; a tight second server (one worker, a queue of one, a 2 s deadline)
shows the 503 of a full queue and the cut-off of a request past its deadline, and that the
service serves again afterwards.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.queues import Queue
from multiprocessing.synchronize import Event

import httpx
import pytest

from tests.service.http.conftest import Recorded, Server, running_server, scenario_data

CONCURRENT = 16
HEALTH_BUDGET_S = 0.100
TIGHT_TIMEOUT_S = 2.0


def probe_health(url: str, ready: Event, stop: Event, out: Queue) -> None:
    """In a process of its own (so the uploading threads do not hold it up): GET health every
    20 ms until ``stop``, setting ``ready`` after the first answer; puts the list of answer
    times (s) on ``out``."""
    times = []
    with httpx.Client(base_url=url) as probe:
        while not stop.is_set():
            start = time.perf_counter()
            assert probe.get("/v1/health").status_code == 200
            times.append(time.perf_counter() - start)
            ready.set()
            time.sleep(0.02)
    out.put(times)


def test_sixteen_concurrent_diagnoses_succeed_while_health_stays_fast(
        client: httpx.Client, recordings: dict[str, Recorded]) -> None:
    """16 uploads at once on 2 workers: all come back right (planet 2), and every health probe
    meanwhile (from another process) is answered within 100 ms, because no analysis runs on the
    event loop and the workers run at a lower CPU priority than it."""
    record = recordings["planet2"].mcap
    content = record.read_bytes()

    def one(_: int) -> httpx.Response:
        with httpx.Client(base_url=str(client.base_url), headers=client.headers,
                          timeout=120) as c:
            return c.post("/v1/diagnoses", files={"file": (record.name, content)})

    context = multiprocessing.get_context("spawn")
    ready, stop, out = context.Event(), context.Event(), context.Queue()
    prober = context.Process(target=probe_health, args=(str(client.base_url), ready, stop, out))
    prober.start()
    try:
        # A spawned interpreter may take seconds to start on a loaded machine: load only once
        # it is probing, so that the probes cover the load.
        assert ready.wait(120), "the health prober never answered"
        with ThreadPoolExecutor(CONCURRENT) as executor:
            answers = list(executor.map(one, range(CONCURRENT)))
    finally:
        stop.set()
        probes = out.get(timeout=30)
        prober.join(10)
    assert [r.status_code for r in answers] == [200] * CONCURRENT
    assert all(r.json()["attributions"][0]["planet"] == 2 for r in answers)
    assert len(probes) >= 10
    # Every probe, not a percentile: nothing but request parsing runs on the event loop (spool
    # writes and removal in threads, no thread-pool hop for the dependencies), and the workers
    # run at a lower CPU priority than the server.
    assert max(probes) < HEALTH_BUDGET_S, sorted(probes)[-5:]


@pytest.fixture(scope="module")
def tight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One worker, one queue place, a 2 s deadline, no keys; long simulations allowed."""
    with running_server(tmp_path_factory.mktemp("tight"), SIDEBANDS_WORKERS="1",
                        SIDEBANDS_QUEUE_LIMIT="1",
                        SIDEBANDS_REQUEST_TIMEOUT_S=str(TIGHT_TIMEOUT_S),
                        SIDEBANDS_MAX_SIMULATION_S="60") as s:
        yield s


def wait_for(server: Server, condition: Callable[[dict], bool], timeout_s: float = 60) -> dict:
    """Poll health until ``condition(health)``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        health = httpx.get(f"{server.url}/v1/health").json()
        if condition(health):
            return health
        time.sleep(0.05)
    raise AssertionError(f"health never satisfied the condition: {health}")


def long_simulation(server: Server) -> httpx.Response:
    """30 s of a 20 kHz record: several seconds of integration, past the 2 s deadline."""
    scenario = scenario_data("paper", [], duration_s=30.0)
    scenario["sensor"]["sample_rate_hz"] = 20_000.0
    return httpx.post(f"{server.url}/v1/simulations", json=scenario, timeout=120)


def modes(server: Server) -> httpx.Response:
    return httpx.post(f"{server.url}/v1/modes", json=scenario_data("paper", []), timeout=120)


def test_full_queue_sheds_load_with_503_and_recovers(tight: Server) -> None:
    """The worker busy and the one queue place taken: the next request is refused at once with
    503 and a Retry-After; once the queue drains the service answers again."""
    with ThreadPoolExecutor(2) as executor:
        running = executor.submit(long_simulation, tight)
        wait_for(tight, lambda h: h["workers_busy"] == 1)
        queued = executor.submit(modes, tight)
        wait_for(tight, lambda h: h["queued"] == 1)
        start = time.monotonic()
        shed = modes(tight)
        assert shed.status_code == 503 and time.monotonic() - start < 1.0
        assert int(shed.headers["retry-after"]) >= 1
        assert "queue is full" in shed.json()["detail"]
        assert running.result().status_code == 504
        assert queued.result().status_code == 200
    assert modes(tight).status_code == 200
    assert httpx.get(f"{tight.url}/v1/health").json()["status"] == "ok"


def test_request_past_the_deadline_is_cut_off_and_the_next_is_served(tight: Server) -> None:
    """The simulation is stopped at the 2 s deadline (504, naming the setting), its worker
    process is killed and replaced, and the next request is served by the replacement."""
    wait_for(tight, lambda h: h["workers_ready"] == 1 and h["workers_busy"] == 0)
    start = time.monotonic()
    cut = long_simulation(tight)
    elapsed = time.monotonic() - start
    assert cut.status_code == 504
    assert "SIDEBANDS_REQUEST_TIMEOUT_S" in cut.json()["detail"]
    assert TIGHT_TIMEOUT_S <= elapsed < TIGHT_TIMEOUT_S + 2.0
    after = modes(tight)
    assert after.status_code == 200 and after.json()["modes"]
    assert "ran past the deadline; replacing it" in tight.log()
