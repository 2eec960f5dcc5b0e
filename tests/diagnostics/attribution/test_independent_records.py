"""The attribution on records of the independent kinematic generator (bench/independent_generator.py).

The generator shares no code with the diagnosis or the simulator (docs/independent-benchmark.md):
these are the short-record defects it found, as regression tests, each on one seeded record.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.independent import build, draw_specs, with_kind
from bench.independent_generator import gearset_tables, generate, write_csv
from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.recordings import read_recording


def _diagnosed(spec: dict, folder: Path, baseline: bool = False):
    """Generate one bench record (as ``bench/independent.py`` does), write it as the contract's
    CSV and diagnose it with its declared facts."""
    machine, fault, acq = build(spec)
    rec = generate(machine, fault, acq, snr_db=spec["snr_db"])
    path = folder / "record.csv"
    write_csv(path, rec)
    recording = read_recording(path)
    context = gear_context(recording, gearset_tables(machine, acq), "gearset.toml")
    return diagnose(recording, context).report


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_noise_peak_in_one_bin_is_no_planet_family(tmp_path: Path) -> None:
    """Seed 99, record 60, made healthy: 43/32/107 N = 3, 20 revolutions, carrier tachometer.
    ``H_m + H_p/c - 4`` and ``H_m - 2 H_p/c + 6`` are 0.031 order apart, one bin of this record;
    one noise peak of 11.9 dB there, against a floor estimated from 15 bins, was read as two
    lines over 11 dB and gave "planet 2, 100 %". Read once, at its F-distributed noise
    probability (10.3 dB against a known floor), it is noise: the record is healthy."""
    spec = with_kind({**draw_specs(99, 120)[60], "tach": "carrier"}, "healthy")
    assert (spec["sun_teeth"], spec["planet_teeth"], spec["ring_teeth"]) == (43, 32, 107)
    report = _diagnosed(spec, tmp_path)
    assert report.attributions == ()
    assert [u.member for u in report.unjudged] == ["ring"]
    assert report.healthy and report.healthy_qualification is not None


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_ring_runout_without_a_baseline_is_not_an_unqualified_healthy(tmp_path: Path) -> None:
    """A held ring's run-out (ring fixed: H_r/c = 1) moves no line off the whole-order grid, so
    without a baseline record it cannot be judged. The report must list the ring as unjudged
    and qualify its ``healthy``, not read a bare ``healthy: true`` (defect 6)."""
    spec = with_kind({**draw_specs(20240611, 8)[0], "tach": "carrier"}, "held-gear")
    assert spec["fixed"] == spec["member"]
    report = _diagnosed(spec, tmp_path)
    held = spec["fixed"]
    assert held not in {a.source for a in report.attributions}
    assert held in [u.member for u in report.unjudged]
    assert held not in report.judged_members
    if report.healthy:
        assert held in report.healthy_qualification
