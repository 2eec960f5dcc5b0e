"""`sidebands serve` (what `make run` starts): where it listens, a taken port in one line, the
compile line of a cold start, ready only when warm, and its curl line works as printed."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from service.http.server import COMPILING_MESSAGE, StartupNotices, kernel_cache_cold
from tests.service.http.conftest import REPO, free_port, stop

START_TIMEOUT_S = 240.0


def _serve(port: int, log: Path, **env: str) -> subprocess.Popen:
    environ = {k: v for k, v in os.environ.items() if not k.startswith("SIDEBANDS_")}
    environ.update(env)
    environ["PYTHONPATH"] = os.pathsep.join([str(REPO), environ.get("PYTHONPATH", "")])
    with open(log, "wb") as fh:
        return subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--host",
                                 "127.0.0.1", "--port", str(port), "--workers", "1"],
                                stdout=fh, stderr=subprocess.STDOUT, env=environ, cwd=REPO)


def _curl_line(log: Path, process: subprocess.Popen) -> str:
    start = time.monotonic()
    while time.monotonic() - start < START_TIMEOUT_S:
        if process.poll() is not None:
            raise AssertionError(f"serve exited ({process.returncode}):\n{log.read_text()}")
        for line in log.read_text(errors="replace").splitlines():
            if "try  curl" in line:
                return line.split("try  ", 1)[1]
        time.sleep(0.2)
    raise AssertionError(f"no ready line in {START_TIMEOUT_S} s:\n{log.read_text()}")


@pytest.mark.skipif(shutil.which("curl") is None, reason="curl is not installed")
def test_the_printed_curl_line_diagnoses_the_bundled_planet_fault(tmp_path: Path) -> None:
    """A person copies the line `serve` prints once it is ready: it uploads the bundled example
    (a planet-1 run-out) and gets the report naming planet 1."""
    port = free_port()
    log = tmp_path / "serve.log"
    process = _serve(port, log)
    try:
        command = _curl_line(log, process)
        assert f"http://127.0.0.1:{port}/v1/diagnoses" in command
        done = subprocess.run(shlex.split(command) + ["-sS", "--fail"], cwd=REPO,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        top = json.loads(done.stdout)["attributions"][0]
        assert (top["source"], top["planet"]) == ("planet", 1)
    finally:
        stop(process)
    assert process.returncode == 0, log.read_text()


def test_make_run_passes_port_and_host_to_serve() -> None:
    """`make run PORT=... HOST=...` listens where asked; without them on 127.0.0.1:8000."""
    def serve_line(*assignments: str) -> str:
        done = subprocess.run(["make", "-n", "run", *assignments], cwd=REPO, capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        return next(line for line in done.stdout.splitlines() if "sidebands serve" in line)

    asked = shlex.split(serve_line("PORT=8123", "HOST=0.0.0.0"))
    assert asked[asked.index("--port") + 1] == "8123"
    assert asked[asked.index("--host") + 1] == "0.0.0.0"
    default = shlex.split(serve_line())
    assert (default[default.index("--host") + 1], default[default.index("--port") + 1]) == (
        "127.0.0.1", "8000")


def test_a_taken_port_is_one_line_naming_the_flag(tmp_path: Path) -> None:
    """A port another socket listens on: exit status 2 and one line naming `--port` and
    `make run PORT=`, no traceback, and no worker started."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        environ = {k: v for k, v in os.environ.items() if not k.startswith("SIDEBANDS_")}
        environ["PYTHONPATH"] = os.pathsep.join([str(REPO), environ.get("PYTHONPATH", "")])
        done = subprocess.run([sys.executable, "-m", "service.cli", "serve", "--host", "127.0.0.1",
                               "--port", str(port), "--workers", "1"], capture_output=True,
                              text=True, env=environ, cwd=REPO, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert f"port {port} on 127.0.0.1 is taken" in lines[0]
    assert "sidebands serve --port" in lines[0] and "make run PORT=" in lines[0]
    assert "Traceback" not in done.stderr and "Errno" not in done.stderr


def _write_module(folder: Path, name: str, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    path.write_text(text)
    return path


def test_kernel_cache_is_cold_until_every_cached_module_has_an_index(tmp_path: Path) -> None:
    """A module declaring `cache=True` with no numba index (`STEM.FUNC-LINE.pyXY.nbi`) beside it
    or under NUMBA_CACHE_DIR is a cold cache; modules without cached kernels do not count."""
    package = tmp_path / "pkg"
    _write_module(package, "plain", "x = 1\n")
    _write_module(package / "sub", "kernels", "@njit(cache=True)\ndef f(): pass\n")
    assert kernel_cache_cold([package], cache_dir="")
    index = package / "sub" / "__pycache__" / "kernels.f-1.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    assert not kernel_cache_cold([package], cache_dir="")
    # NUMBA_CACHE_DIR moves the cache: the index beside the module no longer counts.
    elsewhere = tmp_path / "numba-cache"
    elsewhere.mkdir()
    assert kernel_cache_cold([package], cache_dir=str(elsewhere))
    mirrored = elsewhere / "pkg_sub" / "kernels.f-1.py311.nbi"
    mirrored.parent.mkdir()
    mirrored.write_bytes(b"")
    assert not kernel_cache_cold([package], cache_dir=str(elsewhere))


def test_notices_say_compiling_once_and_never_after_ready() -> None:
    """A cold cache says the compile line at once, then ready; a warm one says only ready when
    ready comes first, and the timer's compile line after ready is dropped."""
    said: list[str] = []
    cold = StartupNotices(said.append, "READY", cold=True, after_s=3600)
    cold.arm()
    cold.compiling()  # the timer's turn: said once only
    cold.ready()
    assert said == [COMPILING_MESSAGE, "READY"]
    said.clear()
    warm = StartupNotices(said.append, "READY", cold=False, after_s=3600)
    warm.arm()
    warm.ready()
    warm.compiling()  # a timer firing late
    assert said == ["READY"]
    assert "compiling numerical kernels, first start only, about a minute" in COMPILING_MESSAGE


@pytest.mark.slow
def test_a_cold_start_says_it_compiles_then_ready_when_the_workers_are(tmp_path: Path) -> None:
    """With an empty numba cache (NUMBA_CACHE_DIR) the compile line comes before the ready
    line, the ready line only after the worker's warm-up, and health says ok at that line."""
    port = free_port()
    log = tmp_path / "serve.log"
    process = _serve(port, log, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    try:
        _curl_line(log, process)
        health = httpx.get(f"http://127.0.0.1:{port}/v1/health", timeout=10)
        assert health.status_code == 200 and health.json()["status"] == "ok", health.text
        lines = log.read_text(errors="replace").splitlines()
        compiling = [i for i, line in enumerate(lines) if "compiling numerical kernels" in line]
        warm = [i for i, line in enumerate(lines) if "worker 1 (pid" in line and "ready" in line]
        ready = [i for i, line in enumerate(lines) if "sidebands: ready on" in line]
        assert len(compiling) == 1 and len(ready) == 1 and warm, "\n".join(lines)
        assert compiling[0] < warm[0] < ready[0]
    finally:
        stop(process)
