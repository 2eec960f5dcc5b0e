"""Slow-loris against the service at its default settings: do dribbling clients hold it?

Method. Starts ``python -m service.http.server`` on a free loopback port with every
``SIDEBANDS_*`` setting at its default (the workers: the CPU count; 34 places on two cores), then
opens ``--dribblers`` connections (default 34, every place of a two-core machine), each from its
own loopback address (127.0.0.2 and up, so that the per-client limit does not refuse them: the
body's minimum rate must cut them), each sending the head of a multipart upload and then one body
byte every ``--interval`` s (default 20). ``--after`` s later (default 10) it sends the bundled
example recording as a normal upload from 127.0.0.1 and times its answer. It prints each
dribbler's status and the time from its connection to the answer, and the normal upload's.
A second phase does the same with every dribbler from one address (127.0.0.1): the per-client
limit answers most of them 429 at once.

Bounded: every client gives up after ``--give-up`` s (default 90) and the server is stopped at
the end, so a run takes about two minutes at most (most of it the server's warm-up). Loopback only.

    python bench/hostile.py [--dribblers 34] [--interval 20] [--after 10]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import select
import socket
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.service import server  # noqa: E402

EXAMPLE = ROOT / "examples" / "recordings" / "planet1-runout.mcap"
BOUNDARY = "B0undary"
BODY = (f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"file\"; "
        "filename=\"slow.csv\"\r\n\r\ntime_s,acceleration_m_s2\r\n").encode() + b"0" * 4096


def dribble(port: int, source: str, interval_s: float, give_up_s: float) -> tuple[int, float, str]:
    """One slow-loris upload; (status, seconds from connecting to the answer, detail)."""
    with socket.socket() as s:
        s.bind((source, 0))
        s.connect(("127.0.0.1", port))
        started = time.monotonic()
        s.sendall((f"POST /v1/diagnoses HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                   f"Content-Type: multipart/form-data; boundary={BOUNDARY}\r\n"
                   "Content-Length: 100000\r\n\r\n").encode())
        sent = 0
        while time.monotonic() - started < give_up_s:
            s.sendall(BODY[sent:sent + 1])
            sent += 1
            readable, _, _ = select.select([s], [], [], interval_s)
            if readable:
                data = b""
                s.settimeout(5)
                with contextlib.suppress(OSError):
                    while chunk := s.recv(65536):
                        data += chunk
                        if b"}" in data:
                            break
                seconds = time.monotonic() - started
                status = int(data.split(b" ", 2)[1]) if data else 0
                body = data.partition(b"\r\n\r\n")[2]
                try:
                    detail = json.loads(body)["detail"]
                except ValueError:
                    detail = body.decode(errors="replace")
                return status, seconds, detail
        return 0, time.monotonic() - started, "no answer"


def phase(url: str, sources: list[str], interval_s: float, after_s: float,
          give_up_s: float) -> None:
    port = int(url.rsplit(":", 1)[1])
    with ThreadPoolExecutor(len(sources) + 1) as pool:
        t0 = time.monotonic()
        futures = [pool.submit(dribble, port, src, interval_s, give_up_s) for src in sources]
        time.sleep(1.0)
        early = httpx.get(f"{url}/v1/health", timeout=10).json()["requests"]
        time.sleep(max(0.0, after_s - (time.monotonic() - t0)))
        held = httpx.get(f"{url}/v1/health", timeout=10).json()["requests"]
        sent_at = time.monotonic() - t0
        start = time.monotonic()
        with httpx.Client(timeout=give_up_s) as c:
            r = c.post(f"{url}/v1/diagnoses",
                       files={"file": (EXAMPLE.name, EXAMPLE.read_bytes())})
        normal = time.monotonic() - start
        results = [f.result() for f in futures]
    by_status: dict[int, list[float]] = {}
    for status, seconds, _ in results:
        by_status.setdefault(status, []).append(seconds)
    print(f"  requests in the service 1 s after the dribblers: {early}; when the normal upload "
          f"was sent: {held}")
    print(f"  normal upload sent at {sent_at:.1f} s: {r.status_code} in {normal * 1000:.0f} ms")
    for status, times in sorted(by_status.items()):
        print(f"  dribblers answered {status}: {len(times)}, after {min(times):.2f} s (first) / "
              f"{statistics.median(times):.2f} s (median) / {max(times):.2f} s (last)")
    details = {d.split(":")[0] if "too slowly" in d else d for s, _, d in results if s}
    for d in sorted(details):
        print(f"    detail: {d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dribblers", type=int, default=34)
    parser.add_argument("--interval", type=float, default=20.0, help="s between dribbled bytes")
    parser.add_argument("--after", type=float, default=10.0,
                        help="s after the dribblers when the normal upload is sent")
    parser.add_argument("--give-up", type=float, default=90.0)
    args = parser.parse_args()
    with server(one_address=False) as (url, _, ready_s):
        health = httpx.get(f"{url}/v1/health", timeout=10).json()
        print(f"server at defaults, ok after {ready_s:.1f} s: {health['workers']} workers")
        print(f"phase 1: {args.dribblers} dribblers from {args.dribblers} addresses, 1 byte / "
              f"{args.interval:g} s")
        phase(url, [f"127.0.0.{2 + i}" for i in range(args.dribblers)], args.interval,
              args.after, args.give_up)
        print(f"phase 2: {args.dribblers} dribblers from 127.0.0.1 (the normal upload's address)")
        phase(url, ["127.0.0.1"] * args.dribblers, args.interval, args.after, args.give_up)


if __name__ == "__main__":
    main()
