"""Blind, independent test-record generator for planetary-gearbox vibration diagnosis.

This module is written from the outside contract (``shared/contract``), the reference paper
(M. Inalpolat, A. Kahraman, J. Sound Vib. 329 (2010) 371-393, "the paper") and its reading
notes (``shared/reference/NOTES.md``) only. It shares no code and no assumptions with the
project's simulator or diagnostics: it is a kinematic / phenomenological model of what a fixed
housing accelerometer records, meant to check the diagnosis from the outside.

Model (all angles in rad, speeds in rad/s, orders in carrier orders)
-----------------------------------------------------------------
Carrier angle ``theta`` (rad, positive in the direction of carrier rotation) is the single
independent variable; every other rotation follows from it by the kinematics.

* Planet numbering (contract): planets are numbered in the order they pass the fixed sensor;
  planet ``i``'s angle ``psi_i`` is the carrier rotation between planet 1 and planet ``i``
  passing the same housing point. Planet ``i``'s centre therefore sits at absolute angle
  ``phi_i = theta - psi_i`` (it lags planet 1 by ``psi_i``), and ``psi_i`` lies on the assembly
  grid ``2 pi / (Z_s + Z_r)`` (NOTES, Geometry).
* Kinematics (Willis, NOTES and erratum of Eq. (9)): ``Z_s (w_s - w_c) = -Z_r (w_r - w_c)
  = -Z_p (w_p - w_c) = w_m`` (signed). With the mesh phase ``Phi = Z_r (theta_c - theta_r)``
  (rad) the relative rotations are ``theta_s - theta_c = Phi / Z_s``, ``theta_r - theta_c =
  -Phi / Z_r`` and ``theta_p - theta_c = -Phi / Z_p`` (constants absorbed in the phases).
  Ring fixed: ``Phi = Z_r theta`` (mesh order ``H_m = Z_r``, ``H_s/c = Z_r/Z_s``,
  ``H_r/c = 1``, ``H_p/c = Z_r/Z_p``). Sun fixed: ``Phi = -Z_s theta`` (mesh order ``Z_s``,
  ``H_s/c = 1``, ``H_r/c = Z_s/Z_r``, ``H_p/c = Z_s/Z_p``).
* Physical convention (NOTES, "Two conventions", 1): planet ``i``'s mesh phase is taken from
  the same planet angle as its window: the contact of planet ``i`` with the ring has traversed
  ``Z_r (phi_i - theta_r)`` rad of ring teeth, so both meshes of planet ``i`` run at
  ``Phi_i = Phi - Z_r psi_i`` (``= Phi + Z_s psi_i`` modulo ``2 pi`` on the assembly grid;
  the sun mesh of Eq. (10a) already has this sign, the ring mesh of Eq. (10b) as printed has the
  mirrored one). Identical equally spaced planets then give lines only at carrier orders that
  are multiples of ``N`` (McFadden-Smith).
* Mesh excitation (Eqs. (10a), (10b), (13a), (13b), L harmonics): each mesh ``j`` (sun ``s``,
  ring ``r``) of planet ``i`` contributes ``sum_l a_jl C_ji sin(l (Phi_i + D_ji) + phi_jl)``
  (a quasi-static, off-resonance mesh force: stiffness and transmission error lumped).
* Fault modulations (Eqs. (11b), (12b), (14b), (15b) for AM; Eqs. (11c), (12c), (14c), (15c)
  for FM in the stationary "phase" form of NOTES, "Two conventions", 2): a run-out of member
  ``k`` gives ``C = 1 + beta sin(chi)`` and ``D = delta sin(chi - pi/2)`` where ``chi`` is the
  run-out direction relative to the line of centres (the phase integral of
  ``1 + b sin(chi)`` is ``-b/chi' cos(chi)``, hence the ``-pi/2``; ``delta`` (rad) is the
  phase deviation of the fundamental mesh harmonic, harmonic ``l`` gets ``l delta``):

  - sun (Eqs. (9a), (11b)): sun meshes only, ``chi_i = theta_s - phi_i + eps
    = Phi / Z_s + psi_i + eps``;
  - ring (Eqs. (9c), (12b)): ring meshes only, ``chi_i = theta_r - phi_i + eps
    = -Phi / Z_r + psi_i + eps``. For the held ring (ring fixed) this is ``eps - phi_i``: a
    function of the planet's position alone, i.e. it reshapes every planet's pass identically;
  - planet ``f`` (Eqs. (9b), (9d), (11b), (12b)): both meshes of planet ``f``,
    ``chi = theta_pf - theta_c + eps = -Phi_f / Z_p + eps`` on the sun mesh and ``chi + pi`` on
    the ring mesh (the ``+ pi`` of Eq. (12b));
  - planet run-out shared by torque balance ("planet-torque"): the load the faulty planet
    sheds goes to the others, ``C_f = 1 + beta sin(chi)``, ``C_i = 1 - beta sin(chi)/(N - 1)``
    for ``i != f`` on both meshes (same sign on both meshes: it is the planet's load), so
    ``sum_i (C_i - 1) = 0``. FM (for "am+fm") stays on planet ``f``'s own meshes.

* Planet-pass window (Eq. (16), generalised): planet ``i`` is seen through ``w(x_i)``,
  ``x_i = (theta - psi_i) mod 2 pi``, non-zero for ``0 <= x_i < W``, ``W = width_factor
  2 pi / N`` with ``width_factor`` in 0.7-1.5. Shapes: ``hann`` (``0.5 - 0.5 cos(2 pi x/W)``,
  Eq. (16) for ``W = 2 pi / N``), ``tukey`` (taper fraction ``alpha``), ``raised-cosine``
  (``sin(pi x / W) ** q``, ``q`` in 1-4; ``q = 2`` is Hann). No slot truncation: the window
  depends on the planet's own position only (for equal spacing and ``W = 2 pi/N`` this is
  exactly Eq. (16)).
* Sensor (Eqs. (17), (18a)): ``a = scale sum_i w(x_i) (F_ri + F_si)``; ``S_r = 1`` and the sun
  mesh's relative sensitivity ``S_s / S_r`` is folded into its amplitudes ``a_sl``.

Conventions of the files
------------------------
* ``planet1_offset_deg`` (written only with a carrier tachometer): the carrier angle from the
  tachometer pulse's RISING edge to planet 1 ENTERING THE VIEW, where "entering the view" is the
  LEADING EDGE (leading zero) of planet 1's window (``x_1 = 0``), as in Eq. (16) where the Hann
  window of planet 1 starts from zero at ``t = 0`` and as in the contract's "planet 1 enters at
  t = 0". The truth also gives ``planet1_centre_offset_deg`` (to the window's centre,
  ``offset + W/2``).
* Tachometer (``tachometer_v``): 5 V while the shaft angle is inside a pulse of 5 % of a turn
  (0 V otherwise). Hard edges: each sample is high iff the shaft angle at that sample instant is
  inside the pulse (sub-sample timing lost). Soft edges: a linear ramp of ``ramp_samples``
  samples centred on the true edge (the 2.5 V crossing is at the true edge).
* Noise: white Gaussian, ``noise_rms_m_s2``, drawn from ``SeedSequence([noise_seed, 0])`` for the
  record and ``SeedSequence([noise_seed, 1])`` for the baseline, independent of the case draw.
* Ideal detector: line amplitudes (single-sided, m/s^2) from a noiseless constant-speed signal of
  an integer number ``R`` of carrier revolutions on which every line is on an exact bin; per-bin
  noise amplitude of the record's own length ``n``: ``2 sigma / sqrt(n)``.
"""

from __future__ import annotations

import argparse
import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi
TACH_HIGH_V = 5.0
TACH_DUTY = 0.05
MAX_SAMPLES = 1_200_000
MAX_DURATION_S = 40.0
POPULATIONS = ("mixed", "tach-healthy", "baseline-pairs", "held", "strong")


# --------------------------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------------------------
def mesh_order_signed(gearset: dict[str, Any]) -> int:
    """Signed mesh order ``H_m`` such that the mesh phase is ``Phi = H_m theta_c``.

    Parameters
    ----------
    gearset : dict
        ``sun_teeth``, ``planet_teeth``, ``ring_teeth``, ``fixed`` (``"ring"`` or ``"sun"``).

    Returns
    -------
    int
        ``Z_r`` with the ring fixed, ``-Z_s`` with the sun fixed (carrier orders; Willis
        relation of NOTES, ``w_m = Z_r (w_c - w_r) = Z_s (w_s - w_c)``).
    """
    if gearset["fixed"] == "ring":
        return int(gearset["ring_teeth"])
    if gearset["fixed"] == "sun":
        return -int(gearset["sun_teeth"])
    raise ValueError(f"fixed = {gearset['fixed']!r}: this generator holds the ring or the sun")


def relative_orders(gearset: dict[str, Any]) -> dict[str, float]:
    """Characteristic orders in carrier orders (magnitudes).

    Parameters
    ----------
    gearset : dict
        Gear set (see :func:`mesh_order_signed`).

    Returns
    -------
    dict
        ``mesh`` (``|H_m|``), ``sun``, ``ring``, ``planet`` (rotation of that member relative to
        the carrier, ``|H_m| / Z_j``; NOTES, Kinematics) and ``planet_pass`` (``N``).
    """
    hm = abs(mesh_order_signed(gearset))
    return {
        "mesh": float(hm),
        "sun": hm / gearset["sun_teeth"],
        "ring": hm / gearset["ring_teeth"],
        "planet": hm / gearset["planet_teeth"],
        "planet_pass": float(len(gearset["planet_ticks"])),
    }


def input_speed_ratio(gearset: dict[str, Any]) -> float:
    """Input-member speed over carrier speed (Willis).

    Parameters
    ----------
    gearset : dict
        Gear set.

    Returns
    -------
    float
        ``w_s / w_c = 1 + Z_r / Z_s`` with the ring fixed (sun input), ``w_r / w_c = 1 + Z_s / Z_r``
        with the sun fixed (ring input), from ``Z_s (w_s - w_c) = -Z_r (w_r - w_c)``.
    """
    zs, zr = gearset["sun_teeth"], gearset["ring_teeth"]
    return 1.0 + zr / zs if gearset["fixed"] == "ring" else 1.0 + zs / zr


def planet_angles_rad(gearset: dict[str, Any]) -> np.ndarray:
    """Planet angles ``psi_i`` (rad) from their assembly-grid ticks.

    Parameters
    ----------
    gearset : dict
        Gear set with ``planet_ticks`` (multiples of ``2 pi / (Z_s + Z_r)``, first 0).

    Returns
    -------
    numpy.ndarray
        ``psi_i`` (rad), increasing: planet ``i`` passes the sensor ``psi_i`` of carrier rotation
        after planet 1.
    """
    grid = gearset["sun_teeth"] + gearset["ring_teeth"]
    return TWO_PI * np.asarray(gearset["planet_ticks"], dtype=float) / grid


# --------------------------------------------------------------------------------------------
# Window (Eq. 16, generalised)
# --------------------------------------------------------------------------------------------
def window(x: np.ndarray, win: dict[str, Any], n_planets: int) -> np.ndarray:
    """Planet-pass window of one planet.

    Parameters
    ----------
    x : numpy.ndarray
        Carrier angle since the planet's window leading edge, wrapped to ``[0, 2 pi)`` (rad).
    win : dict
        ``shape`` (``"hann"``, ``"tukey"``, ``"raised-cosine"``), ``width_factor`` (window
        width in units of ``2 pi / N``) and ``param`` (Tukey taper fraction, or the
        raised-cosine exponent ``q``).
    n_planets : int
        Number of planets ``N``.

    Returns
    -------
    numpy.ndarray
        Window value (dimensionless, 0..1); zero outside ``[0, W)``.
    """
    width = win["width_factor"] * TWO_PI / n_planets
    u = x / width
    inside = u < 1.0
    u = np.where(inside, u, 0.0)
    shape = win["shape"]
    if shape == "hann":
        w = 0.5 - 0.5 * np.cos(TWO_PI * u)
    elif shape == "raised-cosine":
        w = np.abs(np.sin(math.pi * u)) ** float(win["param"])
    elif shape == "tukey":
        alpha = float(win["param"])
        edge = np.minimum(u, 1.0 - u)
        w = np.where(edge < alpha / 2.0, 0.5 - 0.5 * np.cos(TWO_PI * edge / alpha), 1.0)
    else:
        raise ValueError(f"unknown window shape {shape!r}")
    return np.where(inside, w, 0.0)


# --------------------------------------------------------------------------------------------
# The machine's signal as a function of the carrier angle (Eqs. 10-18)
# --------------------------------------------------------------------------------------------
def _modulations(
    spec: dict[str, Any], phi: np.ndarray, psi: np.ndarray, faulty: bool
) -> tuple[list[np.ndarray | float], ...]:
    """AM factors ``C`` and FM phase deviations ``D`` of every mesh of every planet.

    Parameters
    ----------
    spec : dict
        Case specification.
    phi : numpy.ndarray
        Mesh phase ``Phi = H_m theta`` (rad).
    psi : numpy.ndarray
        Planet angles (rad).
    faulty : bool
        Apply the specification's fault (False: the healthy machine).

    Returns
    -------
    tuple of lists
        ``(C_sun, C_ring, D_sun, D_ring)``, one entry per planet (arrays or scalars;
        ``C`` dimensionless, ``D`` in rad at the fundamental mesh harmonic).
    """
    g = spec["gearset"]
    n = len(psi)
    c_s: list[np.ndarray | float] = [1.0] * n
    c_r: list[np.ndarray | float] = [1.0] * n
    d_s: list[np.ndarray | float] = [0.0] * n
    d_r: list[np.ndarray | float] = [0.0] * n
    fault = spec.get("fault")
    if not faulty or fault is None:
        return c_s, c_r, d_s, d_r
    mod = fault["modulation"]
    am = mod in ("am", "am+fm")
    fm = mod in ("fm", "am+fm")
    eps = float(fault["phase_rad"])
    b_s, b_r, delta = float(fault["am_sun"]), float(fault["am_ring"]), float(fault["fm_rad"])
    member = fault["member"]
    if member == "sun":
        for i in range(n):
            chi = phi / g["sun_teeth"] + psi[i] + eps  # theta_s - phi_i (Eq. 9a)
            if am:
                c_s[i] = 1.0 + b_s * np.sin(chi)  # Eqs. (11b), (14b)
            if fm:
                d_s[i] = delta * np.sin(chi - math.pi / 2)  # Eqs. (11c), (14c), phase form
    elif member == "ring":
        for i in range(n):
            chi = -phi / g["ring_teeth"] + psi[i] + eps  # theta_r - phi_i (Eq. 9c)
            if am:
                c_r[i] = 1.0 + b_r * np.sin(chi)  # Eqs. (12b), (15b)
            if fm:
                d_r[i] = delta * np.sin(chi - math.pi / 2)  # Eqs. (12c), (15c), phase form
    elif member == "planet":
        f = int(fault["planet"]) - 1
        phi_f = phi - g["ring_teeth"] * psi[f]
        chi = -phi_f / g["planet_teeth"] + eps  # theta_pf - theta_c (Eqs. 9b, 9d)
        if fault["kind"] == "planet-torque":
            if am:
                share = np.sin(chi)
                for i in range(n):
                    k = 1.0 if i == f else -1.0 / (n - 1)
                    c_s[i] = 1.0 + k * b_s * share
                    c_r[i] = 1.0 + k * b_r * share
        elif am:
            c_s[f] = 1.0 + b_s * np.sin(chi)  # Eqs. (11b), (14b)
            c_r[f] = 1.0 + b_r * np.sin(chi + math.pi)  # Eqs. (12b), (15b): + pi
        if fm:
            d_s[f] = delta * np.sin(chi - math.pi / 2)
            d_r[f] = delta * np.sin(chi + math.pi - math.pi / 2)
    else:
        raise ValueError(f"unknown fault member {member!r}")
    return c_s, c_r, d_s, d_r


def machine_signal(theta: np.ndarray, spec: dict[str, Any], faulty: bool = True) -> np.ndarray:
    """Noiseless fixed-sensor acceleration as a function of the carrier angle.

    Parameters
    ----------
    theta : numpy.ndarray
        Carrier angle (rad); ``theta = 0 (mod 2 pi)`` is planet 1's window leading edge.
    spec : dict
        Case specification (``gearset``, ``mesh``, ``window``, optional ``fault``).
    faulty : bool
        Include the fault (False: the same machine healthy).

    Returns
    -------
    numpy.ndarray
        Acceleration (m/s^2), Eqs. (17) and (18a).
    """
    g, mesh, win = spec["gearset"], spec["mesh"], spec["window"]
    psi = planet_angles_rad(g)
    n = len(psi)
    phi = mesh_order_signed(g) * np.asarray(theta, dtype=float)
    c_s, c_r, d_s, d_r = _modulations(spec, phi, psi, faulty)
    total = np.zeros_like(phi)
    for i in range(n):
        w = window(np.mod(theta - psi[i], TWO_PI), win, n)
        phi_i = phi - g["ring_teeth"] * psi[i]  # physical convention: same angle as the window
        force = np.zeros_like(phi)
        for ell in range(1, mesh["harmonics"] + 1):
            a_r, p_r = mesh["ring_amp"][ell - 1], mesh["ring_phase"][ell - 1]
            a_s, p_s = mesh["sun_amp"][ell - 1], mesh["sun_phase"][ell - 1]
            force += a_r * c_r[i] * np.sin(ell * (phi_i + d_r[i]) + p_r)  # Eqs. (10b), (12a)
            force += a_s * c_s[i] * np.sin(ell * (phi_i + d_s[i]) + p_s)  # Eqs. (10a), (11a)
        total += w * force  # Eq. (17)
    return mesh["scale_m_s2"] * total


# --------------------------------------------------------------------------------------------
# Time base, tachometer, noise
# --------------------------------------------------------------------------------------------
def carrier_angle(t: np.ndarray, op: dict[str, Any], duration_s: float) -> np.ndarray:
    """Carrier angle over time with a smooth speed drift of zero mean.

    The speed is ``w(t) = 2 pi f_c (1 + d1 (2 t/T - 1) + d2 sin(2 pi m t / T + p))``, whose mean
    over ``[0, T]`` is exactly ``2 pi f_c`` (``m`` integer); its integral is returned.

    Parameters
    ----------
    t : numpy.ndarray
        Time (s).
    op : dict
        ``carrier_hz`` (mean carrier speed, Hz), ``drift_linear`` ``d1``, ``drift_sine`` ``d2``,
        ``drift_cycles`` ``m``, ``drift_phase_rad`` ``p``, ``start_angle_rad``.
    duration_s : float
        ``T`` (s).

    Returns
    -------
    numpy.ndarray
        Carrier angle (rad).
    """
    T = duration_s
    d1, d2 = op["drift_linear"], op["drift_sine"]
    m, p = op["drift_cycles"], op["drift_phase_rad"]
    k = TWO_PI * m / T
    turns = t + d1 * (t * t / T - t) - d2 / k * (np.cos(k * t + p) - math.cos(p))
    return op["start_angle_rad"] + TWO_PI * op["carrier_hz"] * turns


def carrier_speed(t: np.ndarray, op: dict[str, Any], duration_s: float) -> np.ndarray:
    """Carrier speed (rad/s), the derivative of :func:`carrier_angle`.

    Parameters
    ----------
    t : numpy.ndarray
        Time (s).
    op : dict
        Operating parameters (see :func:`carrier_angle`).
    duration_s : float
        ``T`` (s).

    Returns
    -------
    numpy.ndarray
        Carrier speed (rad/s).
    """
    T = duration_s
    k = TWO_PI * op["drift_cycles"] / T
    rel = op["drift_linear"] * (2 * t / T - 1) + op["drift_sine"] * np.sin(
        k * t + op["drift_phase_rad"]
    )
    return TWO_PI * op["carrier_hz"] * (1.0 + rel)


def pulse_level(
    shaft_angle: np.ndarray, rad_per_sample: np.ndarray, edge: str, ramp_samples: float
) -> np.ndarray:
    """Once-per-turn tachometer voltage for a shaft angle.

    Parameters
    ----------
    shaft_angle : numpy.ndarray
        Shaft angle since a rising edge, i.e. the pulse is high for angles in
        ``[0, 0.05 * 2 pi) (mod 2 pi)`` (rad).
    rad_per_sample : numpy.ndarray
        Shaft rotation per sample (rad), for the soft ramp.
    edge : str
        ``"hard"`` (TTL level sampled) or ``"soft"`` (linear ramp centred on each edge).
    ramp_samples : float
        Ramp length (samples), soft edges only.

    Returns
    -------
    numpy.ndarray
        Voltage (V), 0 or 5 for hard edges.
    """
    u = np.mod(shaft_angle, TWO_PI)
    width = TACH_DUTY * TWO_PI
    if edge == "hard":
        return np.where(u < width, TACH_HIGH_V, 0.0)
    ramp = ramp_samples * rad_per_sample
    d_rise = np.mod(shaft_angle + math.pi, TWO_PI) - math.pi
    d_fall = np.mod(shaft_angle - width + math.pi, TWO_PI) - math.pi
    rise = np.clip(0.5 + d_rise / ramp, 0.0, 1.0)
    fall = np.clip(0.5 - d_fall / ramp, 0.0, 1.0)
    return TACH_HIGH_V * rise * fall


def synthesize(
    spec: dict[str, Any],
    which: str = "record",
    *,
    noise_seed: int | None = None,
    noise: bool = True,
) -> dict[str, np.ndarray | None]:
    """Sampled channels of the record or of its healthy baseline (before any ``gain``).

    Parameters
    ----------
    spec : dict
        Case specification.
    which : str
        ``"record"`` or ``"baseline"``.
    noise_seed : int, optional
        Overrides ``spec["sensor"]["noise_seed"]``.
    noise : bool
        Add the white Gaussian noise.

    Returns
    -------
    dict
        ``time_s`` (s), ``theta`` (carrier angle, rad), ``acceleration`` (m/s^2, the record's
        without ``gain``, the baseline's with its gain ratio), ``tachometer`` (V or None).
    """
    sen = spec["sensor"]
    fs = float(sen["sample_rate_hz"])
    seed = int(sen["noise_seed"] if noise_seed is None else noise_seed)
    if which == "record":
        op, n, gain, faulty, stream = spec["operating"], sen["n_samples"], 1.0, True, 0
    elif which == "baseline":
        b = spec["baseline"]
        op, n, gain, faulty, stream = b["operating"], b["n_samples"], b["gain_ratio"], False, 1
    else:
        raise ValueError(which)
    t = np.arange(n) / fs
    duration = n / fs
    theta = carrier_angle(t, op, duration)
    acc = gain * machine_signal(theta, spec, faulty=faulty)
    if noise:
        rng = np.random.default_rng(np.random.SeedSequence([seed, stream]))
        acc = acc + gain * sen["noise_rms_m_s2"] * rng.standard_normal(n)
    tach = sen["tachometer"]
    volts = None
    if tach["shaft"] is not None:
        speed = carrier_speed(t, op, duration) / fs
        if tach["shaft"] == "carrier":
            angle = theta + math.radians(tach["planet1_offset_deg"])
        else:
            ratio = input_speed_ratio(spec["gearset"])
            angle = ratio * theta + op["input_phase_rad"]
            speed = ratio * speed
        volts = pulse_level(angle, speed, tach["edge"], tach.get("ramp_samples") or 0.0)
    return {"time_s": t, "theta": theta, "acceleration": acc, "tachometer": volts}


# --------------------------------------------------------------------------------------------
# Ideal detector
# --------------------------------------------------------------------------------------------
def ideal_revolutions(spec: dict[str, Any]) -> int:
    """Carrier revolutions ``R`` that put every line of the case on an exact DFT bin.

    Parameters
    ----------
    spec : dict
        Case specification.

    Returns
    -------
    int
        ``R``: the denominator of ``|H_m| / Z_j`` for the faulty member ``j`` (lines sit at
        ``l H_m + k |H_m|/Z_j + n``), 1 when healthy.
    """
    fault = spec.get("fault")
    if fault is None:
        return 1
    g = spec["gearset"]
    teeth = {"sun": g["sun_teeth"], "ring": g["ring_teeth"], "planet": g["planet_teeth"]}
    return Fraction(abs(mesh_order_signed(g)), teeth[fault["member"]]).denominator


def line_spectrum(
    spec: dict[str, Any], faulty: bool, revolutions: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact complex line amplitudes of the noiseless constant-speed signal.

    Parameters
    ----------
    spec : dict
        Case specification.
    faulty : bool
        Faulty (True) or healthy machine.
    revolutions : int, optional
        ``R`` (default :func:`ideal_revolutions`).

    Returns
    -------
    orders : numpy.ndarray
        Carrier orders ``k / R``.
    amplitudes : numpy.ndarray
        Complex single-sided amplitudes (m/s^2): ``|amplitude|`` is the line's peak amplitude.
    """
    r = ideal_revolutions(spec) if revolutions is None else revolutions
    hm = abs(mesh_order_signed(spec["gearset"]))
    max_order = spec["mesh"]["harmonics"] * hm + 80
    m = 1 << int(math.ceil(math.log2(2.5 * max_order)))
    theta = TWO_PI * np.arange(r * m) / m
    x = machine_signal(theta, spec, faulty=faulty)
    amp = 2.0 * np.fft.rfft(x) / x.size
    amp[0] /= 2.0
    return np.arange(amp.size) / r, amp


def detector_from_lines(
    faulty: np.ndarray,
    healthy: np.ndarray,
    noise_rms: float,
    n_samples: int,
    *,
    remove_gain: bool,
) -> dict[str, float]:
    """Ideal detector from exact line amplitudes.

    Parameters
    ----------
    faulty, healthy : numpy.ndarray
        Complex line amplitudes (m/s^2) on the same order grid, DC excluded by the caller.
    noise_rms : float
        Noise RMS of the record (m/s^2).
    n_samples : int
        Record length (samples); per-bin noise amplitude ``2 sigma / sqrt(n)``.
    remove_gain : bool
        Measure the change of SHAPE: ``r = |F| - g |H|`` with the least-squares common gain
        ``g = sum |F||H| / sum |H|^2`` (held-member faults judged against a baseline);
        otherwise ``r = |F| - |H|``.

    Returns
    -------
    dict
        ``ideal_line_db`` (``20 log10(max |r| / a_n)``), ``ideal_family_db``
        (``10 log10(sum r^2 / a_n^2)``), ``family_db`` (``10 log10(sum |F - H|^2 / a_n^2)``,
        the fault's own contribution; for ``remove_gain`` the shape change),
        ``shape_change_db`` (shape residual after the common gain, dB over per-bin noise power),
        ``gain`` and ``noise_bin_amplitude`` (m/s^2).
    """
    a_noise = 2.0 * noise_rms / math.sqrt(n_samples)
    fa, ha = np.abs(faulty), np.abs(healthy)
    g = float(np.sum(fa * ha) / np.sum(ha * ha))
    shape = fa - g * ha
    resid = shape if remove_gain else fa - ha
    tiny = 1e-300

    def db_amp(v: float) -> float:
        return 20.0 * math.log10(max(v, tiny) / a_noise)

    def db_pow(v: float) -> float:
        return 10.0 * math.log10(max(v, tiny) / a_noise**2)

    family = (
        float(np.sum(shape**2)) if remove_gain else float(np.sum(np.abs(faulty - healthy) ** 2))
    )
    return {
        "ideal_line_db": db_amp(float(np.max(np.abs(resid)))),
        "ideal_family_db": db_pow(float(np.sum(resid**2))),
        "family_db": db_pow(family),
        "shape_change_db": db_pow(float(np.sum(shape**2))),
        "gain": g,
        "noise_bin_amplitude": a_noise,
    }


def ideal_detector(spec: dict[str, Any]) -> dict[str, Any]:
    """Ideal detector of a case and the noise RMS implied by its SNR.

    Parameters
    ----------
    spec : dict
        Case specification with ``sensor.snr_db`` and ``sensor.n_samples``.

    Returns
    -------
    dict
        ``signal_rms_m_s2`` (constant-speed RMS of the record's noiseless signal),
        ``noise_rms_m_s2`` (``signal_rms / 10^(snr/20)``) and, for faulty cases, the fields of
        :func:`detector_from_lines` plus ``visible`` and ``revolutions``.
    """
    orders, f_amp = line_spectrum(spec, faulty=True)
    rms = float(np.sqrt(np.sum(np.abs(f_amp[1:]) ** 2) / 2.0 + abs(f_amp[0]) ** 2))
    sigma = rms / 10.0 ** (spec["sensor"]["snr_db"] / 20.0)
    out: dict[str, Any] = {"signal_rms_m_s2": rms, "noise_rms_m_s2": sigma}
    fault = spec.get("fault")
    if fault is None:
        out.update(
            ideal_line_db=None,
            ideal_family_db=None,
            family_db=None,
            shape_change_db=None,
            visible=False,
            revolutions=1,
        )
        return out
    _, h_amp = line_spectrum(spec, faulty=False)
    det = detector_from_lines(
        f_amp[1:], h_amp[1:], sigma, spec["sensor"]["n_samples"], remove_gain=bool(fault["held"])
    )
    det["visible"] = bool(det["ideal_line_db"] >= 12.0 or det["ideal_family_db"] >= 20.0)
    det["revolutions"] = int(round(1.0 / (orders[1] - orders[0])))
    out.update(det)
    return out


# --------------------------------------------------------------------------------------------
# Drawing cases
# --------------------------------------------------------------------------------------------
def _draw_gearset(rng: np.random.Generator, fixed: str, equal: bool) -> dict[str, Any]:
    """Draw a standard gear set (``Z_r = Z_s + 2 Z_p``) and planets on the assembly grid.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    fixed : str
        ``"ring"`` or ``"sun"``.
    equal : bool
        Equally spaced planets (needs ``(Z_s + Z_r) / N`` integer) or unequally spaced.

    Returns
    -------
    dict
        ``sun_teeth``, ``planet_teeth``, ``ring_teeth``, ``fixed``, ``planet_ticks``,
        ``planet_angles_deg``, ``equally_spaced``.
    """
    for _ in range(10000):
        zp = int(rng.integers(12, 46))
        zs = int(rng.integers(13, 91))
        zr = zs + 2 * zp
        hm = zr if fixed == "ring" else zs
        if not 40 <= hm <= 170 or zs == zp:
            continue
        rel = [Fraction(hm, zs), Fraction(hm, zp), Fraction(hm, zr)]
        held = 0 if fixed == "sun" else 2
        if any(r.denominator == 1 for k, r in enumerate(rel) if k != held):
            continue  # a rotating member's family would sit on the integer-order grid
        n = int(rng.integers(3, 7))
        grid = zs + zr
        clear = (zp + 2) / (zs + zp)  # tip clearance: sin(gap/2) > (Z_p + 2)/(Z_s + Z_p)
        if equal:
            if grid % n:
                continue
            ticks = [i * grid // n for i in range(n)]
        else:
            ticks = [0] + [int(round(i * grid / n)) + int(rng.integers(-3, 4)) for i in range(1, n)]
            if len(set(ticks)) < n or ticks != sorted(ticks) or ticks[-1] >= grid:
                continue
            if grid % n == 0 and ticks == [i * grid // n for i in range(n)]:
                continue
        gaps = np.diff(np.asarray(ticks + [grid], dtype=float)) * TWO_PI / grid
        if np.min(np.sin(gaps / 2)) <= clear:
            continue
        return {
            "sun_teeth": zs,
            "planet_teeth": zp,
            "ring_teeth": zr,
            "fixed": fixed,
            "planet_ticks": ticks,
            "planet_angles_deg": [360.0 * k / grid for k in ticks],
            "equally_spaced": equal,
        }
    raise RuntimeError("no gear set found")


def _draw_mesh(rng: np.random.Generator) -> dict[str, Any]:
    """Draw mesh harmonics (1-3), their amplitudes and phases, and the sun-mesh gain.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.

    Returns
    -------
    dict
        ``harmonics``, ``ring_amp``, ``ring_phase`` (rad), ``sun_amp``, ``sun_phase`` (rad),
        ``sun_gain`` (``S_s / S_r``, already folded into ``sun_amp``) and ``scale_m_s2``.
    """
    ell = int(rng.integers(1, 4))
    base = [1.0, float(rng.uniform(0.1, 0.6)), float(rng.uniform(0.05, 0.3))][:ell]
    sun_base = [1.0, float(rng.uniform(0.1, 0.6)), float(rng.uniform(0.05, 0.3))][:ell]
    gain = float(rng.uniform(0.2, 1.2))
    return {
        "harmonics": ell,
        "ring_amp": base,
        "ring_phase": [float(v) for v in rng.uniform(0, TWO_PI, ell)],
        "sun_gain": gain,
        "sun_amp": [gain * v for v in sun_base],
        "sun_phase": [float(v) for v in rng.uniform(0, TWO_PI, ell)],
        "scale_m_s2": float(math.exp(rng.uniform(math.log(0.5), math.log(20.0)))),
    }


def _draw_window(rng: np.random.Generator) -> dict[str, Any]:
    """Draw a planet-pass window shape and width.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.

    Returns
    -------
    dict
        ``shape``, ``width_factor`` (0.7-1.5, units of ``2 pi / N``), ``param``.
    """
    shape = str(rng.choice(["hann", "tukey", "raised-cosine"]))
    param = None
    if shape == "tukey":
        param = float(rng.uniform(0.3, 0.9))
    elif shape == "raised-cosine":
        param = float(rng.uniform(1.0, 4.0))
    return {"shape": shape, "width_factor": float(rng.uniform(0.7, 1.5)), "param": param}


def _draw_drift(rng: np.random.Generator, p_drift: float = 0.7) -> dict[str, float]:
    """Draw a smooth speed drift (within 3 % of the mean) and a start angle.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    p_drift : float
        Probability of a non-zero drift.

    Returns
    -------
    dict
        ``drift_linear``, ``drift_sine``, ``drift_cycles``, ``drift_phase_rad``,
        ``start_angle_rad``, ``input_phase_rad``.
    """
    on = rng.random() < p_drift
    return {
        "drift_linear": float(rng.uniform(-0.02, 0.02)) if on else 0.0,
        "drift_sine": float(rng.uniform(0.0, 0.01)) if on else 0.0,
        "drift_cycles": int(rng.integers(1, 3)),
        "drift_phase_rad": float(rng.uniform(0, TWO_PI)),
        "start_angle_rad": float(rng.uniform(0, TWO_PI)),
        "input_phase_rad": float(rng.uniform(0, TWO_PI)),
    }


def _draw_fault(
    rng: np.random.Generator, kind: str, gearset: dict[str, Any]
) -> dict[str, Any] | None:
    """Draw a fault of a kind.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    kind : str
        ``"healthy"``, ``"planet-own"``, ``"planet-torque"``, ``"rotating"`` (the central gear
        that turns: the sun with the ring fixed, the ring with the sun fixed) or ``"held"`` (the
        fixed central gear).
    gearset : dict
        Gear set.

    Returns
    -------
    dict or None
        ``kind``, ``member``, ``planet``, ``held``, ``modulation``, ``am_sun``, ``am_ring``
        (AM depths), ``fm_rad`` (phase deviation, rad), ``phase_rad`` (run-out angle ``eps``).
    """
    if kind == "healthy":
        return None
    n = len(gearset["planet_ticks"])
    other = "sun" if gearset["fixed"] == "ring" else "ring"
    if kind in ("planet-own", "planet-torque"):
        member, planet = "planet", int(rng.integers(1, n + 1))
    elif kind == "rotating":
        member, planet = other, None
    elif kind == "held":
        member, planet = gearset["fixed"], None
    else:
        raise ValueError(kind)
    mods = ["am", "am+fm"] if kind == "planet-torque" else ["am", "fm", "am+fm"]
    depth = float(rng.uniform(0.015, 0.06))
    return {
        "kind": member if kind in ("rotating", "held") else kind,
        "member": member,
        "planet": planet,
        "held": member == gearset["fixed"],
        "modulation": str(rng.choice(mods)),
        "am_sun": depth * float(rng.uniform(0.8, 1.2)),
        "am_ring": depth * float(rng.uniform(0.8, 1.2)),
        "fm_rad": float(rng.uniform(0.005, 0.04)),
        "phase_rad": float(rng.uniform(0, TWO_PI)),
    }


def _draw_speed(
    rng: np.random.Generator, fs: float, revs: float, gearset: dict[str, Any], ell: int
) -> float | None:
    """Draw a mean carrier speed that fits the band, the duration and the sample limits.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    fs : float
        Sample rate (Hz).
    revs : float
        Carrier revolutions wanted.
    gearset : dict
        Gear set.
    ell : int
        Mesh harmonics.

    Returns
    -------
    float or None
        Mean carrier speed (Hz), None when no speed fits.
    """
    hm = abs(mesh_order_signed(gearset))
    n = len(gearset["planet_ticks"])
    hi = min(0.43 * fs / (ell * hm + 3 * n + 25) / 1.03, 40.0)
    lo = max(revs / min(MAX_DURATION_S, MAX_SAMPLES / fs), 1.0)
    if lo >= hi:
        return None
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _draw_case(rng: np.random.Generator, population: str) -> dict[str, Any]:
    """Draw one case (without the ideal detector and the noise level).

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    population : str
        Population name.

    Returns
    -------
    dict
        Case specification (JSON-able).
    """
    fixed = "ring" if rng.random() < 0.8 else "sun"
    equal = rng.random() < 0.6
    baseline = False
    gain_range, speed_range = (0.9, 1.1), (0.99, 1.01)
    fs_choice = 20000.0 if rng.random() < 0.8 else float(rng.choice([12800, 25600, 51200]))
    revs = rng.uniform(20, 40) if rng.random() < 0.8 else rng.uniform(80, 160)
    u = rng.random()
    tach_shaft: str | None = "carrier" if u < 0.7 else (None if u < 0.85 else "input")
    edge = "hard" if rng.random() < 0.5 else "soft"
    p_drift = 0.7
    if population == "mixed":
        u = rng.random()
        if u < 0.25:
            kind = "healthy"
            baseline = rng.random() < 1.0 / 3.0
        elif u < 0.50:
            kind = "planet-own"
        elif u < 0.65:
            kind = "planet-torque"
        elif u < 0.85:
            kind = "rotating"
        else:
            kind = "held"
            baseline = True
    elif population == "tach-healthy":
        kind, tach_shaft, edge = "healthy", "carrier", "hard"
        fs_choice = float(rng.integers(12800, 51201))
        revs = rng.uniform(20, 40)
        p_drift = 0.5
    elif population == "baseline-pairs":
        kind, baseline = "healthy", True
        gain_range, speed_range = (0.85, 1.15), (0.98, 1.02)
    elif population == "held":
        kind, baseline = "held", True
    elif population == "strong":
        kind = str(rng.choice(["planet-own", "planet-torque", "rotating", "held"]))
        baseline = kind == "held"
    else:
        raise ValueError(f"unknown population {population!r}; one of {POPULATIONS}")
    gearset = _draw_gearset(rng, fixed, equal)
    mesh = _draw_mesh(rng)
    f_c = None
    while f_c is None:
        f_c = _draw_speed(rng, fs_choice, revs, gearset, mesh["harmonics"])
        if f_c is None:
            revs = rng.uniform(20, 40)
            mesh = _draw_mesh(rng)
    if population == "tach-healthy":
        while abs(fs_choice / f_c - round(fs_choice / f_c)) < 0.05:
            f_c = _draw_speed(rng, fs_choice, revs, gearset, mesh["harmonics"]) or f_c
    n_samples = int(round(revs / f_c * fs_choice))
    op = {"carrier_hz": f_c, **_draw_drift(rng, p_drift)}
    spec: dict[str, Any] = {
        "version": 1,
        "population": population,
        "gearset": gearset,
        "mesh": mesh,
        "window": _draw_window(rng),
        "fault": _draw_fault(rng, kind, gearset),
        "operating": op,
        "sensor": {
            "sample_rate_hz": fs_choice,
            "n_samples": n_samples,
            "snr_db": float(rng.uniform(10.0, 30.0)),
            "noise_rms_m_s2": None,
            "noise_seed": int(rng.integers(0, 2**31 - 1)),
            "tachometer": {
                "shaft": tach_shaft,
                "edge": edge if tach_shaft else None,
                "ramp_samples": float(rng.uniform(1.0, 5.0))
                if tach_shaft and edge == "soft"
                else None,
                "planet1_offset_deg": float(rng.uniform(0.0, 360.0)),
            },
        },
        "baseline": None,
    }
    if baseline:
        bop = {
            "carrier_hz": f_c * float(rng.uniform(*speed_range)),
            **_draw_drift(rng, p_drift),
        }
        spec["baseline"] = {
            "gain_ratio": float(rng.uniform(*gain_range)),
            "operating": bop,
            "n_samples": n_samples,
        }
    return spec


def _accept(spec: dict[str, Any], population: str) -> bool:
    """Population filters on the ideal detector.

    Parameters
    ----------
    spec : dict
        Case specification with ``ideal``.
    population : str
        Population name.

    Returns
    -------
    bool
        ``held``: ``shape_change_db >= 15``; ``strong``: ``family_db >= 40``; others: True.
    """
    ideal = spec["ideal"]
    if population == "held":
        return ideal["shape_change_db"] >= 15.0
    if population == "strong":
        return ideal["family_db"] >= 40.0
    return True


def draw_cases(population: str, seed: int, count: int) -> list[dict[str, Any]]:
    """Draw case specifications of a population.

    Parameters
    ----------
    population : str
        ``"mixed"``, ``"tach-healthy"``, ``"baseline-pairs"``, ``"held"`` or ``"strong"``.
    seed : int
        Draw seed; case ``k`` uses ``SeedSequence([seed, k])``, so it does not depend on
        ``count``.
    count : int
        Number of cases.

    Returns
    -------
    list of dict
        JSON-able specifications, each with its ``ideal`` detector and ``noise_rms_m_s2``.
    """
    if population not in POPULATIONS:
        raise ValueError(f"unknown population {population!r}; one of {POPULATIONS}")
    cases = []
    for index in range(count):
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), index]))
        for _ in range(200):
            spec = _draw_case(rng, population)
            spec["index"] = index
            spec["draw_seed"] = int(seed)
            spec["ideal"] = ideal_detector(spec)
            spec["sensor"]["noise_rms_m_s2"] = spec["ideal"]["noise_rms_m_s2"]
            if _accept(spec, population):
                break
        else:
            raise RuntimeError(f"case {index} of {population!r} never met its filter")
        cases.append(json.loads(json.dumps(spec)))
    return cases


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------
def _write_csv(path: Path, ch: dict[str, Any], acc: np.ndarray) -> None:
    """Write a record in the contract's CSV format.

    Parameters
    ----------
    path : pathlib.Path
        Output file.
    ch : dict
        Channels from :func:`synthesize`.
    acc : numpy.ndarray
        Acceleration to write (m/s^2).
    """
    cols = [ch["time_s"], acc]
    header = "time_s,acceleration_m_s2"
    fmt = ["%.10f", "%.9g"]
    if ch["tachometer"] is not None:
        cols.append(ch["tachometer"])
        header += ",tachometer_v"
        fmt.append("%.5g")
    np.savetxt(path, np.column_stack(cols), fmt=fmt, delimiter=",", header=header, comments="")


def _toml_value(v: Any) -> str:
    """TOML literal of a scalar or list.

    Parameters
    ----------
    v : Any
        bool, int, float, str or list of those.

    Returns
    -------
    str
        TOML text.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def gearset_toml(spec: dict[str, Any]) -> str:
    """The case's ``gearset.toml`` text.

    Parameters
    ----------
    spec : dict
        Case specification.

    Returns
    -------
    str
        ``[gearset]``, ``[operating]`` (``mesh_frequency_hz`` = the record's mean mesh
        frequency, Hz), ``[model]`` and ``[sensor]`` (``planet1_offset_deg`` with a carrier
        tachometer, ``tachometer_shaft`` for the input shaft).
    """
    g = spec["gearset"]
    tach = spec["sensor"]["tachometer"]
    tables: dict[str, dict[str, Any]] = {
        "gearset": {
            "sun_teeth": g["sun_teeth"],
            "planet_teeth": g["planet_teeth"],
            "ring_teeth": g["ring_teeth"],
            "planet_angles_deg": g["planet_angles_deg"],
            "fixed": g["fixed"],
            "pressure_angle_deg": 20.0,
        },
        "operating": {
            "mesh_frequency_hz": abs(mesh_order_signed(g)) * spec["operating"]["carrier_hz"]
        },
        "model": {"convention": "physical", "fm_form": "phase"},
        "sensor": {"sample_rate_hz": spec["sensor"]["sample_rate_hz"]},
    }
    if tach["shaft"] == "carrier":
        tables["sensor"]["planet1_offset_deg"] = tach["planet1_offset_deg"]
    elif tach["shaft"] == "input":
        tables["sensor"]["tachometer_shaft"] = "input"
    lines = ["# Written by tests/oracles/blind_generator.py (independent blind generator)"]
    for name, table in tables.items():
        lines.append(f"\n[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def truth_of(spec: dict[str, Any], *, noise_seed: int | None = None, gain: float = 1.0) -> dict:
    """Ground truth of a case.

    Parameters
    ----------
    spec : dict
        Case specification (with ``ideal``).
    noise_seed : int, optional
        Noise seed actually used.
    gain : float
        Gain applied to the record's acceleration (signal and noise).

    Returns
    -------
    dict
        The truth fields (see the module docstring and :func:`write_case`).
    """
    g, sen, op, fault = spec["gearset"], spec["sensor"], spec["operating"], spec["fault"]
    tach = sen["tachometer"]
    ideal = spec["ideal"]
    n = len(g["planet_ticks"])
    fs = sen["sample_rate_hz"]
    duration = sen["n_samples"] / fs
    width_deg = spec["window"]["width_factor"] * 360.0 / n
    base = spec["baseline"]
    members = []
    if fault is not None:
        members = [{"member": fault["member"], "planet": fault["planet"]}]
    return {
        "members": members,
        "kind": "healthy" if fault is None else fault["kind"],
        "held_fault": bool(fault["held"]) if fault else False,
        "modulation": fault["modulation"] if fault else None,
        "has_tachometer": tach["shaft"] is not None,
        "tachometer_shaft": tach["shaft"],
        "tachometer_edge": tach["edge"],
        "tachometer_ramp_samples": tach["ramp_samples"],
        "planet_identifiable": tach["shaft"] == "carrier",
        "planet1_offset_deg": tach["planet1_offset_deg"] if tach["shaft"] == "carrier" else None,
        "planet1_offset_reference": "window leading edge (x_1 = 0) after the pulse rising edge",
        "planet1_centre_offset_deg": (tach["planet1_offset_deg"] + width_deg / 2.0) % 360.0
        if tach["shaft"] == "carrier"
        else None,
        "sample_rate_hz": fs,
        "n_samples": sen["n_samples"],
        "duration_s": duration,
        "carrier_revolutions": op["carrier_hz"] * duration,
        "carrier_hz": op["carrier_hz"],
        "mesh_frequency_hz": abs(mesh_order_signed(g)) * op["carrier_hz"],
        "speed_drift": {k: op[k] for k in ("drift_linear", "drift_sine", "drift_cycles")},
        "noise_rms_m_s2": sen["noise_rms_m_s2"] * gain,
        "noise_seed": int(sen["noise_seed"] if noise_seed is None else noise_seed),
        "snr_db": sen["snr_db"],
        "gain": gain,
        "baseline": "baseline.csv" if base else None,
        "baseline_gain_ratio": base["gain_ratio"] / gain if base else None,
        "baseline_speed_ratio": base["operating"]["carrier_hz"] / op["carrier_hz"]
        if base
        else None,
        "ideal_line_db": ideal["ideal_line_db"],
        "ideal_family_db": ideal["ideal_family_db"],
        "family_db": ideal["family_db"],
        "shape_change_db": ideal["shape_change_db"],
        "visible": ideal["visible"],
        "ideal_revolutions": ideal["revolutions"],
        "fixed": g["fixed"],
        "n_planets": n,
        "equally_spaced": g["equally_spaced"],
        "planet_angles_deg": g["planet_angles_deg"],
        "orders": relative_orders(g),
        "window": spec["window"],
        "mesh_harmonics": spec["mesh"]["harmonics"],
        "convention": "physical",
        "fm_form": "phase",
    }


def write_case(
    spec: dict[str, Any], directory: Path, *, noise_seed: int | None = None, gain: float = 1.0
) -> dict[str, Any]:
    """Write a case: ``record.csv``, ``gearset.toml``, ``truth.json``, optional ``baseline.csv``.

    Parameters
    ----------
    spec : dict
        Case specification from :func:`draw_cases`.
    directory : pathlib.Path
        Output directory (created).
    noise_seed : int, optional
        Overrides the specification's noise seed (record and baseline noise; nothing else
        changes).
    gain : float
        Scales the record's acceleration channel (signal and noise), not the baseline's.

    Returns
    -------
    dict
        The truth written to ``truth.json``.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rec = synthesize(spec, "record", noise_seed=noise_seed)
    _write_csv(directory / "record.csv", rec, gain * rec["acceleration"])
    if spec["baseline"] is not None:
        bas = synthesize(spec, "baseline", noise_seed=noise_seed)
        _write_csv(directory / "baseline.csv", bas, bas["acceleration"])
    (directory / "gearset.toml").write_text(gearset_toml(spec))
    truth = truth_of(spec, noise_seed=noise_seed, gain=gain)
    (directory / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")
    return truth


def main(argv: list[str] | None = None) -> int:
    """Command line: write a population of cases.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", required=True, choices=POPULATIONS)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--count", type=int, required=True)
    parser.add_argument("-o", "--output", type=Path, required=True)
    args = parser.parse_args(argv)
    cases = draw_cases(args.population, args.seed, args.count)
    listing = []
    for spec in cases:
        name = f"{spec['index']:06d}"
        truth = write_case(spec, args.output / name)
        listing.append({"index": spec["index"], "directory": name, "spec": spec, "truth": truth})
    (args.output / "cases.json").write_text(json.dumps(listing, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
