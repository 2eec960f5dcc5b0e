"""Invariances of the diagnosis: changes that carry no information about a fault leave the members
it names unchanged (bench/metamorphic.py's relations, docs/benchmarks.md "Invariances").

Four simulator records of the paper's 80/30/140 set (ring held, 4 planets) at 10 carrier rev/s,
20 kHz, 54 revolutions (so that each half holds the 24 revolutions separating the sun and planet
families, 1/12 order apart) and white noise at 30 dB SNR added here, so that a record can be made
again with another noise seed: healthy; planet 2 with a 20 um run-out; the sun with 25 um; the
held ring with 20 um, judged against a healthy baseline of the same gearbox (its own noise; both
at 50 dB SNR, :data:`QUIET_SNR`).
Each record is written as a case (record.csv, gearset.toml, truth.json, baseline.csv) and
diagnosed through ``service.usecases.diagnose_source``, as the population benches do.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.metamorphic import (
    RELATIONS,
    CsvRecord,
    check,
    diagnose_case,
    members,
    toml_text,
)
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict

pytestmark = pytest.mark.slow

GEARSET = {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
           "fixed": "ring", "pressure_angle_deg": 22.5}
MESH_HZ = 1400.0                          # 10 carrier rev/s: H_m = Z_r = 140
SAMPLE_RATE_HZ = 20_000.0
DURATION_S = 5.4                          # 54 carrier revolutions; a half holds 27 >= 24
SNR = 10 ** (-30 / 20)                    # noise RMS over the clean signal's RMS
#: The held-ring record and its baseline are quieter, 50 dB: a held ring's 20 um run-out
#: changes the grid lines' shape by about 10 dB over their noise at 30 dB (54 revolutions),
#: too little for any shape comparison to tell from noise, by 30 dB at 50 dB
#: (docs/diagnostics.md, "6. The held member").
QUIET_SNR = {"ring-held-20um": 10 ** (-50 / 20)}
RECORDS: dict[str, list[dict[str, Any]]] = {
    "healthy": [],
    "planet2-20um": [{"member": "planet", "planet": 2, "runout_um": 20.0}],
    "sun-25um": [{"member": "sun", "runout_um": 25.0}],
    "ring-held-20um": [{"member": "ring", "runout_um": 20.0}],
}
#: Records judged against a healthy baseline (the held member cannot be judged without one).
WITH_BASELINE = {"ring-held-20um"}
NOISE_SEEDS = {name: 11 + i for i, name in enumerate(RECORDS)}
BASELINE_NOISE_SEED = 99

#: Relations that fail on today's code for a record (xfail, strict: the fix makes them pass).
KNOWN_FAILURES: dict[tuple[str, str], str] = {}
#: Relations that cannot apply to a record, with what their reason must say. (Without a
#: tachometer both records are still resampled on the mesh line's angle, so the held ring's
#: run-out is compared with phases up to a fitted carrier-angle offset, and found: none here.)
NOT_APPLICABLE: dict[tuple[str, str], str] = {}


def _clean(faults: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    scenario = scenario_from_dict({
        "gearset": GEARSET, "operating": {"mesh_frequency_hz": MESH_HZ, "sun_torque_nm": 500.0},
        "model": {"convention": "physical", "fm_form": "phase"},
        "faults": [{**f, "modulation": "am+fm"} for f in faults],
        "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": DURATION_S, "tachometer": True,
                   "s_sun": 0.0, "s_ring": 1.0}})
    rec = simulate_recording(scenario)
    t = np.arange(rec.acceleration_m_s2.size) / rec.sample_rate_hz
    return t, rec.acceleration_m_s2, rec.tachometer_v


def _write_record(path: Path, clean: tuple[np.ndarray, np.ndarray, np.ndarray], seed: int,
                  snr: float = SNR) -> None:
    t, acc, tach = clean
    noise = np.random.default_rng(seed).normal(0.0, snr * float(np.std(acc)), acc.size)
    CsvRecord(["time_s", "acceleration_m_s2", "tachometer_v"],
              {"time_s": t, "acceleration_m_s2": acc + noise, "tachometer_v": tach}).write(path)


def _write_case(directory: Path, name: str, clean: dict[str, tuple], seed: int) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    snr = QUIET_SNR.get(name, SNR)
    _write_record(directory / "record.csv", clean[name], seed, snr)
    if name in WITH_BASELINE:
        _write_record(directory / "baseline.csv", clean["healthy"], BASELINE_NOISE_SEED, snr)
    tables = {"gearset": GEARSET, "operating": {"mesh_frequency_hz": MESH_HZ},
              "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "planet1_offset_deg": 0.0,
                         "tachometer_shaft": "carrier", "tachometer_pulses_per_revolution": 1}}
    (directory / "gearset.toml").write_text(toml_text(tables))
    faults = RECORDS[name]
    truth = {"generator": "own", "population": "invariances", "kind": name,
             "members": [{"member": f["member"], "planet": f.get("planet")} for f in faults],
             "held_fault": any(f["member"] == GEARSET["fixed"] for f in faults),
             "has_tachometer": True, "visible": bool(faults), "sample_rate_hz": SAMPLE_RATE_HZ,
             "duration_s": DURATION_S, "carrier_revolutions": DURATION_S * MESH_HZ / 140.0,
             "noise_seed": seed}
    (directory / "truth.json").write_text(json.dumps(truth, indent=1))
    return directory


@pytest.fixture(scope="session")
def clean_signals() -> dict[str, tuple]:
    """The noise-free simulated signals, one per record (simulated once per session)."""
    return {name: _clean(faults) for name, faults in RECORDS.items()}


@pytest.fixture(scope="session")
def cases(clean_signals: dict[str, tuple], tmp_path_factory: pytest.TempPathFactory
          ) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("invariance-cases")
    return {name: _write_case(root / name, name, clean_signals, NOISE_SEEDS[name])
            for name in RECORDS}


@pytest.fixture(scope="session")
def originals(cases: dict[str, Path]) -> dict[str, dict]:
    return {name: diagnose_case(case) for name, case in cases.items()}


@pytest.fixture(scope="session")
def regenerate(clean_signals: dict[str, tuple], tmp_path_factory: pytest.TempPathFactory):
    """The population adapter's callback: the same record with another noise seed."""
    root = tmp_path_factory.mktemp("reseeded")

    def make(case_dir: Path, noise_seed: int) -> Path:
        name = json.loads((case_dir / "truth.json").read_text())["kind"]
        return _write_case(root / f"{name}-{noise_seed}", name, clean_signals, noise_seed)

    return make


@pytest.mark.parametrize("name", list(RECORDS))
def test_records_are_diagnosed_as_simulated(name: str, originals: dict[str, dict]) -> None:
    """The invariances compare a diagnosis with itself; this says what the originals are: each
    record names exactly its simulated member (the planet by its number, with the tachometer),
    so no relation below holds only because both sides are empty."""
    truth = [(f["member"], f.get("planet")) for f in RECORDS[name]]
    assert "refused" not in originals[name] and "error" not in originals[name], originals[name]
    assert members(originals[name]) == truth


def _params() -> list:
    out = []
    for relation in RELATIONS:
        for name in RECORDS:
            reason = KNOWN_FAILURES.get((relation, name))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            out.append(pytest.param(relation, name, marks=marks, id=f"{relation}-{name}"))
    return out


@pytest.mark.parametrize(("relation", "name"), _params())
def test_relation_holds(relation: str, name: str, cases: dict[str, Path],
                        originals: dict[str, dict], regenerate, tmp_path: Path) -> None:
    """A change that carries no information about the fault names the same members:
    gain x0.5..x2, the tachometer removed (planet naming aside), the start moved by a fraction of
    a carrier turn or the clock by 1000 s, each half of the record, an unrelated known line
    declared, another noise draw. Every relation applies to these records (each half holds the
    revolutions the families need), so not-applicable is a failure too, except where
    :data:`NOT_APPLICABLE` says why it cannot apply (and the verdict must say that)."""
    rng = np.random.default_rng([NOISE_SEEDS[name], len(relation)])
    [verdict] = check(cases[name], diagnose_case, [relation], rng, regenerate=regenerate,
                      out_dir=tmp_path, original=originals[name])
    if (why := NOT_APPLICABLE.get((relation, name))) is not None:
        assert verdict.status == "not-applicable" and why in verdict.reason, verdict.reason
    else:
        assert verdict.status == "holds", verdict.reason
