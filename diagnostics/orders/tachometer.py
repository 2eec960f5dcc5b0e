"""Shaft angle and speed from a tachometer channel, or from a declared constant speed.

The chain follows MATLAB's ``tachorpm`` [1]_ where it fits:

1. *State levels.* The low and high levels of the two-level pulse train are estimated from the
   signal itself (``tachorpm``'s ``StateLevels`` default comes from ``statelevels``, a histogram
   split of the signal range into halves; here the median of each half, i.e. the 50th percentile
   of the samples below and above the middle of the range, which is insensitive to ringing).
2. *Edges.* A rising edge is counted when the signal goes from below the lower hysteresis
   threshold (30 % of the way from the low to the high level by default) to above the upper one
   (70 %); its time is the centroid of the transition: the first moment of the rises
   ``x[i+1] - x[i]`` (placed at ``i + 1/2``) over the monotone run of samples around the
   mid-reference (50 %) crossing. For a symmetric edge that is its mid-reference instant, the
   instant of ``midcross``; unlike ``midcross``'s linear interpolation between the two samples
   that straddle the crossing, it carries almost no bias that depends on where the edge falls
   between samples (a logistic edge of 2.5 samples: at most 3e-5 sample against 0.019; 4 samples:
   4e-6 against 0.008). That bias matters: at a constant speed the pulses come back at the same
   sample phases, so a phase-dependent timing error repeats every few pulses and is a phase
   modulation of every order, at fractional orders where a family sits (a false sun family at
   12002.5 Hz, 1200.25 samples per carrier turn). An asymmetric edge gets a constant delay,
   which no order sees. Noise chatter smaller than the hysteresis band cannot create extra
   edges.
3. *Clean-up* (not in ``tachorpm``). Spurious pulses (electrical spikes) make intervals much
   shorter than the local median interval; they are removed one at a time, keeping the pulse whose
   removal leaves intervals closest to the median. Missing pulses leave intervals close to an
   integer multiple ``k >= 2`` of the local median; ``k - 1`` pulses are inserted at equal spacing.
4. *Angle and speed: a fit, not an interpolation.* Pulse ``j`` (0-based) is at
   ``theta_j = j / pulses_per_revolution`` revolutions; its time ``t_j`` is a measurement with
   an error. The shaft's inertia keeps its speed from changing appreciably within a few turns,
   so the angle comes from a fit of ``t(theta)`` (:func:`fit_pulse_times`): a cubic spline on
   uniform knots at least ``knot_revolutions`` (2) apart, at least two pulses per coefficient,
   that minimises ``sum_j (t_j - t(theta_j))^2 + lam sum (Delta^3 c)^2``. The third differences
   of its coefficients are its third derivative, the change of the shaft's acceleration: a
   constant acceleration (a ramp) is free, and ``lam`` sets how much change the record must
   show to be followed. ``lam`` minimises Mallows' ``C_p = RSS + 2 s^2 dof``, the expected
   squared error of the fit at the pulses for pulse-time errors of variance ``s^2`` (computed
   for every ``lam`` at once in the Demmler-Reinsch basis). ``s`` is the sampling's error (5);
   when the residuals imply a larger variance, ``RSS / (n - dof)`` (jitter of the probe or the
   tape), that one, iterated to agreement (a discrepancy principle). The angle at any time is
   the inverse of the fitted ``t(theta)`` (the PCHIP through it at 16 points per knot span),
   continued for one pulse interval before the first and after the last pulse, then linearly;
   the speed is ``1 / t'(theta)``, positive, and the angle monotone (a fit that is not falls
   back to the angle through every pulse, with a warning).
5. *What the fit assumes and leaves.* An edge sharper than a sample (a TTL probe: the
   transition has no intermediate sample, :func:`detect_edges`) is timed only to the sample
   grid, an error uniform in +/- half a sample, ``s = 1 / (sqrt(12) f_s)``; a softer edge, the
   error of the centroid on a linear ramp as wide as the record's edges
   (:func:`edge_timing_error_samples`: 0 for a whole number of samples, a few hundredths of a
   sample otherwise). That error is not random: the sample phase of pulse ``j`` is
   ``frac(j P + phi)`` for ``P`` samples per pulse, so it repeats with the beat of the sample
   clock and the shaft (every 4 turns at ``P = 4480.25``). Through every pulse it was a phase
   modulation of every order ``h`` by ``2 pi h e_j / P`` rad at the beat's orders (0.25, 0.75,
   1.75 ... for ``P = k + 1/4``: the sun's fractional orders of an 80/30/140 set). The fit
   keeps only variations slower than about ``dof / (2 * revolutions)`` cycles per turn
   (``ShaftAngle.angle_error_extent_orders``); each fitted instant is an average of about
   ``n / dof`` pulses, so a white error would be reduced ``sqrt(n / dof)`` times and a
   pattern at the beat's orders is removed. What remains is the pattern's slow part: a beat
   slower than the record (``P`` within ``1/n`` of a whole number: the pulses then look like
   a slightly different constant speed, which no record can tell apart) and the fit's
   averaging of the rest. ``ShaftAngle.angle_error_rms_rad`` is its RMS about the record's
   mean (a constant offset no order sees), propagated through the fit's linear map with the
   record's own sample phases (16 clock offsets, fitted periods spread over their
   uncertainty, about ``1/sqrt(n)`` sample over the record) plus the jitter as white errors.

Timing accuracy of one edge: a smooth edge that spans at least two samples is located to 3e-4
sample or better (a ramp with hard corners, not band-limited, to 0.05 sample); an ideal
one-sample step only to +/- 0.5 sample (RMS 0.289), which the fit then averages (5).

References
----------
.. [1] The MathWorks, "tachorpm: Extract RPM signal from tachometer pulses", Signal Processing
   Toolbox documentation (``StateLevels``, ``PulsesPerRev``, ``FitType``, ``FitPoints``).
.. [2] IEEE Std 181-2011, "IEEE Standard for Transitions, Pulses, and Related Waveforms"
   (state levels, mid-reference level instants).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numba import njit
from scipy.interpolate import BSpline, PchipInterpolator
from scipy.linalg import eigh
from scipy.ndimage import median_filter

from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.validation import as_signal, positive, whole_number

SpeedSource = Literal["tachometer", "declared"]

#: Fewest pulses from which a speed profile (two intervals) can be formed.
MIN_PULSES = 3


@dataclass(frozen=True)
class SpeedProfile:
    """Shaft speed versus time.

    Attributes
    ----------
    times_s : ndarray
        Mid-times of the pulse intervals (s).
    instantaneous_hz : ndarray
        ``1 / (pulses_per_revolution * interval)`` for each interval (rev/s).
    smooth_hz : ndarray
        The smoothed speed at ``times_s`` (rev/s), see :meth:`ShaftAngle.speed_hz`.
    """

    times_s: np.ndarray
    instantaneous_hz: np.ndarray
    smooth_hz: np.ndarray


@dataclass(frozen=True, eq=False)
class ShaftAngle:
    """Cumulative angle of the reference shaft versus time.

    Build it with :func:`shaft_angle_from_tachometer`, :func:`shaft_angle_from_pulses` or
    :func:`angle_from_declared_speed` rather than directly.

    Attributes
    ----------
    source : {"tachometer", "declared"}
        Where the speed information came from.
    t_start_s, t_end_s : float
        Time of the first and last sample of the record the angle belongs to (s).
    pulse_times_s : ndarray or None
        Cleaned pulse times (s), including filled-in pulses; ``None`` for a declared speed.
    pulses_per_revolution : int
        Pulses per revolution of the reference shaft.
    n_rejected : int
        Spurious pulses removed.
    n_filled : int
        Missing pulses filled in.
    state_levels : tuple of float or None
        Low and high state levels of the tachometer channel (V).
    warnings : tuple of str
        Irregularities that did not stop the analysis.
    method : str or None
        How the speed was obtained when ``source`` does not say it all (e.g. ``"refined from
        the mesh lines"``); None: as ``source`` says.
    pulse_timing_error_s : float or None
        Standard deviation of each pulse time that the fit assumes (s): the sampling's
        quantisation or edge error, or the jitter the pulses show, whichever is larger; None
        without pulses.
    angle_error_rms_rad : float
        RMS over the record of the error of :meth:`angle_rev` (radians of this shaft), the
        pulse-timing error propagated through the fit (module docstring, 5). A line of order
        ``h`` and amplitude ``A`` spreads about ``A^2 h^2 angle_error_rms_rad^2`` of its power
        into its neighbourhood. 0.0 for a declared speed, and for a speed refined or tracked
        from the mesh lines (not estimated there).
    angle_error_extent_orders : float
        How far from a line (orders of this shaft) that spread power reaches, about: the fit
        follows variations up to ``dof / (2 * revolutions)`` cycles per revolution, so its
        error is a phase modulation slower than that. 0.0 where ``angle_error_rms_rad`` is.
    """

    source: SpeedSource
    t_start_s: float
    t_end_s: float
    pulse_times_s: np.ndarray | None
    pulses_per_revolution: int
    n_rejected: int
    n_filled: int
    state_levels: tuple[float, float] | None
    _angle: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    _speed: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    _speed_range: tuple[float, float] = field(repr=False)
    warnings: tuple[str, ...] = ()
    method: str | None = None
    pulse_timing_error_s: float | None = None
    angle_error_rms_rad: float = 0.0
    angle_error_extent_orders: float = 0.0

    def angle_rev(self, t: np.ndarray | float) -> np.ndarray:
        """Shaft angle (revolutions) at times ``t`` (s); 0 at the first pulse (or at ``t = t0``)."""
        return self._angle(np.asarray(t, dtype=float))

    def speed_hz(self, t: np.ndarray | float) -> np.ndarray:
        """Smoothed shaft speed (rev/s) at times ``t`` (s)."""
        return self._speed(np.asarray(t, dtype=float))

    @property
    def speed_range_hz(self) -> tuple[float, float]:
        """Lowest and highest speed (rev/s) seen in the record (instantaneous, per interval)."""
        return self._speed_range

    @property
    def revolutions(self) -> float:
        """Revolutions turned between the first and the last sample of the record."""
        a = self.angle_rev(np.array([self.t_start_s, self.t_end_s]))
        return float(a[1] - a[0])

    @property
    def mean_speed_hz(self) -> float:
        """Mean speed over the record (rev/s)."""
        span = self.t_end_s - self.t_start_s
        return self.revolutions / span if span > 0 else float(self.speed_hz(self.t_start_s))

    def scaled(self, ratio: float) -> ShaftAngle:
        """The angle of a shaft turning ``ratio`` times as fast as this one (``ratio > 0``).

        A tachometer on one member gives the angle of any other through the gear train's
        fixed speed ratio (the Willis relations, :meth:`diagnostics.kinematics.GearSet.
        speed_ratios`): the pulses, levels and warnings stay those of the measured shaft; the
        angle error scales with the angle (``ratio`` times the radians) and its extent, in
        orders of the new shaft, by ``1 / ratio``.
        """
        lo, hi = self.speed_range_hz
        return replace(self, _angle=lambda t: ratio * self.angle_rev(t),
                       _speed=lambda t: ratio * self.speed_hz(t),
                       _speed_range=(ratio * lo, ratio * hi),
                       angle_error_rms_rad=ratio * self.angle_error_rms_rad,
                       angle_error_extent_orders=self.angle_error_extent_orders / ratio)

    def with_warning(self, note: str) -> ShaftAngle:
        """The same angle with one more irregularity noted."""
        return replace(self, warnings=(*self.warnings, note))

    def speed_profile(self) -> SpeedProfile:
        """Instantaneous and smoothed speed at the pulse-interval mid-times.

        Raises
        ------
        InputError
            For a declared speed, which has no pulses.
        """
        if self.pulse_times_s is None:
            raise InputError("a declared speed has no pulse intervals; evaluate speed_hz(t)")
        tp = self.pulse_times_s
        mid = 0.5 * (tp[1:] + tp[:-1])
        inst = 1.0 / (self.pulses_per_revolution * np.diff(tp))
        return SpeedProfile(times_s=mid, instantaneous_hz=inst, smooth_hz=self.speed_hz(mid))


# --------------------------------------------------------------------------------------------
# Pulse detection
# --------------------------------------------------------------------------------------------
def state_levels(tachometer: np.ndarray) -> tuple[float, float]:
    """Low and high state levels of a two-level pulse signal (V).

    The signal range ``[min, max]`` is split at its middle; each level is the median of the
    samples on its side (the histogram method of MATLAB's ``statelevels``, with medians in
    place of modes).

    Parameters
    ----------
    tachometer : array_like
        Tachometer voltage samples (V).

    Returns
    -------
    (low, high) : tuple of float
        State levels (V).

    Raises
    ------
    InputError
        A flat channel or one without two distinct levels (noise only).
    """
    x = as_signal(tachometer, "tachometer channel")
    lo, hi = float(np.min(x)), float(np.max(x))
    if not hi > lo:
        raise InputError(f"the tachometer channel is flat (every sample = {lo:g} V): no pulses; "
                         "check the channel, or declare the shaft speed instead")
    mid = 0.5 * (lo + hi)
    # The samples below and at/above the middle, into one work array (no masks, no copies);
    # the medians are taken in place (the same order statistics as np.median).
    sides = np.empty(x.size)
    n_low = _split_at(x, mid, sides)
    low_side, high_side = sides[:n_low], sides[n_low:]
    low, high = _median_in_place(low_side), _median_in_place(high_side)
    np.abs(low_side - low, out=low_side)
    spread = 1.4826 * _median_in_place(low_side)
    if high - low <= 5.0 * spread:
        raise InputError(
            f"the tachometer channel has no clear two-level pulse train (levels {low:.3g} V and "
            f"{high:.3g} V, noise {spread:.3g} V): give a pulse channel whose pulse height is "
            "well above its noise, explicit state_levels, or declare the shaft speed")
    return low, high


def detect_edges(
    tachometer: np.ndarray,
    fs: float,
    *,
    levels: tuple[float, float] | None = None,
    hysteresis: tuple[float, float] = (0.3, 0.7),
    reference: float = 0.5,
    edge: Literal["rising", "falling"] = "rising",
    t0: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Times of the pulse edges of a tachometer channel, to a fraction of a sample, and their widths.

    Parameters
    ----------
    tachometer : array_like
        Tachometer voltage samples (V), uniformly sampled.
    fs : float
        Sample rate (Hz).
    levels : (float, float), optional
        Low and high state levels (V); by default from :func:`state_levels`.
    hysteresis : (float, float)
        Lower and upper thresholds as fractions of the way from the low to the high level. An
        edge is a passage from below the lower to above the upper threshold.
    reference : float
        Reference level (fraction) whose crossing inside the transition is the edge time; 0.5 is
        the mid-reference instant of IEEE Std 181 and MATLAB's ``midcross``.
    edge : {"rising", "falling"}
        Which edges mark the pulses.
    t0 : float
        Time of the first sample (s).

    Returns
    -------
    times : ndarray
        Edge times (s), increasing.
    widths : ndarray
        Each edge's effective number of rising samples, ``(sum r)^2 / sum r^2`` of its rises
        ``r``: 1 when the transition has no intermediate sample (an edge sharper than a sample,
        timed only to +/- half a sample), about ``w`` for a ramp ``w`` samples wide.

    Raises
    ------
    InputError
        A flat or noise-only channel, bad thresholds, or no edge at all.
    """
    x = as_signal(tachometer, "tachometer channel")
    fs = positive(fs, "fs (sample rate, Hz)")
    h_lo, h_hi = (float(v) for v in hysteresis)
    if not 0.0 < h_lo < h_hi < 1.0 or not h_lo <= reference <= h_hi:
        raise InputError(f"hysteresis = {hysteresis}, reference = {reference}: need "
                         "0 < lower <= reference <= upper < 1, e.g. (0.3, 0.7) and 0.5")
    if edge not in ("rising", "falling"):
        raise InputError(f"edge = {edge!r}: use 'rising' or 'falling'")
    low, high = state_levels(x) if levels is None else (float(levels[0]), float(levels[1]))
    if not high > low:
        raise InputError(f"state levels {levels}: the high level must exceed the low level")
    if edge == "falling":
        x, low, high = -x, -high, -low
    span = high - low
    thr_lo, thr_hi, mid = low + h_lo * span, low + h_hi * span, low + reference * span

    j = _edge_crossings(x, thr_lo, thr_hi, mid)
    if j.size == 0:
        raise InputError(
            f"no {edge} edge found in the tachometer channel (levels {low:.3g} to {high:.3g} V, "
            f"{x.size} samples): the record may be shorter than one pulse period; record longer "
            "or declare the shaft speed")
    times, widths = _edge_centroids(x, j, low, high)
    return t0 + times / fs, widths


def detect_pulses(
    tachometer: np.ndarray,
    fs: float,
    *,
    levels: tuple[float, float] | None = None,
    hysteresis: tuple[float, float] = (0.3, 0.7),
    reference: float = 0.5,
    edge: Literal["rising", "falling"] = "rising",
    t0: float = 0.0,
) -> np.ndarray:
    """Times (s) of the pulse edges of a tachometer channel: :func:`detect_edges` without the
    widths."""
    return detect_edges(tachometer, fs, levels=levels, hysteresis=hysteresis, reference=reference,
                        edge=edge, t0=t0)[0]


#: Longest run of samples, each side of the mid-reference crossing, an edge's centroid is taken
#: over: a conditioned probe's edge spans a few samples; a slower ramp is still located, by the
#: part of it nearest the crossing.
EDGE_HALF_SPAN_SAMPLES = 16


@njit(cache=True, nogil=True)
def _edge_centroids(x: np.ndarray, crossings: np.ndarray, low: float,
                    high: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample position of each rising edge, the centroid of its rises (module docstring, 2), and
    its width: the effective number of rises ``(sum r)^2 / sum r^2`` (1: no intermediate sample).

    ``crossings[k]`` is the sample ``i`` with ``x[i] < mid <= x[i + 1]``. The edge is the run of
    strictly rising samples through it, at most :data:`EDGE_HALF_SPAN_SAMPLES` each side, from
    the last one at or below the low state level to the first at or above the high one; its
    rises ``x[i+1] - x[i]`` weigh the positions ``i + 1/2``.
    """
    out = np.empty(crossings.size)
    width = np.empty(crossings.size)
    for k in range(crossings.size):
        j = crossings[k]
        a = j
        while (a > 0 and j - a < EDGE_HALF_SPAN_SAMPLES and x[a - 1] < x[a]
               and x[a] > low):
            a -= 1
        b = j + 1
        while (b < x.size - 1 and b - j < EDGE_HALF_SPAN_SAMPLES and x[b + 1] > x[b]
               and x[b] < high):
            b += 1
        moment = 0.0
        total = 0.0
        squares = 0.0
        for i in range(a, b):
            rise = x[i + 1] - x[i]
            moment += (i + 0.5) * rise
            total += rise
            squares += rise * rise
        out[k] = moment / total
        width[k] = total * total / squares
    return out, width


@njit(cache=True, nogil=True)
def _split_at(x: np.ndarray, mid: float, out: np.ndarray) -> int:
    """Samples below ``mid`` to the front of ``out``, the others to its back; the front count."""
    n_low = 0
    back = x.size
    for v in x:
        if v < mid:
            out[n_low] = v
            n_low += 1
        else:
            back -= 1
            out[back] = v
    return n_low


def _median_in_place(a: np.ndarray) -> float:
    """``np.median(a)`` of a non-empty float array, partitioning ``a`` itself."""
    half = a.size // 2
    if a.size % 2:
        a.partition(half)
        return float(a[half])
    a.partition([half - 1, half])
    return float((a[half - 1] + a[half]) / 2.0)


@njit(cache=True, nogil=True)
def _edge_crossings(x: np.ndarray, thr_lo: float, thr_hi: float, mid: float) -> np.ndarray:
    """For each passage from at or below ``thr_lo`` to at or above ``thr_hi``, the last ``i``
    before its first sample above with ``x[i] < mid <= x[i + 1]`` (one pass over ``x``)."""
    out = np.empty(16, dtype=np.int64)
    n = 0
    state = 0                                   # last state outside the hysteresis band
    last = -1                                   # last mid-reference crossing seen
    for i in range(x.size):
        v = x[i]
        if i > 0 and x[i - 1] < mid <= v:
            last = i - 1
        if v <= thr_lo:
            state = -1
        elif v >= thr_hi:
            if state == -1:
                if n == out.size:
                    grown = np.empty(2 * n, dtype=np.int64)
                    grown[:n] = out
                    out = grown
                out[n] = last
                n += 1
            state = 1
    return out[:n]


def clean_pulse_times(
    pulse_times: np.ndarray,
    *,
    spike_ratio: float = 0.5,
    fill_tolerance: float = 0.2,
    median_window: int = 9,
) -> tuple[np.ndarray, int, int, tuple[str, ...]]:
    """Remove spurious pulses and fill in missing ones.

    Parameters
    ----------
    pulse_times : array_like
        Detected pulse times (s), increasing.
    spike_ratio : float
        An interval shorter than ``spike_ratio`` times the local median interval marks a spurious
        pulse at one of its ends.
    fill_tolerance : float
        An interval within ``fill_tolerance`` (in units of the local median interval) of ``k``
        median intervals, ``k >= 2``, gets ``k - 1`` pulses at equal spacing.
    median_window : int
        Number of intervals in the running median (odd).

    Returns
    -------
    times : ndarray
        Cleaned pulse times (s).
    n_rejected, n_filled : int
        Pulses removed and inserted.
    warnings : tuple of str
        Intervals that are neither regular nor explained by a missing or spurious pulse.

    Notes
    -----
    A spurious pulse splits one interval into two whose sum is the true interval. The shortest
    too-short interval is repaired first, by dropping whichever of its two pulses leaves the
    merged interval closest to the local median; then a pulse between two irregular intervals
    whose sum is a whole number of median intervals is dropped (a spike inside a gap left by a
    missing pulse). Only then are gaps filled.
    """
    t = np.array(pulse_times, dtype=float).ravel()
    if t.size >= 2 and np.any(np.diff(t) <= 0):
        raise InputError("pulse times must increase strictly")
    n_in = t.size
    if t.size < MIN_PULSES:
        return t, 0, 0, ()
    win = max(3, int(median_window) | 1)
    t = _drop_spikes(t, spike_ratio, win)
    t = _drop_pulses_inside_gaps(t, fill_tolerance, win)
    n_rejected = n_in - t.size
    t, n_filled, notes = _fill_gaps(t, fill_tolerance, win)
    return t, n_rejected, n_filled, notes


def _local_median(d: np.ndarray, win: int) -> np.ndarray:
    """Running median of the intervals over ``win`` of them (fewer at the ends)."""
    return median_filter(d, size=min(win, d.size | 1), mode="nearest")


def _drop_spikes(t: np.ndarray, spike_ratio: float, win: int) -> np.ndarray:
    """Step 1: while an interval is much shorter than the local median, drop whichever of its
    two pulses leaves the merged interval closest to the median."""
    while t.size >= MIN_PULSES:
        d = np.diff(t)
        med = _local_median(d, win)
        ratio = d / med
        j = int(np.argmin(ratio))
        if ratio[j] >= spike_ratio:
            break
        cost_drop_j = (abs(np.log((d[j - 1] + d[j]) / med[j])) if j > 0
                       else abs(np.log(d[j + 1] / med[j])) if j + 1 < d.size else 0.0)
        cost_drop_j1 = (abs(np.log((d[j] + d[j + 1]) / med[j])) if j + 1 < d.size
                        else abs(np.log(d[j - 1] / med[j])) if j > 0 else 0.0)
        t = np.delete(t, j if cost_drop_j < cost_drop_j1 else j + 1)
    return t


def _drop_pulses_inside_gaps(t: np.ndarray, fill_tolerance: float, win: int) -> np.ndarray:
    """Step 2: a pulse between two irregular intervals that sum to a whole number of median
    intervals is a spike inside a gap left by a missing pulse."""
    if t.size < MIN_PULSES + 1:
        return t
    d = np.diff(t)
    q = d / _local_median(d, win)
    odd = np.abs(q - np.round(q)) > fill_tolerance
    both = q[:-1] + q[1:]
    cand = np.flatnonzero(odd[:-1] & odd[1:] & (np.abs(both - np.round(both))
                                                <= fill_tolerance)) + 1
    chosen: list[int] = []
    for j in cand:  # never drop two neighbouring pulses on the same evidence
        if not chosen or j > chosen[-1] + 1:
            chosen.append(int(j))
    return np.delete(t, chosen)


def _fill_gaps(t: np.ndarray, fill_tolerance: float,
               win: int) -> tuple[np.ndarray, int, tuple[str, ...]]:
    """Step 3: ``k - 1`` pulses at equal spacing in every interval close to ``k >= 2`` local
    median intervals; intervals explained by neither are noted."""
    n_filled = 0
    notes: list[str] = []
    if t.size >= 2:
        d = np.diff(t)
        med = _local_median(d, win) if d.size >= 2 else d
        q = d / med
        k = np.round(q).astype(int)
        fill = (k >= 2) & (np.abs(q - k) <= fill_tolerance)
        pieces = [t[:1]]
        for j in range(d.size):
            if fill[j]:
                pieces.append(t[j] + d[j] * np.arange(1, k[j]) / k[j])
                n_filled += int(k[j] - 1)
            pieces.append(t[j + 1:j + 2])
        odd = np.flatnonzero(~fill & (np.abs(q - k) > fill_tolerance))
        if odd.size:
            notes.append(f"{odd.size} tachometer interval(s) are not a whole number of median "
                         f"intervals (the first, {q[odd[0]]:.2f} median intervals, starts at "
                         f"t = {t[odd[0]]:.4f} s); the angle there is interpolated as measured")
        t = np.concatenate(pieces)
    return t, n_filled, tuple(notes)


# --------------------------------------------------------------------------------------------
# Shaft angle
# --------------------------------------------------------------------------------------------
def shaft_angle_from_pulses(
    pulse_times: np.ndarray,
    *,
    pulses_per_revolution: int = 1,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
    clean: bool = True,
    sampling: EdgeTiming | None = None,
    knot_revolutions: float = 2.0,
    spike_ratio: float = 0.5,
    fill_tolerance: float = 0.2,
    state_levels_v: tuple[float, float] | None = None,
) -> ShaftAngle:
    """Shaft angle and speed from pulse times: the fit of module docstring, 5.

    Parameters
    ----------
    pulse_times : array_like
        Pulse times (s), increasing.
    pulses_per_revolution : int
        Pulses per revolution of the reference shaft (``tachorpm``'s ``PulsesPerRev``).
    t_start_s, t_end_s : float, optional
        Time span of the record (s); default the first and last pulse.
    clean : bool
        Remove spurious and fill missing pulses (:func:`clean_pulse_times`).
    sampling : EdgeTiming, optional
        How the sampling errs on each pulse time (:func:`edge_timing`); None for times known
        without a sampling error. The fit assumes its standard deviation, or the larger one
        its residuals show (jitter), see :func:`fit_pulse_times`.
    knot_revolutions : float
        Narrowest knot span of the spline of pulse time versus angle (rev): the shaft's speed
        is taken to change appreciably only over this many revolutions.
    spike_ratio, fill_tolerance : float
        See :func:`clean_pulse_times`.
    state_levels_v : (float, float), optional
        Recorded on the result only.

    Returns
    -------
    ShaftAngle
        Angle 0 where the fit puts the first (cleaned) pulse, ``1 / pulses_per_revolution`` rev
        per pulse; ``angle_error_rms_rad`` the fit's RMS angle error.

    Raises
    ------
    InsufficientDataError
        Fewer than 3 pulses.
    InputError
        Bad arguments.
    """
    ppr = whole_number(pulses_per_revolution, "pulses_per_revolution")
    knots_rev = positive(knot_revolutions, "knot_revolutions (narrowest knot span, rev)")
    tp = np.array(pulse_times, dtype=float).ravel()
    if not np.all(np.isfinite(tp)):
        raise InputError("pulse times must be finite numbers (s)")
    notes: tuple[str, ...] = ()
    n_rej = n_fill = 0
    if clean:
        tp, n_rej, n_fill, notes = clean_pulse_times(tp, spike_ratio=spike_ratio,
                                                     fill_tolerance=fill_tolerance)
    elif tp.size >= 2 and np.any(np.diff(tp) <= 0):
        raise InputError("pulse times must increase strictly")
    if tp.size < MIN_PULSES:
        raise InsufficientDataError(
            f"found {tp.size} tachometer pulse(s); a speed profile needs at least {MIN_PULSES} "
            f"(two intervals, i.e. {2 / ppr:g} revolutions at {ppr} pulse(s)/rev): record longer "
            "or declare the shaft speed")
    t_start = float(tp[0] if t_start_s is None else t_start_s)
    t_end = float(tp[-1] if t_end_s is None else t_end_s)
    if t_end < t_start:
        raise InputError(f"record span {t_start} .. {t_end} s: the end precedes the start")

    inst = 1.0 / (ppr * np.diff(tp))
    fit = fit_pulse_times(tp, ppr, 0.0 if sampling is None else sampling.std_s, knots_rev)
    sigma = fit.timing_error_s
    made = _angle_from_fit(fit, ppr)
    error_rad = 2.0 * np.pi * fit.angle_error_rms_rev(sampling)
    extent = 0.5 * fit.dof / fit.span_rev
    if made is None:
        notes = (*notes, "the fit of the tachometer pulses is not monotone; the angle is "
                 "interpolated through every pulse, with each pulse's timing error")
        made = (_angle_through_pulses(tp, ppr, inst), _speed_through_pulses(tp, inst))
        error_rad = 2.0 * np.pi * float(np.mean(inst)) * sigma
        extent = 0.5 * ppr
    angle, speed = made
    return ShaftAngle(
        source="tachometer", t_start_s=t_start, t_end_s=t_end, pulse_times_s=tp,
        pulses_per_revolution=ppr, n_rejected=n_rej, n_filled=n_fill,
        state_levels=state_levels_v, _angle=angle, _speed=speed,
        _speed_range=(float(inst.min()), float(inst.max())), warnings=notes,
        pulse_timing_error_s=sigma, angle_error_rms_rad=float(error_rad),
        angle_error_extent_orders=float(extent))


def _angle_from_fit(fit: PulseFit, ppr: int) -> tuple[Callable[[np.ndarray], np.ndarray],
                                                       Callable[[np.ndarray], np.ndarray]] | None:
    """The angle and speed functions of time from the fitted ``t(theta)``; None if not monotone.

    The fitted time is inverted on a grid of angles 16 per knot span (and 4 per pulse
    interval at least), from one pulse interval before the first pulse to one after the last;
    the PCHIP of angle versus time through that grid is the angle there (its error, for a
    cubic between grid points 1/16 of a knot span apart, is below 1e-7 of the angle change over
    a span), and beyond it the angle goes on linearly with the fit's end speeds.
    """
    step = min(fit.knot_span_rev / 16.0, 0.25 / ppr)
    lo, hi = -1.0 / ppr, fit.span_rev + 1.0 / ppr
    theta = np.linspace(lo, hi, int(np.ceil((hi - lo) / step)) + 1)
    t = fit.time_s(theta)
    slope = fit.seconds_per_rev(theta)
    if not (np.all(np.diff(t) > 0) and np.all(slope > 0)):
        return None
    pchip = PchipInterpolator(t, theta, extrapolate=True)
    breaks = np.ascontiguousarray(pchip.x, dtype=float)
    coef = np.ascontiguousarray(pchip.c.reshape(4, -1), dtype=float)
    lo_edge, hi_edge = float(t[0]), float(t[-1])
    ends = (float(theta[0]), float(1.0 / slope[0]), float(theta[-1]), float(1.0 / slope[-1]))
    span = fit.span_rev

    def angle(tq: np.ndarray) -> np.ndarray:
        tq = np.atleast_1d(tq)
        out = np.empty(tq.shape)
        _pchip_angle(breaks, coef, np.ascontiguousarray(tq, dtype=float).ravel(), lo_edge,
                     hi_edge, ends, out.reshape(-1))
        return out

    def speed(tq: np.ndarray) -> np.ndarray:
        return 1.0 / fit.seconds_per_rev(np.clip(angle(tq), 0.0, span))

    return angle, speed


def _speed_through_pulses(tp: np.ndarray, inst: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The instantaneous speeds at the interval mid-times, linearly interpolated, constant
    beyond (the fallback of an angle through every pulse)."""
    mid = 0.5 * (tp[1:] + tp[:-1])

    def speed(t: np.ndarray) -> np.ndarray:
        return np.interp(np.atleast_1d(t), mid, inst)

    return speed


def _angle_through_pulses(tp: np.ndarray, ppr: int,
                          inst: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The angle (rev) at any time: the PCHIP of pulse index versus time through every pulse,
    its end pieces continued for one interval, then linear with the speed reached. Each
    pulse's timing error goes into the angle unsmoothed: only the fallback of a fit that is not
    monotone."""
    rev = np.arange(tp.size) / ppr
    pchip = PchipInterpolator(tp, rev, extrapolate=True)
    dpchip = pchip.derivative()
    # The end cubic pieces are continued for one interval beyond the first and last pulse (they
    # follow a speed ramp there), then the angle goes on linearly with the speed reached.
    lo_edge, hi_edge = float(2 * tp[0] - tp[1]), float(2 * tp[-1] - tp[-2])
    for edge, inner in ((lo_edge, tp[0]), (hi_edge, tp[-1])):
        if np.any(dpchip(np.linspace(edge, inner, 33)) <= 0):
            lo_edge, hi_edge = float(tp[0]), float(tp[-1])  # not monotone: extend linearly
            break
    ends = np.array([lo_edge, hi_edge])
    a_lo, a_hi = (float(v) for v in pchip(ends))
    s_lo, s_hi = (float(v) for v in dpchip(ends))
    if not s_lo > 0:
        s_lo = float(inst[0])
    if not s_hi > 0:
        s_hi = float(inst[-1])

    breaks = np.ascontiguousarray(pchip.x, dtype=float)
    coef = np.ascontiguousarray(pchip.c.reshape(4, -1), dtype=float)

    def angle(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(t)
        out = np.empty(t.shape)
        _pchip_angle(breaks, coef, np.ascontiguousarray(t, dtype=float).ravel(), lo_edge,
                     hi_edge, (a_lo, s_lo, a_hi, s_hi), out.reshape(-1))
        return out

    return angle


@njit(cache=True, nogil=True)
def _pchip_angle(breaks: np.ndarray, coef: np.ndarray, t: np.ndarray, lo: float, hi: float,
                 ends: tuple[float, float, float, float], out: np.ndarray) -> None:
    """The angle of :func:`shaft_angle_from_pulses` at times ``t``: the PCHIP piecewise cubic
    (``breaks``, ``coef`` of ``PchipInterpolator``) on ``[lo, hi]``, linear beyond.

    Evaluates each cubic as ``PPoly`` does (interval ``breaks[i] <= t < breaks[i+1]``, the end
    intervals extended, and the same sum of powers of ``t - breaks[i]``), so the values are
    those of ``PchipInterpolator.__call__``; only the temporary arrays are saved.
    """
    a_lo, s_lo, a_hi, s_hi = ends
    nb = breaks.size
    first, last = breaks[0], breaks[nb - 1]
    i = 0
    for q in range(t.size):
        v = t[q]
        if v < lo:
            out[q] = a_lo + s_lo * (v - lo)
            continue
        if v > hi:
            out[q] = a_hi + s_hi * (v - hi)
            continue
        if not v == v:
            out[q] = np.nan
            continue
        if v < first:
            i = 0
        elif v >= last:
            i = nb - 2
        elif not (breaks[i] <= v < breaks[i + 1]):
            low, high = 0, nb - 2               # breaks[low] <= v < breaks[high + 1]
            while low < high:
                m = (low + high + 1) // 2
                if v < breaks[m]:
                    high = m - 1
                else:
                    low = m
            i = low
        d = v - breaks[i]
        z = d * d
        out[q] = ((coef[3, i] + coef[2, i] * d) + coef[1, i] * z) + coef[0, i] * (z * d)


def shaft_angle_from_tachometer(
    tachometer: np.ndarray,
    fs: float,
    *,
    pulses_per_revolution: int = 1,
    levels: tuple[float, float] | None = None,
    hysteresis: tuple[float, float] = (0.3, 0.7),
    edge: Literal["rising", "falling"] = "rising",
    t0: float = 0.0,
    clean: bool = True,
    knot_revolutions: float = 2.0,
    spike_ratio: float = 0.5,
    fill_tolerance: float = 0.2,
) -> ShaftAngle:
    """Shaft angle and speed profile from a tachometer voltage channel.

    Parameters
    ----------
    tachometer : array_like
        Tachometer voltage samples (V), sampled with the vibration channel.
    fs : float
        Sample rate (Hz).
    pulses_per_revolution : int
        Pulses per revolution of the reference shaft.
    levels, hysteresis, edge, t0
        See :func:`detect_pulses`.
    clean : bool
        Reject spurious and fill missing pulses (:func:`clean_pulse_times`).
    knot_revolutions : float
        Narrowest knot span of the fit of the pulse times (rev), see
        :func:`shaft_angle_from_pulses`.
    spike_ratio, fill_tolerance : float
        See :func:`clean_pulse_times`.

    Returns
    -------
    ShaftAngle
        Angle in revolutions, 0 where the fit puts the first pulse; valid over the whole record
        (the fit continued for one pulse interval before the first and after the last pulse,
        then a linear continuation). The fit assumes the timing error the edges' shape leaves
        (:func:`pulse_timing_error_s`) or the jitter the pulses show, whichever is larger.

    Raises
    ------
    InputError
        Flat or noise-only channel, no edges.
    InsufficientDataError
        Fewer than 3 pulses after clean-up.
    """
    x = as_signal(tachometer, "tachometer channel")
    fs = positive(fs, "fs (sample rate, Hz)")
    lv = state_levels(x) if levels is None else (float(levels[0]), float(levels[1]))
    tp, widths = detect_edges(x, fs, levels=lv, hysteresis=hysteresis, edge=edge, t0=t0)
    return shaft_angle_from_pulses(
        tp, pulses_per_revolution=pulses_per_revolution, t_start_s=t0,
        t_end_s=t0 + (x.size - 1) / fs, clean=clean,
        sampling=edge_timing(widths, fs), knot_revolutions=knot_revolutions,
        spike_ratio=spike_ratio, fill_tolerance=fill_tolerance, state_levels_v=lv)


def angle_from_declared_speed(speed_hz: float, n_samples: int, fs: float,
                              t0: float = 0.0) -> ShaftAngle:
    """Shaft angle for a declared constant speed: ``angle = speed_hz * (t - t0)``.

    Parameters
    ----------
    speed_hz : float
        Shaft speed (rev/s), > 0.
    n_samples : int
        Samples in the record.
    fs : float
        Sample rate (Hz).
    t0 : float
        Time of the first sample (s), where the angle is 0.

    Returns
    -------
    ShaftAngle
        With ``source = "declared"`` and no pulses.
    """
    v = positive(speed_hz, "speed_hz (declared shaft speed, rev/s)")
    fs = positive(fs, "fs (sample rate, Hz)")
    n = whole_number(n_samples, "n_samples")

    def angle(t: np.ndarray) -> np.ndarray:
        return v * (np.atleast_1d(t) - t0)

    def speed(t: np.ndarray) -> np.ndarray:
        return np.full(np.shape(np.atleast_1d(t)), v)

    return ShaftAngle(source="declared", t_start_s=float(t0), t_end_s=float(t0 + (n - 1) / fs),
                      pulse_times_s=None, pulses_per_revolution=1, n_rejected=0, n_filled=0,
                      state_levels=None, _angle=angle, _speed=speed, _speed_range=(v, v))


def resolve_shaft_angle(
    n_samples: int,
    fs: float,
    *,
    tachometer: np.ndarray | None = None,
    speed_hz: float | None = None,
    pulses_per_revolution: int = 1,
    t0: float = 0.0,
    fallback_to_declared: bool = True,
    hysteresis: tuple[float, float] = (0.3, 0.7),
    knot_revolutions: float = 2.0,
    spike_ratio: float = 0.5,
    fill_tolerance: float = 0.2,
) -> ShaftAngle:
    """The shaft angle from the best speed information available: the one speed fallback.

    A tachometer channel wins; when it is unusable (flat, noise only, too few pulses, NaN
    samples, not as long as the record) and a speed is declared, the declared speed is used and
    the reason is kept in ``warnings``.

    Parameters
    ----------
    n_samples : int
        Samples in the vibration record.
    fs : float
        Sample rate (Hz).
    tachometer : array_like, optional
        Tachometer voltage channel, ``n_samples`` long.
    speed_hz : float, optional
        Declared constant speed (rev/s) of the shaft whose angle is wanted.
    pulses_per_revolution : int
        Of the tachometer.
    t0 : float
        Time of the first sample (s).
    fallback_to_declared : bool
        Use ``speed_hz`` when the tachometer channel cannot be used.
    hysteresis, knot_revolutions
        See :func:`shaft_angle_from_tachometer`.
    spike_ratio, fill_tolerance
        See :func:`clean_pulse_times`.

    Raises
    ------
    InputError
        Neither a tachometer channel nor a speed (no speed information; ``supply="gearset"``:
        the declared speed is an ``[operating]`` key), or an unusable tachometer channel and no
        declared speed.
    """
    if tachometer is None and speed_hz is None:
        raise InputError("no speed information: the record has no tachometer channel (a "
                         "tachometer_v column or /tachometer topic) and no declared speed "
                         "(operating.input_speed_rpm or operating.mesh_frequency_hz) is given",
                         supply="gearset")
    if tachometer is None:
        return angle_from_declared_speed(float(speed_hz), n_samples, fs, t0)  # type: ignore[arg-type]
    try:
        tach = as_signal(tachometer, "tachometer channel")
        if tach.size != n_samples:
            raise InputError(f"the tachometer channel has {tach.size} samples and the vibration "
                             f"channel {n_samples}: they must be sampled together")
        return shaft_angle_from_tachometer(
            tach, fs, pulses_per_revolution=pulses_per_revolution, hysteresis=hysteresis, t0=t0,
            knot_revolutions=knot_revolutions, spike_ratio=spike_ratio,
            fill_tolerance=fill_tolerance)
    except InputError as exc:
        if speed_hz is None or not fallback_to_declared:
            raise
        declared = angle_from_declared_speed(speed_hz, n_samples, fs, t0)
        return declared.with_warning(f"tachometer channel unusable ({exc.reason}); using the "
                                     "declared speed")


# --------------------------------------------------------------------------------------------
# Pulse timing error and the fit of the pulse times (module docstring, 4 and 5)
# --------------------------------------------------------------------------------------------
#: Most knot spans of the pulse-time spline: a longer record gets proportionally wider spans
#: (the fit's linear algebra is dense in the spline's coefficients).
MAX_KNOT_SPANS = 400


@dataclass(frozen=True)
class EdgeTiming:
    """How sampling errs on an edge's time: the error versus where the edge falls between samples.

    Attributes
    ----------
    fs : float
        Sample rate (Hz).
    errors_samples : ndarray
        Error of the centroid time (samples) for an edge at the sub-sample phases
        ``(k + 1/2) / K``, ``k = 0 .. K-1`` (:func:`edge_timing_error_samples`).
    """

    fs: float
    errors_samples: np.ndarray

    @property
    def std_s(self) -> float:
        """Standard deviation of the error (s) over a uniformly distributed phase."""
        return float(np.sqrt(np.mean(self.errors_samples**2))) / self.fs

    def error_s(self, times_s: np.ndarray, offset: float) -> np.ndarray:
        """The errors (s) of edges at ``times_s`` with the sample clock shifted by ``offset``
        samples."""
        k = self.errors_samples.size
        phase = np.mod(times_s * self.fs + offset, 1.0)
        return self.errors_samples[np.minimum((phase * k).astype(int), k - 1)] / self.fs


def edge_timing_error_samples(width_samples: float, phases: int = 64) -> np.ndarray:
    """Error (samples) of an edge time located by the centroid of its rises, versus its phase.

    The edge is modelled as a linear ramp ``width_samples`` wide (0: an instantaneous step)
    whose mid-level instant falls at the sub-sample phases ``(k + 1/2) / phases``; the error of
    :func:`_edge_centroids` is returned for each. A step gives the uniform quantisation error
    (RMS ``1 / sqrt(12) = 0.289`` sample); a ramp with hard corners, a few hundredths of a
    sample or less.
    """
    w = max(float(width_samples), 0.0)
    n = int(2 * np.ceil(w) + 8)
    idx = np.arange(n, dtype=float)
    errors = np.empty(phases)
    for q, phase in enumerate((np.arange(phases) + 0.5) / phases):
        c = n / 2 + phase
        x = (np.where(idx >= c, 1.0, 0.0) if w == 0.0
             else np.clip((idx - c) / w + 0.5, 0.0, 1.0))
        j = np.flatnonzero((x[:-1] < 0.5) & (x[1:] >= 0.5))
        errors[q] = _edge_centroids(x, j.astype(np.int64), 0.0, 1.0)[0][0] - c
    return errors


def edge_timing(widths: np.ndarray, fs: float) -> EdgeTiming:
    """The timing error that sampling leaves in each pulse time, from the edges' widths.

    ``widths`` are the edges' effective numbers of rising samples (:func:`detect_edges`: 1
    when the transition has no intermediate sample). An edge sharper than a sample (a TTL probe
    sampled by the acquisition: at least half the edges have no intermediate sample) is timed
    only to the sample grid: a uniform error of +/- half a sample, ``1 / (sqrt(12) fs)``. A
    softer edge, the median width wide, gets the error of a linear ramp that wide
    (:func:`edge_timing_error_samples`).
    """
    hard = widths.size == 0 or float(np.mean(widths <= 1.0 + 1e-9)) >= 0.5
    width = 0.0 if hard else float(np.median(widths))
    return EdgeTiming(fs=float(fs), errors_samples=edge_timing_error_samples(width))


@dataclass(frozen=True)
class PulseFit:
    """The penalised spline of pulse time versus shaft angle (module docstring, 4).

    Attributes
    ----------
    spline : BSpline
        Pulse time minus the record's mean-speed line, versus angle (rev).
    t0_s, period_s : float
        The mean-speed line ``t0_s + period_s * theta`` added back (s, s/rev).
    span_rev : float
        Angle of the last pulse (rev); the first is at 0.
    ppr : int
        Pulses per revolution.
    timing_error_s : float
        The pulse-timing standard deviation the fit assumes (s).
    lam : float
        The chosen smoothing (``inf``: the penalty's null space alone, constant acceleration).
    dof : float
        Effective degrees of freedom, the trace of the hat matrix.
    knot_span_rev : float
        Width of the knot spans (rev).
    error_angles_rev : ndarray
        Where the fit's error is evaluated: uniformly over ``[0, span_rev]``.
    white_modes : ndarray
        ``(k, grid)``: for independent pulse-time errors of standard deviation ``s`` the fitted
        time's error at ``error_angles_rev`` is ``s * white_modes.T @ xi``, ``xi`` ``k``
        independent unit variables.
    smoother : callable
        The fit's linear map from pulse-time errors (s, one per pulse) to the fitted time's
        error at ``error_angles_rev`` (s).
    """

    spline: BSpline
    t0_s: float
    period_s: float
    span_rev: float
    ppr: int
    timing_error_s: float
    lam: float
    dof: float
    knot_span_rev: float
    error_angles_rev: np.ndarray
    white_modes: np.ndarray
    smoother: Callable[[np.ndarray], np.ndarray]

    def time_s(self, theta: np.ndarray) -> np.ndarray:
        """Fitted time (s) at which the shaft is at angle ``theta`` (rev)."""
        return self.t0_s + self.period_s * theta + self.spline(theta)

    def seconds_per_rev(self, theta: np.ndarray) -> np.ndarray:
        """Fitted ``dt / dtheta`` (s/rev), the reciprocal of the speed."""
        return self.period_s + self.spline.derivative()(theta)

    def angle_error_rms_rev(self, sampling: EdgeTiming | None = None) -> float:
        """RMS over the record of the fitted angle's error about its mean (rev).

        The angle error is ``speed * time error``; its mean over the record is a constant
        angle offset that no order sees. The sampling's share is propagated with the record's
        own sample phases (the error pattern of edges at the fitted pulse instants, averaged
        over 16 offsets of the sample clock and periods within the fit's uncertainty),
        the rest of ``timing_error_s^2`` (jitter) as
        independent errors.
        """
        v = 1.0 / self.seconds_per_rev(self.error_angles_rev)
        white = v * self.white_modes
        white -= white.mean(axis=1, keepdims=True)
        per_unit = float(np.mean(np.sum(white**2, axis=0)))
        if sampling is None:
            return float(np.sqrt(self.timing_error_s**2 * per_unit))
        jitter2 = max(self.timing_error_s**2 - sampling.std_s**2, 0.0)
        n_pulses = int(round(self.span_rev * self.ppr)) + 1
        instants = self.time_s(np.arange(n_pulses) / self.ppr)
        # The fitted instants are only known to the sampling too: the fitted period is uncertain
        # by about 1/sqrt(n) sample over the record (a straight line through n pulses with
        # errors of 1/sqrt(12) sample), and a beat slower than the record hides in it, so the
        # clock offsets are paired with periods spread uniformly that much (at most +/- 1/2).
        spread = min(1.0, np.sqrt(12.0 / n_pulses))
        ramp = spread * np.arange(n_pulses) / max(n_pulses - 1, 1) / sampling.fs
        total = 0.0
        for k in range(16):
            shifted = instants + ramp * (((7 * k) % 16 + 0.5) / 16 - 0.5)
            err = v * self.smoother(sampling.error_s(shifted, (k + 0.5) / 16))
            total += float(np.mean((err - err.mean()) ** 2)) / 16
        return float(np.sqrt(total + jitter2 * per_unit))


def _smoothing_by_cp(d: np.ndarray, z: np.ndarray, s2: float) -> tuple[float, np.ndarray]:
    """The smoothing ``lam`` that minimises Mallows' C_p, ``RSS + 2 s^2 dof``, and the hat
    matrix's eigenvalues ``g = 1 / (1 + lam d)`` on the penalised modes for it.

    In the Demmler-Reinsch basis of the penalised part ``RSS(lam) = const + sum((1 - g) z)^2``
    and ``dof = const + sum g``, so each candidate costs O(m); the candidates are infinity (the
    penalty's null space alone: constant acceleration) and 161 values over 20 decades of
    ``lam * max(d)``. Ties go to the smoother fit.
    """
    scale = float(np.max(d)) if d.size else 1.0
    best_lam, best_cp, best_g = np.inf, float(np.sum(z**2)), np.zeros(d.size)
    for lam in np.logspace(12, -8, 161) / scale:
        g = 1.0 / (1.0 + lam * d)
        cp = float(np.sum(((1.0 - g) * z) ** 2) + 2.0 * s2 * np.sum(g))
        if cp < best_cp * (1.0 - 1e-9):
            best_lam, best_cp, best_g = float(lam), cp, g
    return best_lam, best_g


def fit_pulse_times(tp: np.ndarray, ppr: int, timing_error_s: float,
                    knot_revolutions: float) -> PulseFit:
    """Penalised cubic spline of the pulse times versus their angles, smoothing from the record.

    The spline (uniform knots ``h >= knot_revolutions`` apart, at least two pulses per
    coefficient) minimises ``sum (t_j - t(theta_j))^2 + lam * sum (Delta^3 c)^2``: the third
    differences of its coefficients are its third derivative, the change of the shaft's
    acceleration, so the penalty leaves a constant acceleration free. ``lam`` minimises
    Mallows' C_p for the timing variance ``s^2`` (the expected squared error of the fit at the
    pulses); ``s`` is ``timing_error_s``, or the larger value the residuals imply,
    ``RSS / (n - dof)``, iterated to agreement (a discrepancy principle for the jitter).

    Parameters
    ----------
    tp : ndarray
        Pulse times (s), increasing, at least 3.
    ppr : int
        Pulses per revolution: pulse ``j`` is at ``j / ppr`` rev.
    timing_error_s : float
        Standard deviation of each pulse time (s) that the sampling leaves.
    knot_revolutions : float
        Narrowest knot span (rev).

    Returns
    -------
    PulseFit
    """
    theta = np.arange(tp.size) / ppr
    span = float(theta[-1])
    period = float((tp[-1] - tp[0]) / span)
    y = tp - tp[0] - period * theta             # small: the conditioning of the normal equations
    degree = 3 if tp.size >= 4 else 2
    n_spans = max(1, min(int(np.ceil(span / knot_revolutions - 1e-9)), MAX_KNOT_SPANS,
                         (tp.size - 2) // 2))
    h = span / n_spans
    knots = h * np.arange(-degree, n_spans + degree + 1, dtype=float)
    basis = BSpline.design_matrix(theta, knots, degree, extrapolate=True).tocsr()
    m = basis.shape[1]
    gram = np.asarray((basis.T @ basis).todense())
    r = np.asarray(basis.T @ y).ravel()
    # Coefficients = null (polynomial sequences of the penalty's order, unpenalised) + the
    # orthogonal complement (penalised); the complement's fit is taken after the null part's.
    order = min(3, m - 1)
    null, _ = np.linalg.qr(np.vander(np.linspace(-1.0, 1.0, m), order, increasing=True))
    full, _ = np.linalg.qr(np.hstack([null, np.eye(m)]))
    comp = full[:, order:m]
    diff = np.diff(comp, order, axis=0)
    pen = diff.T @ diff
    gnn = null.T @ gram @ null
    e = np.linalg.solve(gnn, null.T @ gram @ comp)                 # alpha = alpha0 - e beta
    alpha0 = np.linalg.solve(gnn, null.T @ r)
    gtil = comp.T @ gram @ comp - (comp.T @ gram @ null) @ e
    rtil = comp.T @ r - (comp.T @ gram @ null) @ alpha0
    d, v = eigh(pen, gtil)                                         # v^T gtil v = I
    d = np.clip(d, 0.0, None)
    z = v.T @ rtil                                                 # Cov(z) = s^2 I
    null_fit = null @ alpha0
    base_rss = max(float(y @ y - 2 * null_fit @ r + null_fit @ gram @ null_fit - z @ z), 0.0)
    s2 = float(timing_error_s) ** 2
    for _ in range(8):
        lam, g = _smoothing_by_cp(d, z, s2)
        rss = base_rss + float(np.sum(((1.0 - g) * z) ** 2))
        # Jitter beyond the sampling's error shows as residuals larger than it: the variance
        # the residuals imply, RSS / (n - dof), replaces the assumed one until they agree.
        implied = rss / max(tp.size - order - float(np.sum(g)), 1.0)
        if implied <= s2 * 1.01:
            break
        s2 = implied
    beta = v @ (g * z)
    coef = null @ (alpha0 - e @ beta) + comp @ beta
    spline = BSpline(knots, coef, degree, extrapolate=True)
    grid = np.linspace(0.0, span, int(min(4000, max(64, 8 * n_spans + 1))))
    rows = BSpline.design_matrix(grid, knots, degree, extrapolate=True).toarray()
    # Independent errors: the null part's coordinates (whitened by the Cholesky factor of its
    # Gram matrix) and z are independent with the variance s^2 each.
    chol = np.linalg.cholesky(gnn)
    modes = np.vstack([np.linalg.solve(chol, (rows @ null).T),
                       g[:, None] * (v.T @ ((comp - null @ e).T @ rows.T))])

    def smoother(err: np.ndarray) -> np.ndarray:
        rr = np.asarray(basis.T @ err).ravel()
        a0 = np.linalg.solve(gnn, null.T @ rr)
        b = v @ (g * (v.T @ (comp.T @ rr - (comp.T @ gram @ null) @ a0)))
        return rows @ (null @ (a0 - e @ b) + comp @ b)

    return PulseFit(spline=spline, t0_s=float(tp[0]), period_s=period, span_rev=span, ppr=ppr,
                    timing_error_s=float(np.sqrt(s2)), lam=lam, dof=order + float(np.sum(g)),
                    knot_span_rev=h, error_angles_rev=grid, white_modes=modes,
                    smoother=smoother)
