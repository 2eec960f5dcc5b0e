"""From a scenario to a labelled fixed-sensor recording: dynamics, sensor, noise, tachometer.

Before anything is integrated, :func:`check_record` refuses records that would be meaningless
(the mesh frequency or its first sidebands outside the recorded band, a tachometer pulse shorter
than the acquisition resolves) or that could not be held in memory, each with the limit and what
would work.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from diagnostics.errors import InputError
from diagnostics.kinematics import member_speeds
from diagnostics.recordings.recording import Recording
from simulator.dynamics import simulate_dynamics
from simulator.integrator import AA_PASSBAND
from simulator.parameters import resolve_physics
from simulator.scenario import MAX_DURATION_S, Scenario
from simulator.sensor import (
    add_noise,
    apply_speed_drift,
    drifted_time,
    planet_windows,
    pulse_duty,
    tachometer_edge_s,
    tachometer_shaft,
    tachometer_signal,
    tachometer_time,
    transducer_acceleration,
)

#: Most samples one simulation keeps. The whole record is held in memory while it is simulated
#: and written, about 300 bytes a sample with four planets (measured on the paper's example), so
#: the limit is about 6 GB; a TiB request otherwise fails only when it is allocated.
MAX_SAMPLES = 20_000_000
#: The tachometer pulse must stay high this many edge rise times, so that both edges and the high
#: level between them are in the record (:func:`simulator.sensor.tachometer_edge_s`).
TACHO_PULSE_EDGES = 2.0


def check_record(scenario: Scenario, duration_s: float | None = None) -> int:
    """Refuse a record that would be meaningless or too large, before any integration.

    Parameters
    ----------
    scenario : Scenario
    duration_s : float, optional
        The override of ``sensor.duration_s``, checked like it: finite, 0 < T <= 3600 s.

    Returns
    -------
    int
        Samples of the kept record.

    Raises
    ------
    InputError
        In this order: the override is not a finite duration in ``(0, MAX_DURATION_S]``
        (``supply="duration"``); physical parameters :func:`~simulator.parameters.resolve_physics`
        refuses (a negative mesh stiffness); the mesh frequency or its first sidebands lie outside the
        recorded band (:func:`_check_band`); the tachometer pulse is too short to be recorded
        (:func:`_check_tachometer`); fewer than 2 or more than ``MAX_SAMPLES`` samples.
    """
    if duration_s is not None and not (math.isfinite(duration_s)
                                       and 0.0 < duration_s <= MAX_DURATION_S):
        raise InputError(f"a record of {duration_s!r} s cannot be simulated: give a finite "
                         f"duration, 0 < duration <= {MAX_DURATION_S:g} s", supply="duration")
    resolve_physics(scenario.gearset, scenario.physics, scenario.model.harmonics)
    _check_band(scenario)
    if scenario.sensor.tachometer:
        _check_tachometer(scenario)
    fs = scenario.sensor.sample_rate_hz
    duration = scenario.sensor.duration_s if duration_s is None else duration_s
    n = int(round(duration * fs))
    supply = "duration" if duration_s is not None else None
    if n < 2:
        raise InputError(f"{duration:g} s at {fs:g} Hz gives {n} samples; a record needs at "
                         "least 2", "sensor.duration_s", supply=supply)
    if n > MAX_SAMPLES:
        raise InputError(
            f"{duration:g} s at {fs:g} Hz is {n:.3g} samples, over the limit of "
            f"{MAX_SAMPLES:.3g}: a simulation holds the whole record in memory (about 300 bytes "
            f"a sample with four planets); give duration_s <= {MAX_SAMPLES / fs:.4g} s at this "
            "rate, or a lower sample_rate_hz", "sensor.duration_s", supply=supply)
    return n


def _check_band(scenario: Scenario) -> None:
    """The highest mesh harmonic and its first sidebands must lie in the output's pass band.

    The top frequency is ``L f_m + N |f_c| + f_m / Z_min`` (harmonic ``L`` of the mesh frequency,
    shifted by the planet pass and by the fastest gear rotation relative to the carrier, Section
    2.3 of Inalpolat & Kahraman 2010) at the top of the speed drift; the decimation filter of the
    integrator passes ``AA_PASSBAND f_s`` and removes everything above ``0.6 f_s``.
    """
    gs, sensor = scenario.gearset, scenario.sensor
    speeds = member_speeds(gs, scenario.operating)
    relative_hz = speeds.mesh_frequency_hz / min(gs.sun_teeth, gs.planet_teeth, gs.ring_teeth)
    harmonics = scenario.model.harmonics
    top_hz = (1.0 + 0.5 * abs(sensor.speed_drift)) * (
        harmonics * speeds.mesh_frequency_hz + gs.n_planets * abs(speeds.carrier_hz) + relative_hz)
    band_hz = AA_PASSBAND * sensor.sample_rate_hz
    if top_hz <= band_hz:
        return
    speed_key, speed = _speed_key(scenario)
    harmonic = f"harmonic {harmonics} of the " if harmonics > 1 else ""
    raise InputError(
        f"{sensor.sample_rate_hz:g} Hz does not record the {harmonic}mesh frequency "
        f"{speeds.mesh_frequency_hz:.4g} Hz and its first sidebands (up to {top_hz:.4g} Hz): a "
        f"record keeps frequencies below {AA_PASSBAND:g} f_s = {band_hz:.4g} Hz; give "
        f"sample_rate_hz >= {top_hz / AA_PASSBAND:.4g} or operating.{speed_key} <= "
        f"{speed * band_hz / top_hz:.4g}", "sensor.sample_rate_hz")


def _check_tachometer(scenario: Scenario) -> None:
    """Every tachometer pulse must be long enough for the record to show it.

    A pulse is high for :func:`~simulator.sensor.pulse_duty` of its period (5 % of a revolution
    for a once-per-turn tape, half the pitch of an encoder) and each edge takes
    :func:`~simulator.sensor.tachometer_edge_s` (at least 2.5 samples): the pulses may come at
    most ``min(duty, 1 - duty) / (TACHO_PULSE_EDGES t_edge)`` per second, else the record holds
    no pulse at all. The pulse rate is ``pulses_per_revolution`` times the shaft's speed, at the
    top of the speed drift.
    """
    gs, sensor = scenario.gearset, scenario.sensor
    ppr = sensor.tachometer_pulses_per_revolution
    member, shaft_hz = tachometer_shaft(gs, member_speeds(gs, scenario.operating),
                                        sensor.tachometer_shaft)
    shaft_hz *= 1.0 + 0.5 * abs(sensor.speed_drift)
    duty = pulse_duty(ppr)
    edge_s = tachometer_edge_s(sensor.sample_rate_hz)
    limit_rate_hz = min(duty, 1.0 - duty) / (TACHO_PULSE_EDGES * edge_s)
    rate_hz = ppr * shaft_hz
    if rate_hz <= limit_rate_hz:
        return
    speed_key, speed = _speed_key(scenario)
    fs = sensor.sample_rate_hz
    lower = speed * limit_rate_hz / rate_hz
    if ppr == 1:
        raise InputError(
            f"{speed:g} turns the {member} at {shaft_hz:.4g} Hz, too fast for its tachometer "
            f"pulse at {fs:g} Hz: high for {100 * duty:g} % of a revolution, the pulse must "
            f"last {TACHO_PULSE_EDGES:g} edges of {1e6 * edge_s:.3g} us, so the {member} may "
            f"turn at most {limit_rate_hz:.4g} Hz; give {speed_key} <= {lower:.4g}, a higher "
            "sensor.sample_rate_hz, or sensor.tachometer = false", f"operating.{speed_key}")
    fewer = math.floor(limit_rate_hz / shaft_hz)
    fewer_words = (f"sensor.tachometer_pulses_per_revolution <= {fewer}, " if fewer >= 2 else "")
    raise InputError(
        f"{ppr} pulses per revolution of the {member} at {shaft_hz:.4g} Hz come at "
        f"{rate_hz:.4g} Hz, too fast for the tachometer channel at {fs:g} Hz: high for "
        f"{100 * duty:g} % of each pulse period, a pulse must last {TACHO_PULSE_EDGES:g} edges "
        f"of {1e6 * edge_s:.3g} us, so the pulses may come at most {limit_rate_hz:.4g} Hz; give "
        f"{fewer_words}operating.{speed_key} <= {lower:.4g}, a higher sensor.sample_rate_hz, or "
        "sensor.tachometer = false", "sensor.tachometer_pulses_per_revolution")


def _speed_key(scenario: Scenario) -> tuple[str, float]:
    """The operating key the scenario gives the speed by, and its value."""
    op = scenario.operating
    if op.input_speed_rpm is not None:
        return "input_speed_rpm", op.input_speed_rpm
    return "mesh_frequency_hz", op.mesh_frequency_hz


def ground_truth(scenario: Scenario) -> dict[str, Any]:
    """The labels of a simulated record: its faults, and where its tachometer is.

    ``tachometer`` (None without one): ``member`` the member it sits on (``"input"`` and
    ``"output"`` resolved), ``pulses_per_revolution``, ``shaft_hz`` that member's mean speed
    (Hz), ``planet1_offset_deg`` the carrier angle from a carrier pulse to planet 1 entering the
    transducer's view (``[sensor] planet1_offset_deg``); what
    :func:`diagnostics.diagnosis.gear_context` reads from a record.
    """
    sensor = scenario.sensor
    speeds = member_speeds(scenario.gearset, scenario.operating)
    member, hz = tachometer_shaft(scenario.gearset, speeds, sensor.tachometer_shaft)
    return {
        "faults": [f.model_dump(mode="json") for f in scenario.faults],
        "healthy": not any(f.runout_um > 0 or f.am or f.fm for f in scenario.faults),
        "mesh_frequency_hz": speeds.mesh_frequency_hz,
        "carrier_hz": speeds.carrier_hz,
        "tachometer": {"member": member,
                       "pulses_per_revolution": sensor.tachometer_pulses_per_revolution,
                       "shaft_hz": hz, "planet1_offset_deg": sensor.planet1_offset_deg}
        if sensor.tachometer else None,
    }


def simulate_recording(scenario: Scenario, *, duration_s: float | None = None,
                       mesh_forces: bool = False,
                       progress: Callable[[float], None] | None = None) -> Recording:
    """Simulate what the housing accelerometer of a scenario records (Sections 2.1-2.3).

    Parameters
    ----------
    scenario : Scenario
    duration_s : float, optional
        Overrides ``sensor.duration_s``.
    mesh_forces : bool
        Keep the mesh forces ``sp1..spN``, ``rp1..rpN`` as channels of the record.
    progress : callable, optional
        Receives the completed fraction of the integration.

    Returns
    -------
    Recording
        ``format="memory"``, the scenario and ground truth attached, ``t = 0`` when planet 1
        enters its window; the carrier's tachometer pulse ``planet1_offset_deg`` of carrier
        angle before it (:func:`~simulator.sensor.tachometer_time`).

    Raises
    ------
    InputError
        A record :func:`check_record` refuses.
    """
    check_record(scenario, duration_s)
    sensor = scenario.sensor
    response = simulate_dynamics(scenario, duration_s=duration_s, progress=progress)
    speeds = member_speeds(scenario.gearset, scenario.operating)
    t = response.time_s
    windows = planet_windows(scenario.gearset, t, speeds.carrier_hz, scenario.model.convention,
                             sensor.carrier_rotation)
    clean = transducer_acceleration(response.mesh_force_sp_n, response.mesh_force_rp_n, windows,
                                    sensor.s_sun, sensor.s_ring)
    n = scenario.gearset.n_planets
    rows = [clean]
    if mesh_forces:
        rows += list(response.mesh_force_sp_n) + list(response.mesh_force_rp_n)
    rows = apply_speed_drift(np.vstack(rows), t, sensor.speed_drift)
    acceleration = add_noise(rows[0], sensor.noise_rms_m_s2, sensor.seed)
    tacho = None
    if sensor.tachometer:
        member, shaft_hz = tachometer_shaft(scenario.gearset, speeds, sensor.tachometer_shaft)
        at = tachometer_time(drifted_time(t, sensor.speed_drift), member, shaft_hz,
                             sensor.planet1_offset_deg)
        tacho = tachometer_signal(at, shaft_hz, sensor.tachometer_pulses_per_revolution,
                                  edge_s=tachometer_edge_s(sensor.sample_rate_hz))
    forces = {}
    if mesh_forces:
        for i in range(n):
            forces[f"sp{i + 1}"] = rows[1 + i]
            forces[f"rp{i + 1}"] = rows[1 + n + i]
    return Recording(
        sample_rate_hz=sensor.sample_rate_hz, start_time_s=0.0, acceleration_m_s2=acceleration,
        tachometer_v=tacho, mesh_forces_n=forces, scenario=scenario.to_json_dict(),
        ground_truth=ground_truth(scenario), source=None, format="memory")
