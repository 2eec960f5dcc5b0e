"""Fit the calibration of the attributions' confidence and check it on a population not fitted.

Run::

    python bench/calibrate.py --fit OWN_DIR IND_DIR [--check BLIND_DIR ...] \
        [--table diagnostics/attribution/calibration_table.py] [--no-write-table] \
        [--min-count 30] [--variants] [--write-docs]

Reads the ``results.jsonl`` of ``bench/populations.py run`` in each directory. Every
attribution of a diagnosed case is one labelled example: *right* when its member is one of the
case's faulty members (``truth.members``), the planet number aside (the contract's confidence is
the probability that the member is faulty). The FITTING populations (the project's dynamic model
and the independent generator) give the table (:func:`diagnostics.attribution.calibration.
fit_table`: a shrunk isotonic map per stratum), written as the Python literal
``diagnostics/attribution/calibration_table.py``. The CHECK population (the blind generator, not
used for the fit) measures it.

Printed, for the confidence in the reports (``reported``) and this fit's (``calibrated``), per
population: the expected calibration error (10 equal-width bins, weighted by count), the issue's
bins (< 0.7, 0.7-0.9, 0.9-0.99, >= 0.99) with count and share right, and the wrong members at a
confidence of 0.9 or more. Without ``--check`` each fitting generator is also checked against a
table fitted on the others (leave one generator out), so that a check that was not fitted is
always reported. ``--write-docs`` puts the tables into docs/benchmarks.md's calibration block.
"""

from __future__ import annotations

import argparse
import pprint
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() not in (ROOT, BENCH)]
sys.path.append(str(BENCH))

from populations import machine_line, read_results, true_members, write_docs_block  # noqa: E402

from diagnostics.attribution.calibration import (  # noqa: E402
    calibrated_input,
    calibration_input,
    expected_calibration_error,
    fit_table,
)

TABLE_PATH = ROOT / "diagnostics" / "attribution" / "calibration_table.py"
#: The issue's reliability bins: (label, low, high).
ISSUE_BINS = (("< 0.7", 0.0, 0.7), ("0.7-0.9", 0.7, 0.9), ("0.9-0.99", 0.9, 0.99),
              (">= 0.99", 0.99, 1.01))
HIGH_CONFIDENCE = 0.9


def examples(results: list[dict[str, Any]], variants: bool = False) -> list[dict[str, Any]]:
    """One labelled example per attribution of a diagnosed case."""
    out = []
    for r in results:
        if r["status"] != "ok" or (r["variant"] != "original" and not variants):
            continue
        truth = true_members(r)
        tach = r.get("speed_method") == "tachometer"
        for a in r["attributions"]:
            out.append({"generator": r["generator"], "population": r["population"],
                        "case": r["case"], "input": calibration_input(a, tachometer=tach),
                        "raw": float(a["confidence"]), "right": a["source"] in truth,
                        "source": a["source"], "truth": sorted(truth)})
    return out


def reliability(conf: list[float], right: list[bool]) -> dict[str, Any]:
    """ECE, the issue's bins and the wrong members at high confidence."""
    bins = []
    for label, lo, hi in ISSUE_BINS:
        sel = [r for c, r in zip(conf, right, strict=True) if lo <= c < hi]
        bins.append((label, len(sel), sum(sel)))
    return {"n": len(conf), "right": sum(right),
            "ece": expected_calibration_error(conf, right) if conf else None, "bins": bins,
            "wrong_high": sum(1 for c, r in zip(conf, right, strict=True) if c >= HIGH_CONFIDENCE and not r)}


def _cell(n: int, k: int) -> str:
    return f"{n} ({100.0 * k / n:.0f} % right)" if n else "0"


def table_rows(name: str, ex: list[dict[str, Any]], table: dict[str, Any] | None) -> list[str]:
    rows = []
    right = [e["right"] for e in ex]
    # "reported": the confidence in the report (today 1 - p_noise; once the pipeline calibrates,
    # the table in effect when the cases were diagnosed); "calibrated": this fit's map.
    kinds = [("reported", [e["raw"] for e in ex])]
    if table is not None:
        kinds.append(("calibrated", [calibrated_input(e["input"], table) for e in ex]))
    for kind, conf in kinds:
        rel = reliability(conf, right)
        ece = "-" if rel["ece"] is None else f"{rel['ece']:.3f}"
        rows.append("| " + " | ".join([name, kind, str(rel["n"]), _cell(rel["n"], rel["right"]),
                                       ece, *(_cell(n, k) for _, n, k in rel["bins"]),
                                       str(rel["wrong_high"])]) + " |")
    return rows


HEADER = ["population", "confidence", "attributions", "all", "ECE (10 bins)",
          *(f"conf {label}" for label, _, _ in ISSUE_BINS),
          "wrong at >= 0.9 (wrong member or false alarm)"]


def by_generator(ex: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for e in ex:
        out[f"{e['generator']}/{e['population']}"].append(e)
    return dict(sorted(out.items()))


def report(fit_ex: list[dict[str, Any]], check_ex: list[dict[str, Any]], table: dict[str, Any],
           min_count: int) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + " --- |" * len(HEADER)]
    for name, ex in by_generator(fit_ex).items():
        lines += table_rows(f"{name} (fitted, in sample)", ex, table)
    for name, ex in by_generator(check_ex).items():
        lines += table_rows(f"{name} (CHECK, not fitted)", ex, table)
    gens = sorted({e["generator"] for e in fit_ex})
    if not check_ex and len(gens) > 1:
        # No check population: each fitting generator against a table of the others.
        for g in gens:
            rest = [e for e in fit_ex if e["generator"] != g]
            held = [e for e in fit_ex if e["generator"] == g]
            t = fit_table([e["input"] for e in rest], [e["right"] for e in rest],
                          min_count=min_count)
            lines += [r for r in table_rows(f"{g} (left out of the fit)", held, t)
                      if "| calibrated |" in r]
    strata = ", ".join(f"`{k}` ({sum(b['n'] for b in v)})" for k, v in table["strata"].items())
    lines += ["", f"Strata of the table (attributions fitted): {strata}."]
    return "\n".join(lines)


def write_table(table: dict[str, Any], path: Path) -> None:
    """The table as a Python literal module (package data without a data file)."""
    text = ('"""The fitted calibration table of :mod:`diagnostics.attribution.calibration` '
            '(written by\n``bench/calibrate.py``; do not edit by hand)."""\n\n'
            f"TABLE = {pprint.pformat(table, width=100, sort_dicts=False)}\n")
    path.write_text(text, encoding="utf-8")


def _round_table(table: dict[str, Any]) -> dict[str, Any]:
    for blocks in table["strata"].values():
        for b in blocks:
            b["x_lo"], b["x_hi"], b["p"] = (round(b["x_lo"], 6), round(b["x_hi"], 6),
                                            round(b["p"], 6))
    return table


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--fit", nargs="+", type=Path, required=True,
                   help="population directories (results.jsonl) to fit on")
    p.add_argument("--check", nargs="*", type=Path, default=[],
                   help="population directories to check on (not fitted)")
    p.add_argument("--table", type=Path, default=TABLE_PATH)
    p.add_argument("--no-write-table", action="store_true")
    p.add_argument("--min-count", type=int, default=30)
    p.add_argument("--variants", action="store_true", help="fit on the variants too")
    p.add_argument("--write-docs", action="store_true")
    args = p.parse_args(argv)
    fit_ex = examples(read_results(args.fit), args.variants)
    check_ex = examples(read_results(args.check)) if args.check else []
    if not fit_ex:
        raise SystemExit("no attributions in the fitting populations")
    source = ", ".join(sorted({f"{e['generator']}/{e['population']}" for e in fit_ex}))
    table = _round_table(fit_table([e["input"] for e in fit_ex], [e["right"] for e in fit_ex],
                                   min_count=args.min_count,
                                   source=f"{source}: {len(fit_ex)} attributions"))
    if not args.no_write_table:
        write_table(table, args.table)
        print(f"wrote {args.table}")
    text = report(fit_ex, check_ex, table, args.min_count)
    if args.write_docs:
        write_docs_block("calibration", f"{machine_line()}\n\n{text}")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
