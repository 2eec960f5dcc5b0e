"""Throughput, latency, memory and start-up time of the HTTP service, against in-process diagnosis.

Targets (issue 9), on this two-core machine:

* with 4 concurrent clients at least :data:`TARGET_SCALING` times the single-client throughput;
* the HTTP path adds at most :data:`TARGET_OVERHEAD` to a single request's in-process time;
* p95 latency at 16 clients at most :data:`TARGET_P95_RATIO` times the p50 at one client.

Case: the bundled example ``examples/recordings/planet1-runout.mcap`` (10 s at 20 kHz, 1.1 MB; the
paper's 80/30/140 set with a 20 um planet-1 run-out, noise and tachometer), uploaded as it is to
``POST /v1/diagnoses`` (its MCAP metadata carries the gear set).

Measured in one run:

* in-process: ``read_recording`` + ``diagnose`` of the same file in this process, after a warm-up
  call, median of :data:`IN_PROCESS_RUNS` (one BLAS/numba thread, as a worker has); and, as the
  ceiling of any scaling, the throughput of two processes doing that over one process's (what
  the two cores give at the time of the run, other load included);
* over loopback: ``python -m service.http.server`` with its defaults (one worker per core), then
  for 1, 4 and 16 clients (threads, one keep-alive connection each) every client sends requests
  back to back until :data:`REQUESTS_PER_LEVEL` have been answered; throughput = answers / wall
  time, latency per request (p50, p95);
* memory: the resident set (``VmRSS``) of the server and of every process under it (the
  workers, multiprocessing's resource tracker), sampled every 50 ms during the 16-client load;
  the peak of the sum, and each process's peak;
* start-up: seconds from launching the server to ``/v1/health`` answering ``ok``, cold (numba
  cache in a fresh empty ``NUMBA_CACHE_DIR``: every worker compiles every kernel) and warm (the
  same cache directory again).

The machine is shared: load slows both sides of each ratio, which is why they are measured in the
same run. Run: ``.venv/bin/python bench/service.py [--json FILE]`` (2-4 minutes, most of it the
cold start). Exits 0 whatever the outcome and prints PASS/FAIL per target.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import socket  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from concurrent.futures import ThreadPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import httpx  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EXAMPLE = ROOT / "examples" / "recordings" / "planet1-runout.mcap"
LEVELS = (1, 4, 16)
REQUESTS_PER_LEVEL = {1: 20, 4: 40, 16: 64}
IN_PROCESS_RUNS = 9
TARGET_SCALING = 1.6
TARGET_OVERHEAD = 0.30
TARGET_P95_RATIO = 10.0
START_TIMEOUT_S = 600.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def server(env: dict[str, str] | None = None, *, one_address: bool = True,
           ) -> Iterator[tuple[str, subprocess.Popen, float]]:
    """Start the service; yields (url, process, seconds to ok); stops it at exit.

    No ``SIDEBANDS_*`` variable of this process is passed on, only ``env``. ``one_address``:
    every client of the bench comes from 127.0.0.1, so let one address hold every place (or the
    per-client limit, SIDEBANDS_MAX_REQUESTS_PER_CLIENT, would answer most of 16 clients 429);
    False serves at the defaults themselves.
    """
    port = free_port()
    environ = {k: v for k, v in os.environ.items()
               if not k.startswith("SIDEBANDS_") and not k.endswith("_NUM_THREADS")}
    if one_address:
        environ.update({"SIDEBANDS_MAX_REQUESTS_PER_CLIENT": "1000",
                        "SIDEBANDS_RESERVED_PLACES": "0"})
    environ.update(env or {})
    environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), environ.get("PYTHONPATH", "")])
    start = time.monotonic()
    process = subprocess.Popen([sys.executable, "-m", "service.http.server", "--host",
                                "127.0.0.1", "--port", str(port)], env=environ, cwd=ROOT,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}"
    try:
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"server exited with {process.returncode}")
            if time.monotonic() - start > START_TIMEOUT_S:
                raise RuntimeError("server did not become ready")
            with contextlib.suppress(httpx.HTTPError):
                r = httpx.get(f"{url}/v1/health", timeout=2)
                if r.status_code == 200:
                    break
            time.sleep(0.1)
        yield url, process, time.monotonic() - start
    finally:
        process.terminate()
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            process.kill()


def in_process_seconds() -> float:
    """Median time of reading and diagnosing the example here, kernels warm."""
    from diagnostics.diagnosis import diagnose, gear_context
    from diagnostics.recordings.file_io import read_recording

    def once() -> float:
        t = time.perf_counter()
        record = read_recording(EXAMPLE)
        diagnose(record, gear_context(record))
        return time.perf_counter() - t

    once()
    return statistics.median(once() for _ in range(IN_PROCESS_RUNS))


def _diagnose_repeatedly(runs: int) -> float:
    """Seconds for ``runs`` in-process diagnoses of the example, after one warm-up (in a pool
    process: the machine's own two-process scaling, for reference)."""
    from diagnostics.diagnosis import diagnose, gear_context
    from diagnostics.recordings.file_io import read_recording

    record = read_recording(EXAMPLE)
    diagnose(record, gear_context(record))
    start = time.perf_counter()
    for _ in range(runs):
        record = read_recording(EXAMPLE)
        diagnose(record, gear_context(record))
    return time.perf_counter() - start


def machine_scaling(runs: int = 8) -> float:
    """Throughput of two processes diagnosing in-process over that of one: what the cores give
    right now (other load on a shared machine lowers it), the ceiling for the service's."""
    import multiprocessing

    rates = []
    for procs in (1, 2):
        with multiprocessing.get_context("spawn").Pool(procs) as pool:
            seconds = pool.map(_diagnose_repeatedly, [runs] * procs)
        rates.append(procs * runs / max(seconds))
    return rates[1] / rates[0]


def load(url: str, clients: int, total: int, content: bytes) -> dict[str, float]:
    """``clients`` threads posting the example back to back until ``total`` answers."""
    latencies: list[float] = []
    lock = threading.Lock()
    remaining = [total]

    def client() -> None:
        with httpx.Client(base_url=url, timeout=300) as c:
            while True:
                with lock:
                    if remaining[0] == 0:
                        return
                    remaining[0] -= 1
                t = time.perf_counter()
                r = c.post("/v1/diagnoses", files={"file": (EXAMPLE.name, content)})
                elapsed = time.perf_counter() - t
                if r.status_code != 200 or r.json()["attributions"][0]["planet"] != 1:
                    raise RuntimeError(f"bad answer {r.status_code}: {r.text[:200]}")
                with lock:
                    latencies.append(elapsed)

    start = time.perf_counter()
    with ThreadPoolExecutor(clients) as pool:
        for f in [pool.submit(client) for _ in range(clients)]:
            f.result()
    wall = time.perf_counter() - start
    latencies.sort()
    return {"clients": clients, "requests": total, "throughput_per_s": total / wall,
            "p50_s": statistics.median(latencies),
            "p95_s": latencies[min(len(latencies) - 1, round(0.95 * (len(latencies) - 1)))]}


def descendants(pid: int) -> list[int]:
    """``pid`` and every process under it (from /proc/*/task/*/children)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        with contextlib.suppress(OSError):
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
    return out


def rss_mb(pid: int) -> float:
    with contextlib.suppress(OSError), open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


class MemorySampler(threading.Thread):
    """Peak resident set of a process tree, sampled every 50 ms."""

    def __init__(self, pid: int) -> None:
        super().__init__(daemon=True)
        self.pid = pid
        self.stop = threading.Event()
        self.peak_total = 0.0
        self.peaks: dict[int, float] = {}

    def run(self) -> None:
        while not self.stop.is_set():
            sizes = {p: rss_mb(p) for p in descendants(self.pid)}
            self.peak_total = max(self.peak_total, sum(sizes.values()))
            for p, mb in sizes.items():
                self.peaks[p] = max(self.peaks.get(p, 0.0), mb)
            time.sleep(0.05)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--no-cold", action="store_true",
                        help="skip the cold start (the slow part) when iterating")
    parser.add_argument("--worker-nice", type=int,
                        help="SIDEBANDS_WORKER_NICE for the server (default: the service's)")
    args = parser.parse_args()
    content = EXAMPLE.read_bytes()
    results: dict[str, object] = {"cores": os.cpu_count(), "record": EXAMPLE.name,
                                  "record_bytes": len(content)}

    inproc = in_process_seconds()
    results["in_process_s"] = inproc
    print(f"in-process read + diagnose of {EXAMPLE.name} (10 s at 20 kHz, "
          f"{len(content) / 1e6:.2f} MB): {1e3 * inproc:.0f} ms (median of {IN_PROCESS_RUNS})")
    ceiling = machine_scaling()
    results["machine_scaling_2_processes"] = ceiling
    print(f"the machine now: 2 processes diagnosing in-process = {ceiling:.2f}x the throughput "
          "of 1 (the ceiling of any scaling below)")

    with tempfile.TemporaryDirectory(prefix="sidebands-bench-numba-") as cache:
        env = {"NUMBA_CACHE_DIR": cache} if not args.no_cold else {}
        if args.worker_nice is not None:
            env["SIDEBANDS_WORKER_NICE"] = str(args.worker_nice)
        cold = float("nan")
        if not args.no_cold:
            with server(env) as (_, _, cold):
                pass
        with server(env) as (url, process, warm):
            levels = []
            sampler = None
            for clients in LEVELS:
                if clients == 16:
                    sampler = MemorySampler(process.pid)
                    sampler.start()
                row = load(url, clients, REQUESTS_PER_LEVEL[clients], content)
                levels.append(row)
                print(f"{clients:3d} client(s): {row['throughput_per_s']:5.2f} diagnoses/s, "
                      f"p50 {1e3 * row['p50_s']:6.0f} ms, p95 {1e3 * row['p95_s']:6.0f} ms "
                      f"({row['requests']} requests)")
            assert sampler is not None
            sampler.stop.set()
            sampler.join()
    results.update(levels=levels, start_cold_s=cold, start_warm_s=warm,
                   memory_peak_total_mb=sampler.peak_total,
                   memory_peak_per_process_mb=sorted(sampler.peaks.values(), reverse=True))
    print(f"server memory under 16 clients: peak {sampler.peak_total:.0f} MB resident in "
          f"{len(sampler.peaks)} processes (each at most: "
          f"{', '.join(f'{mb:.0f}' for mb in sorted(sampler.peaks.values(), reverse=True))} MB)")
    print(f"start to ok: cold (empty numba cache) {cold:.1f} s, warm {warm:.1f} s")

    by = {row["clients"]: row for row in levels}
    scaling = by[4]["throughput_per_s"] / by[1]["throughput_per_s"]
    overhead = by[1]["p50_s"] / inproc - 1.0
    p95_ratio = by[16]["p95_s"] / by[1]["p50_s"]
    results.update(scaling_4=scaling, http_overhead=overhead, p95_16_over_p50_1=p95_ratio)
    print(f"scaling with 4 clients = {scaling:.2f}x against the machine's {ceiling:.2f}x now: the "
          f"service reaches {100 * scaling / ceiling:.0f} % of what the cores gave")
    checks = [
        (f"4 clients / 1 client throughput = {scaling:.2f}x (target >= {TARGET_SCALING}x)",
         scaling >= TARGET_SCALING),
        (f"HTTP p50 at 1 client vs in-process = {100 * overhead:+.0f} % "
         f"(target <= +{100 * TARGET_OVERHEAD:.0f} %)", overhead <= TARGET_OVERHEAD),
        (f"p95 at 16 clients / p50 at 1 = {p95_ratio:.1f}x (target <= {TARGET_P95_RATIO:g}x)",
         p95_ratio <= TARGET_P95_RATIO),
    ]
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
