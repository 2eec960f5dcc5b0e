"""A healthy record whose carrier tachometer has TTL edges sharper than a sample: the diagnosis
attributes nothing. Through every pulse, the quantisation of the pulse times (a pattern that
repeats with the beat of the sample clock and the shaft: every 4 turns at 1/4 sample per turn)
was a phase modulation at the sun's fractional orders, read as a sun FM family."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from diagnostics import diagnose, gear_context
from simulator.recording import simulate_recording
from simulator.scenario import load_scenario

HEALTHY = Path(__file__).parents[3] / "examples" / "healthy.toml"


def healthy_with_hard_tachometer(fs: float, per_turn: float, revs: int = 24):
    """The healthy 80/30/140 example at ``per_turn`` samples per carrier turn, its tachometer
    replaced by a hard-edged one: high iff the ground-truth carrier angle (``f_c t`` rev, the
    simulated record's carrier, no drift, no offset) lies in the first 5 % of a turn."""
    sc = load_scenario(HEALTHY)
    fc = fs / per_turn
    data = sc.model_dump()
    data["operating"]["mesh_frequency_hz"] = fc * 140.0
    data["sensor"]["sample_rate_hz"] = fs
    data["sensor"]["duration_s"] = revs / fc
    rec = simulate_recording(type(sc).model_validate(data))
    theta = fc * np.arange(rec.n_samples) / fs
    return replace(rec, tachometer_v=np.where(np.mod(theta, 1.0) < 0.05, 5.0, 0.0))


@pytest.mark.slow
@pytest.mark.parametrize(("fs", "per_turn"), [(12800.0, 4480.25), (25600.0, 8960.75),
                                              (25600.0, 8960.25), (51200.0, 17920.25)])
def test_a_healthy_record_with_a_hard_edged_tachometer_is_healthy(fs, per_turn):
    """The four combinations each gave a sun FM family at 100 % with the angle through every
    pulse; with the fit, no attribution."""
    rec = healthy_with_hard_tachometer(fs, per_turn)
    report = diagnose(rec, gear_context(rec)).report
    assert report.attributions == ()
