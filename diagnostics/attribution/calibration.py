"""Calibrated confidence: the probability that an attributed member is faulty.

The contract's ``confidence`` is a calibrated probability: among attributions at about ``c``, a
share of about ``c`` name a faulty member. ``1 - p_noise`` is not one: it is the chance that the
lines are not noise, and lines that are not noise may still be another member's (a ghost of a
coinciding family, a line of the rest of the machine), so it saturates at 1.0 for right and wrong
attributions alike. This module maps an attribution's raw statistics to a probability with a
monotone map fitted on labelled records of two generators (``bench/calibrate.py``: the project's
dynamic model and the independent kinematic generator) and checked on a third that was not used
for the fit (the blind generator).

The score and the map
---------------------
The score is one number per attribution, ``s = -log10 p_noise`` (unclipped: the attribution's
``score_log10_p_noise`` when it carries it; else, from its strongest evidence line of SNR ``z``
(amplitude ratio) among ``n`` lines, the noise probability of :func:`~diagnostics.attribution.
line_statistics.noise_probability` without its floating-point floor, for a strong line ``-log10
p = z^2 log10(e) - log10 n``), compressed as ``x = log10(1 + max(s, 0))``. The map from ``x`` to
a probability is an isotonic regression (pool-adjacent-violators): monotone by construction and
free of a parametric shape, which matters because the wrong attributions are not the weak ones
(a ghost family is as strong as the true one), so a logistic curve in ``x`` would be pulled by
the weak end. Each isotonic block of ``r`` right attributions among ``n`` is shrunk to the rule
of succession ``(r + 1) / (n + 2)`` (Laplace), and adjacent blocks that the shrinkage put out of
order are pooled again: no confidence is 1.0, and a block of few examples stays near 1/2.

Strata. Attributions differ in kind: ``method`` (a sideband family, a change against a
baseline), whether the record had a tachometer, whether a planet was named, and when the
attribution carries ``unexplained_margin_db`` whether that margin reaches the table's
``margin_split_db``. A map is fitted for every stratum of the hierarchy

    method|tachometer|planet named|margin  ->  method|tachometer|planet named
    ->  method|tachometer  ->  method  ->  all

that holds at least ``min_count`` fitted attributions; an attribution is mapped by its most
specific stratum in the table. The table (:mod:`diagnostics.attribution.calibration_table`,
written by ``bench/calibrate.py``) holds the breakpoints and counts, and is loaded once.

References
----------
.. [1] B. Zadrozny, C. Elkan, "Transforming classifier scores into accurate multiclass
   probability estimates", Proc. KDD 2002 (isotonic calibration).
.. [2] M. P. Naeini, G. Cooper, M. Hauskrecht, "Obtaining well calibrated probabilities using
   Bayesian binning", Proc. AAAI 2015 (expected calibration error).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

#: Attributions a stratum needs to get a map of its own (the table's default).
MIN_COUNT = 30
#: Margin (dB) that splits the strata by ``unexplained_margin_db`` (the table's default).
MARGIN_SPLIT_DB = 6.0
_LOG10_E = math.log10(math.e)


@dataclass(frozen=True)
class CalibrationInput:
    """The raw statistics of one attribution that the map reads.

    Attributes
    ----------
    method : str
        ``"sideband-family"``, ``"baseline-change"``, ...
    score : float
        ``-log10 p_noise`` (unclipped; >= 0).
    tachometer : bool
        The record's speed came from a tachometer.
    planet_named : bool
        A planet number was given (only a carrier tachometer can name one).
    margin_db : float or None
        ``unexplained_margin_db`` when the attribution carries it.
    """

    method: str
    score: float
    tachometer: bool
    planet_named: bool
    margin_db: float | None = None

    @property
    def x(self) -> float:
        """The compressed score ``log10(1 + s)`` the map is tabulated in."""
        return math.log10(1.0 + max(self.score, 0.0))

    def keys(self, margin_split_db: float = MARGIN_SPLIT_DB) -> tuple[str, ...]:
        """Stratum keys, most specific first (module docstring)."""
        tach = "tachometer" if self.tachometer else "no-tachometer"
        named = "planet-named" if self.planet_named else "no-planet"
        out = []
        if self.margin_db is not None:
            margin = "margin-high" if self.margin_db >= margin_split_db else "margin-low"
            out.append(f"{self.method}|{tach}|{named}|{margin}")
        out += [f"{self.method}|{tach}|{named}", f"{self.method}|{tach}", self.method, "all"]
        return tuple(out)


def _get(obj: Any, name: str, default: Any = None) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def fallback_score(strongest_snr_db: float | None, lines: int) -> float:
    """``-log10`` of the chance that noise gives one of ``lines`` lines an SNR of
    ``strongest_snr_db`` (dB, amplitude): :func:`~diagnostics.attribution.line_statistics.
    noise_probability` ``1 - (1 - exp(-z^2))^n``, ``z = 10^(SNR/20)``, without its floor (beyond
    ``z^2 = 600`` its small-``p`` form ``z^2 log10(e) - log10(n)``, where ``exp(-z^2)`` would
    underflow), at least 0."""
    if strongest_snr_db is None or not math.isfinite(strongest_snr_db):
        return 0.0
    z2 = 10.0 ** (strongest_snr_db / 10.0)
    n = max(lines, 1)
    if z2 < 600.0:
        # Exact while exp(-z^2) is a normal float: 1 - (1 - exp(-z^2))^n.
        p = -math.expm1(n * math.log1p(-math.exp(-z2)))
        return max(-math.log10(p), 0.0)
    return z2 * _LOG10_E - math.log10(n)


def calibration_input(attribution: Any, *, tachometer: bool) -> CalibrationInput:
    """The raw statistics of an :class:`~diagnostics.report.Attribution` (or of its JSON form,
    or a result row of ``bench/populations.py``)."""
    log_p = _get(attribution, "score_log10_p_noise")
    if log_p is not None and math.isfinite(float(log_p)):
        score = -float(log_p)
    else:
        evidence = _get(attribution, "evidence") or ()
        snrs = [float(_get(e, "snr_db")) for e in evidence if _get(e, "snr_db") is not None]
        strongest = _get(attribution, "strongest_snr_db")
        strongest = max(snrs) if snrs else strongest
        lines = _get(attribution, "evidence_lines") or len(evidence)
        score = fallback_score(strongest, int(lines))
    margin = _get(attribution, "unexplained_margin_db")
    return CalibrationInput(
        method=str(_get(attribution, "method") or "sideband-family"), score=score,
        tachometer=bool(tachometer), planet_named=_get(attribution, "planet") is not None,
        margin_db=None if margin is None else float(margin))


# ------------------------------------------------------------------------------------------------
# fitting: isotonic blocks with shrinkage
# ------------------------------------------------------------------------------------------------
def _pool(blocks: list[list[float]], value, ties: bool) -> list[list[float]]:
    """Pool adjacent violators: blocks ``[x_lo, x_hi, right, n]`` merged until ``value`` of the
    blocks is non-decreasing (with ``ties``, increasing: equal neighbours are pooled too)."""
    out: list[list[float]] = []
    for b in blocks:
        out.append(list(b))
        while len(out) > 1 and (value(out[-2]) > value(out[-1])
                                or (ties and value(out[-2]) == value(out[-1]))):
            hi = out.pop()
            lo = out[-1]
            out[-1] = [lo[0], hi[1], lo[2] + hi[2], lo[3] + hi[3]]
    return out


def isotonic_blocks(x: Sequence[float], right: Sequence[bool]) -> list[dict[str, float]]:
    """The shrunk isotonic map of labelled scores.

    Parameters
    ----------
    x : sequence of float
        Compressed scores (:attr:`CalibrationInput.x`).
    right : sequence of bool
        Whether each attribution named a faulty member.

    Returns
    -------
    list of dict
        Blocks in increasing ``x``: ``x_lo``, ``x_hi`` (the scores they span), ``right``, ``n``
        and ``p = (right + 1) / (n + 2)``, non-decreasing in ``p``.
    """
    if len(x) != len(right) or not x:
        raise ValueError("isotonic_blocks needs as many labels as scores, at least one")
    pairs = sorted(zip((float(v) for v in x), (bool(r) for r in right), strict=True))
    # Equal scores form one block: a map cannot tell them apart.
    blocks: list[list[float]] = []
    for v, r in pairs:
        if blocks and blocks[-1][1] == v:
            blocks[-1][2] += r
            blocks[-1][3] += 1
        else:
            blocks.append([v, v, float(r), 1.0])
    # Neighbours of one share are one block (their shrunk share then rests on all of them);
    # the shrinkage can put a small block above a large one: pooled again.
    blocks = _pool(blocks, lambda b: b[2] / b[3], ties=True)
    blocks = _pool(blocks, lambda b: (b[2] + 1.0) / (b[3] + 2.0), ties=False)
    return [{"x_lo": b[0], "x_hi": b[1], "right": int(b[2]), "n": int(b[3]),
             "p": (b[2] + 1.0) / (b[3] + 2.0)} for b in blocks]


def fit_table(inputs: Sequence[CalibrationInput], right: Sequence[bool], *,
              min_count: int = MIN_COUNT, margin_split_db: float = MARGIN_SPLIT_DB,
              source: str = "") -> dict[str, Any]:
    """The calibration table of labelled attributions: a shrunk isotonic map per stratum that
    holds at least ``min_count`` of them (``"all"`` always)."""
    if len(inputs) != len(right) or not inputs:
        raise ValueError("fit_table needs as many labels as inputs, at least one")
    members: dict[str, list[int]] = {}
    for i, item in enumerate(inputs):
        for key in item.keys(margin_split_db):
            members.setdefault(key, []).append(i)
    strata = {}
    for key, idx in sorted(members.items()):
        if key == "all" or len(idx) >= min_count:
            strata[key] = isotonic_blocks([inputs[i].x for i in idx], [right[i] for i in idx])
    return {"version": 1, "score": "x = log10(1 + -log10 p_noise)", "min_count": min_count,
            "margin_split_db": margin_split_db, "source": source, "strata": strata}


# ------------------------------------------------------------------------------------------------
# the map
# ------------------------------------------------------------------------------------------------
def block_value(blocks: Sequence[Mapping[str, float]], x: float) -> float:
    """The map at ``x``: its block's ``p``; between two blocks linear in ``x``; beyond the
    ends the end block's."""
    if x <= blocks[0]["x_hi"]:
        return float(blocks[0]["p"])
    for lo, hi in zip(blocks, blocks[1:], strict=False):
        if x < hi["x_lo"]:
            span = hi["x_lo"] - lo["x_hi"]
            w = (x - lo["x_hi"]) / span if span > 0 else 1.0
            return float(lo["p"] + w * (hi["p"] - lo["p"]))
        if x <= hi["x_hi"]:
            return float(hi["p"])
    return float(blocks[-1]["p"])


@lru_cache(maxsize=1)
def default_table() -> Mapping[str, Any]:
    """The package's fitted table (:mod:`diagnostics.attribution.calibration_table`), loaded
    once."""
    from diagnostics.attribution.calibration_table import TABLE

    return TABLE


def calibrated_input(item: CalibrationInput, table: Mapping[str, Any] | None = None) -> float:
    """The calibrated probability of a :class:`CalibrationInput`, in (0, 1)."""
    table = default_table() if table is None else table
    strata = table["strata"]
    for key in item.keys(table.get("margin_split_db", MARGIN_SPLIT_DB)):
        if key in strata:
            return block_value(strata[key], item.x)
    raise KeyError("the calibration table has no 'all' stratum")


def calibrated(attribution: Any, *, tachometer: bool,
               table: Mapping[str, Any] | None = None) -> float:
    """The probability that the attributed member is faulty (the contract's ``confidence``).

    Parameters
    ----------
    attribution : Attribution or mapping
        An :class:`~diagnostics.report.Attribution` (its ``method``, ``planet``,
        ``score_log10_p_noise`` or else ``evidence``, and ``unexplained_margin_db`` if it has
        one), or its JSON form.
    tachometer : bool
        The record's speed came from a tachometer (``report.record.speed_source ==
        "tachometer"``).
    table : mapping, optional
        A table of :func:`fit_table`; default the package's.

    Returns
    -------
    float
        In (0, 1), never 1.0: the map's blocks are shrunk (module docstring).
    """
    return calibrated_input(calibration_input(attribution, tachometer=tachometer), table)


# ------------------------------------------------------------------------------------------------
# reliability
# ------------------------------------------------------------------------------------------------
def expected_calibration_error(confidence: Iterable[float], right: Iterable[bool],
                               bins: int = 10) -> float:
    """ECE: ``sum_b (n_b / N) |share right_b - mean confidence_b|`` over ``bins`` equal-width
    bins of [0, 1] (a confidence of exactly 1 in the last), weighted by count (Naeini et al.
    2015)."""
    conf = [float(c) for c in confidence]
    ok = [bool(r) for r in right]
    if len(conf) != len(ok):
        raise ValueError("as many labels as confidences")
    if not conf:
        return 0.0
    sums: dict[int, list[float]] = {}
    for c, r in zip(conf, ok, strict=True):
        b = min(int(c * bins), bins - 1)
        s = sums.setdefault(b, [0.0, 0.0, 0.0])
        s[0] += c
        s[1] += r
        s[2] += 1
    return sum(abs(s[1] / s[2] - s[0] / s[2]) * s[2] for s in sums.values()) / len(conf)
