"""Peak memory and time of read + diagnose against record length, beside ``np.fromfile``.

Issue 10 ("recordings of any length"): a record is read and diagnosed in pieces
(:func:`diagnostics.segmented.diagnose_segments`, through :func:`service.usecases.
diagnose_source`), so that peak memory stops growing with the record's length past the piece
size (``DiagnosisSettings.max_segment_samples``) and time grows linearly with it. Target: memory
flat past the piece size, time linear in length; a 10-minute record at 51.2 kHz (30.7 M samples)
diagnosed within 2 GB.

Case: the paper's gear set (Z_s/Z_p/Z_r = 80/30/140, four planets, ring fixed), carrier at
400/140 = 2.857 rev/s (mesh 400 Hz), a planet-1 run-out (3 % AM of its meshes), white noise of
:data:`NOISE_RMS_M_S2` (broadband SNR about 3 dB) and a once-per-revolution tachometer, sampled at
51.2 kHz. The record is *synthesised* from the kinematic window model of
``bench/independent_generator.py`` (Inalpolat & Kahraman 2010, Eq. 16-18), in blocks of
:data:`BLOCK_SAMPLES`, because simulating 30 minutes would take 10-15 minutes; its gear set and
operating point travel in the file (MCAP metadata, CSV side file).

For each length (1, 5, 10, 30 minutes; ``--quick``: 1 and 5) and format (MCAP, CSV), in a fresh
child process each (its peak memory its own: ``VmHWM``, see :func:`run_child`), one BLAS/numba
thread:

* baseline: ``np.fromfile`` of the same samples (acceleration and tachometer, float64) from a raw
  file written beside the recording;
* read + diagnose: ``service.usecases.diagnose_source(path)``, what ``sidebands diagnose`` runs;

with the wall time, the child's CPU time (user + system: on a shared machine the wall time
carries the other jobs' load, the CPU time much less), its peak resident set and the
attributed member. Files go to ``$TMPDIR`` (a 30-minute CSV is about 2.9 GB) and are deleted
after each length. Run: ``.venv/bin/python bench/long_records.py [--quick] [--json FILE]``
(about 25 minutes on 2 cores).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.independent_generator import (  # noqa: E402
    Machine,
    PlanetarySet,
    RunOut,
    pulse_train,
    transducer_signal,
)

SAMPLE_RATE_HZ = 51_200.0
MESH_FREQUENCY_HZ = 400.0
CARRIER_HZ = MESH_FREQUENCY_HZ / 140.0
NOISE_RMS_M_S2 = 0.5
AM_DEPTH = 0.03
SEED = 11
MINUTES = (1, 5, 10, 30)
QUICK_MINUTES = (1, 5)
FORMATS = ("mcap", "csv")
#: Samples synthesised at a time (the kinematic model's temporaries are ~20 arrays of a block).
BLOCK_SAMPLES = 1 << 20
#: The target of the issue for a 10-minute record.
TARGET_PEAK_MB = 2048.0

GEARSET = PlanetarySet.equally_spaced(80, 30, 140, 4, fixed="ring")
MACHINE = Machine(GEARSET)
FAULT = RunOut("planet", 1, am_depth=AM_DEPTH)


def gear_tables() -> dict:
    """The ``[gearset]``, ``[operating]`` and ``[sensor]`` tables of the synthesised gearbox."""
    return {
        "gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                    "fixed": "ring", "pressure_angle_deg": 22.5},
        "operating": {"mesh_frequency_hz": MESH_FREQUENCY_HZ, "sun_torque_nm": 500.0},
        "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "planet1_offset_deg": 0.0},
    }


def synthesise(n_samples: int, seed: int = SEED, fault: RunOut | None = FAULT,
               sample_rate_hz: float = SAMPLE_RATE_HZ, carrier_hz: float = CARRIER_HZ,
               noise_rms: float = NOISE_RMS_M_S2,
               block: int = BLOCK_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration (m/s^2) and tachometer (V) of the synthesised gearbox, built block by block.

    Constant carrier speed, tachometer pulse at carrier angle 0 (planet 1 entering the view),
    Gaussian noise drawn block by block from one generator (so the record does not depend on
    ``block`` except through the noise stream's split, which is not a statistical change).
    """
    accel = np.empty(n_samples)
    tacho = np.empty(n_samples)
    rng = np.random.default_rng(seed)
    period = period_samples(fault, sample_rate_hz, carrier_hz)
    clean_period = tacho_period = None
    if period is not None and period < n_samples:
        clean_period, tacho_period = _clean(0, period, fault, sample_rate_hz, carrier_hz)
    for first in range(0, n_samples, block):
        count = min(block, n_samples - first)
        if clean_period is None:
            clean, tach = _clean(first, count, fault, sample_rate_hz, carrier_hz)
        else:                           # the noise-free record repeats: tile one period
            idx = np.arange(first, first + count) % period
            clean, tach = clean_period[idx], tacho_period[idx]
        accel[first:first + count] = clean + rng.normal(0.0, noise_rms, count)
        tacho[first:first + count] = tach
    return accel, tacho


def period_samples(fault: RunOut | None, sample_rate_hz: float = SAMPLE_RATE_HZ,
                   carrier_hz: float = CARRIER_HZ) -> int | None:
    """Samples after which the noise-free record repeats exactly, or None.

    At a constant carrier speed with a whole number ``S`` of samples per carrier revolution
    (17 920 here), the signal's orders are whole (mesh, windows) except the fault's ``rho =
    p / q`` (14/3 for a planet of 80/30/140): it repeats every ``q`` revolutions.
    """
    per_rev = sample_rate_hz / carrier_hz
    if abs(per_rev - round(per_rev)) > 1e-9:
        return None
    q = 1 if fault is None else GEARSET.relative_order(fault.member).denominator
    return int(round(per_rev)) * q


def _clean(first: int, count: int, fault: RunOut | None, sample_rate_hz: float,
           carrier_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free acceleration and tachometer of samples ``first .. first + count - 1``."""
    t = np.arange(first, first + count, dtype=np.float64) / sample_rate_hz
    revs = carrier_hz * t
    accel = transducer_signal(MACHINE, fault, 2.0 * math.pi * revs)
    tacho = pulse_train(revs, np.full(count, carrier_hz), sample_rate_hz)
    return accel, tacho


def write_record(path: Path, minutes: float, seed: int = SEED,
                 fault: RunOut | None = FAULT) -> int:
    """Write ``minutes`` of the synthesised record to ``path`` (format from its extension),
    with its gear tables (MCAP metadata, CSV side file), and the raw float64 samples
    (acceleration then tachometer) to ``path`` + ``.f64``. Returns the samples per channel."""
    from diagnostics.recordings import Recording, write_recording

    n = int(round(minutes * 60.0 * SAMPLE_RATE_HZ))
    accel, tacho = synthesise(n, seed, fault)
    accel.flags.writeable = False
    tacho.flags.writeable = False
    record = Recording(SAMPLE_RATE_HZ, 0.0, accel, tacho, {}, gear_tables(),
                       {"faults": [] if fault is None else
                        [{"member": fault.member, "planet": fault.planet}]})
    write_recording(record, path)
    with open(str(path) + ".f64", "wb") as fh:
        accel.tofile(fh)
        tacho.tofile(fh)
    return n


# ------------------------------------------------------------------------------------------------
# the child processes
# ------------------------------------------------------------------------------------------------
_HWM = """
import resource
def hwm_mb():
    with open("/proc/self/status") as fh:
        return next(float(l.split()[1]) / 1024 for l in fh if l.startswith("VmHWM:"))
def cpu_s():
    use = resource.getrusage(resource.RUSAGE_SELF)
    return use.ru_utime + use.ru_stime
"""

_BASELINE = _HWM + """
import sys, time, json
import numpy as np
t0 = time.perf_counter()
x = np.fromfile(sys.argv[1])
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "cpu_s": cpu_s(), "samples": x.size // 2, "peak_mb": hwm_mb()}))
"""

_DIAGNOSE = _HWM + """
import sys, time, json
t0 = time.perf_counter()
from service.usecases import diagnose_source
result = diagnose_source(sys.argv[1])
wall = time.perf_counter() - t0
r = result.report
top = [r.attributions[0].source, r.attributions[0].planet] if r.attributions else None
print(json.dumps({"wall_s": wall, "cpu_s": cpu_s(), "peak_mb": hwm_mb(), "top": top,
                  "duration_s": r.record.duration_s, "revolutions": r.record.revolutions,
                  "warnings": list(r.warnings), "ambiguities": list(r.ambiguities)}))
"""


def run_child(code: str, path: Path) -> dict:
    """Run ``code`` with ``path`` in a fresh interpreter; its JSON line.

    Peak memory is the child's ``VmHWM`` (the high-water mark of its address space): Linux keeps
    ``ru_maxrss`` across ``fork`` + ``exec``, so a child of this process, which holds the
    synthesised record, would report this process's peak instead of its own.
    """
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code, str(path)], env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(minutes: float, fmt: str, folder: Path) -> dict:
    """Write one record, then time and measure the baseline and read + diagnose."""
    path = folder / f"long-{minutes:g}min.{fmt}"
    t0 = time.perf_counter()
    n = write_record(path, minutes)
    written_s = time.perf_counter() - t0
    size_mb = path.stat().st_size / 1e6
    run_child(_BASELINE, Path(str(path) + ".f64"))           # page cache warm for both sides
    base = run_child(_BASELINE, Path(str(path) + ".f64"))
    diag = run_child(_DIAGNOSE, path)
    return {"minutes": minutes, "format": fmt, "samples": n, "file_mb": size_mb,
            "write_s": written_s, "baseline": base, "diagnose": diag}


def table(rows: list[dict]) -> str:
    """The Markdown table: time per minute and memory against the 1-minute run of the format."""
    first = {}
    for r in rows:
        first.setdefault(r["format"], r)
    lines = ["| format | minutes | samples | file | np.fromfile: wall / peak | read + diagnose: "
             "wall / CPU / peak | CPU per minute | peak vs shortest | top attribution |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        d, b, f = r["diagnose"], r["baseline"], first[r["format"]]
        top = "healthy" if d["top"] is None else (
            d["top"][0] + ("" if d["top"][1] is None else f" {d['top'][1]}"))
        lines.append(
            f"| {r['format'].upper()} | {r['minutes']:g} | {r['samples'] / 1e6:.1f} M | "
            f"{r['file_mb']:.0f} MB | {b['wall_s']:.2f} s / {b['peak_mb']:.0f} MB | "
            f"{d['wall_s']:.1f} s / {d['cpu_s']:.1f} s / {d['peak_mb']:.0f} MB | "
            f"{d['cpu_s'] / r['minutes']:.2f} s | "
            f"{d['peak_mb'] / f['diagnose']['peak_mb']:.2f}x | {top} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1 and 5 minutes only")
    p.add_argument("--minutes", type=float, nargs="+", help="lengths to run (minutes)")
    p.add_argument("--formats", nargs="+", default=list(FORMATS), choices=FORMATS)
    p.add_argument("--json", help="also write the measurements to this file")
    args = p.parse_args(argv)
    lengths = args.minutes or (QUICK_MINUTES if args.quick else MINUTES)
    rows = []
    for minutes in lengths:
        for fmt in args.formats:
            folder = Path(tempfile.mkdtemp(prefix="sidebands-long-"))
            try:
                row = measure(minutes, fmt, folder)
            finally:
                shutil.rmtree(folder, ignore_errors=True)
            rows.append(row)
            d = row["diagnose"]
            print(f"{fmt} {minutes:g} min: {d['wall_s']:.1f} s, {d['peak_mb']:.0f} MB, "
                  f"top {d['top']}", flush=True)
    print()
    print(table(rows))
    ten = [r for r in rows if r["minutes"] == 10]
    for r in ten:
        ok = r["diagnose"]["peak_mb"] < TARGET_PEAK_MB and r["diagnose"]["top"] == ["planet", 1]
        print(f"10 min {r['format'].upper()}: peak {r['diagnose']['peak_mb']:.0f} MB "
              f"(target < {TARGET_PEAK_MB:.0f} MB), top {r['diagnose']['top']}: "
              f"{'PASS' if ok else 'FAIL'}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
