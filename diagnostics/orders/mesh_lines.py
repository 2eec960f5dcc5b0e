"""The mesh lines a declared planetary set must show, and whether a record shows them.

Before any sideband is read as a fault, the record must show the machine it is said to be: a
fixed sensor on the ring of a turning carrier sees each mesh harmonic ``l H_m`` spread by the
planet-pass windows (Eq. (16) of [1]) over the carrier orders ``l H_m + k``. Planet ``i``'s
window ``W(theta_c - psi_i)`` has the Fourier coefficients ``c_k e^{-i k psi_i}``
(:mod:`diagnostics.planet_pass`), and its mesh with gear ``j`` the phase ``sigma_j Z_j psi_i``
(``docs/conventions.md``), so the summed mesh line at ``l H_m + k`` has the amplitude

    ``A_j(l, k) = |c_k| |sum_i exp(i psi_i (l sigma_j Z_j - k))|``

(per unit mesh amplitude). With ``N`` equally spaced planets the sum vanishes unless
``l sigma_j Z_j - k`` is a multiple of ``N``: the McFadden-Smith rule [2], lines only at carrier
orders that are multiples of ``N``. For a sequentially phased set (``Z_r`` not a multiple of
``N``) the strongest lines therefore sit next to ``l H_m``, not at it (79/31/141, N = 4: 140,
144, 136). With the carrier held there is no planet pass: the lines are the ``l H_m`` of the
input shaft's orders.

:func:`check_mesh_lines` reads the expected lines on the DFT of a whole number of revolutions
(a line of a whole order sits on a bin) against the local floor, and :func:`refine_speed` finds,
within a few per cent of a declared speed, the one that puts those lines on their orders.

References
----------
.. [1] M. Inalpolat, A. Kahraman, "A dynamic model to predict modulation sidebands of a planetary
   gear set having manufacturing errors", J. Sound Vib. 329 (2010) 371-393, Eq. (16).
.. [2] P.D. McFadden, J.D. Smith, "An explanation for the asymmetry of the modulation sidebands
   about the tooth meshing frequency in epicyclic gear vibration", Proc. IMechE C 199 (1985).
.. [3] The MathWorks, "rpmtrack: Track and extract RPM profile from vibration signal", Signal
   Processing Toolbox documentation (a speed from a ridge of an order in a time-frequency map).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from diagnostics.kinematics import GearSet
from diagnostics.known_lines import KnownLine
from diagnostics.orders.order_tracking import AngleSignal
from diagnostics.orders.tachometer import ShaftAngle
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class ExpectedLine:
    """A mesh line the declared set must show.

    Attributes
    ----------
    order : float
        Order of the reference shaft (``l H_m + k``).
    harmonic : int
        ``l``.
    share : float
        Its amplitude over the strongest line of its harmonic (the larger of the sun's and the
        ring's mesh, whose relative strength the record alone decides), in (0, 1].
    """

    order: float
    harmonic: int
    share: float


@dataclass(frozen=True)
class LineReading:
    """An expected line read on the record: its power over the local floor (dB) and whether
    the spectrum peaks on its order (a line of another frequency leaking into its bin does not)."""

    line: ExpectedLine
    snr_db: float
    on_order: bool


@dataclass(frozen=True)
class MeshLineCheck:
    """What the record shows of the declared set's mesh lines.

    Attributes
    ----------
    readings : tuple of LineReading
        Every expected line read, strongest first.
    expected_first : tuple of float
        The orders expected of the first mesh harmonic.
    needed : int
        Lines that must stand ``mesh_line_db`` above the floor, on their order.
    threshold_db : float
    strongest : tuple of (float, float)
        The record's strongest peaks near the first mesh harmonic: (order, dB over the floor).
    """

    readings: tuple[LineReading, ...]
    expected_first: tuple[float, ...]
    needed: int
    threshold_db: float
    strongest: tuple[tuple[float, float], ...]

    @property
    def present(self) -> tuple[LineReading, ...]:
        """The expected lines that stand above the threshold on their order."""
        return tuple(r for r in self.readings if r.on_order and r.snr_db >= self.threshold_db)

    #: One line of the largest share this far above the floor, on its order, is enough.
    single_line_db: float = math.inf

    @property
    def passed(self) -> bool:
        """Whether the record shows the declared set's mesh: ``needed`` lines present, or one
        of the strongest expected ones ``single_line_db`` above the floor on its order."""
        if len(self.present) >= self.needed:
            return True
        return any(r.on_order and r.line.share == 1.0 and r.snr_db >= self.single_line_db
                   for r in self.readings)


def expected_mesh_lines(gearset: GearSet, harmonic: int,
                        settings: DiagnosisSettings = DEFAULT_SETTINGS) -> list[ExpectedLine]:
    """The lines of mesh harmonic ``l`` a fixed sensor must see, strongest first.

    Parameters
    ----------
    gearset : GearSet
    harmonic : int
        ``l`` (1, 2, ...).
    settings : DiagnosisSettings
        ``mesh_line_min_share`` keeps the lines of at least that share of the strongest;
        shifts up to :meth:`~diagnostics.settings.DiagnosisSettings.max_shift`.

    Returns
    -------
    list of ExpectedLine
        Orders of the reference shaft. With the carrier held: ``l H_m`` alone.
    """
    orders = gearset.reference_orders()
    centre = harmonic * orders.mesh
    if gearset.reference_shaft != "carrier":
        return [ExpectedLine(centre, harmonic, 1.0)]
    n = gearset.n_planets
    psi = np.asarray(gearset.planet_angles_rad, dtype=float)
    shifts = np.arange(-settings.max_shift(n), settings.max_shift(n) + 1)
    c = np.array([window_coefficient(int(k), n) for k in shifts])
    signs = gearset.relative_rotation_signs()
    share = np.zeros(shifts.size)
    for member, teeth in (("sun", gearset.sun_teeth), ("ring", gearset.ring_teeth)):
        phase = psi[None, :] * (harmonic * signs[member] * teeth - shifts[:, None])
        amp = c * np.abs(np.exp(1j * phase).sum(axis=1))
        if amp.max() > 0:
            share = np.maximum(share, amp / amp.max())
    keep = np.flatnonzero(share >= settings.mesh_line_min_share - 1e-12)
    lines = [ExpectedLine(float(centre + shifts[i]), harmonic, float(share[i])) for i in keep]
    return sorted(lines, key=lambda e: -e.share)


def window_coefficient(k: int, n_planets: int) -> float:
    """``|c_k|`` of one planet-pass window of width ``2 pi / N`` (per carrier revolution):
    ``1/(2N)`` at 0, ``1/(4N)`` at ``+/-N``, else ``N^2 |sin(pi k/N)| / (2 pi |k| |k^2 - N^2|)``
    (:mod:`diagnostics.planet_pass`)."""
    n = n_planets
    if k == 0:
        return 1.0 / (2 * n)
    if abs(k) == n:
        return 1.0 / (4 * n)
    return n * n * abs(math.sin(math.pi * k / n)) / (2 * math.pi * abs(k) * abs(k * k - n * n))


def _other_shaft_orders(gearset: GearSet) -> list[tuple[float, int]]:
    """Speeds of the turning central shafts other than the reference one, in reference orders,
    with the harmonics below which their lines are their own (run-out, unbalance), never
    evidence of a mesh: below the gear's tooth count (at it, a shaft's harmonic is the mesh of
    a held carrier). The planets turn on the carrier, not on a shaft of the housing."""
    ratios = gearset.speed_ratios()
    ref = abs(ratios[gearset.reference_shaft])
    teeth = {"sun": gearset.sun_teeth, "ring": gearset.ring_teeth,
             "carrier": gearset.sun_teeth + gearset.ring_teeth}
    return [(abs(ratios[m]) / ref, teeth[m]) for m in ("sun", "ring", "carrier")
            if m != gearset.reference_shaft and ratios[m] != 0.0]


def check_mesh_lines(signal: AngleSignal, gearset: GearSet,
                     settings: DiagnosisSettings = DEFAULT_SETTINGS,
                     known: Sequence[KnownLine] = ()) -> MeshLineCheck:
    """Read the declared set's mesh lines on an order-tracked record.

    Each expected line (:func:`expected_mesh_lines`, harmonics ``l = 1 ..
    max_mesh_harmonics`` below the angle grid's usable order) is read on the DFT of the whole
    revolutions, where a whole order sits on a bin, against the floor of its harmonic's band
    (the median power of the off-grid bins within ``mesh_floor_orders`` of the band, over
    ``ln 2``: the mean of an exponential). A line counts when it stands ``mesh_line_db`` above
    that floor and the spectrum peaks on its order (its power at the bin exceeds that a quarter
    of a bin to either side: a line of another frequency leaks into a bin but peaks beside
    it). Orders on which a harmonic of another turning shaft falls (within half a bin) are not
    read: a shaft line is not a mesh line; nor are those a declared known line of the rest of
    the machine explains (``known``, :mod:`diagnostics.known_lines`: another stage's mesh on
    this set's order is not this set's mesh).

    Returns
    -------
    MeshLineCheck
        ``needed`` is ``mesh_min_lines``, or the first harmonic's readable expected lines when
        fewer (20/40/100 with 3 planets: 99, as 102 is a sun-shaft harmonic). With the
        carrier held nothing is needed (``needed = 0``): the planets' meshes then reach a fixed
        sensor with weights of their fixed paths, which can cancel every harmonic below ``N``
        (equal paths and ``Z_r`` not a multiple of ``N``), so a missing line is no contradiction.
    """
    if gearset.reference_shaft != "carrier":
        return MeshLineCheck((), (), 0, settings.mesh_line_db, ())
    x = np.asarray(signal.signal, dtype=float)
    p = signal.samples_per_rev
    r = int(round(signal.revolutions))
    x = x[: r * p] - float(np.mean(x[: r * p]))
    spec = np.fft.rfft(x)
    power = np.abs(spec) ** 2
    shafts = _other_shaft_orders(gearset)
    top_order = signal.max_order - settings.harmonic_headroom_orders
    readings: list[LineReading] = []
    strongest: tuple[tuple[float, float], ...] = ()
    expected_first: tuple[float, ...] = ()
    for ell in range(1, settings.max_mesh_harmonics + 1):
        lines = expected_mesh_lines(gearset, ell, settings)
        lo = min(e.order for e in lines) - settings.mesh_floor_orders
        hi = max(e.order for e in lines) + settings.mesh_floor_orders
        if hi > top_order or lo <= 0:
            break
        b_lo, b_hi = int(math.floor(lo * r)), int(math.ceil(hi * r))
        band = np.arange(b_lo, b_hi + 1)
        off_grid = band[band % r != 0] if r > 1 else band
        floor = float(np.median(power[off_grid])) / math.log(2.0)
        if ell == 1:
            expected_first = tuple(sorted(e.order for e in lines))
            strongest = _strongest_peaks(power, band, r, floor, settings.mesh_report_peaks)
        for e in lines:
            if any(_near_harmonic(e.order, q, below, r) for q, below in shafts) or \
                    any(k.explains(e.order, 0.5 / r) for k in known):
                continue
            b = int(round(e.order * r))
            snr = 10.0 * math.log10(max(power[b], 1e-300) / floor) if floor > 0 else math.inf
            side = max(_dft_power(x, (b + d) / (r * p)) for d in (-0.25, 0.25))
            readings.append(LineReading(e, snr, bool(power[b] >= side)))
    readable_first = sum(1 for rd in readings if rd.line.harmonic == 1)
    needed = min(settings.mesh_min_lines, max(readable_first, 1))
    readings.sort(key=lambda rd: -rd.snr_db)
    return MeshLineCheck(tuple(readings), expected_first, needed, settings.mesh_line_db,
                         strongest, settings.mesh_single_line_db)


def _near_harmonic(order: float, shaft_order: float, below: int, revolutions: int) -> bool:
    """Whether a harmonic ``j < below`` of a shaft turning ``shaft_order`` times per reference
    revolution falls within half a bin of ``order``."""
    j = round(order / shaft_order)
    return 1 <= j < below and abs(j * shaft_order - order) * revolutions < 0.5


def _dft_power(x: np.ndarray, cycles_per_sample: float) -> float:
    """``|sum_n x_n exp(-2 pi i f n)|^2`` at any frequency (cycles per sample)."""
    n = np.arange(x.size)
    return float(np.abs(np.dot(x, np.exp(-2j * math.pi * cycles_per_sample * n))) ** 2)


def _strongest_peaks(power: np.ndarray, band: np.ndarray, r: int, floor: float,
                     count: int) -> tuple[tuple[float, float], ...]:
    """The ``count`` strongest local maxima of ``power`` in ``band``: (order, dB over floor)."""
    seg = power[band]
    peaks = [i for i in range(1, seg.size - 1) if seg[i] >= seg[i - 1] and seg[i] >= seg[i + 1]]
    peaks.sort(key=lambda i: -seg[i])
    kept: list[int] = []
    for i in peaks:                    # one line's split top is one peak
        if all(abs(i - j) > r / 4 for j in kept):
            kept.append(i)
    return tuple((float(band[i] / r), 10.0 * math.log10(seg[i] / floor))
                 for i in kept[:count] if floor > 0)


def describe_missing(check: MeshLineCheck, gearset: GearSet, speed_hz: float) -> str:
    """Why a record is refused: the expected lines not found, and what it shows instead.

    Parameters
    ----------
    check : MeshLineCheck
    gearset : GearSet
    speed_hz : float
        The reference shaft's mean speed the record was tracked with (rev/s).
    """
    o = gearset.reference_orders()
    ref = gearset.reference_shaft
    first = check.expected_first
    best = check.readings[0] if check.readings else None
    said = (f"no mesh line of the declared {gearset.sun_teeth}/{gearset.planet_teeth}/"
            f"{gearset.ring_teeth} set with {gearset.n_planets} planets stands above the noise: "
            f"at {speed_hz:.4g} rev/s of the {ref} (mesh order {o.mesh:g}, "
            f"{o.mesh * speed_hz:.1f} Hz) it must show lines at orders "
            f"{', '.join(f'{v:g}' for v in first)}")
    if best is not None:
        said += (f"; the strongest expected line read, order {best.line.order:g} (mesh "
                 f"harmonic {best.line.harmonic}), is "
                 f"{best.snr_db:.1f} dB over the local floor"
                 f"{'' if best.on_order else ' and peaks beside its order'}")
    said += (f" (the mesh needs {check.needed} line(s) {check.threshold_db:g} dB over it, or "
             f"its strongest {check.single_line_db:g} dB, on their orders)")
    if check.strongest:
        peaks = ", ".join(f"{order * speed_hz:.1f} Hz ({db:.0f} dB)"
                          for order, db in check.strongest)
        f0 = check.strongest[0][0] * speed_hz
        said += (f". The record's strongest lines near the mesh frequency are at {peaks}; the "
                 f"mesh order {o.mesh:g} at {f0:.1f} Hz would mean {f0 / o.mesh:.4g} rev/s of "
                 f"the {ref}")
    return (said + ": check the gear set, the declared speed and where the sensor is; no fault "
            "is attributed")


# --------------------------------------------------------------------------------------------
# the speed from the mesh lines (no tachometer)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpeedFromMesh:
    """The reference shaft's speed read from the record's mesh lines.

    Attributes
    ----------
    speed_hz : float or None
        The speed (rev/s) that puts the expected lines on their orders, None when no speed in
        the range searched puts ``mesh_min_lines`` of them ``mesh_line_db`` above the floor.
    declared_hz : float
        The speed the search started from (rev/s).
    line_snr_db : tuple of float
        The expected lines' power over the floor at ``speed_hz`` (dB), strongest first.
    """

    speed_hz: float | None
    declared_hz: float
    line_snr_db: tuple[float, ...]

    @property
    def correction(self) -> float:
        """``speed_hz / declared_hz - 1`` (0 when nothing was found)."""
        return 0.0 if self.speed_hz is None else self.speed_hz / self.declared_hz - 1.0


def speed_from_mesh_lines(x: np.ndarray, fs: float, gearset: GearSet, declared_hz: float,
                          search_fraction: float,
                          settings: DiagnosisSettings = DEFAULT_SETTINGS) -> SpeedFromMesh:
    """The constant speed, within ``search_fraction`` of the declared one, that puts the first
    mesh harmonic's expected lines (:func:`expected_mesh_lines`) on the record's lines.

    The Hann power spectrum of the time record (zero-padded four times) is read at
    ``o v`` for every expected order ``o`` and trial speed ``v``, in steps that move the highest
    line a quarter of a bin. The speed kept matches the expected pattern best (the lines' dB
    over the band's floor, the median over ``ln 2``, weighted by their shares), and is kept
    only when ``mesh_min_lines`` lines stand ``mesh_line_db`` over that floor there: a single
    strong line of another machine can be put on any order by some speed, two lines of the
    planet-pass pattern cannot.

    Parameters
    ----------
    x : ndarray
        Acceleration samples (any unit), uniformly sampled at ``fs`` (Hz).
    gearset : GearSet
    declared_hz : float
        Declared reference-shaft speed (rev/s).
    search_fraction : float
        Relative half width of the range searched (0.03: +/- 3 %).

    Returns
    -------
    SpeedFromMesh
    """
    lines = expected_mesh_lines(gearset, 1, settings)
    orders = np.array([e.order for e in lines])
    if orders.size < 2 and gearset.reference_shaft == "carrier":
        return SpeedFromMesh(None, declared_hz, ())
    x = np.asarray(x, dtype=float)
    n = x.size
    nfft = 1 << int(math.ceil(math.log2(4 * n)))
    power = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), nfft)) ** 2
    scan = _pattern_scan(power, fs / nfft, orders, np.array([e.share for e in lines]),
                         declared_hz, search_fraction, fs / n, settings.mesh_floor_orders)
    if scan is None:
        return SpeedFromMesh(None, declared_hz, ())
    ranked = np.sort(scan[1])[::-1]
    needed = min(settings.mesh_min_lines, orders.size)
    top = tuple(float(v) for v in ranked)
    if ranked[needed - 1] < settings.mesh_line_db:
        return SpeedFromMesh(None, declared_hz, top)
    return SpeedFromMesh(scan[0] * declared_hz, declared_hz, top)


def _pattern_scan(power: np.ndarray, df: float, orders: np.ndarray, shares: np.ndarray,
                  speed_hz: float, search_fraction: float, bin_hz: float, floor_orders: float
                  ) -> tuple[float, np.ndarray] | None:
    """The speed scale in ``1 +/- search_fraction`` whose lines ``orders * speed * scale`` best
    match the expected pattern in ``power``, with every line's dB over the floor there; None
    when the band leaves the spectrum.

    The match is the sum of the lines' dB over the band's floor (from 0 dB), weighted by their
    expected shares: an equally spaced set's pattern repeats every ``N`` orders, and the
    speeds ``N / H_m`` apart (2.9 % for 80/30/140) that put it on its own neighbours are told
    apart by which line is strongest."""
    lo_hz = (orders.min() - floor_orders) * speed_hz * (1 - search_fraction)
    hi_hz = (orders.max() + floor_orders) * speed_hz * (1 + search_fraction)
    if hi_hz >= df * (power.size - 1) or lo_hz <= 0:
        return None
    floor = float(np.median(power[int(lo_hz / df): int(hi_hz / df) + 1])) / math.log(2.0)
    if not floor > 0:
        return None
    step = 0.25 * bin_hz / (orders.max() * speed_hz)
    scales = np.arange(1 - search_fraction, 1 + search_fraction + step / 2, step)
    idx = np.rint(np.outer(scales * speed_hz, orders) / df).astype(int)
    half = max(1, int(round(0.25 * bin_hz / df)))
    at = np.max(np.stack([power[np.clip(idx + d, 0, power.size - 1)]
                          for d in range(-half, half + 1)]), axis=0)
    snr = 10.0 * np.log10(np.maximum(at, 1e-300) / floor)
    score = np.maximum(snr, 0.0) @ shares
    best = int(np.argmax(score))
    return float(scales[best]), snr[best]


def ridge_degree(centres: np.ndarray, top_orders: np.ndarray,
                 settings: DiagnosisSettings = DEFAULT_SETTINGS) -> int:
    """Degree of the polynomial speed profile through the ridge's frames: the lowest from 2 (a
    steady run-up) whose fit leaves the frames' highest expected line within
    ``ridge_residual_orders`` RMS of it, up to ``ridge_max_degree`` and with at least
    ``ridge_frames_per_degree`` frames per coefficient. A drift of a cycle or two of a slow
    oscillation needs more than a quadratic; a steady record keeps the quadratic, whose angle
    puts no wiggle (sidebands a few hundredths of an order off the grid lines) into the record.

    Parameters
    ----------
    centres : ndarray
        The frames' centre times (s).
    top_orders : ndarray
        The highest expected line's order scaled by each frame's speed (orders).
    """
    top = min(settings.ridge_max_degree, centres.size // settings.ridge_frames_per_degree - 1)
    degree = 2
    while degree < top:
        fit = np.polyval(np.polyfit(centres, top_orders, degree), centres)
        if math.sqrt(float(np.mean((top_orders - fit) ** 2))) <= settings.ridge_residual_orders:
            break
        degree += 1
    return degree


def angle_from_mesh_ridge(x: np.ndarray, fs: float, t0: float, gearset: GearSet,
                          speed_hz: float, search_fraction: float = 0.03,
                          settings: DiagnosisSettings = DEFAULT_SETTINGS) -> ShaftAngle | None:
    """The reference shaft's angle from the ridge of its mesh lines, as ``rpmtrack`` [3].

    1. *Ridge.* Short-time spectra (Hann frames of four revolutions at the declared speed, half
       overlapping) each get the speed within ``search_fraction`` of ``speed_hz`` that puts the
       first mesh harmonic's expected pattern on its peaks (as :func:`speed_from_mesh_lines`:
       the planet-pass pattern, not one line, fixes the speed). Frames whose second line
       stands less than ``mesh_line_db - 10`` dB over their floor are dropped, and those more
       than a third of an order (at the highest expected line) from a straight-line fit of
       the others (twice); a quadratic of the rest versus time (weighted by the lines' power)
       is the first speed profile.
    2. *Phase.* The record is demodulated along the strongest line's profile, low-passed to a
       sixth of an order (fault sidebands and the other planet-pass lines, a quarter of an order
       or more away, are removed), and the unwrapped phase left, away from the filter's edges,
       is fitted with a cubic in time: the line's phase is ``2 pi o theta(t)``, so the angle.

    Returns
    -------
    ShaftAngle or None
        ``source = "declared"`` (no tachometer; the angle is 0 at the first sample), ``method``
        naming the line; None when fewer than eight frames fit in the record, fewer than 60 %
        of them show the lines, or the phase fit fails.
    """
    lines = expected_mesh_lines(gearset, 1, settings)
    orders = np.array([e.order for e in lines])
    shares = np.array([e.share for e in lines])
    x = np.asarray(x, dtype=float) - float(np.mean(x))
    n = x.size
    t = np.arange(n) / fs
    frame = int(round(4.0 / speed_hz * fs))
    hop = max(1, frame // 2)
    starts = np.arange(0, n - frame + 1, hop)
    if starts.size < 8:
        return None
    win = np.hanning(frame)
    nfft = 1 << int(math.ceil(math.log2(4 * frame)))
    df = fs / nfft
    scale = np.full(starts.size, np.nan)
    strength = np.zeros((starts.size, orders.size))
    for j, s0 in enumerate(starts):
        power = np.abs(np.fft.rfft(x[s0:s0 + frame] * win, nfft)) ** 2
        scan = _pattern_scan(power, df, orders, shares, speed_hz, search_fraction, fs / frame,
                             settings.mesh_floor_orders)
        if scan is None:
            return None
        second = np.sort(scan[1])[-2] if orders.size > 1 else scan[1][0]
        if second >= settings.mesh_line_db - 10.0:
            scale[j] = scan[0]
            strength[j] = 10.0 ** (scan[1] / 10.0)
    good = np.isfinite(scale)
    if good.sum() < 0.6 * starts.size:
        return None
    centres = (starts + frame / 2) / fs
    degree = 2
    for _ in range(2):                  # a frame on a neighbour of the pattern is an outlier
        degree = ridge_degree(centres[good], scale[good] * orders.max(), settings)
        trend = np.polyval(np.polyfit(centres[good], scale[good], degree), centres)
        good &= np.abs(np.where(good, scale, np.inf) - trend) * orders.max() <= 1.0 / 3.0
        if good.sum() < 0.6 * starts.size:
            return None
    line = int(np.argmax(strength[good].sum(axis=0)))
    order = float(orders[line])
    w = np.sqrt(strength[good, line] / strength[good, line].max())
    coef = np.polyfit(centres[good], order * speed_hz * scale[good], degree, w=w)
    phase0 = 2 * np.pi * np.polyint(coef)                           # rad, polynomial in t
    z = x * np.exp(-1j * np.polyval(phase0, t))
    band = speed_hz / 6.0
    zf = np.fft.fft(z)
    zf[np.abs(np.fft.fftfreq(n, 1.0 / fs)) > band] = 0.0
    zb = np.fft.ifft(zf)
    edge = int(round(0.5 / band * fs))
    if n <= 3 * edge:
        return None
    keep = slice(edge, n - edge)
    psi = np.unwrap(np.angle(zb[keep]))
    amp = np.abs(zb[keep])
    fit = np.polyfit(t[keep] / t[-1], psi, degree + 1, w=amp / amp.max())
    fit = fit / (t[-1] ** np.arange(degree + 1, -1, -1))           # back to powers of t
    total_rev = np.polyadd(phase0, fit) / (2 * np.pi * order)      # angle, rev, in t
    speed_poly = np.polyder(total_rev)
    origin = float(np.polyval(total_rev, 0.0))
    v = np.polyval(speed_poly, t)
    if not np.all(v > 0):
        return None

    def angle(tq: np.ndarray) -> np.ndarray:
        return np.polyval(total_rev, np.atleast_1d(tq) - t0) - origin

    def speed(tq: np.ndarray) -> np.ndarray:
        return np.polyval(speed_poly, np.atleast_1d(tq) - t0)

    return ShaftAngle(source="declared", t_start_s=float(t0), t_end_s=float(t0 + (n - 1) / fs),
                      pulse_times_s=None, pulses_per_revolution=1, n_rejected=0, n_filled=0,
                      state_levels=None, _angle=angle, _speed=speed,
                      _speed_range=(float(v.min()), float(v.max())),
                      method=f"tracked from the mesh line of order {order:g}")
