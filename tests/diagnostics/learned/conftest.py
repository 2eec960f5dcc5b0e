"""Short simulator records for the learned baseline's tests (cached: each is simulated once).

The paper's gear set (80/30/140, N = 4, ring fixed) and a 3-planet set (25/32/89), 30 carrier
revolutions at 10 rev/s and 12 kHz with a tachometer and a little white noise: the families are
resolved (the resolution check) and each record takes about a second to simulate.
"""

from __future__ import annotations

import functools

from diagnostics.recordings.recording import Recording
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict

GEARSETS = {
    "paper": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
              "fixed": "ring"},
    "three": {"sun_teeth": 25, "planet_teeth": 32, "ring_teeth": 89, "n_planets": 3,
              "fixed": "ring"},
}
CARRIER_HZ = 10.0


@functools.cache
def record(gearset: str = "paper", member: str | None = None, planet: int | None = None,
           noise_rms_m_s2: float = 0.01, duration_s: float = 3.0) -> Recording:
    """A short record of a gear set, healthy or with a 20 um run-out of ``member``."""
    gs = GEARSETS[gearset]
    faults = []
    if member is not None:
        fault = {"member": member, "runout_um": 20.0, "modulation": "am+fm"}
        if planet is not None:
            fault["planet"] = planet
        faults.append(fault)
    mesh_order = gs["ring_teeth"]           # ring fixed: H_m = Z_r carrier orders
    scenario = scenario_from_dict({
        "gearset": gs, "operating": {"mesh_frequency_hz": CARRIER_HZ * mesh_order},
        "model": {"convention": "physical", "fm_form": "phase"}, "faults": faults,
        "sensor": {"sample_rate_hz": 12_000.0, "duration_s": duration_s, "tachometer": True,
                   "noise_rms_m_s2": noise_rms_m_s2}})
    return simulate_recording(scenario)
