"""Sideband families of each member: candidate lines, their fitted evidence, and detection.

Physics (Inalpolat & Kahraman 2010, Sections 3-4). A run-out of gear ``x`` modulates its meshes
once per revolution of ``x`` relative to the carrier, so the mesh forces carry sidebands at
``l H_m +/- n H_x/c``; the planet-pass windows of a rotating carrier then spread every line by whole
carrier orders (``+ k``). A healthy set only has lines on the grid ``l H_m + k``, which is made of
whole orders (``H_m = Z_r`` or ``Z_s``). A member is therefore seen by the *fractional part* of its
family's orders, and only when ``n H_x/c`` is not a whole number: a run-out of the held member
(``H_r/c = 1`` with the ring fixed) moves no line to a new order and is judged against a baseline
record of the same gearbox instead (:mod:`diagnostics.attribution.baseline`).

Method (the thresholds are fields of :class:`diagnostics.settings.DiagnosisSettings`).

1. Candidate lines of each member: ``l H_m + s n H_x/c + k`` for the mesh harmonics present,
   ``s = +/-1``, ``n = 1..max_sideband_order``, ``|k| <= 2N + 2`` (:meth:`~diagnostics.settings.
   DiagnosisSettings.max_shift`), dropping those on the healthy grid (:func:`candidate_lines`).
2. Each candidate's complex amplitude from a joint least-squares fit of all candidates of a mesh
   harmonic's band (:func:`diagnostics.attribution.line_fit.fit_lines`), against its *local*
   floor: the residual within ``noise_window_orders`` of the line (a cell-averaging CFAR; the
   floor of an order spectrum is not white: strong grid lines carry skirts of tachometer phase
   noise), never below ``dynamic_range`` times the mesh line (-90 dB, the spurious-free range of
   a good 24-bit acquisition and of the order tracking), both inflated by the line's collinearity
   with its neighbours in the fit. Candidates of two members closer than ``merge_bins`` are
   fitted as one line, marked shared.
3. A family is detected by its first-order lines (``n = 1``; a run-out is a once-per-revolution
   eccentricity, :func:`detection`): the strongest reaches ``strong_line_db``, or at least
   ``min_weak_lines`` reach ``weak_detection_db`` (or ``min_faint_lines`` reach
   ``faint_detection_db``), or the summed power of its few strongest lines is improbable under
   noise (:func:`energy_p_value`: an energy detector for families spread over planet-pass lines,
   with the exact null of the top-K sum, :mod:`diagnostics.attribution.line_statistics`). Under
   Rayleigh noise against the local floor one line passes 13 dB with probability ``exp(-20)`` and
   two of ~150 pass 11 dB with ~1e-7; the margin over those figures is for the phase-noise skirts,
   which are not Rayleigh: a sampled tachometer's angle error is one chirp-like sequence that
   lifts the lines at one offset from *every* strong grid line together (so counts of lines at one
   offset are not independent evidence). On the 336 families of the 168 healthy records of the
   benchmark (``bench/attribution.py``) no line passed 10.7 dB. Its confidence is one minus the
   chance that noise alone gives such a strongest line among all candidates tested or such a
   summed power (the smaller).

   Short records (defect 4 of ``docs/independent-benchmark.md``): the local floor of a line is
   estimated from only 8-20 complex bins in a record of 20-40 revolutions, so ``|c|^2 / var_hat``
   is ``F(2, 2d)``-distributed, not ``Exp(1)``: every rule above reads a line's
   :attr:`LineReading.detection_db`, the SNR of the same noise probability against a known
   noise (:func:`diagnostics.attribution.line_statistics.exp_equivalent_db`), and the reported
   SNR stays the measured one. Two candidates of a member in one fitted column (closer than
   ``merge_bins``: one resolution bin) are one line of the record, read once (with the label of
   the lower sideband order and window shift).

   Physical plausibility (issue 11, Build 3): a line is evidence only when the planet-pass window
   can put a run-out's energy there and the mesh harmonic it sidebands is present. The Hann bump
   of width ``2 pi / N`` has its main lobe within ``|k| < 2N`` window shifts of the sideband's
   centre ``l H_m + s n H_x/c`` and its coefficients fall as ``k^-3`` beyond (30 dB under the
   centre line by ``k = 2N + 1`` for N = 3), so lines at larger shifts
   (``plausible_shift_per_planet``) are fitted, to take their leakage, but never detect or
   support a family; and a mesh harmonic none of whose grid lines within ``N`` orders (where the
   planet-pass window puts the healthy mesh energy: for a sequentially phased set the strongest
   lines sit at the multiples of N next to ``l H_m``) stands ``harmonic_presence_factor`` over
   its band's median carries no evidence: there is no mesh line to modulate.

   Known lines (issue 11, Build 2): a line the rest of the machine is declared to make (a
   further stage's mesh, a shaft harmonic, the mains, a bearing defect frequency:
   :mod:`diagnostics.known_lines`) is fitted as a column of its band, so its energy does not
   leak into its neighbours, and a candidate it explains (within ``merge_bins``, or within the
   order interval a fixed-frequency line sweeps with the speed) is labelled with it
   (:attr:`LineReading.explained_by`) and is never evidence.

   The rule that detected a family is kept with it (:attr:`FamilyEvidence.rule`), and with the
   lines it rested on: an attribution always carries the evidence that made it, the energy
   detector's summed power as an evidence entry of its own (``kind = "summed-power"``).

   What stronger lines explain (:func:`spreading_power`, :func:`explained_families`). A line's
   floor is ``max(local residual noise, sqrt(E_j))``, ``E_j`` the squared peak amplitude its
   stronger neighbours explain of it:

   a. the residual angle error ``sigma`` (rad of the reference shaft) spreads a line of order
      ``h`` and amplitude ``A`` by ``A^2 h^2 sigma^2`` over the noise window's ``2 w R`` bins
      (:func:`~diagnostics.attribution.line_statistics.phase_noise_spread`), and its linear
      part leaks ``A^2 sin^2(pi delta) / (pi^2 d^2)`` at ``d`` bins, ``delta = h sqrt(3) sigma
      / pi`` (:func:`~diagnostics.attribution.line_statistics.drift_leakage`), summed over the
      fitted and grid lines within the window that are stronger than the line;
   b. a stronger detected family ``F`` explains ``intermodulation_floor * P_F(l)`` of every
      line of a weaker member in harmonic ``l``'s band (``P_F(l)`` the power of its significant
      lines there): the products a fit of pure lines leaves (AM x FM, planet-pass windows that
      are not Hann, drift within the record, the dynamics' coupling between the meshes), which
      reach -46 dB of a strong simulated run-out's power at the other member's orders.

   Rule 2, *a second member needs evidence the first cannot explain*: the families are judged
   strongest first (detected before not, then by their significant power); each after the
   first is read again with (b) from the detected families before it, by the same detection
   rules, and a family detected on its local floor but not so is not detected
   (``explained_by_family``). A second fault of comparable strength stands far above (b).

Steps 4-5 (planet and AM/FM) are :mod:`diagnostics.attribution.planet_separation`, step 6
(several families, coincidences) :mod:`diagnostics.attribution.verdicts`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from diagnostics.attribution.line_fit import LineFit, fit_lines
from diagnostics.attribution.line_statistics import (
    best_top_sum,
    drift_leakage,
    exp_equivalent_db,
    log10_noise_probability,
    noise_probability,
    phase_noise_spread,
)
from diagnostics.kinematics import GearSet
from diagnostics.known_lines import KnownLine
from diagnostics.orders.order_tracking import AngleSignal
from diagnostics.report import Evidence, FamilySummary
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

MEMBERS = ("sun", "ring", "planet")
#: The owner of a known line's column in a band fit (not a member: it shares no family).
KNOWN = "known"


@dataclass(frozen=True)
class MemberOrders:
    """The orders the attribution works in, worked out once from the gear set.

    Attributes
    ----------
    reference_shaft : str
        The shaft whose orders these are: the carrier, or the input member when it is held
        (:attr:`diagnostics.kinematics.GearSet.reference_shaft`).
    mesh : float
        Mesh order ``H_m``.
    members : mapping
        ``H_x/c`` of the sun, ring and planet: each gear's rotation relative to the carrier, in
        orders of the reference shaft.
    n_planets : int
        ``N``.
    rotating_carrier : bool
        Whether the carrier turns (planet-pass grid of whole orders, step ``k = 1``).
    held : tuple of str
        Members whose run-out moves no line to a new order (the held member when its ``H_x/c``
        is whole): judged only against a baseline record.
    coincide_within : float
        Two members' families coincide when their fractional orders are closer than this
        (orders, :func:`coinciding`): exactly equal ones (``Z_s = Z_p``) for the gear set alone,
        closer than the record resolves for a record (:meth:`in_record`).
    unresolved : mapping
        Members whose family lies closer to the healthy grid than the record resolves (member ->
        distance of its fractional orders from the nearest whole order, orders): no fit of this
        record separates their lines from the grid's, so they are not judged.
    revolutions : float or None
        The record's revolutions (None: the gear set alone).
    """

    reference_shaft: str
    mesh: float
    members: Mapping[str, float]
    n_planets: int
    rotating_carrier: bool
    held: tuple[str, ...]
    coincide_within: float = 1e-9
    unresolved: Mapping[str, float] = field(default_factory=dict)
    revolutions: float | None = None

    @classmethod
    def of(cls, gearset: GearSet) -> MemberOrders:
        """The orders of a gear set in orders of its reference shaft."""
        reference = gearset.reference_shaft
        rotating = reference == "carrier"
        orders = gearset.reference_orders()
        members = {"sun": orders.sun, "ring": orders.ring, "planet": orders.planet}
        held = tuple(m for m, h in members.items()
                     if rotating and abs(h - round(h)) < 1e-9 and m == gearset.fixed)
        return cls(reference, orders.mesh, members, gearset.n_planets, rotating, held)

    @property
    def grid_step(self) -> float | None:
        """Spacing of the healthy grid ``l H_m + k g`` (1 order; None: mesh harmonics only)."""
        return 1.0 if self.rotating_carrier else None

    @property
    def judgeable(self) -> list[str]:
        """Members whose run-out shows as a family of its own (in this record, when one is given:
        not closer to the grid than it resolves)."""
        return [m for m in self.members if m not in self.held and m not in self.unresolved]

    def grid_distance(self, member: str) -> float:
        """Distance of a member's fractional orders from the nearest whole order (orders)."""
        f = self.members[member] % 1.0
        return min(f, 1.0 - f)

    def separation(self, a: str, b: str) -> float:
        """Distance between two members' fractional orders on the circle of one order, mirrored
        (a line ``l H_m + H_a/c + k`` meets ``l H_m - H_b/c + k'`` when the fractions add to 1)."""
        return fraction_separation(self.members[a], self.members[b])

    def coincide(self, a: str, b: str) -> bool:
        """Whether members ``a`` and ``b`` have coinciding families (``coincide_within``)."""
        return coinciding(self.members, a, b, self.coincide_within)

    def in_record(self, revolutions: float, settings: DiagnosisSettings = DEFAULT_SETTINGS,
                  ) -> MemberOrders:
        """The orders as a record of ``revolutions`` whole revolutions sees them.

        Two families whose fractional orders are closer than ``merge_bins`` resolution bins
        (``1 / R`` orders) share their fitted columns (:func:`family_evidence`): no fit of this
        record tells them apart, so they coincide here as ``Z_s = Z_p`` families do everywhere
        (:mod:`diagnostics.attribution.verdicts`). A family closer to the healthy grid than
        ``separation_bins`` bins, inside a grid line's main lobe, is unresolved: not judged (the
        grid's lines are far stronger than any run-out's, so the residue of their fit there, from
        a speed drift or an angle error or a window other than the one assumed, reads as a
        family; a blind generator's healthy record at 1.1 bins gave a planet at 99 %). Without a
        turning carrier there is no planet-pass grid of fractional orders, and the orders are
        returned as they are.
        """
        if not self.rotating_carrier or revolutions <= 0:
            return self
        res = 1.0 / revolutions
        grid_reach = settings.separation_bins * res
        unresolved = {m: self.grid_distance(m) for m in self.members if m not in self.held
                      and 1e-9 < self.grid_distance(m) < grid_reach}
        return replace(self, coincide_within=max(settings.merge_bins * res, 1e-9),
                       unresolved=unresolved, revolutions=float(revolutions))


@dataclass(frozen=True)
class Candidate:
    """One line a member's run-out would produce."""

    order: float
    member: str
    harmonic: int
    n: int
    label: str
    #: Planet-pass window shift ``k`` of this line from its sideband's centre ``l H_m + s n H_x/c``.
    shift: int = 0


@dataclass(frozen=True)
class LineReading:
    """A fitted candidate line; ``shared`` when another member has a line within half a bin.

    ``snr_db`` is ``20 log10(amplitude / floor)``, the floor the larger of the local residual
    noise and the square root of ``spreading`` (what stronger lines near it explain, squared
    peak amplitude: :func:`spreading_power`); ``noise_dof`` the complex degrees of freedom of
    the noise estimate (``inf`` when the spreading or the resolution floor rules: a model, not
    an estimate); ``column`` the fitted line it was read from (harmonic, column);
    ``plausible`` whether the line can be a run-out's evidence at all (module docstring);
    ``explained_by`` the known line of the machine it is (then never plausible).
    """

    candidate: Candidate
    amplitude: float
    snr_db: float
    shared: bool = False
    coefficient: complex = 0j
    noise_dof: float = math.inf
    column: tuple[int, int] | None = None
    plausible: bool = True
    explained_by: str | None = None
    spreading: float = 0.0

    @property
    def unexplained_margin_db(self) -> float | None:
        """``10 log10(amplitude^2 / spreading)``: how far the line stands above what stronger
        lines explain of it (dB; None when nothing explains any of it)."""
        if self.spreading <= 0.0:
            return None
        return 10.0 * math.log10(max(self.amplitude, 1e-300) ** 2 / self.spreading)

    @property
    def detection_db(self) -> float:
        """The SNR against a known noise with the same noise probability (dB): what every
        detection rule and the significance threshold read."""
        return exp_equivalent_db(self.snr_db, self.noise_dof)


@dataclass(frozen=True)
class SummedPower:
    """The energy detector's figure: the ``lines`` strongest first-order lines of a family, their
    summed ``Exp(1)``-equivalent power over the noise (``power_db``, ``10 log10 sum y``) and the
    chance that noise gives as much (``p_noise``, Bonferroni over the K tried)."""

    lines: tuple[LineReading, ...]
    power_db: float
    p_noise: float


@dataclass(frozen=True)
class FamilyEvidence:
    """Everything measured about one member's family.

    ``significant`` are its plausible lines whose :attr:`LineReading.detection_db` reaches
    ``significant_line_db`` (the evidence, the energy, the envelope); ``detected_on_its_own``
    whether lines no other member shares detect it (:func:`detection`); ``rule`` the detection
    rule that fired (:func:`detection_rule`), ``detecting`` the lines it rested on and ``summed``
    the energy detector's figure when that rule fired.

    Raw statistics for a calibration (never saturated): ``log10_p_noise`` is ``log10`` of the
    chance that noise explains the family (``p_noise`` is its value, which rounds to 0 for
    any clear family), computed in log space; ``unexplained_margin_db`` the detecting lines'
    power over what stronger lines explain of them (:attr:`LineReading.unexplained_margin_db`
    of their sums; None when nothing explains any of it). ``explained_by_family`` names the
    stronger detected member whose family explains this one's lines when they stand out of
    the local noise (``detected_locally``) but not above that family's spreading (rule 2 of
    the module docstring): such a family is not detected.
    """

    member: str
    member_order: float
    readings: tuple[LineReading, ...]
    detected: bool
    p_noise: float
    energy_ratio: float
    judgeable: bool
    significant: tuple[LineReading, ...] = ()
    detected_on_its_own: bool = False
    rule: str | None = None
    detecting: tuple[LineReading, ...] = ()
    summed: SummedPower | None = None
    log10_p_noise: float = 0.0
    unexplained_margin_db: float | None = None
    detected_locally: bool = False
    explained_by_family: str | None = None

    @property
    def strongest_snr_db(self) -> float | None:
        return max((r.snr_db for r in self.readings), default=None)


@dataclass(frozen=True)
class SpectrumFit:
    """The DFT of a record of whole revolutions and the line fits of its mesh harmonics' bands.

    Attributes
    ----------
    dft : ndarray of complex
        ``rfft`` of the mean-free angle-domain record.
    harmonics : dict
        Mesh harmonic ``l`` -> the :class:`~diagnostics.attribution.line_fit.LineFit` of its band.
    mesh_amplitude : float
        Peak amplitude of the mesh line ``H_m`` (signal units).
    revolutions : int
        Revolutions of the record (bin ``k`` is order ``k / revolutions``).
    mesh_present : dict
        Mesh harmonic ``l`` -> whether its grid lines stand out (module docstring): a harmonic
        that is not there carries no evidence.
    """

    dft: np.ndarray
    harmonics: dict[int, LineFit]
    mesh_amplitude: float
    revolutions: int
    mesh_present: dict[int, bool] = field(default_factory=dict)

    @property
    def transform_length(self) -> int:
        """Samples of the transformed record (even: whole revolutions of an even grid)."""
        return 2 * (self.dft.size - 1)


@dataclass(frozen=True)
class KnownLineReading:
    """A known line of the machine inside an analysed band: its fitted amplitude and SNR (None
    when it is not fitted: on the healthy grid, or sweeping more than a bin with the speed) and
    the candidate lines it explains (``"planet: H_m + H_p/c - 1"``)."""

    line: KnownLine
    harmonic: int
    amplitude: float | None
    snr_db: float | None
    explains: tuple[str, ...]


@dataclass(frozen=True)
class FamilyAnalysis:
    """Steps 1-3 of one record: every member's family and the fit they were read from."""

    families: dict[str, FamilyEvidence]
    fit: SpectrumFit
    orders: MemberOrders
    known: tuple[KnownLineReading, ...] = ()


def is_on_grid(order: float, mesh_order: float, grid_step: float | None, tol: float) -> bool:
    """Whether an order is on the healthy grid ``l H_m + k g`` (``g`` None: mesh harmonics only)."""
    if grid_step is None:
        ratio = order / mesh_order
        return abs(ratio - round(ratio)) * mesh_order < tol
    offset = (order - mesh_order * round(order / mesh_order)) / grid_step
    return abs(offset - round(offset)) * grid_step < tol


def candidate_lines(mesh_order: float, member_orders: Mapping[str, float], harmonics: list[int],
                    max_shift: int, grid_step: float | None, tol: float, max_order: float, *,
                    max_sideband_order: int = DEFAULT_SETTINGS.max_sideband_order,
                    ) -> dict[str, list[Candidate]]:
    """Candidate sideband orders of each member, off the healthy grid (step 1)."""
    shifts = range(-max_shift, max_shift + 1) if grid_step is not None else (0,)
    out: dict[str, list[Candidate]] = {}
    for member, h in member_orders.items():
        lines: dict[float, Candidate] = {}
        for ell in harmonics:
            for n in range(1, max_sideband_order + 1):
                for s in (-1, 1):
                    for k in shifts:
                        o = ell * mesh_order + s * n * h + k * (grid_step or 0.0)
                        if o <= 0 or o >= max_order or is_on_grid(o, mesh_order, grid_step, tol):
                            continue
                        key = round(o, 9)
                        # One order, several readings (l, s, n, k): the lowest sideband order
                        # and the smallest window shift name it.
                        old = lines.get(key)
                        if old is None or (n, abs(k)) < (old.n, abs(old.shift)):
                            lines[key] = Candidate(o, member, ell, n, _label(member, ell, s, n, k),
                                                   k)
        out[member] = sorted(lines.values(), key=lambda c: c.order)
    return out


def _label(member: str, ell: int, sign: int, n: int, k: int) -> str:
    """``2H_m + 2 H_p/c - 3``: the line's place in its family, as the report shows it."""
    shift = f" {'+' if k >= 0 else '-'} {abs(k)}" if k else ""
    return (f"{ell if ell > 1 else ''}H_m {'+' if sign > 0 else '-'} {f'{n} ' if n > 1 else ''}"
            f"H_{member[0]}/c{shift}")


@dataclass(frozen=True)
class _Band:
    """The fit of one mesh harmonic's band and which candidate sits in which of its columns."""

    fit: LineFit
    column_of: dict[tuple[str, float], int]
    owners: dict[int, set[str]]


def family_evidence(signal: AngleSignal, orders: MemberOrders,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS,
                    known: Sequence[KnownLine] = (), *,
                    angle_error_rms_rad: float = 0.0) -> FamilyAnalysis:
    """Steps 1-3 for every member: fitted lines, their SNR, detection and its p-value.

    Parameters
    ----------
    signal : AngleSignal
        The order-tracked record, whole revolutions (``order_track(..., whole_revolutions=True)``).
    orders : MemberOrders
        The gear set's orders (:meth:`MemberOrders.of`).
    settings : DiagnosisSettings
    known : sequence of KnownLine, optional
        Lines the rest of the machine makes (:func:`diagnostics.known_lines.known_lines`): fitted,
        labelled and never evidence.
    angle_error_rms_rad : float, optional
        RMS residual error of the angle the record was tracked on (rad of the reference shaft;
        0: none known), which spreads every strong line over its neighbours
        (:func:`spreading_power`).

    Returns
    -------
    FamilyAnalysis
        The evidence per member and the fit (for the envelopes and the baseline comparison).
    """
    x = np.asarray(signal.signal, dtype=float)
    revolutions = int(round(signal.revolutions))
    m = x.size
    dft = np.fft.rfft(x - x.mean())
    max_order = 0.5 * (m / revolutions)
    res = 1.0 / revolutions
    # Half a bin, widened by 1e-4 so that rounding of an order on the grid does not move it off.
    tol = settings.line_half_width_bins * res * 1.0001
    max_shift = settings.max_shift(orders.n_planets)
    span = (max_shift + settings.max_sideband_order * max(orders.members.values())
            + settings.band_margin_orders)
    harmonics = _harmonics_present(dft, revolutions, orders.mesh, span, max_order, settings)
    cands = candidate_lines(orders.mesh, orders.members, harmonics,
                            max_shift + settings.candidate_extra_shifts, orders.grid_step, tol,
                            max_order, max_sideband_order=settings.max_sideband_order)
    mesh_amp = 2.0 * abs(dft[int(round(orders.mesh * revolutions))]) / m
    bands = {ell: _fit_band(dft, revolutions, m, cands, ell, (ell * orders.mesh - span,
                                                               ell * orders.mesh + span), settings,
                            _fitted_known(known, (ell * orders.mesh - span,
                                                  ell * orders.mesh + span),
                                          orders, tol, settings.merge_bins * res))
             for ell in harmonics}
    present = {ell: mesh_present(dft, revolutions, ell * orders.mesh, span,
                                 orders.n_planets if orders.rotating_carrier else 0, settings)
               for ell in harmonics}
    fit = SpectrumFit(dft, {ell: b.fit for ell, b in bands.items()}, mesh_amp, revolutions,
                      present)
    n_tested = sum(b.fit.orders.size for b in bands.values())
    spread = {ell: _band_spreading(b, dft, revolutions, m, angle_error_rms_rad, settings)
              for ell, b in bands.items()}

    def family(member: str, explaining: Sequence[FamilyEvidence] = ()) -> FamilyEvidence:
        # Rule (c): a stronger detected family explains rho of its band's power in every line.
        extra = {ell: settings.intermodulation_floor * sum(
            r.amplitude**2 for f in explaining for r in f.significant if r.candidate.harmonic == ell)
            for ell in bands}
        return _member_family(member, cands[member], orders, bands, fit, span, n_tested,
                              len(cands), settings, known,
                              {ell: spread[ell] + extra[ell] for ell in bands})

    families = explained_families({member: family(member) for member in cands}, family)
    return FamilyAnalysis(families, fit, orders,
                          _known_readings(known, families, bands, fit, orders, span, settings))


def explained_families(families: dict[str, FamilyEvidence],
                       rejudge: Callable[[str, Sequence[FamilyEvidence]], FamilyEvidence],
                       ) -> dict[str, FamilyEvidence]:
    """Rule 2 (module docstring): each family judged against what the stronger detected
    families explain of it.

    The families are taken strongest first (detected before not, then by the power of their
    significant lines); the first keeps its readings, each next one is read again
    (``rejudge(member, explaining)``) with the intermodulation floor of the detected families
    before it, and joins them when it is still detected. A family detected on its local floor
    but not so names the strongest of them in ``explained_by_family``.
    """
    order = sorted(families.values(), key=lambda f: (f.detected, f.energy_ratio), reverse=True)
    accepted: list[FamilyEvidence] = []
    out = dict(families)
    for f in order:
        if accepted:
            again = rejudge(f.member, tuple(accepted))
            out[f.member] = replace(again, detected_locally=f.detected, explained_by_family=(
                accepted[0].member if f.detected and not again.detected else None))
        else:
            out[f.member] = replace(f, detected_locally=f.detected)
        if out[f.member].detected:
            accepted.append(out[f.member])
    return {m: out[m] for m in families}


def spreading_power(orders: np.ndarray, amplitudes: np.ndarray, strong_orders: np.ndarray,
                    strong_amplitudes: np.ndarray, angle_error_rms_rad: float, revolutions: int,
                    half_width: float) -> np.ndarray:
    """Power (squared peak amplitude) that the stronger lines near each line explain of it.

    For line ``j`` the sum over every line ``i`` at most ``half_width`` orders away (the noise
    window) and stronger than it of the angle error's spreading
    (:func:`~diagnostics.attribution.line_statistics.phase_noise_spread`, over the window's
    ``2 w R`` bins) and of its drift leakage ``d = R |o_i - o_j|`` bins away
    (:func:`~diagnostics.attribution.line_statistics.drift_leakage`):

        E_j = sum_{i: 0 < |o_i - o_j| <= w, A_i > A_j}
              A_i^2 [h_i^2 sigma^2 / (2 w R) + sin^2(pi delta_i) / (pi^2 d_ij^2)],
        delta_i = h_i sqrt(3) sigma / pi.

    Parameters
    ----------
    orders, amplitudes : ndarray
        The lines judged: orders and peak amplitudes.
    strong_orders, strong_amplitudes : ndarray
        Every line that may explain them (fitted lines and grid lines).
    angle_error_rms_rad : float
        ``sigma``, rad of the reference shaft (0: nothing spreads).
    revolutions : int
        ``R``.
    half_width : float
        ``w``, orders.
    """
    o = np.asarray(orders, dtype=float)
    out = np.zeros(o.size)
    if angle_error_rms_rad <= 0.0 or o.size == 0 or np.size(strong_orders) == 0:
        return out
    so = np.asarray(strong_orders, dtype=float)
    sa = np.asarray(strong_amplitudes, dtype=float)
    gap = so[None, :] - o[:, None]
    near = (np.abs(gap) <= half_width) & (np.abs(gap) * revolutions > 1e-9) & \
        (sa[None, :] > np.asarray(amplitudes, dtype=float)[:, None])
    per_line = phase_noise_spread(sa, so, angle_error_rms_rad, 2.0 * half_width * revolutions)
    leak = drift_leakage(np.broadcast_to(sa, gap.shape), np.broadcast_to(so, gap.shape),
                         angle_error_rms_rad, gap * revolutions)
    return np.where(near, per_line[None, :] + leak, 0.0).sum(axis=1)


def _band_spreading(band: _Band, dft: np.ndarray, revolutions: int, n_samples: int,
                    angle_error_rms_rad: float, settings: DiagnosisSettings) -> np.ndarray:
    """:func:`spreading_power` for every fitted column of a band, from its other columns and
    the whole-order (grid) lines within the noise window."""
    fit = band.fit
    cols = np.asarray(fit.orders, dtype=float)
    if angle_error_rms_rad <= 0.0 or cols.size == 0:
        return np.zeros(cols.size)
    amps = 2.0 * np.abs(fit.coefficients)
    w = settings.noise_window_orders
    whole = np.arange(math.ceil(cols.min() - w), math.floor(cols.max() + w) + 1)
    whole = whole[(whole > 0) & (whole * revolutions < dft.size)]
    grid_amps = 2.0 * np.abs(dft[(whole * revolutions).astype(int)]) / n_samples
    return spreading_power(cols, amps, np.r_[cols, whole], np.r_[amps, grid_amps],
                           angle_error_rms_rad, revolutions, w)


def _fitted_known(known: Sequence[KnownLine], band: tuple[float, float], orders: MemberOrders,
                  tol: float, width: float) -> list[float]:
    """The known lines fitted as columns of a band: those in it, off the healthy grid (whose
    bins the fit leaves out), and narrow enough to be one line (a fixed-frequency line that
    sweeps more than ``width`` orders with the speed is no single line of the order spectrum)."""
    return [line.order for line in known
            if band[0] < line.order < band[1] and line.order_hi - line.order_lo <= width
            and not is_on_grid(line.order, orders.mesh, orders.grid_step, tol)]


def _explained_by(order: float, known: Sequence[KnownLine], tolerance: float) -> str | None:
    """The label of the nearest known line that explains a line at ``order``, if any."""
    near = [line for line in known if line.explains(order, tolerance)]
    return min(near, key=lambda line: abs(line.order - order)).label if near else None


def _known_readings(known: Sequence[KnownLine], families: Mapping[str, FamilyEvidence],
                    bands: dict[int, _Band], fit: SpectrumFit, orders: MemberOrders,
                    span: float, settings: DiagnosisSettings) -> tuple[KnownLineReading, ...]:
    """Each known line whose order interval reaches an analysed band, with its fit and what it
    explains."""
    floor = settings.dynamic_range * fit.mesh_amplitude
    out = []
    for line in known:
        ell = min(bands, key=lambda h: abs(line.order - h * orders.mesh))
        if line.order_hi < ell * orders.mesh - span or line.order_lo > ell * orders.mesh + span:
            continue
        band = bands[ell]
        amplitude = snr = None
        if (KNOWN, round(line.order, 9)) in band.column_of:
            r = _reading(Candidate(line.order, KNOWN, ell, 0, line.label), band, floor)
            amplitude, snr = r.amplitude, round(r.snr_db, 2)
        explains = tuple(f"{f.member}: {r.candidate.label}" for f in families.values()
                         for r in f.readings if r.explained_by == line.label)
        out.append(KnownLineReading(line, ell, amplitude, snr, explains))
    return tuple(out)


def _harmonics_present(dft: np.ndarray, revolutions: int, mesh_order: float, span: float,
                       max_order: float, settings: DiagnosisSettings) -> list[int]:
    """Mesh harmonics whose band fits below the Nyquist order and whose line stands out."""
    r = revolutions
    harmonics = [ell for ell in range(1, settings.max_mesh_harmonics + 1)
                 if ell * mesh_order + span + settings.harmonic_headroom_orders < max_order and
                 (ell == 1 or abs(dft[int(round(ell * mesh_order * r))]) >
                  settings.harmonic_presence_factor * np.median(np.abs(
                      dft[int((ell * mesh_order - span) * r):int((ell * mesh_order + span) * r)])))]
    return harmonics or [1]


def mesh_present(dft: np.ndarray, revolutions: int, mesh_order: float, span: float,
                 reach: int, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> bool:
    """Whether a mesh harmonic is in the record: its strongest grid line ``l H_m + k``,
    ``|k| <= reach`` (``N`` on a turning carrier: the planet-pass window moves the healthy mesh
    energy to the multiples of ``N`` next to ``l H_m`` in a sequentially phased set), stands
    ``harmonic_presence_factor`` over the median bin of its band."""
    r = revolutions
    lo, hi = int((mesh_order - span) * r), int((mesh_order + span) * r)
    band = np.abs(dft[max(lo, 1):min(hi, dft.size)])
    if band.size == 0:
        return False
    centre = int(round(mesh_order))
    grid = [(centre + k) * r for k in range(-reach, reach + 1) if 0 < (centre + k) * r < dft.size]
    if not grid:
        return False
    return bool(np.max(np.abs(dft[grid])) > settings.harmonic_presence_factor * np.median(band))


def _fit_band(dft: np.ndarray, revolutions: int, n_samples: int,
              cands: dict[str, list[Candidate]], ell: int, band: tuple[float, float],
              settings: DiagnosisSettings, known_orders: Sequence[float] = ()) -> _Band:
    """One harmonic's candidates in columns (those of different members closer than
    ``merge_bins`` share one: no fit of this record can tell them apart) and their joint fit,
    with the known lines of the machine in the band (owner :data:`KNOWN`)."""
    res = 1.0 / revolutions
    pairs = sorted([*((c.order, c.member) for cs in cands.values() for c in cs
                      if c.harmonic == ell), *((o, KNOWN) for o in known_orders)])
    columns: list[float] = []
    column_of: dict[tuple[str, float], int] = {}
    owners: dict[int, set[str]] = {}
    for order, member in pairs:
        if not columns or order - columns[-1] > settings.merge_bins * res:
            columns.append(order)
        j = len(columns) - 1
        column_of[(member, round(order, 9))] = j
        owners.setdefault(j, set()).add(member)
    fit = fit_lines(dft, revolutions, n_samples, band, np.array(columns),
                    noise_window_orders=settings.noise_window_orders,
                    min_noise_dof=settings.min_noise_dof)
    return _Band(fit, column_of, owners)


def _member_family(member: str, lines: list[Candidate], orders: MemberOrders,
                   bands: dict[int, _Band], fit: SpectrumFit, span: float, n_tested: int,
                   n_members: int, settings: DiagnosisSettings,
                   known: Sequence[KnownLine] = (),
                   spreading: Mapping[int, np.ndarray] | None = None) -> FamilyEvidence:
    """One member's readings, detection and the chance that noise explains them; ``spreading``
    is the power stronger lines explain of each fitted column (harmonic -> per column)."""
    judgeable = member not in orders.held and member not in orders.unresolved and bool(lines)
    floor = settings.dynamic_range * fit.mesh_amplitude
    reach = settings.plausible_shift_per_planet * orders.n_planets
    by_column: dict[tuple[int, int] | None, LineReading] = {}
    for c in lines:
        if abs(c.order - c.harmonic * orders.mesh) > span:
            continue
        plausible = (abs(c.shift) <= reach or not orders.rotating_carrier) and \
            fit.mesh_present.get(c.harmonic, True)
        explained = _explained_by(c.order, known, settings.merge_bins / fit.revolutions)
        j = bands[c.harmonic].column_of[(c.member, round(c.order, 9))]
        explainable = 0.0 if spreading is None else float(spreading[c.harmonic][j])
        r = _reading(c, bands[c.harmonic], floor, plausible and explained is None, explained,
                     explainable)
        # Two candidates in one fitted column are one line of this record: read it once.
        old = by_column.get(r.column)
        if old is None or (c.n, abs(c.shift)) < (old.candidate.n, abs(old.candidate.shift)):
            by_column[r.column] = r
    readings = sorted(by_column.values(), key=lambda r: r.candidate.order)
    usable = [r for r in readings if r.plausible]
    strongest = max((r.detection_db for r in usable), default=-math.inf)
    significant = tuple(r for r in usable if r.detection_db >= settings.significant_line_db)
    energy = sum(r.amplitude**2 for r in significant)
    # The chance that noise explains the family: its strongest line among every candidate
    # tested, or its summed power (per family, so times the number of members tested).
    p_line = noise_probability(strongest, max(n_tested, 1))
    first = [r for r in usable if r.candidate.n == 1]
    summed = summed_power(first, settings)
    p_energy = min(1.0, n_members * summed.p_noise)
    log10_p = min(log10_noise_probability(strongest, max(n_tested, 1)),
                  math.log10(n_members) + summed_log10_p_noise(first, settings), 0.0)
    rule = detection_rule(usable, settings) if judgeable else None
    detecting = detecting_lines(usable, rule, settings)
    explained_power = sum(r.spreading for r in detecting)
    margin = None if explained_power <= 0.0 else 10.0 * math.log10(
        max(sum(r.amplitude**2 for r in detecting), 1e-300) / explained_power)
    mesh_amp = fit.mesh_amplitude
    return FamilyEvidence(
        member=member, member_order=orders.members[member], readings=tuple(readings),
        detected=rule is not None, p_noise=min(p_line, p_energy),
        energy_ratio=energy / mesh_amp**2 if mesh_amp > 0 else 0.0, judgeable=judgeable,
        significant=significant,
        detected_on_its_own=judgeable and detection([r for r in usable if not r.shared],
                                                    settings),
        rule=rule, detecting=detecting,
        summed=summed if rule == "summed power" else None, log10_p_noise=log10_p,
        unexplained_margin_db=margin)


def _reading(c: Candidate, band: _Band, floor: float, plausible: bool = True,
             explained_by: str | None = None, spreading: float = 0.0) -> LineReading:
    """A candidate's fitted amplitude and its SNR against the largest of its local noise, the
    resolution floor (which inflates with the line's collinearity, as noise would) and the
    ``spreading`` of stronger lines (squared peak amplitude, :func:`spreading_power`)."""
    j = band.column_of[(c.member, round(c.order, 9))]
    fit = band.fit
    amp = 2.0 * abs(fit.coefficients[j])
    inflation = 1.0 if fit.inflation is None else float(fit.inflation[j])
    estimated = 2.0 * fit.std[j]
    model = max(floor * math.sqrt(inflation), math.sqrt(max(spreading, 0.0)))
    sigma = max(estimated, model)
    # The noise is an estimate (F-distributed ratio) unless a model floor (the resolution floor
    # or what stronger lines explain) rules.
    dof = math.inf
    if fit.noise_dof is not None and estimated >= model:
        dof = float(fit.noise_dof[j])
    if sigma == 0.0:
        snr = math.inf          # a noise-free record: any line at all is infinitely clear
    elif math.isfinite(sigma):
        snr = 20.0 * math.log10(max(amp, 1e-300) / sigma)
    else:
        snr = -math.inf         # a band with too few bins to fit
    return LineReading(c, amp, snr, shared=len(band.owners[j] - {KNOWN}) > 1,
                       coefficient=complex(fit.coefficients[j]), noise_dof=dof,
                       column=(c.harmonic, j), plausible=plausible, explained_by=explained_by,
                       spreading=spreading)


def detection(readings: list[LineReading] | tuple[LineReading, ...],
              settings: DiagnosisSettings = DEFAULT_SETTINGS) -> bool:
    """Step 3: a strong first-order line, or several weaker ones, or their summed power.

    Only the first-order sidebands (``n = 1``) detect a family: a run-out is an eccentricity, a
    once-per-revolution modulation whose first harmonic dominates, so a family seen only through
    its ``n = 2`` lines is another member's first-order lines (or noise) on the same orders (e.g.
    ``2 H_s/c = 3.574`` and ``H_p/c = 4.542`` of 61/24/109 are 0.03 orders apart). Higher orders
    still add to the evidence, the energy and the envelope. Every rule reads
    :attr:`LineReading.detection_db`.
    """
    return detection_rule(readings, settings) is not None


def detection_rule(readings: list[LineReading] | tuple[LineReading, ...],
                   settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str | None:
    """Which rule of :func:`detection` detects the family (``"strong line"``, ``"weak lines"``,
    ``"faint lines"``, ``"summed power"``, tried in that order), or None."""
    first = [r for r in readings if r.candidate.n == 1]
    db = [r.detection_db for r in first]
    if max(db, default=-math.inf) >= settings.strong_line_db:
        return "strong line"
    if sum(v >= settings.weak_detection_db for v in db) >= settings.min_weak_lines:
        return "weak lines"
    if sum(v >= settings.faint_detection_db for v in db) >= settings.min_faint_lines:
        return "faint lines"
    if energy_p_value(first, settings) <= settings.energy_false_alarm:
        return "summed power"
    return None


def detecting_lines(readings: list[LineReading] | tuple[LineReading, ...], rule: str | None,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS) -> tuple[LineReading, ...]:
    """The first-order lines the detecting ``rule`` rested on (strongest first)."""
    first = sorted((r for r in readings if r.candidate.n == 1),
                   key=lambda r: r.detection_db, reverse=True)
    level = {"strong line": settings.strong_line_db, "weak lines": settings.weak_detection_db,
             "faint lines": settings.faint_detection_db}.get(rule or "")
    if level is not None:
        return tuple(r for r in first if r.detection_db >= level)
    if rule == "summed power":
        return summed_power(first, settings).lines
    return ()


def energy_p_value(first_order: list[LineReading],
                   settings: DiagnosisSettings = DEFAULT_SETTINGS) -> float:
    """Chance that noise alone gives the family's strongest lines their summed power.

    The sum of ``y = 10^(detection_db/10)`` (the ``Exp(1)``-equivalent power of each line, equal
    to ``z^2`` against a known noise) over the ``K`` strongest first-order lines, for each ``K``
    of ``energy_top_k``, against its null distribution among the ``M`` lines tested
    (:func:`diagnostics.attribution.line_statistics.top_sum_survival`); the smallest tail, times
    the number of ``K`` tried (Bonferroni). A planet-pass spread family puts its energy in
    several lines, none of which need stand out alone.
    """
    return summed_power(first_order, settings).p_noise


def summed_power(first_order: list[LineReading] | tuple[LineReading, ...],
                 settings: DiagnosisSettings = DEFAULT_SETTINGS) -> SummedPower:
    """The energy detector of :func:`energy_p_value`, with the lines and sum of its best K
    (:func:`~diagnostics.attribution.line_statistics.best_top_sum`)."""
    finite = sorted((r for r in first_order if math.isfinite(r.detection_db)),
                    key=lambda r: r.detection_db, reverse=True)
    best = best_top_sum(np.array([10.0 ** (r.detection_db / 10.0) for r in finite]),
                        settings.energy_top_k)
    if best.k == 0:
        return SummedPower((), -math.inf, 1.0)
    return SummedPower(tuple(finite[:best.k]),
                       10.0 * math.log10(best.total) if best.total > 0 else -math.inf,
                       best.p_noise)


def summed_log10_p_noise(first_order: list[LineReading] | tuple[LineReading, ...],
                         settings: DiagnosisSettings = DEFAULT_SETTINGS) -> float:
    """``log10`` of :func:`summed_power`'s ``p_noise`` (Bonferroni over the K tried), computed in
    log space (:func:`~diagnostics.attribution.line_statistics.top_sum_log_survival`) so that a
    clear family keeps a finite, unsaturated figure; at most 0."""
    y = np.array([10.0 ** (r.detection_db / 10.0) for r in first_order
                  if math.isfinite(r.detection_db)])
    return best_top_sum(y, settings.energy_top_k).log10_p_noise


def fraction_separation(ha: float, hb: float) -> float:
    """Distance between the fractional parts of two orders on the circle of one order, mirrored
    (``H_a/c`` meets ``-H_b/c`` modulo 1 when the fractions add to 1), orders."""
    fa, fb = ha % 1.0, hb % 1.0
    return min(abs(fa - fb), abs(fa + fb - 1.0), 1 - abs(fa - fb))


def coinciding(member_orders: Mapping[str, float], a: str, b: str,
               tolerance: float = 1e-9) -> bool:
    """Whether two members' families share their fractional orders (``Z_s = Z_p``, mirrored), or
    come closer than ``tolerance`` orders (a record's resolution: :meth:`MemberOrders.in_record`)."""
    return fraction_separation(member_orders[a], member_orders[b]) < tolerance


def evidence_of(family: FamilyEvidence, limit: int = DEFAULT_SETTINGS.evidence_lines,
                ) -> tuple[Evidence, ...]:
    """The evidence that made a family's detection, as report entries.

    The energy detector's summed power first when that rule detected it (an entry of kind
    ``"summed-power"``: its order is the strongest line summed, its SNR the summed power over the
    noise, with its own noise probability), then the strongest significant lines and the lines
    the detecting rule rested on (the four 8 dB lines of the faint rule need not be significant).
    """
    out: list[Evidence] = []
    if family.summed is not None and family.summed.lines:
        s = family.summed
        out.append(Evidence(
            order=round(s.lines[0].candidate.order, 6),
            family=f"summed power of the {len(s.lines)} strongest first-order "
                   f"H_{family.member[0]}/c lines",
            amplitude=math.sqrt(sum(r.amplitude**2 for r in s.lines)),
            snr_db=round(s.power_db, 2), kind="summed-power", lines=len(s.lines),
            p_noise=float(f"{s.p_noise:.3g}")))
    seen: set[float] = set()
    lines = []
    for r in sorted([*family.significant, *family.detecting], key=lambda r: r.snr_db,
                    reverse=True):
        if r.candidate.order not in seen:
            seen.add(r.candidate.order)
            lines.append(r)
    out.extend(Evidence(order=round(r.candidate.order, 6), family=r.candidate.label,
                        amplitude=r.amplitude, snr_db=round(r.snr_db, 2))
               for r in lines[:limit])
    return tuple(out)


def summarize(families: Mapping[str, FamilyEvidence]) -> tuple[FamilySummary, ...]:
    """Per-member summary for the report."""
    return tuple(FamilySummary(
        member=f.member, order=f.member_order, lines_tested=len(f.readings),
        lines_significant=len(f.significant), energy_ratio=f.energy_ratio,
        strongest_snr_db=None if f.strongest_snr_db is None else round(f.strongest_snr_db, 2),
        judgeable=f.judgeable, detection_rule=f.rule) for f in families.values())
