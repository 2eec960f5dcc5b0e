"""The common outcome table of the two attribution benches (bench/class_table.py)."""

from __future__ import annotations

import pytest

from bench.class_table import Scored, class_row, class_table


def _rec(outcome: str, faulty: bool = True, target: bool = True, ideal: float | None = 15.0,
         n: str = "N=4, ring fixed") -> Scored:
    return Scored({"set": n, "spacing": "equal, sequential", "record length": "short",
                   "fault kind": "planet-own" if faulty else "healthy", "SNR band": "10-20 dB"},
                  faulty, outcome, target, ideal)


def test_a_row_counts_each_outcome_once() -> None:
    """Two correct, a miss in the target region (ideal line 13 dB), a wrong member and a false
    alarm among two healthy records: each lands in its own column, the miss with its ideal
    figure, so a miss can be told from a record that did not hold the fault."""
    recs = [_rec("correct"), _rec("correct"), _rec("missed", ideal=13.0), _rec("wrong member"),
            _rec("false alarm", faulty=False, target=False, ideal=None),
            _rec("healthy", faulty=False, target=False, ideal=None)]
    assert class_row("b", "v", recs) == ["b", "v", "4", "50.0 % (2/4)", "50.0 % (2/4)",
                                         "1 (1 in target; 13 dB)", "1", "1/2", "0"]


def test_benches_share_one_table_row_by_row() -> None:
    """Rows of one class value stand together, one per bench that has records in it."""
    text = class_table({"independent": [_rec("correct")],
                        "project": [_rec("missed", target=False, n="N=3, ring fixed")]}, "set")
    rows = text.splitlines()[2:]
    assert rows[0].startswith("| project | N=3, ring fixed") and rows[1].startswith(
        "| independent | N=4, ring fixed")


def test_an_unknown_outcome_is_refused() -> None:
    """A typo in a bench's scoring must not silently vanish from every column."""
    with pytest.raises(ValueError, match="outcome"):
        _rec("correctly")
