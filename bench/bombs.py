"""Hostile files and requests against the served app at its default settings: status, time,
worker peak and retained memory of each.

Inputs (built by ``tests/hostile_files.py``, each from a few kB to 39 MB): zstd and lz4 MCAP
chunk bombs of 3 GiB (declared, and lying about their size), a MAT v5 variable of 1 GB zeros
(zlib), a v7.3 (HDF5) file declaring 1e10 samples, a TDMS file listing 1.5 M channels, an MCAP
file whose scenario metadata nests 100 000 deep; a gear-set field with a 5000-digit integer,
JSON nested 5000 deep and TOML nested 50 000 deep; ``/v1/modes`` bodies with the same integer and
depth; a multipart body with a 1000-character boundary.

Measured per input, one request at a time, against ``python -m service.http.server`` with its
defaults (one worker per core, 64 MB bodies) started as ``bench/service.py`` starts it:

* status and seconds from sending to the whole answer;
* worker peak: the largest ``VmHWM`` of the workers over their resident size before the
  request, after resetting ``VmHWM`` (``5`` to ``/proc/PID/clear_refs``): what the request
  added at its worst;
* retained: the largest worker ``VmRSS`` 0.5 s after the answer over that size before.

Targets: every status 4xx, within 5 s, peak <= 512 MB, retained <= 50 MB. Run:
``.venv/bin/python bench/bombs.py [--json FILE]`` (about a minute). Exits 0 whatever the
outcome and prints PASS/FAIL per input.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.service import descendants, server  # noqa: E402
from tests import hostile_files as hostile  # noqa: E402
from tests.service.http.conftest import GEARSETS  # noqa: E402

PEAK_MB, RETAINED_MB, SECONDS = 512.0, 50.0, 5.0
GEARSET = json.dumps(GEARSETS["paper"])
CSV = ("time_s,acceleration_m_s2\n" + "".join(f"{i / 1000:.3f},0.5\n" for i in range(3000))
       ).encode()


def _status(pid: int, key: str) -> float:
    with open(f"/proc/{pid}/status") as fh:
        return next(int(line.split()[1]) / 1024 for line in fh if line.startswith(key))


def _workers(pid: int) -> list[int]:
    out = []
    for p in descendants(pid)[1:]:
        with contextlib.suppress(OSError), open(f"/proc/{p}/cmdline", "rb") as fh:
            if b"resource_tracker" not in fh.read():
                out.append(p)
    return out


def measure(url: str, pid: int, send: Callable[[str], httpx.Response]) -> dict:
    """One request: status, seconds, worker peak and retained MB over the size before."""
    before = {}
    for w in _workers(pid):
        with open(f"/proc/{w}/clear_refs", "w") as fh:
            fh.write("5")
        before[w] = _status(w, "VmRSS:")
    start = time.monotonic()
    r = send(url)
    seconds = time.monotonic() - start
    time.sleep(0.5)
    peak = retained = 0.0
    for w, idle in before.items():
        with contextlib.suppress(OSError, StopIteration):
            peak = max(peak, _status(w, "VmHWM:") - idle)
            retained = max(retained, _status(w, "VmRSS:") - idle)
    detail = r.json().get("detail", "") if r.headers.get("content-type", "").startswith(
        "application/json") else ""
    return {"status": r.status_code, "seconds": round(seconds, 2), "peak_mb": round(peak, 1),
            "retained_mb": round(retained, 1), "detail": str(detail)[:160]}


def _upload(name: str, content: bytes, fields: dict[str, str]) -> Callable[[str], httpx.Response]:
    return lambda url: httpx.post(f"{url}/v1/diagnoses", files={"file": (name, content)},
                                  data={"gearset": GEARSET, **fields}, timeout=120)


def _gearset(text: str) -> Callable[[str], httpx.Response]:
    return lambda url: httpx.post(f"{url}/v1/diagnoses", files={"file": ("r.csv", CSV)},
                                  data={"gearset": text}, timeout=120)


def _body(route: str, text: str) -> Callable[[str], httpx.Response]:
    return lambda url: httpx.post(f"{url}{route}", content=text.encode(), timeout=120,
                                  headers={"content-type": "application/json"})


def _boundary(n: int) -> Callable[[str], httpx.Response]:
    b = "b" * n
    body = (f"--{b}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"r.csv\"\r\n\r\n"
            ).encode() + CSV + f"\r\n--{b}--\r\n".encode()
    return lambda url: httpx.post(f"{url}/v1/diagnoses", content=body, timeout=120,
                                  headers={"content-type": f"multipart/form-data; boundary={b}"})


def cases(tmp: Path) -> dict[str, Callable[[str], httpx.Response]]:
    rate = {"sample_rate_hz": "1000"}
    return {
        "MCAP zstd bomb, 3 GiB declared": _upload("a.mcap", hostile.mcap_chunk_bomb("zstd"), {}),
        "MCAP zstd bomb, 3 GiB lying": _upload(
            "b.mcap", hostile.mcap_chunk_bomb("zstd", declared=False), {}),
        "MCAP lz4 bomb, 3 GiB declared": _upload("c.mcap", hostile.mcap_chunk_bomb("lz4"), {}),
        "MCAP lz4 bomb, 3 GiB lying": _upload(
            "d.mcap", hostile.mcap_chunk_bomb("lz4", declared=False), {}),
        "MAT v5 zlib bomb, 1 GB": _upload("e.mat", hostile.mat_v5_bomb(), rate),
        "HDF5 declaring 1e10 samples": _upload(
            "f.mat", hostile.hdf5_declaring(tmp / "f.mat").read_bytes(), rate),
        "TDMS, 1.5 M objects": _upload("g.tdms", hostile.tdms_objects(), rate),
        "MCAP scenario nested 100 000 deep": _upload("h.mcap", hostile.mcap_deep_metadata(), {}),
        "gearset: 5000-digit integer": _gearset(hostile.long_integer_json(5000)),
        "gearset: JSON nested 5000 deep": _gearset(hostile.deep_json(5000)),
        "gearset: TOML nested 50 000 deep": _gearset(hostile.deep_toml(50_000)),
        "/v1/modes: 5000-digit integer": _body("/v1/modes", hostile.long_integer_json(5000)),
        "/v1/modes: JSON nested 5000 deep": _body("/v1/modes", hostile.deep_json(5000)),
        "multipart boundary of 1000 characters": _boundary(1000),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp, server() as (url, process, ready_s):
        print(f"server ready in {ready_s:.1f} s; workers {_workers(process.pid)}")
        print(f"{'input':40s} {'status':>6s} {'s':>6s} {'peak MB':>8s} {'kept MB':>8s}")
        for name, send in cases(Path(tmp)).items():
            m = measure(url, process.pid, send)
            ok = (400 <= m["status"] < 500 and m["seconds"] <= SECONDS
                  and m["peak_mb"] <= PEAK_MB and m["retained_mb"] <= RETAINED_MB)
            m["pass"] = ok
            results[name] = m
            print(f"{name:40s} {m['status']:6d} {m['seconds']:6.2f} {m['peak_mb']:8.1f} "
                  f"{m['retained_mb']:8.1f}  {'PASS' if ok else 'FAIL'}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
