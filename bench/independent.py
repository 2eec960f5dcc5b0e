"""The project's diagnosis scored on records it did not make (issue 11, item 5).

Run: ``.venv/bin/python bench/independent.py [--seed N] [--quick] [--count K] [--workers W]
[--dump results.json] [--code DIR] [--keep DIR]`` (default 300 records, about 15 min on 2 cores;
``--quick`` 40 records, about 2 min). Exits 0 whatever the outcome; prints the table by record
class and the pooled figures of the issue's targets.

Records come from ``bench/independent_generator.py``, the kinematic window model written apart
from the simulator (no shared code). Each record is written as the project's CSV with a gear-set
TOML (``[gearset]``, ``[operating] mesh_frequency_hz`` (the record's mean), ``[sensor]
planet1_offset_deg`` when there is a carrier tachometer) and diagnosed through the command line,
``sidebands diagnose REC.csv --gearset G.toml --json [--baseline B.csv]`` in a subprocess, so the
bench does not depend on the diagnosis's internal API. ``--code DIR`` diagnoses with another
checkout's code (``PYTHONPATH=DIR``; default this one).

Population (one seeded draw, every value below uniform unless stated):

* Gear set: a random standard set (``Z_r = Z_s + 2 Z_p``) of 3-6 planets on the assembly grid,
  ring fixed (75 %) or sun fixed, planets equally spaced (60 %) or moved a few grid steps off
  (planet tips clear; first-order families at least 0.1 order apart, so 20 revolutions separate
  them); mesh order 40-170.
* Machine: 1-3 mesh harmonics (``A_1`` 0.5-5 m/s^2, ``A_2/A_1`` 0.2-0.6, ``A_3/A_1`` 0.05-0.3), random
  waveform phases, sun-mesh path gain 0.2-0.7 of the ring mesh's, random sun-to-ring mesh phase,
  ``planet1_offset_deg`` 0-360.
* Record: 20 kHz; short (75 %, 20-40 carrier revolutions) or long (100-160, at most 40 s); mesh
  frequency 300-1200 Hz (long records: raised as the 40 s cap needs);
  speed drift within +/-1 %; random start angle; broadband SNR 10-30 dB; tachometer on the carrier
  (80 %), none (10 %, the mean speed declared) or on the input shaft (10 %, once per turn;
  declared in ``[sensor] tachometer_shaft``, which today's diagnosis ignores).
* Fault: healthy (25 %; a third of them with a healthy baseline), a planet run-out on its own
  meshes (22 %) or shared by torque balance (13 %), a run-out of the rotating central gear (sun
  with the ring fixed, ring with the sun fixed; 22 %), a run-out of the held gear (18 %), judged
  against a healthy baseline of the same machine (own noise, drift and start angle) and also
  diagnosed without one. AM depth 2-5 %; 30 % also carry a phase modulation of 0.01-0.04 rad.

Scoring, per record: *correct* when the attributed members are exactly the true one; *missed*
when nothing is attributed; *wrong member* when any attributed member is not the true one (also
when the true one is attributed too); *false alarm* when a healthy record gets an attribution;
*refused* when the command exits non-zero. Planet named: among planet faults attributed to the
planet with a carrier tachometer, the planet number against the truth. The target region is a
fault whose strongest fault line stands at least 12 dB over the per-bin noise, or whose family's
summed power stands 20 dB over it (the generator's ideal detector, from the exact spectrum).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from pathlib import Path  # noqa: E402
from statistics import median  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from class_table import Scored, class_tables  # noqa: E402
from independent_generator import (  # noqa: E402
    Acquisition,
    Machine,
    PlanetarySet,
    RunOut,
    gearset_tables,
    generate,
    random_gearset,
    write_csv,
    write_toml,
)

ROOT = Path(__file__).resolve().parents[1]
SEED = 20240611
COUNT = 300
QUICK_COUNT = 40
WORKERS = 2
SAMPLE_RATE_HZ = 20_000.0
SHORT_REVS = (20.0, 40.0)
LONG_REVS = (100.0, 160.0)
LONG_MAX_S = 40.0
MESH_HZ = (300.0, 1200.0)
SNR_DB = (10.0, 30.0)
AM_DEPTH = (0.02, 0.05)
PM_RAD = (0.01, 0.04)
PM_SHARE = 0.3
DRIFT_MAX = 0.01
#: Fault kinds and their shares of the population.
KINDS = {"healthy": 0.25, "planet-own": 0.22, "planet-torque": 0.13, "rotating-gear": 0.22,
         "held-gear": 0.18}
HEALTHY_BASELINE_SHARE = 1.0 / 3.0
TACHS = {"carrier": 0.8, "none": 0.1, "input": 0.1}
#: The issue's target region (dB over the per-bin noise).
TARGET_LINE_DB = 12.0
TARGET_FAMILY_DB = 20.0
DIAGNOSE_TIMEOUT_S = 900


# ------------------------------------------------------------------------------------------------
# the population
# ------------------------------------------------------------------------------------------------
def _pick(rng: np.random.Generator, shares: dict[str, float]) -> str:
    names = list(shares)
    p = np.asarray([shares[n] for n in names])
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def draw_specs(seed: int, count: int, drift_max: float = DRIFT_MAX,
               window_width: tuple[float, float] = (1.0, 1.0)) -> list[dict[str, Any]]:
    """``count`` record specifications (plain JSON values), drawn from one seeded generator.

    ``drift_max`` and ``window_width`` (range of the planet-pass window's width over 2 pi/N) scale
    draws without changing the others: the same seed gives the same records otherwise.
    """
    rng = np.random.default_rng(seed)
    specs = []
    for index in range(count):
        n = int(rng.integers(3, 7))
        fixed = "ring" if rng.random() < 0.75 else "sun"
        equal = bool(rng.random() < 0.6)
        try:
            gs = random_gearset(rng, n, fixed, equal)
        except RuntimeError:
            gs = random_gearset(rng, n, fixed, True)
            equal = True
        kind = _pick(rng, KINDS)
        length = "long" if rng.random() < 0.25 else "short"
        revs = float(rng.uniform(*(LONG_REVS if length == "long" else SHORT_REVS)))
        mesh_lo = MESH_HZ[0] if length == "short" else max(MESH_HZ[0], revs / LONG_MAX_S * gs.mesh_order)
        mesh_hz = float(rng.uniform(mesh_lo, max(mesh_lo, MESH_HZ[1])))
        harmonics = int(rng.integers(1, 4))
        amps = [float(rng.uniform(0.5, 5.0))]
        amps += [amps[0] * float(rng.uniform(0.2, 0.6)), amps[0] * float(rng.uniform(0.05, 0.3))]
        # The highest harmonic must stay below ~0.4 fs with its window sidebands.
        while harmonics > 1 and harmonics * mesh_hz * (1 + 3.0 * n / gs.mesh_order) > 0.4 * SAMPLE_RATE_HZ:
            harmonics -= 1
        member = planet = None
        if kind.startswith("planet"):
            member, planet = "planet", int(rng.integers(1, n + 1))
        elif kind == "rotating-gear":
            member = gs.input_member
        elif kind == "held-gear":
            member = gs.fixed
        spec = {
            "index": index, "seed": int(rng.integers(2**31)),
            "sun_teeth": gs.sun_teeth, "planet_teeth": gs.planet_teeth,
            "ring_teeth": gs.ring_teeth, "planet_ticks": list(gs.planet_ticks), "fixed": fixed,
            "n_planets": n, "spacing": gs.spacing, "set_label": gs.label(),
            "kind": kind, "member": member, "planet": planet,
            "am_depth": float(rng.uniform(*AM_DEPTH)),
            "pm_rad": float(rng.uniform(*PM_RAD)) if rng.random() < PM_SHARE else 0.0,
            "fault_angle_rad": float(rng.uniform(0, 2 * math.pi)),
            "length": length, "revolutions": revs, "mesh_hz": mesh_hz,
            "carrier_hz": mesh_hz / gs.mesh_order,
            "drift": drift_max * float(rng.uniform(-1.0, 1.0)),
            "start_angle_rad": float(rng.uniform(0, 2 * math.pi)),
            "snr_db": float(rng.uniform(*SNR_DB)),
            "tach": _pick(rng, TACHS),
            "input_phase_rad": float(rng.uniform(0, 2 * math.pi)),
            "mesh_amplitudes": amps[:harmonics],
            "ring_phases": [float(x) for x in rng.uniform(0, 2 * math.pi, harmonics)],
            "sun_phases": [float(x) for x in rng.uniform(0, 2 * math.pi, harmonics)],
            "sun_gain": float(rng.uniform(0.2, 0.7)),
            "sun_ring_phase_rad": float(rng.uniform(0, 2 * math.pi)),
            "planet1_offset_deg": float(rng.uniform(0, 360)),
            "baseline": kind == "held-gear" or (kind == "healthy"
                                                and bool(rng.random() < HEALTHY_BASELINE_SHARE)),
            "baseline_seed": int(rng.integers(2**31)),
            "baseline_drift": drift_max * float(rng.uniform(-1.0, 1.0)),
            "baseline_start_rad": float(rng.uniform(0, 2 * math.pi)),
        }
        lo, hi = window_width
        spec["window_width"] = lo + (hi - lo) * float(rng.random())
        specs.append(spec)
    return specs


def with_kind(spec: dict[str, Any], kind: str) -> dict[str, Any]:
    """The same record with another fault kind (planet faults on planet ``index mod N + 1``)."""
    fixed = spec["fixed"]
    rotating = "sun" if fixed == "ring" else "ring"
    member = {"healthy": None, "planet-own": "planet", "planet-torque": "planet",
              "rotating-gear": rotating, "held-gear": fixed}[kind]
    planet = spec["index"] % spec["n_planets"] + 1 if member == "planet" else None
    return {**spec, "kind": kind, "member": member, "planet": planet,
            "baseline": kind == "held-gear" or (kind == "healthy" and spec["baseline"])}


def build(spec: dict[str, Any]) -> tuple[Machine, RunOut | None, Acquisition]:
    """The generator's objects for one specification."""
    gs = PlanetarySet(spec["sun_teeth"], spec["planet_teeth"], spec["ring_teeth"],
                      tuple(spec["planet_ticks"]), spec["fixed"])
    machine = Machine(gs, tuple(spec["mesh_amplitudes"]), tuple(spec["ring_phases"]),
                      tuple(spec["sun_phases"]), sun_mesh_gain=spec["sun_gain"],
                      sun_ring_phase_rad=spec["sun_ring_phase_rad"],
                      planet1_offset_deg=spec["planet1_offset_deg"],
                      window_width_factor=spec.get("window_width", 1.0))
    fault = None
    if spec["member"] is not None:
        fault = RunOut(spec["member"], spec["planet"], spec["am_depth"], spec["pm_rad"],
                       spec["fault_angle_rad"],
                       "torque" if spec["kind"] == "planet-torque" else "own")
    acq = Acquisition(carrier_hz=spec["carrier_hz"], revolutions=spec["revolutions"],
                      sample_rate_hz=SAMPLE_RATE_HZ, speed_drift=spec["drift"],
                      start_angle_rad=spec["start_angle_rad"],
                      tachometer=None if spec["tach"] == "none" else spec["tach"],
                      input_phase_rad=spec["input_phase_rad"], seed=spec["seed"])
    return machine, fault, acq


# ------------------------------------------------------------------------------------------------
# one record
# ------------------------------------------------------------------------------------------------
def _diagnose(cmd: list[str], env: dict[str, str], record: Path, gearset: Path,
              baseline: Path | None) -> dict[str, Any]:
    args = [*cmd, "diagnose", str(record), "--gearset", str(gearset), "--json"]
    if baseline is not None:
        args += ["--baseline", str(baseline)]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(args, capture_output=True, text=True, env=env,
                              timeout=DIAGNOSE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return {"exit": None, "error": f"timed out after {DIAGNOSE_TIMEOUT_S} s",
                "elapsed_s": time.perf_counter() - t0}
    out: dict[str, Any] = {"exit": proc.returncode, "elapsed_s": time.perf_counter() - t0}
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        out["error"] = lines[-1] if lines else f"exit {proc.returncode}"
        return out
    report = json.loads(proc.stdout)
    out.update({
        "attributions": [{k: a.get(k) for k in ("source", "planet", "confidence", "modulation",
                                                 "method")} for a in report["attributions"]],
        "healthy": report.get("healthy"),
        "unjudged": [u["member"] for u in report.get("unjudged", ())],
        "healthy_qualification": report.get("healthy_qualification"),
        "ambiguities": list(report.get("ambiguities", ())),
        "warnings": list(report.get("warnings", ())),
        "speed_source": report["record"].get("speed_source"),
        "evidence": [e["order"] for e in (report["attributions"][0]["evidence"]
                                          if report["attributions"] else [])][:4],
    })
    return out


def run_one(spec: dict[str, Any], cmd: list[str], code: str, workdir: str,
            keep: str | None) -> dict[str, Any]:
    """Generate, write and diagnose one record (and its baseline); the scored result."""
    machine, fault, acq = build(spec)
    tmp = Path(tempfile.mkdtemp(prefix=f"rec{spec['index']:04d}-", dir=workdir))
    env = dict(os.environ, PYTHONPATH=code)
    result: dict[str, Any] = {"spec": spec}
    try:
        t0 = time.perf_counter()
        base_path = None
        rec = generate(machine, fault, acq, snr_db=spec["snr_db"], with_baseline=spec["baseline"])
        if spec["baseline"]:
            # Same machine and operating point, its own noise, drift and start angle, at the
            # faulty record's noise level.
            base_rms = rec.truth["noise_rms_m_s2"]
            base_acq = Acquisition(**{**acq.__dict__, "seed": spec["baseline_seed"],
                                      "speed_drift": spec["baseline_drift"],
                                      "start_angle_rad": spec["baseline_start_rad"]})
            base = generate(machine, None, base_acq, noise_rms=base_rms)
            base_path = tmp / "baseline.csv"
            write_csv(base_path, base)
        rec_path, toml_path = tmp / "record.csv", tmp / "gearset.toml"
        write_csv(rec_path, rec)
        write_toml(toml_path, gearset_tables(machine, acq))
        result["truth"] = {k: rec.truth[k] for k in ("snr_db", "ideal", "mesh_line_bin_snr_db",
                                                     "samples_in_whole_revolutions", "held_fault")}
        result["generate_s"] = time.perf_counter() - t0
        result["diag"] = _diagnose(cmd, env, rec_path, toml_path, base_path)
        if rec.truth["held_fault"]:
            result["diag_no_baseline"] = _diagnose(cmd, env, rec_path, toml_path, None)
        if keep:
            dest = Path(keep) / f"{spec['index']:04d}"
            dest.mkdir(parents=True, exist_ok=True)
            for f in tmp.iterdir():
                shutil.copy2(f, dest / f.name)
            (dest / "truth.json").write_text(json.dumps(rec.truth, indent=1, default=str))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return result


# ------------------------------------------------------------------------------------------------
# scoring and tables
# ------------------------------------------------------------------------------------------------
def outcome(result: dict[str, Any], key: str = "diag") -> str:
    """``correct``, ``missed``, ``wrong member``, ``false alarm``, ``healthy`` or ``refused``."""
    d = result[key]
    truth = result["spec"]["member"]
    if d.get("exit") != 0:
        return "refused"
    sources = {a["source"] for a in d["attributions"]}
    if truth is None:
        return "false alarm" if sources else "healthy"
    if not sources:
        return "missed"
    return "correct" if sources == {truth} else "wrong member"


def in_target(result: dict[str, Any]) -> bool:
    ideal = result["truth"]["ideal"]
    return bool(ideal) and ideal["strongest_line_db"] is not None and (
        ideal["strongest_line_db"] >= TARGET_LINE_DB or ideal["family_power_db"] >= TARGET_FAMILY_DB)


def planet_named(result: dict[str, Any]) -> str | None:
    """``right``, ``wrong`` or ``not named`` for a planet fault attributed to the planet with a
    carrier tachometer; None otherwise."""
    spec = result["spec"]
    if spec["member"] != "planet" or spec["tach"] != "carrier" or result["diag"].get("exit") != 0:
        return None
    named = [a for a in result["diag"]["attributions"] if a["source"] == "planet"]
    if not named:
        return None
    p = named[0]["planet"]
    return "not named" if p is None else ("right" if p == spec["planet"] else "wrong")


def snr_band(result: dict[str, Any]) -> str:
    return "10-20 dB" if result["spec"]["snr_db"] < 20.0 else "20-30 dB"


def pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:.1f} % ({k}/{n})" if n else "- (0/0)"


def _ideal_db(r: dict[str, Any]) -> float:
    return float(r["truth"]["ideal"]["strongest_line_db"])


CLASSES = {
    "set": lambda r: f"N={r['spec']['n_planets']}, {r['spec']['fixed']} fixed",
    "spacing": lambda r: r["spec"]["spacing"],
    "record length": lambda r: r["spec"]["length"],
    "fault kind": lambda r: r["spec"]["kind"],
    "SNR band": snr_band,
    "tachometer": lambda r: r["spec"]["tach"],
}


def class_rows(results: list[dict[str, Any]], name: str) -> list[list[str]]:
    """One row per value of one record class."""
    key = CLASSES[name]
    rows = []
    for value in sorted({key(r) for r in results}):
        sel = [r for r in results if key(r) == value]
        faulty = [r for r in sel if r["spec"]["member"] is not None]
        healthy = [r for r in sel if r["spec"]["member"] is None]
        oc = [outcome(r) for r in faulty]
        tgt = [r for r in faulty if in_target(r)]
        missed = [r for r in faulty if outcome(r) == "missed"]
        missed_tgt = [r for r in missed if in_target(r)]
        named = [planet_named(r) for r in faulty]
        cell_missed = f"{len(missed)}"
        if missed:
            cell_missed += (f" ({len(missed_tgt)} in target; ideal line "
                            f"{median(_ideal_db(r) for r in missed):.0f} dB median)")
        tgt_carrier = [r for r in tgt if r["spec"]["tach"] == "carrier"]
        rows.append([
            value, str(len(faulty)), pct(oc.count("correct"), len(faulty)),
            pct(sum(outcome(r) == "correct" for r in tgt), len(tgt)),
            pct(sum(outcome(r) == "correct" for r in tgt_carrier), len(tgt_carrier)), cell_missed,
            str(oc.count("wrong member")), str(oc.count("refused") + sum(
                outcome(r) == "refused" for r in healthy)),
            f"{sum(outcome(r) == 'false alarm' for r in healthy)}/{len(healthy)}",
            f"{named.count('right')}/{named.count('wrong')}/{named.count('not named')}",
        ])
    return rows


HEADER = ["class", "faulty", "correct", "correct in target", "same, carrier tachometer", "missed",
          "wrong member", "refused",
          "false alarm / healthy", "planet right/wrong/unnamed"]


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _faulty(sel: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in sel if r["spec"]["member"] is not None]


def _correct_in(sel: list[dict[str, Any]]) -> str:
    return pct(sum(outcome(r) == "correct" for r in sel), len(sel))


def _named(sel: list[dict[str, Any]]) -> str:
    named = [x for x in (planet_named(r) for r in sel) if x is not None]
    return pct(named.count("right"), len(named))


def _held_silent(sel: list[dict[str, Any]], qualified: bool | None = None) -> str:
    """Held-gear run-outs diagnosed without a baseline that read ``healthy: true`` (``qualified``
    True/False: only those whose report does / does not list the held member as unjudged)."""
    held = [r for r in sel if r["truth"]["held_fault"] and "diag_no_baseline" in r]
    silent = [r for r in held if r["diag_no_baseline"].get("exit") == 0
              and r["diag_no_baseline"].get("healthy") is True]
    if qualified is not None:
        silent = [r for r in silent
                  if (r["spec"]["member"] in r["diag_no_baseline"].get("unjudged", ())) == qualified]
    return pct(len(silent), len(held))


#: The issue's figures: (label, function of a list of results).
POOLED = [
    ("correct members, target region (>= 97 %)",
     lambda sel: _correct_in([r for r in _faulty(sel) if in_target(r)])),
    ("  planet and rotating-gear run-outs",
     lambda sel: _correct_in([r for r in _faulty(sel) if in_target(r) and not r["truth"]["held_fault"]])),
    ("  held-gear run-outs against a baseline",
     lambda sel: _correct_in([r for r in _faulty(sel) if in_target(r) and r["truth"]["held_fault"]])),
    ("wrong members, any faulty record (0)",
     lambda sel: pct(sum(outcome(r) == "wrong member" for r in _faulty(sel)), len(_faulty(sel)))),
    ("false alarms on healthy records (0)",
     lambda sel: pct(sum(outcome(r) == "false alarm" for r in sel if r["spec"]["member"] is None),
                     sum(r["spec"]["member"] is None for r in sel))),
    ("planet named right, planet attributions with a carrier tachometer (>= 95 %)", _named),
    ("refused (exit != 0)", lambda sel: pct(sum(outcome(r) == "refused" for r in sel), len(sel))),
    ("held-gear run-outs without a baseline reading healthy: true", _held_silent),
    ("  ... with the held member listed as unjudged", lambda sel: _held_silent(sel, True)),
    ("  ... without that qualification (0)", lambda sel: _held_silent(sel, False)),
]


def scored(result: dict[str, Any]) -> Scored:
    """The record as the common class table reads it (:mod:`class_table`)."""
    s = result["spec"]
    ideal = (result.get("truth") or {}).get("ideal") or {}
    return Scored(classes={"set": f"N={s['n_planets']}, {s['fixed']} fixed",
                           "spacing": s["spacing"], "record length": s["length"],
                           "fault kind": s["kind"], "SNR band": snr_band(result)},
                  faulty=s["member"] is not None, outcome=outcome(result),
                  in_target=s["member"] is not None and in_target(result),
                  ideal_line_db=ideal.get("strongest_line_db"))


def report(results: list[dict[str, Any]], runtime_s: float, seed: int, code: str,
           count: int | None = None, beside: list[Scored] | None = None) -> str:
    """The tables and pooled figures as Markdown (``beside``: the project's attribution bench's
    records, scored for the common class table)."""
    took = "" if math.isnan(runtime_s) else f", {runtime_s / 60:.1f} min"
    out = [f"# Independent benchmark (seed {seed}, {len(results)} records, diagnosis from "
           f"{code}{took})\n"]
    for name in CLASSES:
        out.append(f"## By {name}\n")
        out.append(table([name] + HEADER[1:], class_rows(results, name)) + "\n")
    benches = {"independent": [scored(r) for r in results]}
    if beside:
        benches["project (simulator)"] = beside
    out.append("## By record class, " + ("beside the project's own attribution bench"
                                         if beside else "common table") + "\n")
    out.append(class_tables(benches) + "\n")
    out.append("## Correct in the target region, by fault kind and tachometer\n")
    tachs = sorted({r["spec"]["tach"] for r in results})
    rows = []
    for kind in KINDS:
        if kind == "healthy":
            continue
        row = [kind]
        for tach in tachs:
            sel = [r for r in results if r["spec"]["kind"] == kind and r["spec"]["tach"] == tach
                   and in_target(r)]
            row.append(pct(sum(outcome(r) == "correct" for r in sel), len(sel)))
        rows.append(row)
    row = ["healthy: false alarms"]
    for tach in tachs:
        sel = [r for r in results if r["spec"]["kind"] == "healthy" and r["spec"]["tach"] == tach]
        row.append(pct(sum(outcome(r) == "false alarm" for r in sel), len(sel)))
    rows.append(row)
    out.append(table(["fault kind"] + [f"tachometer {t}" for t in tachs], rows) + "\n")
    out.append("## Pooled figures\n")
    columns = {"all records": results,
               "carrier tachometer": [r for r in results if r["spec"]["tach"] == "carrier"]}
    out.append(table(["figure (issue target)", *columns],
                     [[name, *(f(sel) for sel in columns.values())] for name, f in POOLED]) + "\n")
    bad = [r for r in results if outcome(r) in ("wrong member", "false alarm")
           or (outcome(r) == "missed" and in_target(r)) or outcome(r) == "refused"]
    if bad:
        out.append("## Records to look at (wrong member, false alarm, missed in target, refused)\n")
        out.append(f"Reproduce one: `python bench/independent.py --seed {seed} --count {count} --only N "
                   "--keep DIR` (DIR/N holds the record, gear set, baseline and truth).\n")
        lines = []
        for r in sorted(bad, key=lambda r: r["spec"]["index"]):
            s, d = r["spec"], r["diag"]
            ideal = r["truth"]["ideal"] or {}
            got = d.get("error") or ", ".join(
                f"{a['source']}{'' if a['planet'] is None else a['planet']} {a['confidence']:.2f}"
                for a in d["attributions"]) or "healthy"
            lines.append(
                f"- #{s['index']} {s['set_label']} {s['fixed']} fixed, {s['spacing']}, {s['length']} "
                f"({s['revolutions']:.0f} rev), {s['kind']}"
                f"{'' if s['planet'] is None else ' planet ' + str(s['planet'])}, tach {s['tach']}, "
                f"SNR {s['snr_db']:.0f} dB, ideal line "
                f"{ideal.get('strongest_line_db') or float('nan'):.0f} dB: {outcome(r)}: {got}")
        out.append("\n".join(lines) + "\n")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--count", type=int, default=None, help=f"records (default {COUNT})")
    p.add_argument("--quick", action="store_true", help=f"{QUICK_COUNT} records")
    p.add_argument("--workers", type=int, default=WORKERS)
    p.add_argument("--dump", help="write every record's spec, truth and diagnosis as JSON "
                                  "(rewritten after each record)")
    p.add_argument("--code", default=str(ROOT), help="checkout whose diagnosis is run (PYTHONPATH)")
    p.add_argument("--sidebands", default=str(Path(sys.executable).parent / "sidebands"),
                   help="the sidebands command")
    p.add_argument("--keep", help="copy every record, gear-set file and truth to this directory")
    p.add_argument("--only", type=int, nargs="*", help="run only these record indices")
    p.add_argument("--drift-max", type=float, default=DRIFT_MAX,
                   help=f"largest speed drift, relative (default {DRIFT_MAX})")
    p.add_argument("--window-width", type=float, nargs=2, default=(1.0, 1.0), metavar=("LO", "HI"),
                   help="range of the planet-pass window's width over 2 pi/N (default 1 1)")
    p.add_argument("--tach", choices=list(TACHS), help="give every record this tachometer")
    p.add_argument("--kind", choices=list(KINDS), help="give every record this fault kind")
    p.add_argument("--from-dump", help="print the tables of an earlier --dump instead of running")
    p.add_argument("--beside", help="a `bench/attribution.py --dump` file: its records go beside "
                                    "these in the common table by record class")
    args = p.parse_args(argv)
    beside = None
    if args.beside:
        import attribution
        beside = attribution.scored_records(json.loads(Path(args.beside).read_text()))
    if args.from_dump:
        results = json.loads(Path(args.from_dump).read_text())
        print(report(results, math.nan, args.seed, args.code, args.count or COUNT, beside))
        return 0
    count = args.count or (QUICK_COUNT if args.quick else COUNT)
    specs = draw_specs(args.seed, count, args.drift_max, tuple(args.window_width))
    if args.tach:
        for s in specs:
            s["tach"] = args.tach
    if args.kind:
        specs = [with_kind(s, args.kind) for s in specs]
    if args.only:
        specs = [s for s in specs if s["index"] in set(args.only)]
    cmd = [args.sidebands]
    workdir = tempfile.mkdtemp(prefix="sidebands-independent-")
    t0 = time.perf_counter()
    results = []
    try:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = [pool.submit(run_one, s, cmd, args.code, workdir, args.keep) for s in specs]
            for i, fut in enumerate(as_completed(futures), start=1):
                r = fut.result()
                results.append(r)
                if args.dump:   # after every record: an interrupted run keeps what it did
                    Path(args.dump).write_text(json.dumps(results, indent=1, default=str))
                print(f"[{i}/{len(specs)}] #{r['spec']['index']} {r['spec']['kind']}: {outcome(r)}",
                      file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    results.sort(key=lambda r: r["spec"]["index"])
    runtime = time.perf_counter() - t0
    print(report(results, runtime, args.seed, args.code, count, beside))
    if args.dump:
        Path(args.dump).write_text(json.dumps(results, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
