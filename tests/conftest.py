"""Fixtures shared across the test packages: the Dask clusters the dataset tests run on.

Both clusters live for the whole session (starting one costs several seconds: each worker
process imports numpy, numba and the simulator): a two-worker ``LocalCluster`` in this process,
and a real cluster of a ``dask scheduler`` and two ``dask worker`` processes on loopback, started
here as subprocesses on free ports and stopped at the end.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: One thread per worker process, and this checkout's code on the workers.
WORKER_ENV = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
#: A small dataset: 12 recordings of 1 s at 2 kHz (a fifth of a second of simulation each),
#: random gear sets (some drawn off the assembly grid, so redrawn), a quarter healthy.
SMALL_SPEC = """\
[dataset]
count = 12
seed = 7
healthy_fraction = 0.25

[gearset]
sun_teeth = {choice = [40, 48]}
planet_teeth = {range = [17, 22]}
n_planets = {choice = [3, 4]}

[operating]
mesh_frequency_hz = {range = [200.0, 300.0]}

[sensor]
sample_rate_hz = 2000.0
duration_s = 1.0
noise_rms_m_s2 = {range = [0.0, 0.02]}

[[faults]]
member = "planet"
planet = "any"
runout_um = {range = [5.0, 40.0]}
phase_deg = {range = [0.0, 360.0]}
weight = 2

[[faults]]
member = {choice = ["sun", "ring"]}
runout_um = {range = [5.0, 40.0]}
"""


def free_port() -> int:
    """A TCP port nobody listens on at 127.0.0.1 now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(processes: list[subprocess.Popen[Any]]) -> None:
    """SIGTERM each process started here, then SIGKILL any still running after 10 s."""
    for proc in processes:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + 10.0
    for proc in processes:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="session")
def small_spec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small dataset spec as a file."""
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SMALL_SPEC)
    return path


@pytest.fixture(scope="session")
def local_client() -> Iterator[Any]:
    """A client of a two-worker ``LocalCluster`` (single-threaded worker processes)."""
    pytest.importorskip("distributed")
    from simulator.dataset.runner import dask_client

    with dask_client(workers=2) as client:
        yield client


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address of a real ``dask scheduler`` with two ``dask worker`` processes on loopback."""
    pytest.importorskip("distributed")
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    started: list[subprocess.Popen[Any]] = []
    try:
        with (logs / "scheduler.log").open("wb") as log:
            started.append(subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                 "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT, env=WORKER_ENV))
        for k in range(2):
            with (logs / f"worker{k}.log").open("wb") as log:
                started.append(subprocess.Popen(
                    [*dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                     "--no-nanny", "--no-dashboard", "--local-directory", str(logs / f"w{k}")],
                    stdout=log, stderr=subprocess.STDOUT, env=WORKER_ENV))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        stop(started[::-1])  # the workers first, so none waits for a lost scheduler


@pytest.fixture(scope="session")
def reference_dataset(small_spec: Path, dask_scheduler: str,
                      tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small dataset made once on the real cluster: what every other run must reproduce."""
    from simulator.dataset import generate_dataset, load_dataset_spec

    folder = tmp_path_factory.mktemp("reference") / "dataset"
    result = generate_dataset(load_dataset_spec(small_spec), folder, scheduler=dask_scheduler)
    assert result.failed == 0, [r["error"] for r in result.rows if r["error"]]
    return folder
