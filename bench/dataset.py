"""Dataset throughput on dask.distributed: recordings per minute with 1 and 2 workers, the
parallel efficiency, and the wall time of 10,000 recordings on a 64-core cluster.

Run: ``.venv/bin/python bench/dataset.py [--count 8] [--duration 30] [--workers 1 2]``
(about 2 minutes on 2 idle cores with the defaults). Each worker count gets a fresh
``LocalCluster`` of single-threaded worker processes, warmed up first (every worker imports the
simulator and loads its compiled kernels: a start-up cost paid once per worker, not per
recording), then makes the same ``--count`` recordings (the same spec and seed, so the same
draws: random gear sets of 3-5 planets, ring or sun held, 300-600 Hz mesh, a planet, sun or ring
run-out, ``--duration`` s at 51.2 kHz, MCAP) into a new folder. Timed: from submitting the tasks
to the manifest written, so drawing, simulating, writing, hashing and the manifest all count.

Figures: recordings per minute per worker count; the speed-up of 2 workers over 1 (target
>= 1.7x on this 2-core machine); the per-recording cost on one worker (wall seconds), and the CPU
seconds the workers spent per recording (``time.process_time`` in each worker: what a recording
costs whatever else loads the machine); the
estimate for 10,000 recordings on 64 cores, ``10000 * cost / (64 * e)`` with ``e`` the parallel
efficiency per worker measured here (speed-up / workers): it assumes the cluster's cores are as
fast as these and that the efficiency holds at 64 workers (the tasks share nothing, so only the
scheduler's overhead, about 1 ms a task, and the shared file system's bandwidth could lower it).
A shorter ``--duration`` scales the cost by the simulated time; the integration is linear in it,
but the dropped start-up transient is integrated whatever the duration, so a short record
overstates the cost of a 30 s one.
Exits 0 whatever the outcome; PASS/FAIL per target.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH"))
                                           if p)

TARGET_SPEEDUP = 1.7
CLUSTER_RECORDINGS = 10_000
CLUSTER_CORES = 64
SAMPLE_RATE_HZ = 51_200.0


def bench_spec(count: int, duration_s: float, seed: int = 20240611):
    """The benchmark's dataset: random gear sets and faults, ``duration_s`` at 51.2 kHz."""
    from simulator.dataset import dataset_spec_from_dict

    return dataset_spec_from_dict({
        "dataset": {"count": count, "seed": seed, "healthy_fraction": 0.25},
        "gearset": {"sun_teeth": {"range": [20, 80]}, "planet_teeth": {"range": [17, 35]},
                    "n_planets": {"choice": [3, 4, 5]}, "fixed": {"choice": ["ring", "sun"]}},
        "operating": {"mesh_frequency_hz": {"range": [300.0, 600.0]}},
        "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": duration_s,
                   "noise_rms_m_s2": {"range": [0.0, 0.1]},
                   "speed_drift": {"range": [-0.02, 0.02]}},
        "faults": [
            {"member": "planet", "planet": "any", "runout_um": {"range": [5.0, 40.0]},
             "weight": 2},
            {"member": {"choice": ["sun", "ring"]}, "runout_um": {"range": [5.0, 40.0]}},
        ],
    }, "bench spec")


def _warm_up() -> None:
    """Import the simulator and load its kernels (a short simulation) on a worker."""
    from simulator import shipped_scenario, simulate_recording

    simulate_recording(shipped_scenario(), duration_s=0.05)


def _cpu_s() -> float:
    """CPU time of a worker process so far (s): what its work cost, whatever else loads the
    machine."""
    return time.process_time()


def measure(spec, workers: int, folder: Path) -> dict:
    """Make the dataset on a warmed-up local cluster of ``workers`` workers; timings."""
    from simulator.dataset import dask_client, generate_dataset

    t0 = time.perf_counter()
    with dask_client(workers=workers) as client:
        client.wait_for_workers(workers)
        client.run(_warm_up)
        t_start = time.perf_counter() - t0
        cpu0 = client.run(_cpu_s)
        t1 = time.perf_counter()
        result = generate_dataset(spec, folder, client=client)
        wall = time.perf_counter() - t1
        cpu1 = client.run(_cpu_s)
    cpu = sum(cpu1[w] - cpu0[w] for w in cpu1 if w in cpu0)
    return {"workers": workers, "wall_s": wall, "startup_s": t_start, "cpu_s": cpu,
            "per_minute": 60.0 * spec.dataset.count / wall, "failed": result.failed,
            "made": result.written}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=8, help="recordings per run (8)")
    parser.add_argument("--duration", type=float, default=30.0,
                        help="seconds per recording (30); shorter runs are scaled to it")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args(argv)
    spec = bench_spec(args.count, args.duration)
    runs = []
    with tempfile.TemporaryDirectory(prefix="sidebands-bench-dataset-") as tmp:
        for n in args.workers:
            runs.append(measure(spec, n, Path(tmp) / f"workers-{n}"))
            r = runs[-1]
            print(f"  {n} workers: {r['wall_s']:.1f} s for {args.count} recordings "
                  f"({r['made']} made, {r['failed']} failed; cluster start and warm-up "
                  f"{r['startup_s']:.1f} s, not counted)", file=sys.stderr, flush=True)
    scale = 30.0 / args.duration
    base = runs[0]
    cost_s = base["wall_s"] * base["workers"] / args.count  # worker-seconds per recording
    cpu_s = sum(r["cpu_s"] for r in runs) / (len(runs) * args.count)  # CPU-seconds per recording
    print(f"Dataset throughput: {args.count} recordings of {args.duration:g} s at 51.2 kHz "
          f"(MCAP), {os.cpu_count()} cores\n")
    print("| workers | wall (s) | recordings/min | recordings/min, 30 s records | speed-up |")
    print("|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['workers']} | {r['wall_s']:.1f} | {r['per_minute']:.1f} | "
              f"{r['per_minute'] / scale:.1f} | {base['wall_s'] / r['wall_s']:.2f}x |")
    print()
    if len(runs) > 1:
        two = next((r for r in runs if r["workers"] == 2), runs[1])
        speedup = base["wall_s"] / two["wall_s"] * base["workers"]
        ok = speedup >= TARGET_SPEEDUP
        print(f"Speed-up with {two['workers']} workers: {speedup:.2f}x (target >= "
              f"{TARGET_SPEEDUP}x): {'PASS' if ok else 'FAIL'}")
        efficiency = min(1.0, speedup / two["workers"])
    else:
        efficiency = 1.0
    cost_30, cpu_30 = cost_s * scale, cpu_s * scale
    print(f"Per-recording cost, one worker: {cost_s:.2f} s of wall time ({cost_30:.2f} s for a "
          f"30 s record: {30.0 / cost_30:.1f}x real time); CPU time in the workers "
          f"{cpu_s:.2f} s ({cpu_30:.2f} s for 30 s: {30.0 / cpu_30:.1f}x real time per core)")
    for label, cost in (("wall time on one worker", cost_30), ("CPU time", cpu_30)):
        hours = CLUSTER_RECORDINGS * cost / (CLUSTER_CORES * efficiency) / 3600.0
        print(f"Estimate from the {label}, {CLUSTER_RECORDINGS} recordings of 30 s on "
              f"{CLUSTER_CORES} cores at {100 * efficiency:.0f} % efficiency: {hours:.2f} h "
              f"({60 * hours:.0f} min)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
