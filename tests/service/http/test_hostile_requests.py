"""Hostile uploads and bodies against a served app at default settings (64 MB bodies, one worker
per core): each refused with a 4xx and a ``detail`` that names the bound, never a 5xx, while
the workers' peak stays within 512 MB of their idle size and their size after the answer
within 50 MB of it. The files are built by tests/hostile_files.py.

A worker's peak is read from the kernel (``VmHWM`` in ``/proc/PID/status``) after it was reset
(``5`` written to ``/proc/PID/clear_refs``), so it is the peak of this request alone.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import psutil
import pytest

from tests import hostile_files as hostile
from tests.service.http.conftest import GEARSETS, Server, running_server

PEAK_BOUND = 512 * 2**20
RETAINED_BOUND = 50 * 2**20
GEARSET_FIELD = json.dumps(GEARSETS["paper"])
CSV = ("time_s,acceleration_m_s2\n" + "".join(f"{i / 1000:.3f},0.5\n" for i in range(3000))
       ).encode()


@pytest.fixture(scope="module")
def default_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """The service at its default settings (no keys, so the requests are the attacker's)."""
    with running_server(tmp_path_factory.mktemp("hostile"), SIDEBANDS_WORKERS="2") as s:
        yield s


def workers(server: Server) -> list[psutil.Process]:
    """The pool's worker processes (spawned children running the worker loop)."""
    found = []
    for child in psutil.Process(server.process.pid).children():
        with contextlib.suppress(psutil.Error):
            if "resource_tracker" not in " ".join(child.cmdline()):
                found.append(child)
    return found


def _status(pid: int, key: str) -> int:
    with open(f"/proc/{pid}/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key))


@contextlib.contextmanager
def worker_memory(server: Server) -> Iterator[dict[str, int]]:
    """Yields a dict filled at exit with the largest ``peak_over_idle`` and ``retained`` (bytes)
    of the workers that lived through the block."""
    before = {}
    for w in workers(server):
        with open(f"/proc/{w.pid}/clear_refs", "w") as fh:
            fh.write("5")  # reset VmHWM to the current resident size
        before[w.pid] = _status(w.pid, "VmRSS:")
    out: dict[str, int] = {}
    yield out
    peaks, kept = [], []
    for pid, idle in before.items():
        with contextlib.suppress(FileNotFoundError, StopIteration):
            peaks.append(_status(pid, "VmHWM:") - idle)
            kept.append(_status(pid, "VmRSS:") - idle)
    out["peak_over_idle"], out["retained"] = max(peaks), max(kept)
    out["workers_left"] = len(kept)


def _refused(r: httpx.Response, *words: str) -> str:
    assert 400 <= r.status_code < 500, (r.status_code, r.text)
    detail = r.json()["detail"]
    for word in words:
        assert word in detail, detail
    return detail


def _bomb(name: str, tmp: Path) -> tuple[bytes, dict[str, str], tuple[str, ...]]:
    """The hostile file ``name``: its bytes, the form fields it is sent with, the words its
    ``detail`` must hold."""
    rate = {"sample_rate_hz": "1000"}
    builders = {
        "zstd.mcap": (lambda: hostile.mcap_chunk_bomb("zstd"), {}, ("decompression bomb",)),
        "lz4.mcap": (lambda: hostile.mcap_chunk_bomb("lz4"), {}, ("decompression bomb",)),
        "lying-zstd.mcap": (lambda: hostile.mcap_chunk_bomb("zstd", declared=False), {},
                            ("inflates to more than",)),
        "bomb.mat": (hostile.mat_v5_bomb, rate, ("decompression bomb",)),
        "declare.mat": (lambda: hostile.hdf5_declaring(tmp / "declare.mat").read_bytes(), rate,
                        ("80000000000 bytes",)),
        "flood.tdms": (hostile.tdms_objects, rate, ("1500000 objects",)),
        "deep.mcap": (hostile.mcap_deep_metadata, {}, ("nests more than 64 levels",)),
    }
    build, fields, words = builders[name]
    return build(), fields, words


BOMBS = ["zstd.mcap", "lz4.mcap", "lying-zstd.mcap", "bomb.mat", "declare.mat", "flood.tdms",
         "deep.mcap"]


@pytest.mark.slow
@pytest.mark.parametrize("name", BOMBS)
def test_hostile_files_are_refused_4xx_in_bounded_worker_memory(
        default_server: Server, tmp_path: Path, name: str) -> None:
    content, fields, words = _bomb(name, tmp_path)
    with worker_memory(default_server) as memory:
        r = httpx.post(f"{default_server.url}/v1/diagnoses", files={"file": (name, content)},
                       data={"gearset": GEARSET_FIELD, **fields}, timeout=60)
    _refused(r, *words)
    assert r.status_code == 422
    assert memory["workers_left"] >= 1
    assert memory["peak_over_idle"] <= PEAK_BOUND, memory
    assert memory["retained"] <= RETAINED_BOUND, memory


@pytest.mark.slow
@pytest.mark.parametrize("gearset, words", [
    (hostile.long_integer_json(5000), ("more than 100 digits",)),
    (hostile.deep_json(5000), ("nests more than 64 levels",)),
    (hostile.deep_toml(50_000), ("nests more than 64 levels",)),
    ("[gearset]\nsun_teeth = 1" + "0" * 5000 + "\n", ("more than 100 digits",)),
], ids=["integer-json", "deep-json", "deep-toml", "integer-toml"])
def test_hostile_gearset_fields_are_refused_422(default_server: Server, gearset: str,
                                                words: tuple[str, ...]) -> None:
    r = httpx.post(f"{default_server.url}/v1/diagnoses", files={"file": ("r.csv", CSV)},
                   data={"gearset": gearset}, timeout=60)
    assert r.status_code == 422
    _refused(r, "gearset", *words)


@pytest.mark.slow
@pytest.mark.parametrize("route", ["/v1/modes", "/v1/simulations"])
@pytest.mark.parametrize("body, words", [
    ('{"gearset": {"sun_teeth": 1' + "0" * 5000 + "}}", ("more than 100 digits",)),
    ('{"gearset": ' + "[" * 5000 + "]" * 5000 + "}", ("nests more than 64 levels",)),
], ids=["integer", "deep"])
def test_hostile_scenario_bodies_are_refused_400(default_server: Server, route: str, body: str,
                                                 words: tuple[str, ...]) -> None:
    r = httpx.post(f"{default_server.url}{route}", content=body.encode(),
                   headers={"content-type": "application/json"}, timeout=60)
    assert r.status_code == 400
    _refused(r, "body", *words)


@pytest.mark.slow
def test_a_1000_character_boundary_is_refused_400(default_server: Server) -> None:
    boundary = "b" * 1000
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"r.csv\""
            f"\r\n\r\n").encode() + CSV + f"\r\n--{boundary}--\r\n".encode()
    r = httpx.post(f"{default_server.url}/v1/diagnoses", content=body, timeout=60,
                   headers={"content-type": f"multipart/form-data; boundary={boundary}"})
    assert r.status_code == 400
    _refused(r, "1000 characters", "at most 70")
