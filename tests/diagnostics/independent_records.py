"""Records of the independent kinematic generator (``bench/independent_generator.py``) for tests.

The generator shares no code with the simulator or the diagnosis, so a diagnosis checked on its
records is checked against physics written separately (the window model of Eq. (16)).
"""

from __future__ import annotations

from typing import Any

from bench.independent_generator import (
    Acquisition,
    Machine,
    PlanetarySet,
    RunOut,
    gearset_tables,
    generate,
)
from diagnostics.recordings.recording import Recording


def independent_record(teeth: tuple[int, int, int] = (80, 30, 140), planets: int = 4, *,
                       fault: str = "healthy", am: float = 0.03, tach: str | None = "carrier",
                       ppr: int = 1, revs: float = 30.0, drift: float = 0.0,
                       snr_db: float = 25.0, mesh_hz: float = 400.0, seed: int = 1,
                       sun_gain: float = 0.4, declared_mesh_hz: float | None = None,
                       fs: float = 20_000.0, source: str = "independent"
                       ) -> tuple[Recording, dict[str, Any]]:
    """One record and the facts a user would declare for it (the generator's command line).

    Parameters
    ----------
    fault : str
        ``healthy``, ``sun``, ``ring`` or ``planet:P``.
    tach : {"carrier", "input", None}
        The tachometer's shaft (``ppr`` pulses per revolution), or none.
    declared_mesh_hz : float, optional
        The declared mesh frequency (default the record's mean one), to declare wrong facts.

    Returns
    -------
    (Recording, dict)
        The record (named ``source``) and its ``[gearset]``/``[operating]``/``[sensor]``
        tables.
    """
    gs = PlanetarySet.equally_spaced(*teeth, planets, "ring")
    machine = Machine(gs, (1.0,), (0.3,), (1.1,), sun_mesh_gain=sun_gain, sun_ring_phase_rad=0.7)
    run_out = None
    if fault != "healthy":
        parts = fault.split(":")
        planet = int(parts[1]) if parts[0] == "planet" else None
        run_out = RunOut(parts[0], planet, am, 0.0, 0.0)
    acq = Acquisition(carrier_hz=mesh_hz / gs.mesh_order, revolutions=revs, speed_drift=drift,
                      sample_rate_hz=fs, tachometer=tach, pulses_per_revolution=ppr, seed=seed,
                      input_phase_rad=0.3 if tach == "input" else 0.0)
    rec = generate(machine, run_out, acq, snr_db=snr_db)
    recording = Recording(sample_rate_hz=fs, start_time_s=0.0,
                          acceleration_m_s2=rec.acceleration_m_s2, tachometer_v=rec.tachometer_v,
                          source=source)
    tables = gearset_tables(machine, acq, declared_mesh_hz)
    return recording, tables


def carrier_hz(mesh_hz: float = 400.0, teeth: tuple[int, int, int] = (80, 30, 140)) -> float:
    """The carrier speed (rev/s) of a ring-fixed set at a mesh frequency: ``f_m / Z_r``."""
    return mesh_hz / teeth[2]

