"""Where in the revolution a family lives, and whether it is AM or FM (steps 4-5 of the method).

4. With a tachometer the planets' positions in the record are known (:class:`PlanetView`). The
   family's part of the signal is weighed in each planet's planet-pass window
   (:func:`diagnostics.planet_pass.planet_pass_windows`, the physical convention): a planet
   run-out lives in one planet's window (McFadden 1991), a sun run-out in all of them. That names
   the planet (:func:`named_planet`), and tells a sun from a planet when ``Z_s = Z_p`` makes their
   families coincide. The planet is named when its window holds ``planet_share_factor`` times the
   energy of the runner-up's: the test is against the other planets, not against an even split,
   because the dynamics spread a planet's modulation over its neighbours' meshes (load sharing
   through the floating sun), by an amount that depends on the gear set and the speed (the
   faulty planet's share is 1.5-3 times 1/N in the benchmark, the runner-up's about 1/N).
5. AM or FM: the family's complex envelope about the mesh order, projected on the healthy
   envelope, is real for amplitude and imaginary for phase modulation (McFadden 1986). With the
   planets' windows known the projection is made planet by planet on the planet-separated signals
   (McFadden's planet separation), where the healthy envelope is that planet's alone, so planets
   whose meshes are out of phase are not mixed.

References
----------
.. [1] P.D. McFadden, "A technique for calculating the time domain averages of the vibration of
   the individual planet gears and the sun gear in an epicyclic gearbox", J. Sound Vib. 144
   (1991) 163-172.
.. [2] P.D. McFadden, "Detecting fatigue cracks in gears by amplitude and phase demodulation of
   the meshing vibration", J. Vib. Acoust. Stress Reliab. Des. 108 (1986) 165-170.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from diagnostics.attribution.families import FamilyAnalysis, FamilyEvidence, LineReading
from diagnostics.orders.band_dft import grid_line_sum, revolution_fft, windowed_band_dft
from diagnostics.orders.order_tracking import AngleSignal
from diagnostics.planet_pass import planet_pass_windows
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class PlanetView:
    """Where the planets are in an angle record: known with a tachometer on a turning carrier.

    Attributes
    ----------
    planet_angles_rad : ndarray
        Planet position angles ``psi_i`` (rad), planet 1 at 0.
    planet1_offset_rev : float
        Carrier angle from the tachometer pulse (angle 0 of the record) to planet 1 entering the
        transducer's view (revolutions).
    """

    planet_angles_rad: np.ndarray
    planet1_offset_rev: float = 0.0

    def windows(self, theta_rev: np.ndarray) -> np.ndarray:
        """Every planet's planet-pass window at the carrier angles ``theta_rev`` (rev), (N, T)."""
        return planet_pass_windows(theta_rev - self.planet1_offset_rev, 1.0,
                                   self.planet_angles_rad)


@dataclass(frozen=True)
class EnvelopeAnalysis:
    """Steps 4-5: where in the revolution the family lives and whether it is AM or FM.

    ``planet_shares``: the family's energy in each planet's window, summing to 1 (None without a
    :class:`PlanetView`); ``fm_fraction``: the share of the envelope's projection that is phase
    modulation (0 = pure AM, 1 = pure FM).
    """

    planet_shares: tuple[float, ...] | None
    fm_fraction: float


def envelope_analysis(family: FamilyEvidence, analysis: FamilyAnalysis, signal: AngleSignal,
                      view: PlanetView | None,
                      settings: DiagnosisSettings = DEFAULT_SETTINGS) -> EnvelopeAnalysis:
    """Planet shares of a family's energy and its FM fraction (module docstring).

    The complex envelope about the first mesh harmonic is rebuilt on a coarse angle grid from
    the family's significant fitted lines. With the planets' windows known, and energy in them,
    shares and AM/FM come from the planet-separated signals (:func:`separated_analysis`);
    otherwise the envelope is projected on the healthy envelope of the whole record (the grid
    lines, exact DFT bins).

    Parameters
    ----------
    family : FamilyEvidence
        The family, from ``analysis``.
    analysis : FamilyAnalysis
        The record's family analysis (:func:`diagnostics.attribution.families.family_evidence`).
    signal : AngleSignal
        The angle record the analysis was made of.
    view : PlanetView, optional
        The planets' positions (with a tachometer on a turning carrier).
    settings : DiagnosisSettings
    """
    fit = analysis.fit
    revolutions, mesh_order = fit.revolutions, analysis.orders.mesh
    points = settings.envelope_points_per_rev
    start_rev = signal.start_rev
    theta = start_rev + np.arange(revolutions * points) / points
    rel = theta - start_rev
    fault = np.zeros(theta.size, dtype=complex)
    for r in _envelope_lines(family):
        fault += r.coefficient * np.exp(2j * math.pi * (r.candidate.order - mesh_order) * rel)
    if view is not None and view.planet_angles_rad.size > 1 and _in_windows(fault, theta, view):
        x = signal.signal[: revolutions * signal.samples_per_rev]
        shares, am, fm = separated_analysis(x, revolutions, start_rev, mesh_order, view,
                                            [r.candidate.order for r in _first_harmonic(family)],
                                            settings)
        return EnvelopeAnalysis(shares, _fm_fraction(am, fm))
    m = fit.transform_length
    band = settings.envelope_band_orders
    healthy = np.zeros(theta.size, dtype=complex)
    for h in range(math.ceil(mesh_order - band), math.floor(mesh_order + band) + 1):
        healthy += fit.dft[h * revolutions] / m * np.exp(2j * math.pi * (h - mesh_order) * rel)
    proj = np.conj(healthy) * fault
    return EnvelopeAnalysis(None, _fm_fraction(float(np.sum(proj.real ** 2)),
                                               float(np.sum(proj.imag ** 2))))


def _first_harmonic(family: FamilyEvidence) -> list[LineReading]:
    """The family's lines about the first mesh harmonic that the envelope can rest on: its
    significant ones, or, for a family detected by lines none of which is significant alone (the
    faint-lines and summed-power rules), the lines that detection rested on; without them a
    detected family would have no envelope and its planet could never be named."""
    lines = [r for r in family.significant if r.candidate.harmonic == 1]
    return lines or [r for r in family.detecting if r.candidate.harmonic == 1]


def _envelope_lines(family: FamilyEvidence) -> list[LineReading]:
    """The lines the envelope is built from: shared lines carry a neighbour's energy too, so the
    family's own, unless every line is shared (coinciding families, Z_s = Z_p)."""
    lines = _first_harmonic(family)
    return [r for r in lines if not r.shared] or lines


def _in_windows(fault: np.ndarray, theta: np.ndarray, view: PlanetView) -> bool:
    """Whether the family's envelope has energy in any planet's window (mean power per window)."""
    power = np.abs(fault) ** 2
    energy = [float(np.sum(w * power) / max(np.sum(w), 1e-300)) for w in view.windows(theta)]
    return sum(energy) > 0


def _fm_fraction(am: float, fm: float) -> float:
    return fm / (am + fm) if am + fm > 0 else 0.0


def separated_analysis(x: np.ndarray, revolutions: int, start_rev: float, mesh_order: float,
                       view: PlanetView, orders: list[float],
                       settings: DiagnosisSettings = DEFAULT_SETTINGS,
                       ) -> tuple[tuple[float, ...], float, float]:
    """Planet shares and AM/FM energy of a family from the planet-separated signals.

    Each planet's window ``W_j`` keeps only what reaches the transducer while planet ``j`` is in
    view (McFadden 1991): the family's energy in ``W_j x`` (the DFT bins within
    ``near_line_bins`` of its lines) is planet ``j``'s share, and the projection on that signal's
    own healthy envelope judges AM against FM without mixing planets whose meshes are out of
    phase. AM and FM are summed over the planets holding at least ``modulated_share_of_top`` of
    the largest share.

    Parameters
    ----------
    x : ndarray
        The angle record, ``revolutions`` whole revolutions.
    revolutions : int
    start_rev : float
        Carrier angle of its first sample (rev).
    mesh_order : float
    view : PlanetView
    orders : list of float
        The family's significant first-harmonic line orders.
    settings : DiagnosisSettings

    Returns
    -------
    shares : tuple of float
        Per planet, summing to 1 (even when the family has no energy at all).
    am, fm : float
        Energies of the real and imaginary parts of the projections.
    """
    x = np.asarray(x, dtype=float)
    m = x.size
    spr = m / revolutions
    theta = start_rev + np.arange(m // revolutions) / spr     # the windows repeat every revolution
    n = view.planet_angles_rad.size
    band = settings.envelope_band_orders
    k_lo = max(1, int(math.ceil((mesh_order - band) * revolutions)))
    k_hi = int(math.floor((mesh_order + band) * revolutions))
    k = np.arange(k_lo, k_hi + 1)
    whole = k % revolutions == 0
    near = np.zeros(k.size, dtype=bool)
    for o in orders:
        near |= np.abs(k - o * revolutions) <= settings.near_line_bins
    near &= ~whole
    across = revolution_fft(x, revolutions)
    points = settings.envelope_points_per_rev
    energy, projections = [], []
    for w in view.windows(theta):
        spec = windowed_band_dft(x, revolutions, w, k_lo, k_hi, across) / m
        energy.append(float(np.sum(np.abs(spec[near]) ** 2)))
        healthy = grid_line_sum(spec[whole], k[whole], revolutions, points, mesh_order)
        fault = grid_line_sum(spec[near], k[near], revolutions, points, mesh_order)
        projections.append(np.conj(healthy) * fault)
    total = sum(energy)
    shares = tuple(e / total for e in energy) if total > 0 else tuple(1.0 / n for _ in energy)
    top = max(shares)
    am = fm = 0.0
    for share, proj in zip(shares, projections, strict=True):
        if share >= settings.modulated_share_of_top * top:
            am += float(np.sum(proj.real**2))
            fm += float(np.sum(proj.imag**2))
    return shares, am, fm


def modulation_kind(fm_fraction: float, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str:
    """``am``, ``fm`` or ``am+fm`` from the FM fraction of the family's envelope."""
    if fm_fraction < settings.fm_fraction_am:
        return "am"
    if fm_fraction > settings.fm_fraction_fm:
        return "fm"
    return "am+fm"


def named_planet(shares: tuple[float, ...] | None,
                 settings: DiagnosisSettings = DEFAULT_SETTINGS) -> int | None:
    """The planet (1-based) whose window holds ``planet_share_factor`` times the family energy of
    every other planet's window, or None when none stands out that clearly."""
    if not shares:
        return None
    order = np.argsort(shares)[::-1]
    best, runner_up = int(order[0]), (float(shares[order[1]]) if len(shares) > 1 else 0.0)
    return best + 1 if shares[best] > settings.planet_share_factor * runner_up else None
