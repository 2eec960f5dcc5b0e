"""One outcome table by record class for both attribution benchmarks (issue 11, item 5).

``bench/independent.py`` (records of the independent kinematic generator) and
``bench/attribution.py`` (the project's simulator records) score their records differently in
detail but say the same things of each: which class it belongs to (gear set, spacing, record
length, fault kind, SNR band), its outcome (``correct``, ``missed``, ``wrong member``, ``false
alarm``, ``healthy``, ``refused``) and what an ideal detector could have seen (the strongest
fault line over the per-bin noise, in dB, and whether it lies in the target region). Each bench
maps its results to :class:`Scored`; :func:`class_table` prints them side by side, one row per
bench and class value, so that a class missed on one bench and found on the other shows.

Columns: faulty records; correct (the attributed members exactly the true one); correct in the
target region (the strongest fault line >= 12 dB over the per-bin noise, or the family's summed
power >= 20 dB); missed (how many lay in the target region, and the median ideal line figure over
the misses); wrong member (any attributed member not the true one); false alarms over healthy
records; refused (non-zero exit or an exception).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from statistics import median

#: The record classes both benches give every record.
CLASS_NAMES = ("set", "spacing", "record length", "fault kind", "SNR band")
OUTCOMES = ("correct", "missed", "wrong member", "false alarm", "healthy", "refused")
HEADER = ["bench", "class", "faulty", "correct", "correct in target",
          "missed (in target; ideal line median)", "wrong member", "false alarm / healthy",
          "refused"]


@dataclass(frozen=True)
class Scored:
    """One scored record.

    Attributes
    ----------
    classes : mapping
        Class name (:data:`CLASS_NAMES`) -> the record's value, e.g. ``{"set": "N=4, ring
        fixed", "SNR band": "10-20 dB", ...}``.
    faulty : bool
        Whether the record holds a fault.
    outcome : str
        One of :data:`OUTCOMES`.
    in_target : bool
        The fault lies in the target region (False for healthy records).
    ideal_line_db : float or None
        The ideal detector's strongest fault line over the per-bin noise (dB), None if unknown.
    """

    classes: Mapping[str, str]
    faulty: bool
    outcome: str
    in_target: bool = False
    ideal_line_db: float | None = None

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome {self.outcome!r} is not one of {OUTCOMES}")


def pct(k: int, n: int) -> str:
    """``k/n`` as a percentage with its counts (``-`` when ``n`` is 0)."""
    return f"{100.0 * k / n:.1f} % ({k}/{n})" if n else "- (0/0)"


def class_row(bench: str, value: str, sel: Sequence[Scored]) -> list[str]:
    """The table's cells for one bench and one class value."""
    faulty = [r for r in sel if r.faulty]
    healthy = [r for r in sel if not r.faulty]
    target = [r for r in faulty if r.in_target]
    missed = [r for r in faulty if r.outcome == "missed"]
    cell = str(len(missed))
    if missed:
        ideal = [r.ideal_line_db for r in missed if r.ideal_line_db is not None]
        cell += f" ({sum(r.in_target for r in missed)} in target"
        cell += f"; {round(median(ideal)):d} dB)" if ideal else ")"
    return [bench, value, str(len(faulty)),
            pct(sum(r.outcome == "correct" for r in faulty), len(faulty)),
            pct(sum(r.outcome == "correct" for r in target), len(target)), cell,
            str(sum(r.outcome == "wrong member" for r in faulty)),
            f"{sum(r.outcome == 'false alarm' for r in healthy)}/{len(healthy)}",
            str(sum(r.outcome == "refused" for r in sel))]


def class_table(benches: Mapping[str, Sequence[Scored]], name: str) -> str:
    """A Markdown table by one record class, every bench's rows for a class value together.

    Parameters
    ----------
    benches : mapping
        Bench label -> its scored records.
    name : str
        The class (one of :data:`CLASS_NAMES`).
    """
    values = sorted({r.classes[name] for recs in benches.values() for r in recs})
    rows = []
    for value in values:
        for bench, recs in benches.items():
            sel = [r for r in recs if r.classes[name] == value]
            if sel:
                rows.append(class_row(bench, value, sel))
    header = [HEADER[0], name, *HEADER[2:]]
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def class_tables(benches: Mapping[str, Sequence[Scored]]) -> str:
    """:func:`class_table` for every class of :data:`CLASS_NAMES`, with headings."""
    return "\n\n".join(f"### By {name}\n\n{class_table(benches, name)}" for name in CLASS_NAMES)
