"""Case populations of three generators, diagnosed in-process and scored per generator.

Run::

    python bench/populations.py make --generator own|independent|blind --population P \
        --seed S --count N -o DIR
    python bench/populations.py run DIR [--workers 2] [--relations all|none|name,...]
    python bench/populations.py score DIR... [--markdown] [--write-docs]

A *case* is a directory (``record.csv``, ``gearset.toml``, optional ``baseline.csv``,
``truth.json``); a *result* is one JSON line of ``DIR/results.jsonl`` per diagnosed case and
variant (docs/benchmarks.md, "Populations of three generators").

Generators
----------
``own``
    The project's dynamic model (:mod:`simulator`, Inalpolat & Kahraman 2010), each record drawn
    by the dataset generator (:func:`simulator.dataset.draw_recording`) from a one-record dataset
    spec per case, on the seven gear sets of ``bench/attribution.py`` (``GEARSETS``). Population
    ``mixed``: 25 % healthy (a third of them with a healthy baseline), 30 % a planet run-out,
    25 % a run-out of the turning central member, 20 % a run-out of the held member with a
    baseline; run-out 5-40 um, ``am+fm``; 20-40 carrier revolutions at 20 kHz; speed drift
    within +/-2 %; broadband SNR 0-30 dB; tachometer on the carrier in 80 %; a baseline is another
    acquisition, its gain 0.9-1.1 and its speed 0.99-1.01 times the record's. ``held``: held-member
    faults and healthy records, all with a baseline. ``tach-off``: ``mixed`` without tachometer.
    What an ideal detector sees (``visible``) is computed from the noise-free records: the
    faulty record minus a noise-free healthy one of the same machine, both order tracked with the
    exact carrier angle (the simulator's drift is a time warp of a constant-speed record), over
    the per-bin noise ``sigma^2 / M``; held members on the whole-order grid, against the record's
    and the baseline's noise summed, after the best common gain is taken out.
``independent``
    ``bench/independent_generator.py`` (a kinematic window model written apart from the
    simulator) through ``bench/independent.py``'s population (``draw_specs``: its module
    docstring); population ``mixed``.
``blind``
    ``tests/oracles/blind_generator.py`` (``draw_cases``, ``write_case``), written without reading
    the diagnosis; its populations ``mixed``, ``tach-healthy``, ``baseline-pairs``, ``held``,
    ``strong``.

Running
-------
Every case (and, with ``--relations``, every variant the metamorphic relations of
``bench/metamorphic.py`` make of it) is diagnosed in a ``ProcessPoolExecutor`` of ``--workers``
processes that import the diagnosis once, with one BLAS/numba thread each, through
:func:`service.usecases.diagnose_source` (what ``sidebands diagnose`` runs). Results are appended
as they finish; a rerun diagnoses only what ``results.jsonl`` does not yet hold.

Scoring (per generator and population)
--------------------------------------
Per case: *correct* when the attributed members are exactly the true ones (a healthy case: none);
*missed* when a faulty case gets none; *wrong member* when any attributed member is not a true
one; *false alarm* when a healthy case gets any; *refused* when the diagnosis refused the record.
Also: correct among the faulty cases the ideal detector sees (``truth.visible``), planet named
right (planet faults attributed to the planet with a tachometer), and the issue's targets.
"""

from __future__ import annotations

import os

# One thread per worker process: the workers are the parallelism (set before numpy loads).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
import warnings  # noqa: E402
from collections import Counter, defaultdict  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
# The project first, the bench's own modules (independent, attribution, metamorphic) last: the
# script's folder holds a bench/service.py that must not hide the ``service`` package.
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() not in (ROOT, BENCH)]
sys.path.append(str(BENCH))

GENERATORS = ("own", "independent", "blind")
OWN_POPULATIONS = ("mixed", "held", "tach-off", "strong")
INDEPENDENT_POPULATIONS = ("mixed", "strong")
RESULTS = "results.jsonl"
DOCS = ROOT / "docs" / "benchmarks.md"

#: The own generator's record: cheap (20-40 carrier revolutions at 20 kHz), as the
#: independent generator's short records.
OWN_SAMPLE_RATE_HZ = 20_000.0
OWN_REVS = (20.0, 40.0)
OWN_SNR_DB = (0.0, 30.0)
OWN_RUNOUT_UM = (5.0, 40.0)
OWN_DRIFT_MAX = 0.02
OWN_TACH_SHARE = 0.8
#: The ``strong`` populations: single faults whose family should stand 40 dB or more over the
#: noise (scored on the truth's ``family_db`` >= STRONG_FAMILY_DB): a clean record and a large
#: run-out (own) or modulation depth (independent).
OWN_STRONG_SNR_DB = (25.0, 40.0)
OWN_STRONG_RUNOUT_UM = (20.0, 40.0)
OWN_STRONG_KINDS = {"planet": 0.4, "rotating-gear": 0.35, "held-gear": 0.25}
INDEPENDENT_STRONG_SNR_DB = (25.0, 35.0)
INDEPENDENT_STRONG_AM = (0.04, 0.08)
STRONG_FAMILY_DB = 40.0
#: Kinds of fault of the own ``mixed`` population and their shares.
OWN_KINDS = {"healthy": 0.25, "planet": 0.30, "rotating-gear": 0.25, "held-gear": 0.20}
OWN_HEALTHY_BASELINE_SHARE = 1.0 / 3.0
#: A baseline is another acquisition: the sensor's gain (a re-mounted accelerometer) and the
#: machine's speed differ a little from the record's (ratios baseline / record).
OWN_BASELINE_GAIN = (0.9, 1.1)
OWN_BASELINE_SPEED = (0.99, 1.01)
#: The ideal detector's thresholds (case format, ``visible``): dB over the per-bin noise.
VISIBLE_LINE_DB = 12.0
VISIBLE_FAMILY_DB = 20.0
#: Lines under this (dB over the per-bin noise) are not summed into the family: the residue of
#: resampling two records is not fault energy.
FAMILY_LINE_FLOOR_DB = -10.0

#: The issue's targets.
TARGET_CORRECT_VISIBLE = 0.97
TARGET_FALSE_ALARM = 0.0
TARGET_PLANET = 0.90


# ------------------------------------------------------------------------------------------------
# small helpers
# ------------------------------------------------------------------------------------------------
def _seed_of(*path: int) -> int:
    """A 31-bit seed derived from a path of integers (``SeedSequence``)."""
    return int(np.random.SeedSequence(list(path)).generate_state(1)[0] >> 1)


def _pick(rng: np.random.Generator, shares: dict[str, float]) -> str:
    names = list(shares)
    p = np.asarray([shares[n] for n in names], dtype=float)
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(data, indent=1, default=_json_default), encoding="utf-8")
    tmp.replace(path)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# ------------------------------------------------------------------------------------------------
# generator "own": the project's dynamic model
# ------------------------------------------------------------------------------------------------
def _own_gearsets() -> dict[str, dict]:
    import attribution

    return attribution.GEARSETS


def own_draws(population: str, seed: int, count: int) -> list[dict[str, Any]]:
    """``count`` case descriptions of the own generator (plain JSON values, deterministic)."""
    if population not in OWN_POPULATIONS:
        raise SystemExit(f"own population {population!r}: use one of {', '.join(OWN_POPULATIONS)}")
    names = list(_own_gearsets())
    rng = np.random.default_rng(seed)
    out = []
    for index in range(count):
        name = names[int(rng.integers(len(names)))]
        if population == "held":
            kind = "held-gear" if rng.random() < 0.6 else "healthy"
        elif population == "strong":
            kind = _pick(rng, OWN_STRONG_KINDS)
        else:
            kind = _pick(rng, OWN_KINDS)
        baseline = kind == "held-gear" or (kind == "healthy" and (
            population == "held" or bool(rng.random() < OWN_HEALTHY_BASELINE_SHARE)))
        tach = population != "tach-off" and bool(rng.random() < OWN_TACH_SHARE)
        out.append({
            "index": index, "gearset": name, "kind": kind, "baseline": baseline,
            "tachometer": tach, "revolutions": float(rng.uniform(*OWN_REVS)),
            "snr_db": float(rng.uniform(*(OWN_STRONG_SNR_DB if population == "strong"
                                          else OWN_SNR_DB))),
            "runout_um": list(OWN_STRONG_RUNOUT_UM if population == "strong" else OWN_RUNOUT_UM),
            "group_seed": _seed_of(seed, index),
            "noise_seed": int(rng.integers(1, 2**31 - 1)),
            "baseline_noise_seed": int(rng.integers(1, 2**31 - 1)),
            "baseline_drift": float(rng.uniform(-OWN_DRIFT_MAX, OWN_DRIFT_MAX)),
            "baseline_gain": float(rng.uniform(*OWN_BASELINE_GAIN)),
            "baseline_speed_ratio": float(rng.uniform(*OWN_BASELINE_SPEED)),
        })
    return out


def _own_member(draw: dict[str, Any]) -> str | None:
    fixed = _own_gearsets()[draw["gearset"]]["gearset"]["fixed"]
    rotating = "sun" if fixed == "ring" else "ring"
    return {"healthy": None, "planet": "planet", "rotating-gear": rotating,
            "held-gear": fixed}[draw["kind"]]


def own_scenario(draw: dict[str, Any]) -> dict[str, Any]:
    """The drawn scenario (JSON tables) of one own case: a one-record dataset spec in the
    bench's design, drawn by :func:`simulator.dataset.draw_recording`, then its duration set to
    the drawn number of carrier revolutions."""
    from diagnostics.kinematics import GearSet
    from simulator.dataset import dataset_spec_from_dict, draw_recording

    entry = _own_gearsets()[draw["gearset"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh_order = GearSet(**entry["gearset"]).orders("carrier").mesh
    lo, hi = entry["fc_range"]
    member = _own_member(draw)
    faults = []
    if member is not None:
        fault = {"member": member, "runout_um": {"range": list(draw.get("runout_um",
                                                                       OWN_RUNOUT_UM))},
                 "phase_deg": {"range": [0.0, 360.0]}, "modulation": "am+fm"}
        if member == "planet":
            fault["planet"] = "any"
        faults.append(fault)
    data = {
        "dataset": {"count": 1, "seed": draw["group_seed"],
                    "healthy_fraction": 1.0 if member is None else 0.0},
        "gearset": entry["gearset"],
        "operating": {"mesh_frequency_hz": {"range": [lo * mesh_order, hi * mesh_order]}},
        "model": {"convention": "physical", "fm_form": "phase"},
        "faults": faults,
        "sensor": {"sample_rate_hz": OWN_SAMPLE_RATE_HZ, "duration_s": 10.0,
                   "speed_drift": {"range": [-OWN_DRIFT_MAX, OWN_DRIFT_MAX]},
                   "noise_rms_m_s2": 0.0, "tachometer": draw["tachometer"]},
    }
    spec = dataset_spec_from_dict(data, f"own case {draw['index']}")
    drawn = draw_recording(spec, 0)
    if drawn.error is not None:
        raise RuntimeError(f"own case {draw['index']}: {drawn.error}")
    scenario = drawn.scenario.to_json_dict()
    carrier_hz = scenario["operating"]["mesh_frequency_hz"] / mesh_order
    scenario["sensor"]["duration_s"] = draw["revolutions"] / carrier_hz
    return scenario


def _simulate(tables: dict[str, Any]):
    from simulator.recording import simulate_recording
    from simulator.scenario import scenario_from_dict

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_recording(scenario_from_dict(tables))


def _angle_spectrum(x: np.ndarray, fs: float, carrier_hz: float, drift: float
                    ) -> tuple[np.ndarray, int, int]:
    """Complex line amplitudes ``X_b`` (``x = 2 Re sum X e^{i h theta}``) of a record order
    tracked with its exact carrier angle, over its whole revolutions.

    The simulator reads a constant-speed record at ``tau(t) = t + d (t^2/(2T) - t/2)``
    (:func:`simulator.sensor.drifted_time`), so the angle is ``2 pi f_c tau(t)``; a cubic
    spline resamples it (its error, ~(omega dt)^4, stays ~100 dB under the mesh line at 20 kHz).

    Returns
    -------
    spectrum, revolutions, samples
        ``X`` per bin (bin ``b`` is order ``b / revolutions``), the whole revolutions and the
        time samples ``M`` they hold (for the per-bin noise ``sigma^2 / M``).
    """
    from scipy.interpolate import CubicSpline

    n = x.size
    t = np.arange(n) / fs
    span = n / fs
    revs_axis = carrier_hz * (t + drift * (t**2 / (2.0 * span) - t / 2.0))
    whole = int(math.floor(revs_axis[-1] + 1e-9))
    per_rev = int(round(fs / carrier_hz))
    grid = np.arange(whole * per_rev) / per_rev
    resampled = CubicSpline(revs_axis, x)(grid)
    spectrum = np.fft.rfft(resampled) / resampled.size
    samples = int(np.count_nonzero(revs_axis < whole))
    return spectrum, whole, samples


def own_visibility(faulty, healthy, noise_rms: float, held: bool, draw: dict[str, Any],
                   baseline_noise_rms: float | None) -> dict[str, Any]:
    """What the ideal detector sees in an own case (module docstring, ``visible``).

    ``faulty`` and ``healthy`` are noise-free recordings of the same machine (the healthy one at
    the baseline's drift); the fault's lines are their difference in the angle domain.
    """
    fs = faulty.sample_rate_hz
    carrier_hz = faulty.scenario["operating"]["mesh_frequency_hz"] / _mesh_order(draw)
    xf, revs, m = _angle_spectrum(np.asarray(faulty.acceleration_m_s2), fs, carrier_hz,
                                  faulty.scenario["sensor"]["speed_drift"])
    xh, revs_h, _ = _angle_spectrum(np.asarray(healthy.acceleration_m_s2), fs, carrier_hz,
                                    healthy.scenario["sensor"]["speed_drift"])
    k = min(xf.size, xh.size)
    xf, xh = xf[:k], xh[:k]
    if revs != revs_h:
        return {"visible": None, "ideal_line_db": None, "ideal_family_db": None}
    bins = np.arange(k)
    on_grid = bins % revs == 0
    bin_noise = noise_rms**2 / m
    gain = 1.0
    if held:
        # A held member's run-out changes grid lines only; the baseline is compared after the
        # best common gain (least squares over the grid) is taken out, as any detector must.
        if baseline_noise_rms is not None:
            bin_noise += baseline_noise_rms**2 / m
        g = xh[on_grid]
        gain = float(np.real(np.vdot(g, xf[on_grid])) / max(np.vdot(g, g).real, 1e-300))
        diff = (xf - gain * xh)[on_grid]
    else:
        diff = (xf - xh)[~on_grid & (bins > 0)]
    power_db = 10.0 * np.log10(np.maximum(np.abs(diff) ** 2, 1e-300) / bin_noise)
    strongest = float(power_db.max()) if power_db.size else -math.inf
    kept = power_db[power_db > FAMILY_LINE_FLOOR_DB]
    family = 10.0 * math.log10(float(np.sum(10.0 ** (kept / 10.0)))) if kept.size else -math.inf
    return {"visible": bool(strongest >= VISIBLE_LINE_DB or family >= VISIBLE_FAMILY_DB),
            "ideal_line_db": _finite(strongest), "ideal_family_db": _finite(family),
            "ideal_gain_ratio": gain if held else None}


def _mesh_order(draw: dict[str, Any]) -> int:
    from diagnostics.kinematics import GearSet

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return GearSet(**_own_gearsets()[draw["gearset"]]["gearset"]).orders("carrier").mesh


def _noisy(recording, noise_rms: float, seed: int):
    from simulator.sensor import add_noise

    return dataclasses.replace(recording, acceleration_m_s2=add_noise(
        np.asarray(recording.acceleration_m_s2), noise_rms, seed))


def _write_record_csv(recording, path: Path) -> None:
    """The contract's CSV, without the side file: the diagnosis must not read the truth."""
    from diagnostics.recordings.csv_format import write_csv

    write_csv(recording, path, side_file=False)


def _gear_tables(scenario: dict[str, Any], recording) -> dict[str, dict[str, Any]]:
    """What a user declares: ``[gearset]``, ``[operating] mesh_frequency_hz`` and the
    tachometer's facts in ``[sensor]`` (from the record's ground truth)."""
    sensor: dict[str, Any] = {}
    tacho = (recording.ground_truth or {}).get("tachometer") or {}
    if scenario["sensor"].get("tachometer") and tacho:
        if "planet1_offset_deg" in tacho:
            sensor["planet1_offset_deg"] = float(tacho["planet1_offset_deg"])
        if tacho.get("member"):
            sensor["tachometer_shaft"] = str(tacho["member"])
        if tacho.get("pulses_per_revolution"):
            sensor["tachometer_pulses_per_revolution"] = int(tacho["pulses_per_revolution"])
    tables = {"gearset": dict(scenario["gearset"]),
              "operating": {"mesh_frequency_hz": float(scenario["operating"]["mesh_frequency_hz"])}}
    tables["gearset"] = {k: v for k, v in tables["gearset"].items() if v is not None}
    if sensor:
        tables["sensor"] = sensor
    return tables


def write_own_case(draw: dict[str, Any], directory: Path, population: str) -> dict[str, Any]:
    """Simulate and write one own case; returns its truth."""
    from independent_generator import write_toml

    directory.mkdir(parents=True, exist_ok=True)
    scenario = own_scenario(draw)
    clean = _simulate(scenario)
    x = np.asarray(clean.acceleration_m_s2)
    noise_rms = float(np.std(x)) / 10.0 ** (draw["snr_db"] / 20.0)
    member = _own_member(draw)
    held = draw["kind"] == "held-gear"
    healthy_tables = json.loads(json.dumps(scenario))
    healthy_tables["faults"] = []
    healthy_tables["sensor"]["speed_drift"] = draw["baseline_drift"]
    # The ideal detector compares with the same machine healthy at the record's speed; the
    # baseline is another acquisition, at its own speed and sensor gain.
    healthy_clean = _simulate(healthy_tables) if member is not None else None
    truth: dict[str, Any] = {}
    if member is not None:
        truth.update(own_visibility(clean, healthy_clean, noise_rms, held, draw,
                                    noise_rms if draw["baseline"] else None))
    if draw["baseline"]:
        base_tables = json.loads(json.dumps(healthy_tables))
        base_tables["operating"]["mesh_frequency_hz"] *= draw["baseline_speed_ratio"]
        base_clean = _simulate(base_tables)
        base = _noisy(base_clean, noise_rms, draw["baseline_noise_seed"])
        base = dataclasses.replace(base, acceleration_m_s2=draw["baseline_gain"]
                                   * np.asarray(base.acceleration_m_s2))
        _write_record_csv(base, directory / "baseline.csv")
    _write_record_csv(_noisy(clean, noise_rms, draw["noise_seed"]), directory / "record.csv")
    write_toml(directory / "gearset.toml", _gear_tables(scenario, clean))
    fault = scenario["faults"][0] if scenario["faults"] else None
    truth = {
        "generator": "own", "population": population,
        "members": [] if fault is None else [{"member": fault["member"],
                                              "planet": fault.get("planet")}],
        "kind": draw["kind"], "held_fault": held, "has_tachometer": draw["tachometer"],
        "visible": truth.pop("visible", None) if member is not None else None,
        **truth,
        "family_db": truth.get("ideal_family_db"),
        "baseline_gain_ratio": draw["baseline_gain"] if draw["baseline"] else None,
        "baseline_speed_ratio": draw["baseline_speed_ratio"] if draw["baseline"] else None,
        "sample_rate_hz": OWN_SAMPLE_RATE_HZ, "duration_s": scenario["sensor"]["duration_s"],
        "carrier_revolutions": draw["revolutions"], "snr_db": draw["snr_db"],
        "runout_um": None if fault is None else fault.get("runout_um"),
        "gearset": draw["gearset"], "speed_drift": scenario["sensor"]["speed_drift"],
        "draw": draw,
    }
    _write_json(directory / "truth.json", truth)
    return truth


# ------------------------------------------------------------------------------------------------
# generator "independent": bench/independent_generator.py through bench/independent.py
# ------------------------------------------------------------------------------------------------
def independent_strong(specs: list[dict[str, Any]], seed: int) -> list[dict[str, Any]]:
    """The independent population's records as strong single faults: every healthy record
    given a fault kind (planet run-outs on their own meshes, the rotating and the held central
    gear), a clean record and a deep modulation, the rest of each draw as it was."""
    import independent as ind

    rng = np.random.default_rng(_seed_of(seed, 40))
    kinds = ("planet-own", "rotating-gear", "held-gear")
    out = []
    for spec in specs:
        kind = spec["kind"] if spec["kind"] != "healthy" else kinds[int(rng.integers(3))]
        strong = ind.with_kind(spec, kind)
        strong.update(snr_db=float(rng.uniform(*INDEPENDENT_STRONG_SNR_DB)),
                      am_depth=float(rng.uniform(*INDEPENDENT_STRONG_AM)))
        out.append(strong)
    return out


def _independent_shape_change(machine: Any, fault: Any, line_db: float) -> tuple[float, float]:
    """A held member's fault lines after the best common gain is taken out, in dB over the same
    per-bin noise as the generator's ideal detector (strongest line, summed power).

    The generator's ideal detector of a held member counts every changed grid line, a common
    gain included; a detector against a baseline must take that gain out (another load or a
    remounted sensor changes every line alike), so the target region is measured after it: the
    least-squares complex gain of the healthy grid lines on the faulty ones.
    """
    from independent_generator import fault_lines, line_spectrum

    lines = fault_lines(machine, fault)
    top = float(np.max(np.abs(lines.coefficients) ** 2))
    bin_noise = top / 10.0 ** (line_db / 10.0)
    faulty = line_spectrum(machine, fault)
    healthy = line_spectrum(machine, None, denominator=faulty.denominator)
    keys = np.union1d(faulty.keys[faulty.on_grid()], healthy.keys[healthy.on_grid()])
    f = np.zeros(keys.size, dtype=complex)
    h = np.zeros(keys.size, dtype=complex)
    f[np.searchsorted(keys, faulty.keys[faulty.on_grid()])] = faulty.coefficients[faulty.on_grid()]
    h[np.searchsorted(keys, healthy.keys[healthy.on_grid()])] = healthy.coefficients[
        healthy.on_grid()]
    gain = np.vdot(h, f) / max(np.vdot(h, h).real, 1e-300)
    power = np.abs(f - gain * h) ** 2
    return (10.0 * math.log10(max(float(power.max()), 1e-300) / bin_noise),
            10.0 * math.log10(max(float(power.sum()), 1e-300) / bin_noise))


def write_independent_case(spec: dict[str, Any], directory: Path, population: str
                           ) -> dict[str, Any]:
    """One case of ``bench/independent.py``'s population, as ``independent.run_one`` writes it."""
    import independent as ind
    from independent_generator import Acquisition, gearset_tables, generate, write_csv, write_toml

    directory.mkdir(parents=True, exist_ok=True)
    machine, fault, acq = ind.build(spec)
    rec = generate(machine, fault, acq, snr_db=spec["snr_db"], with_baseline=spec["baseline"])
    if spec["baseline"]:
        base_acq = Acquisition(**{**acq.__dict__, "seed": spec["baseline_seed"],
                                  "speed_drift": spec["baseline_drift"],
                                  "start_angle_rad": spec["baseline_start_rad"]})
        write_csv(directory / "baseline.csv",
                  generate(machine, None, base_acq, noise_rms=rec.truth["noise_rms_m_s2"]))
    write_csv(directory / "record.csv", rec)
    write_toml(directory / "gearset.toml", gearset_tables(machine, acq))
    ideal = rec.truth["ideal"] or {}
    line, fam = ideal.get("strongest_line_db"), ideal.get("family_power_db")
    if fault is not None and rec.truth["held_fault"] and line is not None and math.isfinite(line):
        line, fam = _independent_shape_change(machine, fault, line)
    visible = None
    if spec["member"] is not None:
        visible = bool(line is not None and (line >= ind.TARGET_LINE_DB
                                             or fam >= ind.TARGET_FAMILY_DB))
    truth = {
        "generator": "independent", "population": population,
        "members": [] if spec["member"] is None else [{"member": spec["member"],
                                                       "planet": spec["planet"]}],
        "kind": spec["kind"], "held_fault": bool(rec.truth["held_fault"]),
        "has_tachometer": spec["tach"] != "none", "tachometer_shaft": spec["tach"],
        "visible": visible, "ideal_line_db": _finite(line), "ideal_family_db": _finite(fam),
        "family_db": _finite(fam), "baseline_gain_ratio": 1.0 if spec["baseline"] else None,
        "baseline_speed_ratio": 1.0 if spec["baseline"] else None,
        "sample_rate_hz": ind.SAMPLE_RATE_HZ, "duration_s": spec["revolutions"] / spec["carrier_hz"],
        "carrier_revolutions": spec["revolutions"], "snr_db": spec["snr_db"],
        "spec": spec,
    }
    _write_json(directory / "truth.json", truth)
    return truth


# ------------------------------------------------------------------------------------------------
# generator "blind": tests/oracles/blind_generator.py
# ------------------------------------------------------------------------------------------------
def _blind_module():
    path = ROOT / "tests" / "oracles" / "blind_generator.py"
    if not path.exists():
        raise SystemExit(f"{path} is not in this checkout (git merge blind-generator)")
    import importlib.util

    spec = importlib.util.spec_from_file_location("blind_generator", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["blind_generator"] = module
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------------------------------------
# make
# ------------------------------------------------------------------------------------------------
def _make_one(generator: str, population: str, item: dict[str, Any], directory: str) -> str:
    out = Path(directory)
    if (out / "truth.json").exists():
        return directory
    if generator == "own":
        write_own_case(item, out, population)
    elif generator == "independent":
        write_independent_case(item, out, population)
    else:
        blind = _blind_module()
        out.mkdir(parents=True, exist_ok=True)
        truth = blind.write_case(item, out)
        truth = {**truth, "generator": "blind", "population": population}
        _write_json(out / "truth.json", truth)
    return directory


def make(generator: str, population: str, seed: int, count: int, out: Path,
         workers: int = 1) -> int:
    """Write ``count`` cases of a generator's population into ``out/000000`` ..."""
    if generator == "own":
        items = own_draws(population, seed, count)
    elif generator == "independent":
        import independent as ind

        if population not in INDEPENDENT_POPULATIONS:
            raise SystemExit(f"independent population {population!r}: use one of "
                             f"{', '.join(INDEPENDENT_POPULATIONS)}")
        items = ind.draw_specs(seed, count)
        if population == "strong":
            items = independent_strong(items, seed)
    else:
        items = _blind_module().draw_cases(population, seed, count)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "population.json", {"generator": generator, "population": population,
                                          "seed": seed, "count": count})
    t0 = time.perf_counter()
    jobs = [(generator, population, item, str(out / f"{i:06d}")) for i, item in enumerate(items)]
    failed = 0
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_make_one, *job): job for job in jobs}
        for fut in as_completed(futures):
            try:
                fut.result()
            except Exception as exc:  # noqa: BLE001 - a case that cannot be drawn is reported
                failed += 1
                print(f"{futures[fut][3]}: {type(exc).__name__}: {exc}", file=sys.stderr)
    print(f"{generator}/{population}: {len(jobs) - failed} cases in {out} "
          f"({time.perf_counter() - t0:.0f} s, {failed} failed)")
    return 0 if failed == 0 else 1


# ------------------------------------------------------------------------------------------------
# run: in-process diagnosis in worker processes
# ------------------------------------------------------------------------------------------------
def _record_file(case: Path, stem: str) -> Path | None:
    for ext in (".csv", ".mcap"):
        if (case / f"{stem}{ext}").exists():
            return case / f"{stem}{ext}"
    return None


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, bool | int | float | str)


def attribution_row(a: dict[str, Any]) -> dict[str, Any]:
    """An attribution of the report as a result holds it: every scalar field (``source``,
    ``planet``, ``confidence``, ``method``, ``modulation``, ``score_log10_p_noise`` ...), the
    strongest evidence line and the line count (for the calibration's fallback score)."""
    row = {k: v for k, v in a.items() if _scalar(v)}
    evidence = a.get("evidence") or []
    row["evidence_lines"] = len(evidence)
    row["strongest_snr_db"] = max((e["snr_db"] for e in evidence), default=None)
    row["evidence"] = [{k: e.get(k) for k in ("order", "family", "snr_db", "kind", "lines",
                                             "p_noise")} for e in evidence[:6]]
    if a.get("coincides_with"):
        row["coincides_with"] = list(a["coincides_with"])
    return row


def diagnose_case(case: str, variant: str = "original", generator: str | None = None,
                  population: str | None = None) -> dict[str, Any]:
    """Diagnose one case directory in this process; never raises. ``generator`` and
    ``population`` default to the case's truth (a variant's are its original's)."""
    from diagnostics.errors import InputError
    from service.usecases import diagnose_source

    path = Path(case)
    truth = json.loads((path / "truth.json").read_text())
    out: dict[str, Any] = {"case": str(path), "generator": generator or truth.get("generator"),
                           "population": population or truth.get("population"),
                           "variant": variant,
                           "truth": truth}
    t0 = time.perf_counter()
    try:
        tables = tomllib.loads((path / "gearset.toml").read_text())
        record = _record_file(path, "record")
        baseline = _record_file(path, "baseline")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            diagnosis = diagnose_source(str(record), tables, baseline=None if baseline is None
                                        else str(baseline), where=str(path / "gearset.toml"))
        report = diagnosis.report.model_dump(mode="json")
        out.update(
            status="ok", refusal=None,
            attributions=[attribution_row(a) for a in report["attributions"]],
            unjudged=[u["member"] if isinstance(u, dict) else u for u in report["unjudged"]],
            healthy=report["healthy"], baseline=report.get("baseline"),
            warnings=list(report["warnings"]), speed_method=report["record"].get("speed_method"))
    except InputError as exc:
        out.update(status="refused", refusal=str(exc), attributions=[])
    except Exception as exc:  # noqa: BLE001 - a crash is a result too
        out.update(status="error", refusal=f"{type(exc).__name__}: {exc}", attributions=[])
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _relations(names: str) -> dict[str, Any]:
    """The metamorphic relations asked for (``bench/metamorphic.py``'s ``RELATIONS``), or none
    when the module is not there."""
    if names == "none":
        return {}
    try:
        import metamorphic
    except ImportError:
        print("bench/metamorphic.py is not there: no variants", file=sys.stderr)
        return {}
    relations = dict(metamorphic.RELATIONS)
    if names == "all":
        return relations
    wanted = [n.strip() for n in names.split(",") if n.strip()]
    missing = [n for n in wanted if n not in relations]
    if missing:
        raise SystemExit(f"unknown relation(s) {missing}: {sorted(relations)}")
    return {n: relations[n] for n in wanted}


def _variants(case: Path, name: str, relation: Any) -> list[Path]:
    """The case directories one relation makes of a case (in ``case/variants/NAME``), made once.

    ``bench/metamorphic.py``'s :class:`Relation` is called as ``relation.apply(case, out, rng)``
    (``rng`` seeded by the case and the relation, so a rerun makes the same variants); a
    relation that does not apply to the case (its ``NotApplicableError``) makes none.
    """
    import zlib

    out = case / "variants" / name
    made = sorted(p for p in out.rglob("truth.json")) if out.exists() else []
    if made or (out / ".none").exists():
        return [p.parent for p in made]
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([zlib.crc32(f"{case.name}/{name}".encode()), 1])
    try:
        if hasattr(relation, "apply"):
            paths = relation.apply(case, out, rng)
        else:
            paths = relation(case, out, rng)
    except Exception as exc:
        if type(exc).__name__ != "NotApplicableError":
            raise
        paths = []
    paths = [Path(p) for p in ([paths] if isinstance(paths, str | Path) else list(paths or []))]
    if not paths:
        (out / ".none").touch()
    return paths


def _worker_init() -> None:
    # Import the diagnosis (and compile numba) once per worker, not once per case.
    import diagnostics.diagnosis  # noqa: F401
    import service.usecases  # noqa: F401


def _job(case: str, variant: str, generator: str | None, population: str | None
         ) -> dict[str, Any]:
    return diagnose_case(case, variant, generator, population)


def cases_of(directory: Path) -> list[Path]:
    return sorted(p for p in directory.iterdir() if p.is_dir() and (p / "truth.json").exists()
                  and p.name != "variants")


def run(directory: Path, workers: int = 2, relations: str = "none") -> int:
    """Diagnose every case and variant of a population not yet in ``results.jsonl``."""
    results = directory / RESULTS
    done = set()
    if results.exists():
        for line in results.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done.add((r["case"], r["variant"]))
    jobs = []
    rels = _relations(relations)
    for case in cases_of(directory):
        truth = json.loads((case / "truth.json").read_text())
        origin = (truth.get("generator"), truth.get("population"))
        jobs.append((str(case), "original", *origin))
        for name, relation in rels.items():
            try:
                jobs.extend((str(v), name, *origin) for v in _variants(case, name, relation))
            except Exception as exc:  # noqa: BLE001 - a relation that fails skips its variant
                print(f"{case}: relation {name}: {type(exc).__name__}: {exc}", file=sys.stderr)
    todo = [j for j in jobs if j[:2] not in done]
    t0 = time.perf_counter()
    with results.open("a", encoding="utf-8") as fh, ProcessPoolExecutor(
            max_workers=workers, initializer=_worker_init) as pool:
        futures = [pool.submit(_job, *j) for j in todo]
        for k, fut in enumerate(as_completed(futures), 1):
            fh.write(json.dumps(fut.result(), default=_json_default) + "\n")
            fh.flush()
            if k % 10 == 0 or k == len(todo):
                print(f"{directory}: {k}/{len(todo)} ({time.perf_counter() - t0:.0f} s)",
                      file=sys.stderr)
    elapsed = time.perf_counter() - t0
    print(f"{directory}: {len(todo)} diagnosed ({len(jobs) - len(todo)} already), {elapsed:.0f} s, "
          f"{elapsed * workers / max(len(todo), 1):.1f} s per record per worker")
    return 0


# ------------------------------------------------------------------------------------------------
# score
# ------------------------------------------------------------------------------------------------
def read_results(directories: list[Path]) -> list[dict[str, Any]]:
    out = []
    for d in directories:
        path = d / RESULTS if d.is_dir() else d
        out.extend(json.loads(line) for line in path.read_text().splitlines() if line.strip())
    return out


def true_members(result: dict[str, Any]) -> set[str]:
    return {m["member"] for m in result["truth"].get("members") or []}


def outcome(result: dict[str, Any]) -> str:
    """``correct``, ``missed``, ``wrong member``, ``false alarm``, ``healthy`` or ``refused``."""
    if result["status"] != "ok":
        return "refused"
    said = {a["source"] for a in result["attributions"]}
    truth = true_members(result)
    if not truth:
        return "false alarm" if said else "healthy"
    if not said:
        return "missed"
    return "correct" if said == truth else "wrong member"


def planet_named(result: dict[str, Any]) -> str | None:
    """``right``, ``wrong`` or ``not named`` for a planet fault attributed to the planet with a
    tachometer; None otherwise."""
    truth = result["truth"]
    planets = [m.get("planet") for m in truth.get("members") or [] if m["member"] == "planet"]
    if not planets or not truth.get("has_tachometer") or result["status"] != "ok":
        return None
    named = [a for a in result["attributions"] if a["source"] == "planet"]
    if not named:
        return None
    p = named[0].get("planet")
    return "not named" if p is None else ("right" if p in planets else "wrong")


def score(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of one group of results (one generator and population, one variant)."""
    outcomes = Counter(outcome(r) for r in results)
    faulty = [r for r in results if true_members(r)]
    healthy = [r for r in results if not true_members(r)]
    visible = [r for r in faulty if r["truth"].get("visible")]
    unseen = [r for r in faulty if r["truth"].get("visible") is False]
    named = Counter(p for p in map(planet_named, results) if p is not None)
    wrong_conf = [a["confidence"] for r in results if outcome(r) == "wrong member"
                  for a in r["attributions"] if a["source"] not in true_members(r)]
    return {
        "cases": len(results), "faulty": len(faulty), "healthy": len(healthy),
        "correct": outcomes["correct"] + outcomes["healthy"],
        "correct_faulty": outcomes["correct"], "missed": outcomes["missed"],
        "wrong_member": outcomes["wrong member"], "false_alarm": outcomes["false alarm"],
        "refused": outcomes["refused"],
        "visible": len(visible), "correct_visible": sum(outcome(r) == "correct" for r in visible),
        "unseen": len(unseen), "attributed_unseen": sum(outcome(r) in ("correct", "wrong member")
                                                        for r in unseen),
        "planet_right": named["right"], "planet_wrong": named["wrong"],
        "planet_not_named": named["not named"],
        "wrong_member_max_confidence": max(wrong_conf, default=None),
        "wrong_member_at_0_9": sum(c >= 0.9 for c in wrong_conf),
        "median_elapsed_s": float(np.median([r["elapsed_s"] for r in results])) if results else None,
    }


def as_report(result: dict[str, Any]) -> dict[str, Any]:
    """A result line as the report-like dict the metamorphic relations judge."""
    if result["status"] != "ok":
        return {"refused": result.get("refusal") or result["status"]}
    return {"attributions": result["attributions"],
            "unjudged": [{"member": u, "reason": "unjudged"} if isinstance(u, str) else u
                         for u in result.get("unjudged") or []]}


def relation_verdicts(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every relation's verdict on every case that has variants of it: the variants' results
    judged against their original's by the relation's ``expect`` (``bench/metamorphic.py``)."""
    import metamorphic

    originals = {r["case"]: r for r in results if r["variant"] == "original"}
    variants: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        if r["variant"] != "original":
            origin = str(Path(r["case"]).parents[2]) if "/variants/" in r["case"] else None
            if origin in originals:
                variants[(origin, r["variant"])].append(r)
    out = []
    for (case, name), rs in sorted(variants.items()):
        original = originals[case]
        verdict = metamorphic.RELATIONS[name].expect(
            as_report(original), [as_report(v) for v in sorted(rs, key=lambda v: v["case"])],
            original["truth"])
        out.append({"case": case, "relation": name, "status": verdict.status,
                    "reason": verdict.reason, "generator": original["generator"],
                    "population": original["population"],
                    "faulty": bool(true_members(original))})
    return out


def must_show(results: list[dict[str, Any]]) -> str:
    """The figures the diagnosis must show, each from the populations that test it."""
    originals = [r for r in results if r["variant"] == "original"]
    rows = []

    def of(gen: str | None, pop: str | None) -> list[dict[str, Any]]:
        return [r for r in originals if (gen is None or r["generator"] == gen)
                and (pop is None or r["population"] == pop)]

    tach = of("blind", "tach-healthy")
    if tach:
        attributed = sum(bool(r["attributions"]) for r in tach)
        refused = sum(r["status"] != "ok" for r in tach)
        rows.append(("healthy, hard-edged once-per-turn tachometer, 12.8-51.2 kHz, no whole "
                     "samples per turn (blind tach-healthy)", f"{attributed} attributions in "
                     f"{len(tach)} records ({refused} refused)", "0 attributions in >= 30"))
    verdicts = relation_verdicts(results)
    for name in ("no-tachometer", "gain", "time-shift", "halves", "known-line", "reseed"):
        vs = [v for v in verdicts if v["relation"] == name and (name != "no-tachometer"
                                                                or v["faulty"])]
        if vs:
            c = Counter(v["status"] for v in vs)
            what = "every faulty record, with and without its tachometer channel: the same " \
                "members" if name == "no-tachometer" else f"relation {name}: the same members"
            rows.append((what, f"{c['holds']} hold, {c['violated']} violated, "
                               f"{c['not-applicable']} not applicable (of {len(vs)})",
                         "0 violated"))
    pairs = of("blind", "baseline-pairs")
    if pairs:
        alarms = sum(bool(r["attributions"]) for r in pairs)
        rows.append(("healthy record and baseline, gain 0.85-1.15, speed within 2 % (blind "
                     "baseline-pairs)", f"{alarms} alarms in {len(pairs)} pairs "
                     f"({sum(r['status'] != 'ok' for r in pairs)} refused)", "0 in >= 30"))
    held = [r for r in of("blind", "held") if (r["truth"].get("shape_change_db") or 0) >= 15]
    if held:
        found = sum(outcome(r) == "correct" for r in held)
        rows.append(("held-member run-outs, shape change >= 15 dB over the noise (blind held)",
                     _pct(found, len(held)), ">= 95 %"))
    for gen in GENERATORS:
        strong = [r for r in originals if r["generator"] == gen and r["population"] == "strong"
                  and len(r["truth"].get("members") or []) == 1
                  and (r["truth"].get("family_db") or -math.inf) >= STRONG_FAMILY_DB]
        if strong:
            second = sum(bool({a["source"] for a in r["attributions"]} - true_members(r))
                         for r in strong)
            rows.append((f"strong single faults, family >= {STRONG_FAMILY_DB:.0f} dB ({gen})",
                         f"{second} with a second member in {len(strong)} "
                         f"({sum(outcome(r) == 'correct' for r in strong)} correct)",
                         "0 in >= 100"))
    for gen in GENERATORS:
        rs = [r for r in originals if r["generator"] == gen and r["population"] == "mixed"]
        if rs:
            s = score(rs)
            rows.append((f"{gen} mixed: right where an ideal detector sees the fault; wrong "
                         "members; false alarms",
                         f"{_pct(s['correct_visible'], s['visible'])}; {s['wrong_member']}; "
                         f"{s['false_alarm']} of {s['healthy']}", ">= 97 %; 0; 0"))
    lines = ["| what | measured | target |", "| --- | --- | --- |"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def readme_rows(results: list[dict[str, Any]], commit: str) -> str:
    """The README's Key-figure rows of the verdicts, from the same results as the docs' tables."""
    originals = [r for r in results if r["variant"] == "original"]
    parts, strong = [], []
    for gen in GENERATORS:
        rs = [r for r in originals if r["generator"] == gen and r["population"] == "mixed"]
        if rs:
            s = score(rs)
            parts.append(f"{gen} {_pct(s['correct_visible'], s['visible'])}, "
                         f"{s['wrong_member']} wrong, {s['false_alarm']}/{s['healthy']} false "
                         "alarms")
        st = [r for r in originals if r["generator"] == gen and r["population"] == "strong"
              and (r["truth"].get("family_db") or -math.inf) >= STRONG_FAMILY_DB]
        if st:
            second = sum(bool({a["source"] for a in r["attributions"]} - true_members(r))
                         for r in st)
            strong.append(f"{gen} {second}/{len(st)}")
    rows = []
    if parts:
        rows.append("| [verdicts](docs/benchmarks.md#populations-of-three-generators) | right where an "
                    "ideal detector sees the fault, per generator (mixed populations): "
                    + "; ".join(parts) + (f"; second members beside a strong fault: "
                                          f"{', '.join(strong)}" if strong else "")
                    + f" (`make bench-populations` at {commit}) | >= 97 %, 0, 0; 0 |")
    return "\n".join(rows)


def _pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:.1f} % ({k}/{n})" if n else "-"


def groups(results: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    out: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        out[(r["generator"] or "?", r["population"] or "?", r["variant"])].append(r)
    return dict(sorted(out.items()))


def markdown(results: list[dict[str, Any]]) -> str:
    """The per-generator table and the issue's targets per generator (original cases)."""
    head = ["generator", "population", "variant", "cases", "correct", "correct where visible",
            "missed", "wrong member", "false alarm", "refused", "planet named right",
            "wrong members at conf >= 0.9", "s per record"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for (gen, pop, variant), rs in groups(results).items():
        s = score(rs)
        planet_n = s["planet_right"] + s["planet_wrong"] + s["planet_not_named"]
        lines.append("| " + " | ".join([
            gen, pop, variant, str(s["cases"]), _pct(s["correct"], s["cases"]),
            _pct(s["correct_visible"], s["visible"]), str(s["missed"]), str(s["wrong_member"]),
            f"{s['false_alarm']} of {s['healthy']}", str(s["refused"]),
            _pct(s["planet_right"], planet_n), str(s["wrong_member_at_0_9"]),
            f"{s['median_elapsed_s']:.1f}" if s["median_elapsed_s"] is not None else "-"]) + " |")
    lines += ["", "Targets per generator (original cases): correct where the ideal detector sees "
              f"the fault >= {TARGET_CORRECT_VISIBLE:.0%}, false alarms <= {TARGET_FALSE_ALARM:.0%}"
              f", planet named right >= {TARGET_PLANET:.0%}, no wrong member.", ""]
    by_gen: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        if r["variant"] == "original":
            by_gen[r["generator"]].append(r)
    head2 = ["generator", "correct where visible", "false alarms", "planet named right",
             "wrong members", "verdict"]
    lines += ["| " + " | ".join(head2) + " |", "|" + " --- |" * len(head2)]
    for gen, rs in sorted(by_gen.items()):
        s = score(rs)
        planet_n = s["planet_right"] + s["planet_wrong"] + s["planet_not_named"]
        ok = [s["visible"] == 0 or s["correct_visible"] / s["visible"] >= TARGET_CORRECT_VISIBLE,
              s["healthy"] == 0 or s["false_alarm"] / s["healthy"] <= TARGET_FALSE_ALARM,
              planet_n == 0 or s["planet_right"] / planet_n >= TARGET_PLANET,
              s["wrong_member"] == 0]
        lines.append("| " + " | ".join([
            gen, _pct(s["correct_visible"], s["visible"]), _pct(s["false_alarm"], s["healthy"]),
            _pct(s["planet_right"], planet_n), str(s["wrong_member"]),
            "PASS" if all(ok) else "FAIL"]) + " |")
    return "\n".join(lines)


def machine_line() -> str:
    """The commit and the machine the figures were measured on."""
    commit = _commit()
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"Commit `{commit}`, {os.cpu_count()} CPUs ({cpu})."


def _commit() -> str:
    """The short commit of the tree the figures were measured on (and whether it is dirty)."""
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, check=False).stdout.strip()
        # The files the benches write themselves do not make the code a different one.
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                                "--untracked-files=no", "--", ".", ":!docs/benchmarks.md",
                                ":!diagnostics/attribution/calibration_table.py", ":!README.md"],
                               capture_output=True, text=True, check=False).stdout.strip()
        commit += " with uncommitted changes" if dirty else ""
    except OSError:
        commit = "?"
    return commit


def write_docs_block(name: str, text: str, docs: Path = DOCS) -> None:
    """Replace ``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->`` in docs/benchmarks.md."""
    content = docs.read_text(encoding="utf-8")
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if not pattern.search(content):
        raise SystemExit(f"{docs} has no {begin} ... {end} block")
    content = pattern.sub(lambda _: f"{begin}\n{text.strip()}\n{end}", content)
    docs.write_text(content, encoding="utf-8")


# ------------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("make", help="write a population of cases")
    m.add_argument("--generator", required=True, choices=GENERATORS)
    m.add_argument("--population", default="mixed")
    m.add_argument("--seed", type=int, default=20240611)
    m.add_argument("--count", type=int, default=40)
    m.add_argument("--workers", type=int, default=1)
    m.add_argument("-o", "--out", required=True, type=Path)
    r = sub.add_parser("run", help="diagnose every case of a population")
    r.add_argument("directory", type=Path)
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--relations", default="none", help="all | none | name,name,...")
    s = sub.add_parser("score", help="score results per generator and population")
    s.add_argument("directories", nargs="+", type=Path)
    s.add_argument("--markdown", action="store_true")
    s.add_argument("--write-docs", action="store_true",
                   help="replace the populations block of docs/benchmarks.md")
    args = p.parse_args(argv)
    if args.command == "make":
        return make(args.generator, args.population, args.seed, args.count, args.out,
                    args.workers)
    if args.command == "run":
        return run(args.directory, args.workers, args.relations)
    results = read_results(args.directories)
    if args.markdown or args.write_docs:
        text = markdown(results)
        shown = must_show(results)
        if args.write_docs:
            write_docs_block("populations", f"{machine_line()}\n\n{text}")
            write_docs_block("must-show", f"{machine_line()}\n\n{shown}")
            write_docs_block("verdicts", readme_rows(results, _commit()), ROOT / "README.md")
        print(text, shown, sep="\n\n")
    else:
        for key, rs in groups(results).items():
            print("/".join(key), json.dumps(score(rs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
