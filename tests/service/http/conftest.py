"""A real service for the HTTP tests: ``python -m service.http.server`` on a free loopback port.

One server per test session (:func:`service_url`), started with the settings the tests rely on
(two workers, API keys on, a 16 MB body limit), and a second, tight one (one worker, a queue of
one, a short deadline) for the load-shedding tests, started only by the tests that need it. The
records the tests upload are simulated here, in the test process, so their truth is known.
"""

from __future__ import annotations

import contextlib
import copy
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import pytest

from diagnostics.recordings.file_io import write_recording
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict
from tests.diagnostics.test_diagnosis import GEARSETS as DIAGNOSIS_GEARSETS

REPO = Path(__file__).resolve().parents[3]
API_KEYS = ("key-one", "key-two")
MAX_UPLOAD_MB = 16
#: A cold numba cache compiles every kernel in every worker before health says ok.
START_TIMEOUT_S = 300.0

#: The diagnosis tests' gear sets (tests/diagnostics/test_diagnosis.py): the paper's (ring
#: fixed, here at 10 carrier rev/s) and a sun-fixed one, where a ring run-out moves lines off the
#: healthy grid.
GEARSETS = {name: DIAGNOSIS_GEARSETS[name] for name in ("paper", "sun-fixed")}
#: 30 carrier revolutions at 10 rev/s: resolves every family (the diagnosis' resolution check).
DURATION_S = 3.0
SAMPLE_RATE_HZ = 12_000.0
#: Housing noise about 30 dB under each set's signal (rms 14.5 and 7.7 m/s^2 at these speeds).
NOISE_RMS = {"paper": 0.45, "sun-fixed": 0.25}
#: The held-ring pair (a record and its healthy baseline) is quieter, 50 dB under the signal: a
#: held ring's 20 um run-out changes the grid lines' shape by 28 dB over their noise there, but
#: only by 8 dB at 30 dB, under what any shape comparison can tell from noise
#: (docs/diagnostics.md, "6. The held member").
QUIET_NOISE_RMS = 0.045


def scenario_data(gearset: str, faults: list[dict[str, Any]], *, duration_s: float = DURATION_S,
                  seed: int = 1, noise_rms_m_s2: float | None = None) -> dict[str, Any]:
    """A scenario (JSON form) on one of :data:`GEARSETS`, physical convention, housing noise
    (the set's :data:`NOISE_RMS` unless given)."""
    noise = NOISE_RMS[gearset] if noise_rms_m_s2 is None else noise_rms_m_s2
    return {**copy.deepcopy(GEARSETS[gearset]), "faults": faults,
            "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": duration_s,
                       "tachometer": True, "noise_rms_m_s2": noise, "seed": seed}}


def free_port() -> int:
    """A loopback port nobody listens on (the kernel's pick)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    """A running service process."""

    url: str
    process: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@contextlib.contextmanager
def running_server(log_dir: Path, **env: str) -> Iterator[Server]:
    """Start ``python -m service.http.server`` with ``SIDEBANDS_*`` settings; stop it at exit."""
    port = free_port()
    environ = {k: v for k, v in os.environ.items() if not k.startswith("SIDEBANDS_")}
    environ.update(env)
    environ["PYTHONPATH"] = os.pathsep.join([str(REPO), environ.get("PYTHONPATH", "")])
    log_path = log_dir / f"server-{port}.log"
    with open(log_path, "wb") as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "service.http.server", "--host", "127.0.0.1", "--port",
             str(port)], stdout=log, stderr=subprocess.STDOUT, env=environ, cwd=REPO)
    server = Server(f"http://127.0.0.1:{port}", process, log_path)
    try:
        wait_until_ok(server)
        yield server
    finally:
        stop(process)


def stop(process: subprocess.Popen) -> None:
    """Stop a served process as an operator would (SIGTERM, a graceful shutdown), killing it
    when it has not ended in 30 s."""
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(30)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(5)


def wait_until_ok(server: Server, timeout_s: float = START_TIMEOUT_S) -> float:
    """Poll ``/v1/health`` until it says ok; returns the seconds it took."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if server.process.poll() is not None:
            raise RuntimeError(f"the server exited ({server.process.returncode}):\n{server.log()}")
        with contextlib.suppress(httpx.HTTPError):
            r = httpx.get(f"{server.url}/v1/health", timeout=2.0)
            if r.status_code == 200 and r.json()["status"] == "ok":
                return time.monotonic() - start
        time.sleep(0.2)
    raise RuntimeError(f"the server did not become ready in {timeout_s} s:\n{server.log()}")


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """The service the tests share: 2 workers, keys on, 16 MB bodies, 60 s deadline, no
    per-client limit below its 34 places."""
    with running_server(tmp_path_factory.mktemp("service"), SIDEBANDS_WORKERS="2",
                        SIDEBANDS_API_KEYS=",".join(API_KEYS),
                        SIDEBANDS_MAX_UPLOAD_MB=str(MAX_UPLOAD_MB),
                        SIDEBANDS_QUEUE_LIMIT="32", SIDEBANDS_REQUEST_TIMEOUT_S="60",
                        SIDEBANDS_MAX_SIMULATION_S="10",
                        # Every test client is 127.0.0.1: the load test's 16 at once are 16
                        # clients, not one over its share.
                        SIDEBANDS_MAX_REQUESTS_PER_CLIENT="34",
                        SIDEBANDS_RESERVED_PLACES="0") as s:
        yield s


@pytest.fixture
def client(server: Server) -> Iterator[httpx.Client]:
    """A client with a valid key; asserts after the test that the service is still healthy."""
    with httpx.Client(base_url=server.url, headers={"X-API-Key": API_KEYS[1]},
                      timeout=120.0) as c:
        yield c
        health = c.get("/v1/health")
        assert health.status_code == 200 and health.json()["status"] == "ok", health.text


@dataclass(frozen=True)
class Recorded:
    """A simulated record written in both formats, with the gear set that goes with it."""

    mcap: Path
    csv: Path
    gearset: dict[str, Any]


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Recorded]:
    """Faults of each member (and a healthy baseline) as MCAP and CSV files.

    ``sun``, ``planet2``: the paper's set; ``ring-sun-fixed``: a ring run-out where the ring
    turns; ``ring`` and ``healthy``: a ring run-out of the paper's set (ring held: judged against
    the healthy baseline) and that baseline, both at :data:`QUIET_NOISE_RMS`.
    """
    cases = {
        "sun": ("paper", [{"member": "sun", "runout_um": 20.0, "modulation": "am"}], 1, None),
        "planet2": ("paper", [{"member": "planet", "planet": 2, "runout_um": 20.0,
                               "modulation": "am"}], 2, None),
        "ring-sun-fixed": ("sun-fixed", [{"member": "ring", "runout_um": 20.0,
                                          "modulation": "am+fm"}], 3, None),
        "ring": ("paper", [{"member": "ring", "runout_um": 20.0, "modulation": "am+fm"}], 4,
                 QUIET_NOISE_RMS),
        "healthy": ("paper", [], 99, QUIET_NOISE_RMS),
    }
    out_dir = tmp_path_factory.mktemp("recordings")
    out = {}
    for name, (gearset, faults, seed, noise) in cases.items():
        data = scenario_data(gearset, faults, seed=seed, noise_rms_m_s2=noise)
        record = simulate_recording(scenario_from_dict(data))
        mcap, csv = out_dir / f"{name}.mcap", out_dir / f"{name}.csv"
        write_recording(record, mcap)
        write_recording(record, csv)
        csv.with_suffix(".json").unlink()  # an upload has no side file
        out[name] = Recorded(mcap, csv, {k: data[k] for k in ("gearset", "operating")})
    return out
