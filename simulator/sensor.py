"""What a fixed housing accelerometer records: planet-pass windows, Eqs. (16)-(18), noise, tacho.

Each planet's meshes reach the transducer through a path that changes as the carrier turns; the
paper (after Inalpolat & Kahraman 2009) weights planet ``i`` by a Hann window of width ``T_c/N``
(Eq. 16) and sums ``a_i = S_s w_i F_spi + S_r w_i F_rpi`` over the planets (Eqs. 17, 18a). The
window, in its two conventions (``paper``: Eq. 16 as printed, gated to planet ``i``'s slot of the
revolution; ``physical``: a function of the angle between planet and transducer only), is
:func:`diagnostics.planet_pass.planet_pass_windows`, shared with the diagnosis. With the carrier
held, or ``carrier_rotation = false``, every ``w_i = 1`` (the stationary transducer of Section
2.3), and per-planet sensitivities may be given. The transducer sees the dynamic part of the mesh
forces: the static load (the record mean of each mesh force) produces no acceleration and is
removed before weighting.
"""

from __future__ import annotations

import numpy as np

from diagnostics.errors import InputError
from diagnostics.kinematics import GearSet, MemberSpeeds, shaft_member
from diagnostics.planet_pass import planet_pass_windows

TACHO_HIGH_V = 5.0
#: Fraction of a revolution the reflective tape keeps the probe high.
TACHO_DUTY = 0.05
#: Fraction of each pulse period an encoder (more than one pulse per revolution) is high: the
#: square wave of an incremental encoder's track.
ENCODER_DUTY = 0.5
#: Rise time of the probe itself.
TACHO_EDGE_S = 20e-6
#: The acquisition's anti-alias filter spreads every edge over this many samples.
TACHO_EDGE_SAMPLES = 2.5


def planet_windows(gearset: GearSet, time_s: np.ndarray, carrier_hz: float,
                   convention: str = "physical", carrier_rotation: bool = True) -> np.ndarray:
    """Weights ``w_i(t)`` of Eq. (16) for every planet.

    Parameters
    ----------
    gearset : GearSet
    time_s : ndarray, shape (T,)
        Time, ``t = 0`` when planet 1 enters its window (carrier angle 0).
    carrier_hz : float
        Carrier rotation frequency ``1/T_c`` (Hz).
    convention : {"physical", "paper"}
    carrier_rotation : bool
        ``False`` (or a held carrier) gives the stationary transducer, ``w_i = 1``.

    Returns
    -------
    ndarray, shape (N, T)
    """
    n = gearset.n_planets
    t = np.asarray(time_s, dtype=float)
    if not carrier_rotation or carrier_hz == 0.0:
        return np.ones((n, t.size))
    # At a constant carrier speed the time is the carrier angle, one revolution per period.
    return planet_pass_windows(t, 1.0 / abs(carrier_hz), gearset.planet_angles_rad, convention)


def _per_planet(value: float | tuple[float, ...], n: int, key: str) -> np.ndarray:
    if isinstance(value, tuple):
        if len(value) != n:
            raise InputError(f"{len(value)} sensitivities for {n} planets: give one number or "
                             f"{n} values", f"sensor.{key}")
        return np.asarray(value, dtype=float)
    return np.full(n, float(value))


def transducer_acceleration(force_sp_n: np.ndarray, force_rp_n: np.ndarray, windows: np.ndarray,
                            s_sun: float | tuple[float, ...] = 0.0,
                            s_ring: float | tuple[float, ...] = 1.0) -> np.ndarray:
    """Acceleration at the transducer, Eqs. (17)-(18a) (m/s^2).

    Parameters
    ----------
    force_sp_n, force_rp_n : ndarray, shape (N, T)
        Mesh forces ``F_spi``, ``F_rpi`` (N); their record means (static load) are removed.
    windows : ndarray, shape (N, T)
        ``w_i(t)`` from :func:`planet_windows`.
    s_sun, s_ring : float or tuple
        ``S_s``, ``S_r`` (m/s^2 per N), one value or one per planet.
    """
    n = windows.shape[0]
    s_s = _per_planet(s_sun, n, "s_sun")[:, None]
    s_r = _per_planet(s_ring, n, "s_ring")[:, None]
    dyn_sp = force_sp_n - force_sp_n.mean(axis=1, keepdims=True)
    dyn_rp = force_rp_n - force_rp_n.mean(axis=1, keepdims=True)
    return np.sum(windows * (s_s * dyn_sp + s_r * dyn_rp), axis=0)


def add_noise(signal: np.ndarray, rms: float, seed: int) -> np.ndarray:
    """``signal`` plus white Gaussian noise of the given RMS from a seeded generator."""
    if rms == 0.0:
        return signal.copy()
    rng = np.random.default_rng(seed)
    return signal + rng.normal(0.0, rms, size=signal.shape)


def pulse_duty(pulses_per_revolution: int) -> float:
    """Fraction of a pulse period the probe is high: :data:`TACHO_DUTY` for a once-per-turn tape,
    :data:`ENCODER_DUTY` for an encoder."""
    return TACHO_DUTY if pulses_per_revolution == 1 else ENCODER_DUTY


def tachometer_signal(time_s: np.ndarray, shaft_hz: float, pulses_per_revolution: int = 1,
                      duty: float | None = None, high_v: float = TACHO_HIGH_V,
                      edge_s: float = TACHO_EDGE_S) -> np.ndarray:
    """Pulse train of an optical probe or encoder on a shaft (V).

    Parameters
    ----------
    time_s : ndarray
        Where the shaft's angle, at the constant speed ``shaft_hz``, is ``shaft_hz * time_s``
        revolutions (the shaft angle 0 at ``time_s = 0``).
    shaft_hz : float
        The shaft's speed (Hz); 0 gives a flat channel.
    pulses_per_revolution : int
        Pulses per turn: the rising edges are at shaft angles ``k / pulses_per_revolution``.
    duty : float, optional
        Fraction of a pulse period the pulse stays high (default :func:`pulse_duty`).
    high_v : float
        The high level (V).
    edge_s : float
        Rise time of both edges (a logistic step), as a real probe and its conditioning give.
    """
    t = np.asarray(time_s, dtype=float)
    if shaft_hz == 0.0:
        return np.zeros_like(t)
    duty = pulse_duty(pulses_per_revolution) if duty is None else duty
    period = 1.0 / (abs(shaft_hz) * pulses_per_revolution)
    half_width = 0.5 * duty * period
    # Time from the middle of the nearest pulse, in (-period/2, period/2]: both edges of that
    # pulse lie inside the interval, so the two logistic steps never wrap.
    u = np.mod(t - half_width + 0.5 * period, period) - 0.5 * period
    width = edge_s / 4.0
    return high_v * (_logistic((u + half_width) / width) - _logistic((u - half_width) / width))


def tachometer_time(time_s: np.ndarray, member: str, shaft_hz: float,
                    planet1_offset_deg: float = 0.0) -> np.ndarray:
    """The argument of :func:`tachometer_signal` that places a carrier pulse before planet 1.

    Planet 1 enters the transducer's view at carrier angle 0 (``t = 0``,
    :func:`planet_windows`); ``[sensor] planet1_offset_deg`` is the carrier angle from the
    once-per-turn pulse to that instant, so the pulse comes at carrier angle
    ``-planet1_offset_deg`` and the diagnosis, whose angle is 0 at the pulse, finds planet 1
    at ``theta - planet1_offset_deg / 360`` revolutions
    (:class:`diagnostics.attribution.planet_separation.PlanetView`). Shifting the time by the
    carrier's turn of ``planet1_offset_deg`` does it. Pulses of another shaft are not shifted.

    Parameters
    ----------
    time_s : ndarray
        The (speed-drifted, :func:`drifted_time`) time at which the carrier angle is
        ``|f_c| t`` revolutions.
    member : str
        The member the tachometer sits on.
    shaft_hz : float
        Its speed (Hz).
    planet1_offset_deg : float
        Degrees of carrier angle.
    """
    t = np.asarray(time_s, dtype=float)
    if member != "carrier" or planet1_offset_deg == 0.0 or shaft_hz == 0.0:
        return t
    return t + (planet1_offset_deg / 360.0) / abs(shaft_hz)


def drifted_time(time_s: np.ndarray, drift: float) -> np.ndarray:
    """Where a record at constant mean speed must be read to show a linear speed drift.

    The speed ramps as ``v(t) = v0 (1 + drift (t/T - 1/2))`` over a record of length ``T``, so the
    shaft angle is ``v0 tau(t)`` with ``tau(t) = t + drift (t^2/(2T) - t/2)``; ``tau(0) = 0`` and
    ``tau(T) = T`` keep the revolutions of the record. Reading the constant-speed record at
    ``tau(t)`` is exact for the kinematics and quasi-static for the dynamics (slow drift, off
    resonance).
    """
    t = np.asarray(time_s, dtype=float)
    span = t[-1] - t[0] + (t[1] - t[0] if t.size > 1 else 0.0)
    rel = t - t[0]
    return t[0] + rel + drift * (rel**2 / (2.0 * span) - rel / 2.0)


def apply_speed_drift(channels: np.ndarray, time_s: np.ndarray, drift: float) -> np.ndarray:
    """Resample channels (rows) recorded at constant speed onto a drifting speed (cubic spline)."""
    if drift == 0.0:
        return channels
    from scipy.interpolate import CubicSpline

    tau = drifted_time(time_s, drift)
    return CubicSpline(time_s, channels, axis=-1)(np.clip(tau, time_s[0], time_s[-1]))


def _logistic(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * np.clip(x, -60.0, 60.0)))


def tachometer_edge_s(sample_rate_hz: float) -> float:
    """Rise time of the recorded tachometer edge (s).

    The pulse reaches the record through the same anti-alias filter as the acceleration, which
    band-limits it to about 0.4 ``f_s``: an edge is never sharper than ``TACHO_EDGE_SAMPLES``
    samples, whatever the probe. A sharper simulated edge would be a step between two samples,
    timed only to +/- half a sample, and that jitter would be a phase noise of the record that a
    real acquisition does not have.
    """
    return max(TACHO_EDGE_S, TACHO_EDGE_SAMPLES / sample_rate_hz)


def tachometer_shaft(gearset: GearSet, speeds: MemberSpeeds,
                     shaft: str | None = None) -> tuple[str, float]:
    """The member the tachometer sits on and its speed (Hz, unsigned).

    Parameters
    ----------
    gearset : GearSet
    speeds : MemberSpeeds
    shaft : str, optional
        ``[sensor] tachometer_shaft``: ``"input"``, ``"output"`` or a member
        (:func:`diagnostics.kinematics.shaft_member`); default the reference shaft, the carrier,
        or the input if the carrier is held.
    """
    if shaft is None:
        member = gearset.reference_shaft
    else:
        member = shaft_member(gearset, shaft)
    return member, abs(getattr(speeds, f"{member}_hz"))
