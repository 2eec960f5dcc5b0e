"""Accuracy of the fault attribution on labelled simulator records (the issue's figures).

Run: ``.venv/bin/python bench/attribution.py [--quick] [--dump RECORDS.json] [--cache DIR]
[--seed N ...]`` (full run about 1.5 hours on 2 cores, nearly all of it simulation; with
``--cache`` the noise-free records are kept, about 25 GB, and a second run re-diagnoses them in
about 9 minutes; ``--quick`` about 35 records for a smoke run). Prints the tables and
writes them to ``bench/attribution-results.md``. Exits 0 whatever the outcome; PASS/FAIL per target.

Records. Seven gear sets (``GEARSETS``): the paper's 80/30/140 N=4 (equally spaced, in phase), the
paper's experimental 73/26/125 with planets at 0, 90.909, 180, 270.909 deg (unequal), two sun-fixed
N=4 sets (46/26/98, sequentially phased, and 52/22/96, in phase), a 3-planet 25/32/89, a 5-planet
61/24/109 and a 6-planet 64/17/98 (all with ``Z_r = Z_s + 2 Z_p``, ``Z_s != Z_p`` and
``(Z_s + Z_r)/N`` whole; checked by ``GearSet``). The suggested 40/20/80 sun-fixed set is not
used: with the sun held ``H_p/c = Z_s/Z_p = 2`` and ``H_r/c = 1/2``, so planet sidebands fall on
the healthy grid and no planet run-out can be seen. Three populations (``SEEDS``) are drawn from
this design and scored pooled and one by one. Every record is drawn by the dataset generator
(``simulator.dataset``, docs/datasets.md), one spec per gear set and kind of record
(``population_spec``), so each is reproducible from its spec, seed and index alone. Per gear set
and population ``PER_SET`` records:
about 22 % healthy, the rest faults of the sun, the ring and every planet in turn, each a physical run-out
("am+fm": the paper's contact analysis gives a run-out both coefficients); run-out uniform in
5-40 um, run-out angle uniform; additive white noise at an SNR uniform in 0-30 dB; speed drift
uniform in [-0.02, 0.02] (``[sensor] speed_drift``); tachometer always on; ``[model] convention =
"physical"``, ``fm_form = "phase"``. Every record is ``DURATION_S`` = 30 s at 51.2 kHz, an
ordinary condition-monitoring acquisition (90-240 carrier revolutions here). A further
``IDEALISED_PER_SET`` faults per set carry only the AM or only the FM coefficients: model cases,
reported on their own and not counted in the targets.

Speed. The carrier speed is drawn per record in 3-8 rev/s, capped per gear set so that the mesh
frequency stays at or below about half the first natural frequency of the set's default physics
(``simulator.modes``): the quasi-static regime in which a planet's run-out modulates mainly its own
meshes. Nearer the first (translational) mode the floating sun spreads one planet's modulation
over every mesh (see the report's weaknesses); ``fc_range`` gives the range used per set.

Noise (SNR). Each record is simulated noise-free once; the SNR is the RMS of that clean
acceleration without its mean over the noise RMS, and the noise is then added to the clean record
with a seeded generator (``simulator.sensor.add_noise``, the simulator's own noise stage, which
it would apply at the same point: after the speed drift, before the tachometer is read). This is
the same record ``noise_rms_m_s2`` would give, at half the cost.

Held members. A ring run-out with the ring fixed (a sun run-out with the sun fixed) moves no line
to a new order: those records are diagnosed twice, without a baseline (counted correct when the
report has no attribution and says that the held member cannot be judged) and with a baseline (a
healthy record of the same gear set and operating point, its own speed drift and noise seed, the
same noise RMS), and reported separately.

Scoring. A record is correct when the top attribution's source is the true member (healthy: no
attribution). Member accuracy by SNR and run-out band is over the non-held faulty records. The
smallest run-out detected at 10 dB comes from a separate sweep (``SWEEP_RUNOUTS_UM`` at exactly
10 dB SNR, "am+fm", planet and central-member faults on three gear sets), and is interpolated
from the measured sensitivity of each member. The planet-number target counts every planet fault
at SNR >= 10 dB and run-out >= 10 um (an undetected one counts as not named); the same figure
among the planet-attributed ones is printed below it.

What the records allow. For every judgeable faulty record the worker also computes an *oracle*:
the true family's strongest first-order line in the noise-free record, order tracked with the
exact carrier angle (the simulator's edge instants, ``exact_pulse_times``), over the white-noise
floor of that line at the record's noise level; the SNR a matched filter of the whole family
would have; and the detection with the exact angle instead of the sampled tachometer. That
separates faults that are below the noise (no attribution logic can find them) from faults the
method misses, and shows what the tachometer's sampling costs.
"""

from __future__ import annotations

import os

# One thread per worker process: the two workers are the parallelism (set before numpy loads).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RESULTS_MD = ROOT / "bench" / "attribution-results.md"
SAMPLE_RATE_HZ = 51_200.0
DURATION_S = 30.0
PER_SET = 36
HEALTHY_PER_SET = 8
#: Idealised modulations per gear set (AM only, FM only), reported apart from the targets.
IDEALISED_PER_SET = 4
SNR_RANGE_DB = (0.0, 30.0)
RUNOUT_RANGE_UM = (5.0, 40.0)
DRIFT_MAX = 0.02
SWEEP_RUNOUTS_UM = (1.0, 2.0, 3.0, 5.0, 7.0, 10.0)
SWEEP_SETS = ("paper-80-30-140", "paper-exp-73-26-125", "five-61-24-109")
WORKERS = 2
#: Seeds of the record populations (``--seed`` chooses others): independent draws of the same
#: design, scored pooled and one by one, so the spread of the figures shows. The third was drawn
#: only after the detector's false-alarm setting was fixed on the first two: a held-out check.
SEED = 20240611
SEEDS = (SEED, 7, 3)
#: Folder of cached noise-free records (``--cache``), passed to the workers by environment.
CACHE_ENV = "SIDEBANDS_BENCH_CACHE"

#: SNR a known-shape (matched-filter) detector needs: P_FA = 1e-6, P_D = 0.9, (4.75 + 1.28)^2.
MATCHED_FILTER_DB = 15.6
TARGET_MEMBER = 0.97
TARGET_FALSE_ALARM = 0.02
TARGET_PLANET = 0.90

GEARSETS: dict[str, dict] = {
    "paper-80-30-140": {
        "gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                    "fixed": "ring"},
        "fc_range": (3.0, 3.5)},      # first mode 979 Hz, H_m = 140
    "paper-exp-73-26-125": {
        "gearset": {"sun_teeth": 73, "planet_teeth": 26, "ring_teeth": 125,
                    "planet_angles_deg": [0.0, 90.909, 180.0, 270.909], "fixed": "ring"},
        "fc_range": (3.0, 4.3)},      # 1074 Hz, H_m = 125
    "sun-fixed-46-26-98": {
        "gearset": {"sun_teeth": 46, "planet_teeth": 26, "ring_teeth": 98, "n_planets": 4,
                    "fixed": "sun"},
        "fc_range": (3.0, 8.0)},      # 1618 Hz, H_m = 46
    "three-25-32-89": {
        "gearset": {"sun_teeth": 25, "planet_teeth": 32, "ring_teeth": 89, "n_planets": 3,
                    "fixed": "ring"},
        "fc_range": (3.0, 8.0)},      # 2264 Hz, H_m = 89
    "sun-fixed-52-22-96": {
        "gearset": {"sun_teeth": 52, "planet_teeth": 22, "ring_teeth": 96, "n_planets": 4,
                    "fixed": "sun"},
        "fc_range": (3.0, 8.0)},      # 1489 Hz, H_m = 52 (in phase)
    "five-61-24-109": {
        "gearset": {"sun_teeth": 61, "planet_teeth": 24, "ring_teeth": 109, "n_planets": 5,
                    "fixed": "ring"},
        "fc_range": (3.0, 6.0)},      # 1313 Hz, H_m = 109
    "six-64-17-98": {
        "gearset": {"sun_teeth": 64, "planet_teeth": 17, "ring_teeth": 98, "n_planets": 6,
                    "fixed": "ring"},
        "fc_range": (3.0, 6.8)},      # 1327 Hz, H_m = 98
}


# ------------------------------------------------------------------------------------------------
# record specifications
# ------------------------------------------------------------------------------------------------
def _gearset(name: str):
    from diagnostics.kinematics import GearSet

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return GearSet(**GEARSETS[name]["gearset"])


def _held_members(name: str) -> tuple[str, ...]:
    """Members whose run-out moves no line (the diagnosis's rule): judged against a baseline."""
    from diagnostics.attribution.families import MemberOrders

    return MemberOrders.of(_gearset(name)).held


def make_specs(quick: bool, seed: int = SEED, sweep: bool = True) -> list[dict]:
    """The labelled records of one population (deterministic for a seed), drawn by the dataset
    generator (:mod:`simulator.dataset`).

    Each group of records of one gear set and one kind (healthy, a planet fault, a sun fault, a
    ring fault, an idealised AM or FM fault, a sweep point) is a dataset spec of its own with
    ``count`` records, so the design's exact counts per member are kept while every drawn value
    (speed, drift, run-out, run-out angle, the faulty planet, the noise seed) comes from the
    generator's draw of that record. Its seed is derived from the population's seed, the gear
    set and the group (``SeedSequence``). What is not a scenario value (the SNR, the baseline's
    drift and noise seed) is drawn per record from ``SeedSequence([group seed, index, 1])``.
    """
    specs: list[dict] = []
    per_set, healthy = (5, 1) if quick else (PER_SET, HEALTHY_PER_SET)
    for s, name in enumerate(GEARSETS):
        faulty = per_set - healthy
        n_planet = round(faulty * 0.45)
        n_sun = (faulty - n_planet + 1) // 2
        groups = [(None, healthy), ("planet", n_planet), ("sun", n_sun),
                  ("ring", faulty - n_planet - n_sun)]
        k = 0
        for g, (member, count) in enumerate(groups):
            for spec in _drawn_specs(name, _group_seed(seed, s, g), count, member):
                spec.update(id=len(specs), index_in_set=k)
                specs.append(spec)
                k += 1
    if not quick:
        for s, name in enumerate(GEARSETS):
            central = "sun" if _gearset(name).fixed != "sun" else "ring"
            for k in range(IDEALISED_PER_SET):
                member = "planet" if k % 2 == 0 else central
                modulation = "am" if k < IDEALISED_PER_SET // 2 else "fm"
                for spec in _drawn_specs(name, _group_seed(seed, s, 10 + k), 1, member,
                                         modulation=modulation):
                    spec.update(id=len(specs), idealised=True)
                    specs.append(spec)
        for s, name in enumerate(SWEEP_SETS if sweep else ()):
            central = "sun" if _gearset(name).fixed != "sun" else "ring"
            for r, runout in enumerate(SWEEP_RUNOUTS_UM):
                for m, member in enumerate(("planet", central)):
                    for spec in _drawn_specs(name, _group_seed(seed, 100 + s, 10 * r + m), 1,
                                             member, runout_um=runout):
                        spec.update(id=len(specs), snr_db=10.0, sweep=True)
                        specs.append(spec)
    return specs


def _group_seed(seed: int, *path: int) -> int:
    """A dataset seed for one group of records of a population."""
    return int(np.random.SeedSequence([seed, *path]).generate_state(2, np.uint64)[0] >> 1)


def population_spec(name: str, seed: int, count: int, member: str | None, *,
                    modulation: str = "am+fm", runout_um: float | None = None):
    """The dataset spec of ``count`` records of gear set ``name``: healthy (``member`` None) or a
    run-out of ``member`` (a planet: any of them), with the bench's draws (module docstring)."""
    from simulator.dataset import dataset_spec_from_dict

    lo, hi = GEARSETS[name]["fc_range"]
    mesh_order = _gearset(name).orders("carrier").mesh
    faults = []
    if member is not None:
        # A run-out modulates both the amplitude and the phase of its meshes (the paper's
        # contact analysis gives both coefficients): "am+fm" is the physical fault.
        fault = {"member": member,
                 "runout_um": runout_um if runout_um is not None
                 else {"range": list(RUNOUT_RANGE_UM)},
                 "phase_deg": {"range": [0.0, 360.0]}, "modulation": modulation}
        if member == "planet":
            fault["planet"] = "any"
        faults.append(fault)
    data = {
        "dataset": {"count": count, "seed": seed, "healthy_fraction": 1.0 if member is None
                    else 0.0},
        "gearset": GEARSETS[name]["gearset"],
        "operating": {"mesh_frequency_hz": {"range": [lo * mesh_order, hi * mesh_order]}},
        "model": {"convention": "physical", "fm_form": "phase"},
        "faults": faults,
        "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": DURATION_S,
                   "speed_drift": {"range": [-DRIFT_MAX, DRIFT_MAX]}, "noise_rms_m_s2": 0.0,
                   "tachometer": True},
    }
    return dataset_spec_from_dict(data, f"population {name}")


def _drawn_specs(name: str, seed: int, count: int, member: str | None, **kinds) -> list[dict]:
    """The bench's record specs of one group, each from the generator's draw of its index."""
    from simulator.dataset import draw_recording

    if count == 0:
        return []
    spec = population_spec(name, seed, count, member, **kinds)
    mesh_order = _gearset(name).orders("carrier").mesh
    out = []
    for index in range(count):
        draw = draw_recording(spec, index)
        if draw.error is not None:
            raise RuntimeError(f"{name}, group seed {seed}, record {index}: {draw.error}")
        scenario = draw.scenario
        extra = np.random.default_rng(np.random.SeedSequence([seed, index, 1]))
        record = {
            "id": index, "gearset": name,
            "carrier_hz": scenario.operating.mesh_frequency_hz / mesh_order,
            "snr_db": float(extra.uniform(*SNR_RANGE_DB)),
            "drift": scenario.sensor.speed_drift, "seed": scenario.sensor.seed,
            "base_seed": int(extra.integers(1, 2**31 - 1)),
            "base_drift": float(extra.uniform(-DRIFT_MAX, DRIFT_MAX)),
            "member": None, "planet": None, "runout_um": 0.0, "phase_deg": 0.0,
            "modulation": None, "held": False, "sweep": False, "idealised": False,
            "scenario": scenario.to_json_dict(),
        }
        if scenario.faults:
            fault = scenario.faults[0]
            record.update(member=fault.member, planet=fault.planet, runout_um=fault.runout_um,
                          phase_deg=fault.phase_deg, modulation=fault.modulation,
                          held=fault.member in _held_members(name))
        out.append(record)
    return out


# ------------------------------------------------------------------------------------------------
# one record (worker)
# ------------------------------------------------------------------------------------------------
def _scenario(spec: dict, healthy: bool = False, drift: float | None = None):
    """The drawn scenario of a record; ``healthy`` without its fault, ``drift`` another drift."""
    from simulator.scenario import scenario_from_dict

    data = json.loads(json.dumps(spec["scenario"]))
    if healthy:
        data["faults"] = []
    if drift is not None:
        data["sensor"]["speed_drift"] = drift
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scenario_from_dict(data)


def _noisy(recording, noise_rms: float, seed: int):
    from simulator.sensor import add_noise

    return dataclasses.replace(recording, acceleration_m_s2=add_noise(
        np.asarray(recording.acceleration_m_s2), noise_rms, seed))


def _summary(report) -> dict:
    atts = [{"source": a.source, "planet": a.planet, "confidence": a.confidence,
             "modulation": a.modulation, "fm_fraction": a.fm_fraction,
             "planet_shares": a.planet_shares, "method": a.method,
             "evidence": [(e.order, e.family, round(e.snr_db, 1)) for e in a.evidence[:4]]}
            for a in report.attributions]
    fams = {f.member: {"strongest_snr_db": f.strongest_snr_db,
                       "significant": f.lines_significant, "energy_ratio": f.energy_ratio}
            for f in report.families}
    return {"attributions": atts, "families": fams, "ambiguities": list(report.ambiguities),
            "warnings": list(report.warnings)}


def exact_pulse_times(spec: dict, n_samples: int, fs: float) -> np.ndarray:
    """Instants of the simulated tachometer's rising edges, exactly (no sampling).

    The simulator reads a constant-speed record at ``tau(t) = t + d (t^2 / (2T) - t / 2)``
    (``simulator.sensor.drifted_time``) and puts an edge where ``tau(t) f_c`` is whole.
    """
    fc, d = spec["carrier_hz"], spec["drift"]
    span = n_samples / fs
    t_end = (n_samples - 1) / fs
    tau_end = t_end + d * (t_end**2 / (2.0 * span) - t_end / 2.0)
    target = np.arange(0, math.floor(tau_end * fc) + 1) / fc
    if d == 0.0:
        return target
    a, b = d / (2.0 * span), 1.0 - d / 2.0
    return (-b + np.sqrt(b * b + 4.0 * a * target)) / (2.0 * a)


def _families(x: np.ndarray, recording, angle) -> dict:
    """Family evidence of a channel order-tracked with a given angle: the diagnosis's own
    stages (``track_orders``, then ``family_evidence`` in the gear set's orders)."""
    from diagnostics.attribution.families import MemberOrders, family_evidence
    from diagnostics.diagnosis import gear_context, track_orders

    gearset = gear_context(recording).gearset
    channel = dataclasses.replace(recording, acceleration_m_s2=x)
    tracked = track_orders(channel, angle, gearset)
    return family_evidence(tracked.signal, MemberOrders.of(gearset)).families


def oracle(spec: dict, clean, noisy, noise_rms: float) -> dict:
    """What the record allows, with the tachometer's sampling taken out.

    ``oracle_db``: the true family's strongest first-order line of the *noise-free* record, order
    tracked with the exact angle, over the white-noise floor of that line at the record's noise
    level (a noise-only record through the same fit): the line SNR an ideal angle would give.
    ``family_db``: the same for the whole first-order family, ``10 log10 sum (a_j / sigma_j)^2``:
    the SNR of a matched filter that knew the family's shape (an upper bound for any detector).
    ``exact_detected``: the members detected in the noisy record order tracked with the exact
    angle instead of the sampled tachometer (everything else as in the diagnosis).
    """
    from diagnostics.attribution.families import detection
    from diagnostics.orders.tachometer import shaft_angle_from_pulses
    from simulator.sensor import add_noise

    fs, n = clean.sample_rate_hz, clean.n_samples
    angle = shaft_angle_from_pulses(exact_pulse_times(spec, n, fs), t_start_s=0.0,
                                    t_end_s=(n - 1) / fs)
    member = spec["member"]
    f_clean = _families(np.asarray(clean.acceleration_m_s2), clean, angle)[member]
    noise = add_noise(np.zeros(n), noise_rms, spec["seed"] + 1)
    f_noise = _families(noise, clean, angle)[member]
    sigma = {(r.candidate.order, r.candidate.harmonic): r.amplitude / 10.0 ** (r.snr_db / 20.0)
             for r in f_noise.readings}
    best, total = -math.inf, 0.0
    for r in f_clean.readings:
        key = (r.candidate.order, r.candidate.harmonic)
        if r.candidate.n == 1 and key in sigma and sigma[key] > 0:
            best = max(best, 20.0 * math.log10(max(r.amplitude, 1e-300) / sigma[key]))
            total += (r.amplitude / sigma[key]) ** 2
    fams_exact = _families(np.asarray(noisy.acceleration_m_s2), noisy, angle)
    return {"oracle_db": best if math.isfinite(best) else None,
            "family_db": 10.0 * math.log10(total) if total > 0 else None,
            "exact_detected": [m for m, f in fams_exact.items() if f.judgeable and detection(
                f.readings)],
            "exact_strongest_db": max((r.snr_db for r in fams_exact[member].readings
                                       if r.candidate.n == 1), default=None)}


def _simulated(scenario) -> tuple:
    """The noise-free record of a scenario and whether it came from the ``--cache`` folder.

    The key is a hash of the whole validated scenario, so a changed model or record setting never
    reads a stale record. Written to a temporary name and renamed: a killed run leaves no half file.
    """
    import hashlib
    import pickle

    from simulator.recording import simulate_recording

    folder = os.environ.get(CACHE_ENV)
    if not folder:
        return simulate_recording(scenario), False
    key = hashlib.sha1(scenario.model_dump_json().encode()).hexdigest()[:20]
    path = Path(folder) / f"{key}.pickle"
    if path.exists():
        with path.open("rb") as fh:
            return pickle.load(fh), True
    recording = simulate_recording(scenario)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as fh:
            pickle.dump(recording, fh, protocol=pickle.HIGHEST_PROTOCOL)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return recording, False


def run_one(spec: dict) -> dict:
    """Simulate, add noise, diagnose (twice for held members); never raises."""
    from diagnostics.diagnosis import diagnose, gear_context

    t0 = time.perf_counter()
    out = dict(spec)
    try:
        clean, cached = _simulated(_scenario(spec))
        x = np.asarray(clean.acceleration_m_s2)
        clean_rms = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
        noise_rms = clean_rms / 10.0 ** (spec["snr_db"] / 20.0)
        rec = _noisy(clean, noise_rms, spec["seed"])
        t_sim = time.perf_counter() - t0
        ctx = gear_context(rec)
        out["plain"] = _summary(diagnose(rec, ctx).report)
        if spec["held"]:
            base_clean, base_cached = _simulated(_scenario(spec, healthy=True,
                                                           drift=spec["base_drift"]))
            cached = cached and base_cached
            base = _noisy(base_clean, noise_rms, spec["base_seed"])
            out["with_baseline"] = _summary(diagnose(rec, ctx, baseline=base).report)
        if spec["member"] and not spec["held"]:
            out["oracle"] = oracle(spec, clean, rec, noise_rms)
        out.update(clean_rms=clean_rms, noise_rms=noise_rms, error=None, t_sim=t_sim,
                   cached=cached)
    except Exception as exc:  # noqa: BLE001 - a refused record is a result too
        out.update(error=f"{type(exc).__name__}: {exc}")
    out["t_total"] = time.perf_counter() - t0
    return out


# ------------------------------------------------------------------------------------------------
# scoring and tables
# ------------------------------------------------------------------------------------------------
def _top(result: dict, key: str = "plain") -> dict | None:
    s = result.get(key)
    if not s or not s["attributions"]:
        return None
    return s["attributions"][0]


def predicted(result: dict, key: str = "plain") -> str:
    if result.get("error"):
        return "refused"
    top = _top(result, key)
    return "healthy" if top is None else top["source"]


def truth(result: dict) -> str:
    return result["member"] or "healthy"


def correct(result: dict, key: str = "plain") -> bool:
    return predicted(result, key) == truth(result)


def held_statement(result: dict) -> bool:
    """Without a baseline: no attribution and the report says the held member cannot be judged."""
    s = result.get("plain")
    if not s or s["attributions"]:
        return False
    return any(f"of the {held} (the held member)" in a and "cannot be judged" in a
               for held in _held_members(result["gearset"]) for a in s["ambiguities"])


def pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:5.1f} % ({k}/{n})" if n else "   -   (0/0)"


def table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    fmt = "| " + " | ".join(f"{{:{w}}}" for w in widths) + " |"
    lines = [fmt.format(*header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += [fmt.format(*[str(c) for c in r]) for r in rows]
    return "\n".join(lines)


def band(value: float, edges: list[float]) -> int | None:
    for i in range(len(edges) - 1):
        last = i == len(edges) - 2
        if edges[i] <= value < edges[i + 1] or (last and value == edges[i + 1]):
            return i
    return None


def band_accuracy(records: list[dict], field: str, edges: list[float]) -> list[str]:
    """Correct attributions among ``records`` in each band of ``field`` (one cell per band)."""
    cells = []
    for i in range(len(edges) - 1):
        sel = [r for r in records if band(r[field], edges) == i]
        cells.append(pct(sum(correct(r) for r in sel), len(sel)))
    return cells


def analyse(results: list[dict], runtime_s: float, quick: bool) -> tuple[str, dict]:
    from diagnostics.settings import DEFAULT_SETTINGS

    strong_line_db = DEFAULT_SETTINGS.strong_line_db

    main = [r for r in results if not r["sweep"] and not r.get("idealised")]
    sweep = [r for r in results if r["sweep"]]
    idealised = [r for r in results if r.get("idealised")]
    judged = [r for r in main if not r["held"]]
    faulty = [r for r in judged if r["member"]]
    healthy = [r for r in judged if not r["member"]]
    held = [r for r in main if r["held"]]
    out: list[str] = []
    verdicts: dict[str, bool] = {}
    classes = ["healthy", "sun", "ring", "planet"]

    out.append(f"# Attribution benchmark{' (quick)' if quick else ''}\n")
    n_pop = len({r.get("population") for r in main})
    out.append(f"{len(main)} labelled records over {len(GEARSETS)} gear sets"
               + (f" in {n_pop} populations drawn with different seeds" if n_pop > 1 else "")
               + " "
               f"({len(faulty)} judgeable faults, {len(healthy)} healthy, {len(held)} held-member "
               f"faults with a baseline) + {len(idealised)} idealised-modulation and "
               f"{len(sweep)} sweep records; {DURATION_S:g} s at {SAMPLE_RATE_HZ / 1e3:g} kHz "
               f"({min(DURATION_S * r['carrier_hz'] for r in results):.0f}-"
               f"{max(DURATION_S * r['carrier_hz'] for r in results):.0f} carrier revolutions), "
               f"physical run-outs ('am+fm'), tachometer on, SNR "
               f"{SNR_RANGE_DB[0]:g}-{SNR_RANGE_DB[1]:g} dB, run-out {RUNOUT_RANGE_UM[0]:g}-"
               f"{RUNOUT_RANGE_UM[1]:g} um, speed drift up to {100 * DRIFT_MAX:g} %. "
               f"Wall time {runtime_s / 60:.1f} min with {WORKERS} workers"
               + (f" ({sum(bool(r.get('cached')) for r in results)} of {len(results)} records' "
                  "noise-free simulations read from the --cache folder)"
                  if any(r.get("cached") for r in results) else "") + ".\n")
    refused = [r for r in results if r.get("error")]
    if refused:
        out.append(f"Refused or failed records: {len(refused)}; first: {refused[0]['error']}\n")

    # confusion matrix
    cm: dict[tuple[str, str], int] = Counter((truth(r), predicted(r)) for r in judged)
    cols = classes + (["refused"] if any(predicted(r) == "refused" for r in judged) else [])
    rows = [[t] + [str(cm.get((t, p), 0)) for p in cols] for t in classes
            if any(truth(r) == t for r in judged)]
    out.append("## Confusion matrix (judgeable records; rows true member, columns top "
               "attribution)\n")
    out.append(table(["true \\ attributed"] + cols, rows) + "\n")
    out.append(f"Overall: {pct(sum(correct(r) for r in judged), len(judged))} correct.\n")

    # by SNR and run-out band
    snr_edges, ro_edges = [0.0, 10.0, 20.0, 30.0], [5.0, 10.0, 20.0, 40.0]
    groups = ((faulty, "am+fm (physical)"),
              ([r for r in idealised if r["modulation"] == "am"], "am only (idealised)"),
              ([r for r in idealised if r["modulation"] == "fm"], "fm only (idealised)"))
    rows = [[label] + band_accuracy(sel, "snr_db", snr_edges) for sel, label in groups]
    out.append("## Member accuracy by SNR band (judgeable faulty records)\n")
    out.append("The idealised rows are faults with only the AM or only the FM coefficients of "
               "a run-out (model cases, not counted in the targets): the paper's FM "
               "coefficients are 25-40 dB weaker in effect than its AM ones.\n")
    out.append(table(["modulation", "0-10 dB", "10-20 dB", "20-30 dB"], rows) + "\n")
    rows = [[label] + band_accuracy(sel, "runout_um", ro_edges) for sel, label in groups]
    out.append("## Member accuracy by run-out band (judgeable faulty records)\n")
    out.append(table(["modulation", "5-10 um", "10-20 um", "20-40 um"], rows) + "\n")
    rows = []
    for m in ("sun", "ring", "planet"):
        sel = [r for r in faulty if r["member"] == m]
        if sel:
            rows.append([m] + band_accuracy(sel, "snr_db", snr_edges))
    out.append("By member and SNR band:\n")
    out.append(table(["member", "0-10 dB", "10-20 dB", "20-30 dB"], rows) + "\n")
    rows = []
    for name in GEARSETS:
        sel = [r for r in judged if r["gearset"] == name]
        rows.append([name, pct(sum(correct(r) for r in sel), len(sel))])
    out.append("By gear set (judgeable records incl. healthy):\n")
    out.append(table(["gear set", "correct"], rows) + "\n")

    # smallest run-out at 10 dB
    out.append("## Smallest run-out detected correctly at 10 dB SNR\n")
    if sweep:
        rows = []
        for name in SWEEP_SETS:
            for m in ("planet", "sun", "ring"):
                b = sorted((r for r in sweep if r["gearset"] == name and r["member"] == m),
                           key=lambda r: r["runout_um"])
                if not b:
                    continue
                smallest = None
                for r in reversed(b):
                    if not correct(r):
                        break
                    smallest = r["runout_um"]
                sens = [r["oracle"]["oracle_db"] - r["snr_db"] - 20.0 * math.log10(
                    r["runout_um"] / 20.0) for r in results
                    if r["gearset"] == name and r["member"] == m and r.get("oracle")
                    and r["oracle"]["oracle_db"] is not None and r["modulation"] != "fm"]
                predicted_um = (20.0 * 10.0 ** ((strong_line_db - 10.0 - float(np.median(sens)))
                                                / 20.0) if sens else math.nan)
                rows.append([name, m] + ["ok" if correct(r) else predicted(r) for r in b]
                            + [f"{smallest:g}" if smallest is not None else "> "
                               f"{SWEEP_RUNOUTS_UM[-1]:g}", f"{predicted_um:.1f}"])
        out.append("Sweep at exactly 10 dB SNR, 'am+fm', one planet fault and one central-member "
                   "fault per run-out and gear set (top attribution per run-out). `from`: the "
                   "smallest run-out from which every larger one is attributed correctly; "
                   "`interpolated`: the run-out at which the median sensitivity of that member "
                   f"in that gear set (all records, see 'What the records allow') puts the "
                   f"strongest line at the {strong_line_db:g} dB detection threshold at 10 dB "
                   "SNR.\n")
        out.append(table(["gear set", "member"] + [f"{ro:g} um" for ro in SWEEP_RUNOUTS_UM]
                         + ["from (um)", "interpolated (um)"], rows) + "\n")
    near = [r for r in faulty if 7.0 <= r["snr_db"] <= 13.0 and r["modulation"] != "fm"]
    if near:
        ok = sorted(r["runout_um"] for r in near if correct(r))
        bad = sorted(r["runout_um"] for r in near if not correct(r))
        out.append(f"Main set, SNR 7-13 dB, am/am+fm: {len(near)} records; smallest correct "
                   f"{ok[0] if ok else float('nan'):.1f} um; misattributed at "
                   f"{', '.join(f'{v:.1f}' for v in bad) or 'none'} um.\n")

    # false alarms
    fa = [r for r in healthy if predicted(r) != "healthy"]
    fa_rate = len(fa) / len(healthy) if healthy else math.nan
    out.append("## False alarms on healthy records\n")
    out.append(f"{pct(len(fa), len(healthy))} of healthy records have an attribution"
               + (": " + "; ".join(f"#{r['id']} {r['gearset']} -> {predicted(r)}" for r in fa)
                  if fa else "") + ".\n")

    # planet number
    planets = [r for r in faulty if r["member"] == "planet"]
    named = [r for r in planets if correct(r)]
    ok_named = [r for r in named if _top(r)["planet"] == r["planet"]]
    region = [r for r in planets if r["snr_db"] >= 10.0 and r["runout_um"] >= 10.0]
    ok_region = [r for r in region if correct(r) and _top(r)["planet"] == r["planet"]]
    out.append("## Planet number (planet faults, tachometer)\n")
    rows = [["planet faults attributed to the planet", pct(len(ok_named), len(named))],
            ["all planet faults", pct(sum(correct(r) and _top(r)["planet"] == r["planet"]
                                          for r in planets), len(planets))],
            ["planet faults at SNR >= 10 dB, run-out >= 10 um", pct(len(ok_region), len(region))]]
    out.append(table(["subset", "planet named correctly"], rows) + "\n")
    wrong_planet = Counter("not named" if _top(r)["planet"] is None else "wrong planet"
                           for r in named if _top(r)["planet"] != r["planet"])
    if wrong_planet:
        out.append("Of those attributed to the planet but not named correctly: "
                   + ", ".join(f"{k} {v}" for k, v in wrong_planet.items()) + ".\n")
    rows = []
    for name in GEARSETS:
        sel = [r for r in named if r["gearset"] == name]
        if sel:
            rows.append([name, pct(sum(_top(r)["planet"] == r["planet"] for r in sel), len(sel))])
    out.append(table(["gear set", "planet named (of planet-attributed)"], rows) + "\n")

    # modulation
    out.append("## Modulation agreement (correctly attributed faults)\n")
    good = [r for r in faulty + idealised if correct(r)]
    cmm = Counter((r["modulation"], _top(r)["modulation"]) for r in good)
    kinds = ["am", "fm", "am+fm"]
    out.append(table(["true \\ reported"] + kinds,
                     [[t] + [str(cmm.get((t, p), 0)) for p in kinds] for t in kinds]) + "\n")
    agree = sum(r["modulation"] == _top(r)["modulation"] for r in good)
    has_fm = sum(("fm" in r["modulation"]) == ("fm" in _top(r)["modulation"]) for r in good)
    has_am = sum(("am" in r["modulation"]) == ("am" in _top(r)["modulation"]) for r in good)
    out.append(f"Exact agreement {pct(agree, len(good))}; AM present/absent agrees in "
               f"{pct(has_am, len(good))}; FM present/absent agrees in {pct(has_fm, len(good))}.\n")

    # reliability
    out.append("## Reliability of the reported confidence (top attribution, all records with one)\n")
    pairs = []
    for r in main:
        key = "with_baseline" if r["held"] else "plain"
        top = _top(r, key)
        if top is not None:
            pairs.append((top["confidence"], correct(r, key)))
    edges = [0.0, 0.5, 0.8, 0.95, 0.99, 0.9999, 1.0 + 1e-12]
    rows = []
    for i in range(len(edges) - 1):
        b = [ok for c, ok in pairs if edges[i] <= c < edges[i + 1]]
        cs = [c for c, _ in pairs if edges[i] <= c < edges[i + 1]]
        hi = "1" if i == len(edges) - 2 else f"{edges[i + 1]:g}"
        rows.append([f"[{edges[i]:g}, {hi}{']' if i == len(edges) - 2 else ')'}",
                     str(len(b)), f"{np.mean(cs):.4f}" if cs else "-",
                     pct(sum(b), len(b))])
    out.append(table(["confidence", "records", "mean confidence", "fraction correct"], rows)
               + "\n")

    # held members
    out.append("## Held-member faults (ring with the ring fixed, sun with the sun fixed)\n")
    rows = []
    for m in ("ring", "sun"):
        sel = [r for r in held if r["member"] == m]
        if not sel:
            continue
        rows.append([m, str(len(sel)), pct(sum(held_statement(r) for r in sel), len(sel)),
                     pct(sum(correct(r, "with_baseline") for r in sel), len(sel))])
    out.append(table(["member", "records", "no baseline: 'cannot be judged', no attribution",
                      "with baseline: correct"], rows) + "\n")
    hb = [r for r in held]
    cmh = Counter(predicted(r, "with_baseline") for r in hb)
    out.append("With baseline, top attribution: " + ", ".join(f"{k} {v}" for k, v in
                                                              sorted(cmh.items())) + ".\n")
    rows = []
    for i in range(3):
        b = [r for r in hb if band(r["snr_db"], snr_edges) == i]
        rows.append([f"{snr_edges[i]:g}-{snr_edges[i + 1]:g} dB",
                     pct(sum(correct(r, "with_baseline") for r in b), len(b))])
    out.append(table(["SNR", "with baseline: correct"], rows) + "\n")
    base_healthy = sum(1 for r in held if r.get("with_baseline") and not r["with_baseline"][
        "attributions"])
    out.append(f"Held faults the baseline comparison missed: {base_healthy}.\n")

    # targets
    out.append("## Targets\n")
    tgt = [r for r in faulty if r["snr_db"] >= 10.0 and r["runout_um"] >= 10.0]
    acc = sum(correct(r) for r in tgt) / len(tgt) if tgt else math.nan
    planet_acc = len(ok_region) / len(region) if region else math.nan
    region_named = [r for r in region if correct(r)]
    tgt_allowed = [r for r in tgt if r.get("oracle") and (r["oracle"]["oracle_db"] or -math.inf)
                   >= strong_line_db]
    verdicts["member"] = acc >= TARGET_MEMBER
    verdicts["false_alarm"] = fa_rate <= TARGET_FALSE_ALARM
    verdicts["planet"] = planet_acc >= TARGET_PLANET

    def pf(ok: bool) -> str:
        return "PASS" if ok else "FAIL"

    rows = [
        [">= 97 % correct members, SNR >= 10 dB, run-out >= 10 um",
         pct(sum(correct(r) for r in tgt), len(tgt)), pf(verdicts["member"])],
        ["  the same where the record allows it (oracle line SNR >= detection threshold)",
         pct(sum(correct(r) for r in tgt_allowed), len(tgt_allowed)),
         pf(len(tgt_allowed) > 0 and sum(correct(r) for r in tgt_allowed)
            >= TARGET_MEMBER * len(tgt_allowed))],
        ["<= 2 % false alarms on healthy records", pct(len(fa), len(healthy)),
         pf(verdicts["false_alarm"])],
        [">= 90 % planet named, planet faults with tachometer (SNR >= 10, run-out >= 10)",
         pct(len(ok_region), len(region)), pf(verdicts["planet"])],
        ["  the same among those attributed to the planet",
         pct(len(ok_region), len(region_named)),
         pf(len(region_named) > 0 and len(ok_region) >= TARGET_PLANET * len(region_named))],
    ]
    populations = sorted({r.get("population") for r in main} - {None})
    if len(populations) > 1:
        for pop in populations:
            sel = [r for r in tgt if r.get("population") == pop]
            sel_fa = [r for r in healthy if r.get("population") == pop]
            sel_pl = [r for r in region if r.get("population") == pop]
            rows += [[f"  population {pop}: correct members (same region)",
                      pct(sum(correct(r) for r in sel), len(sel)),
                      pf(sum(correct(r) for r in sel) >= TARGET_MEMBER * len(sel))],
                     [f"  population {pop}: false alarms",
                      pct(sum(predicted(r) != "healthy" for r in sel_fa), len(sel_fa)),
                      pf(sum(predicted(r) != "healthy" for r in sel_fa)
                         <= TARGET_FALSE_ALARM * len(sel_fa))],
                     [f"  population {pop}: planet named (same region)",
                      pct(sum(correct(r) and _top(r)["planet"] == r["planet"] for r in sel_pl),
                          len(sel_pl)),
                      pf(sum(correct(r) and _top(r)["planet"] == r["planet"] for r in sel_pl)
                         >= TARGET_PLANET * len(sel_pl))]]
    out.append(table(["target", "measured", "verdict"], rows) + "\n")
    if len(populations) > 1:
        out.append(f"The first rows pool the {len(populations)} populations (seeds "
                   f"{', '.join(str(p) for p in populations)}: the same design drawn again); the "
                   "population rows show how much the figures move from one draw to the next.\n")

    # what the records allow
    out.append("## What the records allow (judgeable faulty records)\n")
    out.append(f"`oracle`: the true family's strongest first-order line in the noise-free record, "
               f"order tracked with the exact angle, over the white-noise floor of that line at the "
               f"record's noise level: the line SNR an ideal measurement chain would give. Below "
               f"{strong_line_db:g} dB (the detection threshold) the fault is below the noise "
               f"for this detector whatever the attribution does. `exact angle`: the noisy record "
               f"diagnosed (steps 1-3) with the exact carrier angle instead of the sampled "
               f"tachometer.\n")
    out.append(f"`matched filter`: the family's whole first-order energy over the noise "
               f"(``family_db``), what a detector knowing the family's shape would see; "
               f"{MATCHED_FILTER_DB:g} dB is what such a detector needs for a false-alarm "
               f"probability of 1e-6 and a detection probability of 0.9 (d' = 4.75 + 1.28).\n")
    with_oracle = [r for r in faulty if r.get("oracle") and r["oracle"]["oracle_db"] is not None]
    rows = []
    for label, sel in (("all", with_oracle),
                       ("SNR >= 10 dB, run-out >= 10 um", [r for r in with_oracle
                                                            if r["snr_db"] >= 10.0
                                                            and r["runout_um"] >= 10.0])):
        above = [r for r in sel if r["oracle"]["oracle_db"] >= strong_line_db]
        below = [r for r in sel if r["oracle"]["oracle_db"] < strong_line_db]
        exact_ok = [r for r in sel if r["member"] in r["oracle"]["exact_detected"]]
        bound = [r for r in sel if (r["oracle"]["family_db"] or -math.inf) >= MATCHED_FILTER_DB]
        rows.append([label, str(len(sel)), pct(len(above), len(sel)),
                     pct(sum(correct(r) for r in above), len(above)),
                     pct(sum(correct(r) for r in below), len(below)),
                     pct(len(exact_ok), len(sel)), pct(len(bound), len(sel))])
    out.append(table(["records", "n", "oracle >= threshold", "correct, oracle >= thr.",
                      "correct, oracle < thr.", "detected with exact angle",
                      f"matched filter >= {MATCHED_FILTER_DB:g} dB"], rows) + "\n")
    ideal_oracle = [r for r in idealised if r.get("oracle") and r["oracle"]["oracle_db"] is not None]
    rows = []
    for name in GEARSETS:
        cells = [name]
        for sel in (with_oracle, [r for r in ideal_oracle if r["modulation"] == "fm"]):
            sel = [r for r in sel if r["gearset"] == name]
            for m in ("sun", "ring", "planet"):
                v = [r["oracle"]["oracle_db"] - r["snr_db"] - 20.0 * math.log10(
                    r["runout_um"] / 20.0) for r in sel if r["member"] == m]
                cells.append(f"{np.median(v):+.1f} ({len(v)})" if v else "-")
        rows.append(cells)
    out.append("Sensitivity: median oracle line SNR of a 20 um run-out in a record of 0 dB SNR "
               "(oracle - SNR - 20 log10(run-out / 20 um); the record SNR a 20 um fault needs is "
               "about the detection threshold minus this figure; records in brackets):\n")
    out.append(table(["gear set", "sun am+fm", "ring am+fm", "planet am+fm",
                      "sun fm", "ring fm", "planet fm"], rows) + "\n")

    # failures
    bad = [r for r in judged + idealised if not correct(r)]
    bad += [r for r in held if not correct(r, "with_baseline")]
    out.append(f"## Misattributed records ({len(bad)})\n")
    rows = []
    for r in sorted(bad, key=lambda r: (r["gearset"], r["id"])):
        key = "with_baseline" if r["held"] else "plain"
        s = r.get(key) or {}
        fams = s.get("families", {})
        top = _top(r, key)
        fam_txt = " ".join(f"{m[0]}:{'-' if v['strongest_snr_db'] is None else round(v['strongest_snr_db'])}"
                           f"/{v['significant']}" for m, v in fams.items())
        rows.append([str(r["id"]), r["gearset"], truth(r) + (f"{r['planet']}" if r["planet"] else ""),
                     r["modulation"] or "-", f"{r['runout_um']:.1f}", f"{r['snr_db']:.1f}",
                     f"{100 * r['drift']:+.2f}", predicted(r, key)
                     + (f" ({top['confidence']:.3f})" if top else ""), fam_txt,
                     _oracle_cell(r), ",".join(r["oracle"]["exact_detected"]) or "-"
                     if r.get("oracle") else "-"])
    out.append(table(["id", "gear set", "truth", "mod", "um", "SNR dB", "drift %", "attributed",
                      "families: strongest SNR dB / lines >= 10 dB", "oracle dB",
                      "exact angle"], rows) + "\n")
    for label, sel in (("simulation + diagnosis", [r for r in results if not r.get("cached")]),
                       ("diagnosis of a cached record", [r for r in results if r.get("cached")])):
        t_rec = [r["t_total"] for r in sel]
        if t_rec:
            out.append(f"Per-record time ({label}, in a worker): median "
                       f"{np.median(t_rec):.1f} s, max {np.max(t_rec):.1f} s.\n")
    from bench.class_table import class_tables

    out.append("## By record class (the table bench/independent.py prints; `--beside` there "
               "puts the two benches side by side)\n")
    out.append(class_tables({"project (simulator)": scored_records(results)}) + "\n")
    return "\n".join(out), verdicts


def _spacing(name: str) -> str:
    """``unequal`` (planets at given angles), else ``in-phase`` when N divides Z_s and Z_r (every
    planet meshes in the same phase), else ``sequential``, in the words of bench/independent.py."""
    g = GEARSETS[name]["gearset"]
    if "planet_angles_deg" in g:
        return "unequal, sequential"
    n = g["n_planets"]
    in_phase = g["sun_teeth"] % n == 0 and g["ring_teeth"] % n == 0
    return f"equal, {'in-phase' if in_phase else 'sequential'}"


def scored(result: dict) -> list:
    """The record as the common class table reads it (``bench/class_table.py``): the plain
    diagnosis, and for a held member the diagnosis against its baseline. The target region is the
    independent bench's (oracle line >= 12 dB or family >= 20 dB); held members have no oracle and
    take this bench's own region (SNR >= 10 dB and run-out >= 10 um)."""
    from bench.class_table import Scored

    if result.get("sweep") or result.get("idealised"):
        return []
    g = GEARSETS[result["gearset"]]["gearset"]
    n = g.get("n_planets", len(g.get("planet_angles_deg", ())))
    member = result["member"]
    kind = ("healthy" if member is None else "planet" if member == "planet"
            else "held-gear" if result["held"] else "rotating-gear")
    key = "with_baseline" if result["held"] else "plain"
    s = result.get(key)
    if result.get("error") or not s:
        outcome = "refused"
    else:
        sources = {a["source"] for a in s["attributions"]}
        if member is None:
            outcome = "false alarm" if sources else "healthy"
        else:
            outcome = ("missed" if not sources else "correct" if sources == {member}
                       else "wrong member")
    o = result.get("oracle") or {}
    line_db, family_db = o.get("oracle_db"), o.get("family_db")
    if result["held"]:
        target = result["snr_db"] >= 10.0 and result["runout_um"] >= 10.0
    else:
        target = member is not None and line_db is not None and (
            line_db >= 12.0 or (family_db or -math.inf) >= 20.0)
    snr = result["snr_db"]
    return [Scored(classes={"set": f"N={n}, {g['fixed']} fixed",
                            "spacing": _spacing(result["gearset"]), "record length": "long",
                            "fault kind": kind,
                            "SNR band": "0-10 dB" if snr < 10 else "10-20 dB" if snr < 20
                            else "20-30 dB"},
                   faulty=member is not None, outcome=outcome, in_target=bool(target),
                   ideal_line_db=line_db)]


def scored_records(results: list[dict]) -> list:
    """:func:`scored` over a bench's results."""
    return [s for r in results for s in scored(r)]


def _oracle_cell(r: dict) -> str:
    o = r.get("oracle")
    if not o or o["oracle_db"] is None:
        return "-"
    return f"{o['oracle_db']:.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="about 30 records (smoke run)")
    parser.add_argument("--dump", type=Path, help="write the per-record results as JSON")
    parser.add_argument("--load", type=Path, help="re-score a --dump file without simulating")
    parser.add_argument("--output", type=Path, default=RESULTS_MD)
    parser.add_argument("--seed", type=int, action="append", dest="seeds",
                        help="a population of records per seed, scored pooled and one by one "
                             f"(repeatable; default {', '.join(map(str, SEEDS))}); the sweep "
                             "comes with the first")
    parser.add_argument("--cache", type=Path,
                        help="keep the noise-free records here and reuse them (re-scoring a "
                             "changed diagnosis without simulating again)")
    args = parser.parse_args(argv)
    if args.cache:
        os.environ[CACHE_ENV] = str(args.cache.resolve())
    t0 = time.perf_counter()
    if args.load:
        results = json.loads(args.load.read_text())
    else:
        specs = []
        seeds = args.seeds or ((SEED,) if args.quick else SEEDS)
        for k, seed in enumerate(seeds):
            population = make_specs(args.quick, seed, sweep=k == 0)
            for spec in population:
                spec.update(id=spec["id"] + len(specs), population=seed)
            specs += population
        # Longest first, so that the two workers finish together.
        specs.sort(key=lambda s: -(1 + s["held"]) * GEARSETS[s["gearset"]]["gearset"].get(
            "n_planets", 4))
        results = []
        with ProcessPoolExecutor(max_workers=WORKERS) as pool:
            for k, res in enumerate(pool.map(run_one, specs, chunksize=1)):
                results.append(res)
                if (k + 1) % 20 == 0 or k + 1 == len(specs):
                    print(f"  {k + 1}/{len(specs)} records, {time.perf_counter() - t0:.0f} s",
                          file=sys.stderr, flush=True)
        results.sort(key=lambda r: r["id"])
    runtime = time.perf_counter() - t0
    if args.dump:
        args.dump.write_text(json.dumps(results, indent=1, default=str))
    text, verdicts = analyse(results, runtime, args.quick)
    print(text)
    args.output.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
