"""A 200 s record diagnosed in segments against its first 60 s diagnosed whole: the same report.

A record longer than ``DiagnosisSettings.max_segment_samples`` (2**23 samples, 164 s at
51.2 kHz) is diagnosed in segments and their reports combined field by field
(:data:`diagnostics.segmented.RULES`). What it says of the machine must be what a short record
of the same machine says: this script diagnoses a 200 s record at 51.2 kHz with the default
settings (two segments: 163.8 s and 36.2 s) and its first 60 s (one record, ``diagnose``), and
prints whether they agree on the report's fields (the set of keys), ``unjudged``,
``judged_members``, ``healthy_qualification``, ``record.speed_method``, ``record.speed_hz``
(within 0.5 %) and the attributed members.

Case: the paper's gear set of ``simulator/scenarios/paper-fig04-planet-am.toml`` (80/30/140,
four planets, ring fixed, mesh 400 Hz: carrier 2.857 rev/s), healthy and with its 20 um planet-1
run-out, once-per-revolution tachometer, broadband noise of :data:`NOISE_RMS_M_S2`.

Method (the record is *simulated, then tiled*): the simulator (``simulate_recording``) runs
:data:`SIMULATED_S` of the scenario without noise. At a constant speed of 17 920 samples per
carrier revolution every line of the record is a whole order except the planet's ``14/3``, so
the steady-state response repeats every 3 revolutions (53 760 samples); the whole periods after
the first (start-up transient left out) are tiled to 200 s, which keeps the phase of every line
continuous across the joins (the printed "join mismatch" is the RMS difference of two
consecutive periods over the signal's RMS). Gaussian noise is then drawn for the whole 200 s,
so that it does not repeat. The tachometer channel is tiled with it (whole revolutions).

Run: ``.venv/bin/python bench/long_report.py`` (about 2-3 minutes on one core; one BLAS/numba
thread). Exits 1 when a comparison fails.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from diagnostics.diagnosis import diagnose, gear_context  # noqa: E402
from diagnostics.recordings.recording import Recording  # noqa: E402
from diagnostics.report import DiagnosisReport  # noqa: E402
from diagnostics.segmented import diagnose_segments  # noqa: E402
from diagnostics.settings import DEFAULT_SETTINGS  # noqa: E402

SCENARIO_FILE = ROOT / "simulator" / "scenarios" / "paper-fig04-planet-am.toml"
SAMPLE_RATE_HZ = 51_200.0
LONG_S = 200.0
SHORT_S = 60.0
SIMULATED_S = 8.0
NOISE_RMS_M_S2 = 0.5
SEED = 7
#: Samples after which the noise-free steady state repeats: 3 carrier revolutions of 17 920.
PERIOD_SAMPLES = 3 * 17_920
SPEED_TOLERANCE = 0.005


def simulated(faulty: bool) -> Recording:
    """The scenario (healthy: its faults removed) simulated noise-free for SIMULATED_S."""
    from simulator.recording import simulate_recording
    from simulator.scenario import load_scenario

    scenario = load_scenario(SCENARIO_FILE)
    sensor = scenario.sensor.model_copy(update={
        "sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": SIMULATED_S, "noise_rms_m_s2": 0.0,
        "tachometer": True})
    update: dict = {"sensor": sensor}
    if not faulty:
        update["faults"] = ()
    return simulate_recording(scenario.model_copy(update=update))


def tiled(record: Recording, seconds: float, seed: int) -> tuple[Recording, float]:
    """The steady-state periods of ``record`` tiled to ``seconds``, with fresh noise; and the
    join mismatch (RMS difference of two consecutive periods over the signal's RMS)."""
    x, tach = record.acceleration_m_s2, record.tachometer_v
    periods = record.n_samples // PERIOD_SAMPLES - 1
    block = slice(PERIOD_SAMPLES, (periods + 1) * PERIOD_SAMPLES)
    a, b = x[PERIOD_SAMPLES:2 * PERIOD_SAMPLES], x[2 * PERIOD_SAMPLES:3 * PERIOD_SAMPLES]
    mismatch = float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a ** 2)))
    n = int(round(seconds * SAMPLE_RATE_HZ))
    reps = -(-n // (block.stop - block.start))
    accel = np.tile(x[block], reps)[:n]
    accel += np.random.default_rng(seed).normal(0.0, NOISE_RMS_M_S2, n)
    pulses = np.tile(tach[block], reps)[:n]
    return Recording(SAMPLE_RATE_HZ, 0.0, accel, pulses, {}, record.scenario,
                     record.ground_truth, "tiled-200s", "memory"), mismatch


def first(record: Recording, seconds: float) -> Recording:
    n = int(round(seconds * SAMPLE_RATE_HZ))
    return Recording(SAMPLE_RATE_HZ, 0.0, record.acceleration_m_s2[:n],
                     record.tachometer_v[:n], {}, record.scenario, record.ground_truth,
                     "first-60s", "memory")


def compare(long: DiagnosisReport, short: DiagnosisReport) -> list[tuple[str, bool, str]]:
    """(what, agree, the two values) of each comparison."""
    def members(r: DiagnosisReport) -> list:
        return [(a.source, a.planet) for a in r.attributions]

    speeds = long.record.speed_hz, short.record.speed_hz
    ratio = speeds[0] / speeds[1] - 1.0 if None not in speeds else float("nan")
    rows = [
        ("set of keys", _keys(long) == _keys(short), f"{len(_keys(long))} / {len(_keys(short))}"),
        ("unjudged", long.unjudged == short.unjudged,
         f"{[u.member for u in long.unjudged]} / {[u.member for u in short.unjudged]}"),
        ("judged_members", long.judged_members == short.judged_members,
         f"{list(long.judged_members)} / {list(short.judged_members)}"),
        ("healthy", long.healthy == short.healthy, f"{long.healthy} / {short.healthy}"),
        ("healthy_qualification", long.healthy_qualification == short.healthy_qualification,
         f"{long.healthy_qualification!r} / {short.healthy_qualification!r}"),
        ("record.speed_method", long.record.speed_method == short.record.speed_method,
         f"{long.record.speed_method} / {short.record.speed_method}"),
        ("record.speed_hz within 0.5 %", bool(abs(ratio) <= SPEED_TOLERANCE),
         f"{long.record.speed_hz} / {short.record.speed_hz} ({100 * ratio:+.4f} %)"),
        ("attributed members", members(long) == members(short),
         f"{members(long)} / {members(short)}"),
    ]
    return rows


def _keys(report: DiagnosisReport) -> set[str]:
    """Every key of the report's JSON, nested ones as dotted paths (a list's elements as
    ``[]``; the indicators' names are values, not fields, and are not descended into)."""
    out: set[str] = set()

    def walk(value: object, path: str) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                key = f"{path}.{k}" if path else k
                out.add(key)
                if key != "indicators":
                    walk(v, key)
        elif isinstance(value, list):
            for v in value:
                walk(v, f"{path}[]")

    walk(report.model_dump(mode="json"), "")
    return out


def main() -> int:
    ok = True
    print(f"max_segment_samples = {DEFAULT_SETTINGS.max_segment_samples} "
          f"({DEFAULT_SETTINGS.max_segment_samples / SAMPLE_RATE_HZ:.1f} s at "
          f"{SAMPLE_RATE_HZ:g} Hz)")
    for faulty in (False, True):
        name = "planet-1 run-out" if faulty else "healthy"
        start = time.perf_counter()
        sim = simulated(faulty)
        sim_s = time.perf_counter() - start
        record, mismatch = tiled(sim, LONG_S, SEED + faulty)
        context = gear_context(record)
        start = time.perf_counter()
        long = diagnose_segments(record, context).report
        long_s = time.perf_counter() - start
        start = time.perf_counter()
        short = diagnose(first(record, SHORT_S), context).report
        short_s = time.perf_counter() - start
        print(f"\n== {name}: simulated {SIMULATED_S:g} s in {sim_s:.1f} s, tiled to {LONG_S:g} s "
              f"(join mismatch {mismatch:.2e}); diagnosed {LONG_S:g} s in {long_s:.1f} s "
              f"({long.warnings[0].split(' of about')[0]}), first {SHORT_S:g} s in {short_s:.1f} s")
        for what, agree, values in compare(long, short):
            ok &= agree
            print(f"  {'agree' if agree else 'DIFFER':6}  {what}: {values}")
    print("\nPASS" if ok else "\nFAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
