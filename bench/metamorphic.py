"""Metamorphic relations of the diagnosis: changes of a case that carry no information about the
fault must leave the faulty members it names unchanged.

Run: ``.venv/bin/python bench/metamorphic.py run CASES_DIR [--relations gain,halves] [--seed S]
[--workers W] [-o results.jsonl] [--keep DIR]`` diagnoses every case under ``CASES_DIR`` (a
directory holding ``truth.json``, in the case format of ``bench/populations.py``: ``record.csv``,
``gearset.toml``, optional ``baseline.csv``, ``truth.json``) and each of its variants in process
(``service.usecases.diagnose_source``), writes one JSON line per diagnosed record and one per
verdict, and prints a table per relation (holds / violated / not applicable) with the violations.
``.venv/bin/python bench/metamorphic.py make-independent OUT --count 4 --seed 7`` writes a few
cases of the independent generator (``bench/independent.py``) to run it on.

Each :class:`Relation` makes variants of a case (:meth:`Relation.apply`) and judges the variants'
reports against the original's (:meth:`Relation.expect`): the relations compare the diagnosis
with itself, never with the truth, which only says where a variant cannot be expected to
resolve the fault (the visibility edge of the ideal detector, :data:`LINE_VISIBLE_DB`). The
relations and what each must leave unchanged are in docs/benchmarks.md, "Invariances".
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import tomllib  # noqa: E402
import zlib  # noqa: E402
from collections.abc import Callable, Iterable, Mapping, Sequence  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import dataclass, field, replace  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Literal  # noqa: E402

import numpy as np  # noqa: E402

_BENCH = Path(__file__).resolve().parent
# Run as a script, the bench folder is first on the path, where bench/service.py would hide the
# service package: the checkout's root goes there instead.
if sys.path and Path(sys.path[0]).resolve() == _BENCH:
    sys.path[0] = str(_BENCH.parent)

#: The ideal detector's visibility thresholds (the case format's ``visible``): a fault line this
#: far over the per-bin noise, or a family's summed power this far over it (dB).
LINE_VISIBLE_DB = 12.0
FAMILY_VISIBLE_DB = 20.0
#: Half the record holds half the samples: every line's power over the per-bin noise drops by
#: 10 log10(2) dB.
HALF_LENGTH_DB = 10.0 * math.log10(2.0)
#: A fault whose ideal figures lie this close to a threshold may be seen by one noise draw and
#: missed by another (the spread of a line's power over noise at 12 dB is a few dB).
EDGE_DB = 3.0
#: Gain factors of the ``gain`` relation (log-uniform).
GAIN_RANGE = (0.5, 2.0)
#: Shift of the ``time-shift`` relation, in turns of the reference shaft.
SHIFT_TURNS = (0.1, 0.9)
#: Absolute time offset of the second ``time-shift`` variant (s).
TIME_OFFSET_S = 1000.0
#: A declared known line must lie this many orders from every mesh band.
KNOWN_LINE_CLEARANCE = 3.0
#: Mesh harmonics whose bands a known line must clear (the diagnosis fits up to three).
KNOWN_LINE_HARMONICS = 3
#: The speed refinement without a tachometer moves the speed by up to 3 %: a fixed-frequency
#: line's orders are taken over that range.
SPEED_SPREAD = 0.03
#: What the length check says (diagnostics.diagnosis.check_record_length), warning or refusal.
SHORT_RECORD_TEXT = "revolutions; separating the"

Status = Literal["holds", "violated", "not-applicable"]
Report = dict[str, Any]
Diagnose = Callable[[Path], Report]
Regenerate = Callable[[Path, int], "Path | None"]


class NotApplicableError(Exception):
    """A relation cannot be applied to this case (the message says why)."""


@dataclass(frozen=True)
class Verdict:
    """The outcome of one relation on one case.

    ``status`` is ``"holds"``, ``"violated"`` or ``"not-applicable"``; ``reason`` says why, with
    the members named when they differ; ``variants`` are the variant labels judged.
    """

    relation: str
    status: Status
    reason: str
    case: str = ""
    variants: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {"relation": self.relation, "status": self.status, "reason": self.reason,
                "case": self.case, "variants": list(self.variants)}


# ------------------------------------------------------------------------------------------------
# members of a report
# ------------------------------------------------------------------------------------------------
Member = tuple[str, Any]


def refusal(report: Report) -> str | None:
    """The refusal (or error) message of a report, None for a diagnosis."""
    if "refused" in report:
        return str(report["refused"])
    if "error" in report:
        return f"error: {report['error']}"
    return None


def members(report: Report, *, planets: bool = True) -> list[Member]:
    """The faulty members a report names, sorted: ``(source, planet)`` (a bearing by its name).

    ``planets=False`` drops the planet number ("planet naming aside").
    """
    out = []
    for a in report.get("attributions", ()):
        detail = a.get("bearing") if a.get("source") == "bearing" else a.get("planet")
        out.append((a.get("source"), detail if planets or a.get("source") == "bearing" else None))
    return sorted(out, key=lambda m: (str(m[0]), str(m[1])))


def _fmt(ms: Sequence[Member]) -> str:
    if not ms:
        return "healthy"
    return ", ".join(f"{s} {p}" if p is not None else str(s) for s, p in ms)


def truth_members(truth: Mapping[str, Any]) -> list[Member]:
    return sorted(((m.get("member"), m.get("planet")) for m in truth.get("members", ())),
                  key=lambda m: (str(m[0]), str(m[1])))


def ideal_figures(truth: Mapping[str, Any]) -> tuple[float | None, float | None]:
    """The ideal detector's strongest line and family power (dB over the per-bin noise).

    From the case format's ``ideal_line_db``/``ideal_family_db``, else the independent
    generator's ``ideal`` table; ``None`` where the truth does not say.
    """
    line, family = truth.get("ideal_line_db"), truth.get("ideal_family_db")
    ideal = truth.get("ideal") or {}
    line = ideal.get("strongest_line_db") if line is None else line
    family = ideal.get("family_power_db") if family is None else family
    return (None if line is None else float(line)), (None if family is None else float(family))


def visibility_margin(truth: Mapping[str, Any], loss_db: float = 0.0) -> float | None:
    """dB by which the ideal detector's best figure clears its threshold after ``loss_db``
    (negative: below it); None when the truth gives no figure."""
    line, family = ideal_figures(truth)
    margins = [v - loss_db - t for v, t in ((line, LINE_VISIBLE_DB), (family, FAMILY_VISIBLE_DB))
               if v is not None]
    return max(margins) if margins else None


# ------------------------------------------------------------------------------------------------
# the case on disk
# ------------------------------------------------------------------------------------------------
@dataclass
class CsvRecord:
    """A record of the contract's CSV: its header names and one float column per name."""

    names: list[str]
    columns: dict[str, np.ndarray]

    @classmethod
    def read(cls, path: Path) -> CsvRecord:
        with path.open(encoding="ascii") as fh:
            names = [n.strip() for n in fh.readline().split(",")]
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return cls(names, {n: data[:, i] for i, n in enumerate(names)})

    def write(self, path: Path) -> None:
        # time_s keeps the writers' 12 decimals; every other column 10 significant digits, one
        # more than the generators write, so a column passed through is not rounded again.
        fmt = ["%.12f" if n == "time_s" else "%.10g" for n in self.names]
        data = np.column_stack([self.columns[n] for n in self.names])
        np.savetxt(path, data, fmt=",".join(fmt), header=",".join(self.names), comments="")

    def sliced(self, sl: slice) -> CsvRecord:
        return CsvRecord(list(self.names), {n: c[sl] for n, c in self.columns.items()})

    @property
    def sample_rate_hz(self) -> float:
        t = self.columns["time_s"]
        return (t.size - 1) / float(t[-1] - t[0])


def _record_path(case: Path, stem: str) -> Path | None:
    for ext in (".csv", ".mcap"):
        if (case / f"{stem}{ext}").exists():
            return case / f"{stem}{ext}"
    return None


def _csv(case: Path, stem: str) -> CsvRecord | None:
    path = _record_path(case, stem)
    if path is None:
        return None
    if path.suffix != ".csv":
        raise NotApplicableError(f"{path.name}: the relations rewrite CSV records only")
    return CsvRecord.read(path)


def read_truth(case: Path) -> dict[str, Any]:
    return json.loads((case / "truth.json").read_text())


def read_tables(case: Path) -> dict[str, Any]:
    with (case / "gearset.toml").open("rb") as fh:
        return tomllib.load(fh)


def _toml_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_scalar(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def toml_text(tables: Mapping[str, Any], prefix: str = "") -> str:
    """A TOML document of nested tables and arrays of tables (what a gear-set file holds)."""
    plain = {k: v for k, v in tables.items() if not _is_table(v) and not _is_table_array(v)}
    lines = [f"{k} = {_toml_scalar(v)}" for k, v in plain.items()]
    for k, v in tables.items():
        name = f"{prefix}{k}"
        if _is_table(v):
            lines += ["", f"[{name}]", toml_text(v, f"{name}.")]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{name}]]", toml_text(item, f"{name}.")]
    return "\n".join(lines).strip("\n") + ("\n" if not prefix else "")


def _is_table(v: Any) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list | tuple) and bool(v) and all(isinstance(x, Mapping) for x in v)


def new_case(case: Path, out: Path, relation: str, detail: Mapping[str, Any], *,
             truth_update: Mapping[str, Any] | None = None) -> Path:
    """A fresh variant directory: the original's files copied, ``truth.json`` marked with the
    relation (``variant``) and its parameters (``variant_detail``)."""
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    for f in case.iterdir():
        if f.is_file() and f.name != "truth.json":
            shutil.copy2(f, out / f.name)
    truth = read_truth(case)
    truth.update(truth_update or {})
    truth["variant"] = relation
    truth["variant_detail"] = dict(detail)
    truth["original_case"] = str(case)
    (out / "truth.json").write_text(json.dumps(truth, indent=1, default=str))
    return out


# ------------------------------------------------------------------------------------------------
# the gear set from the TOML only
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DeclaredSet:
    """What the gear-set file says: the reference shaft's speed (Hz) and orders per turn of it."""

    reference_hz: float
    mesh_order: float
    member_orders: tuple[float, ...]
    n_planets: int
    input_per_reference: float

    @classmethod
    def of(cls, tables: Mapping[str, Any]) -> DeclaredSet:
        from diagnostics.kinematics import GearSet, OperatingPoint, member_speeds

        gs = GearSet.model_validate(tables["gearset"])
        speeds = member_speeds(gs, OperatingPoint.model_validate(tables["operating"]))
        orders = gs.reference_orders()
        ref_hz = abs(getattr(speeds, f"{gs.reference_shaft}_hz"))
        return cls(ref_hz, orders.mesh, (orders.sun, orders.ring, orders.planet), gs.n_planets,
                   abs(speeds.input_hz) / ref_hz)

    def mesh_bands(self, harmonics: int = KNOWN_LINE_HARMONICS) -> list[tuple[float, float]]:
        """``l H_m +/- ((2N + 4) + 3 max H_x)`` for l = 1..harmonics (reference-shaft orders):
        the planet-pass spread of the families with margin, and two member orders of
        sidebands with one of margin (the diagnosis's fitted band, docs/diagnostics.md)."""
        half = (2 * self.n_planets + 4) + 3.0 * max(self.member_orders)
        return [(ell * self.mesh_order - half, ell * self.mesh_order + half)
                for ell in range(1, harmonics + 1)]

    def clear_of_bands(self, lo: float, hi: float) -> bool:
        """Whether the order interval [lo, hi] lies :data:`KNOWN_LINE_CLEARANCE` from every band."""
        return all(hi < b_lo - KNOWN_LINE_CLEARANCE or lo > b_hi + KNOWN_LINE_CLEARANCE
                   for b_lo, b_hi in self.mesh_bands())


def unrelated_known_lines(tables: Mapping[str, Any], rng: np.random.Generator
                          ) -> dict[str, Any] | None:
    """A ``[known_lines]`` table whose lines all lie far from the set's mesh bands, or None.

    Mains at 50 or 60 Hz with 3 harmonics when every harmonic's order interval (over the speed
    spread) clears the bands; else a bearing on the input shaft at an order drawn below the
    first band, its 3 harmonics clear of every band.
    """
    decl = DeclaredSet.of(tables)
    for mains in rng.permutation([50.0, 60.0]):
        spans = [(h * mains / (decl.reference_hz * (1 + SPEED_SPREAD)),
                  h * mains / (decl.reference_hz * (1 - SPEED_SPREAD))) for h in (1, 2, 3)]
        if all(decl.clear_of_bands(lo, hi) for lo, hi in spans):
            return {"line_frequency_hz": float(mains), "line_harmonics": 3}
    top = decl.mesh_bands()[0][0] - KNOWN_LINE_CLEARANCE
    for _ in range(50):
        ref_order = float(rng.uniform(1.0, max(1.5, top / 3.0)))
        if all(decl.clear_of_bands(h * ref_order, h * ref_order) for h in (1, 2, 3)):
            return {"bearings": [{"name": "unrelated bearing", "shaft": "input",
                                  "order": round(ref_order / decl.input_per_reference, 6),
                                  "harmonics": 3}]}
    return None


# ------------------------------------------------------------------------------------------------
# the relations' variants
# ------------------------------------------------------------------------------------------------
def _apply_gain(case: Path, out: Path, rng: np.random.Generator, **_: Any) -> list[Path]:
    factor = float(np.exp(rng.uniform(*np.log(GAIN_RANGE))))
    record = _csv(case, "record")
    baseline = _csv(case, "baseline")
    both = baseline is not None
    dest = new_case(case, out / "gain", "gain", {"factor": factor, "baseline_too": both})
    for stem, rec in (("record", record), ("baseline", baseline)):
        if rec is not None:
            rec.columns["acceleration_m_s2"] = rec.columns["acceleration_m_s2"] * factor
            rec.write(dest / f"{stem}.csv")
    return [dest]


def _apply_no_tachometer(case: Path, out: Path, rng: np.random.Generator, **_: Any) -> list[Path]:
    record = _csv(case, "record")
    if record is None or "tachometer_v" not in record.names:
        raise NotApplicableError("the record has no tachometer column")
    dest = new_case(case, out / "no-tachometer", "no-tachometer", {},
                    truth_update={"has_tachometer": False})
    for stem in ("record", "baseline"):
        rec = record if stem == "record" else _csv(case, stem)
        if rec is not None and "tachometer_v" in rec.names:
            rec.names.remove("tachometer_v")
            rec.write(dest / f"{stem}.csv")
    tables = read_tables(case)
    sensor = tables.get("sensor", {})
    # A user without a tachometer declares none of its facts; the mesh frequency stays.
    for key in ("tachometer_shaft", "tachometer_pulses_per_revolution", "planet1_offset_deg"):
        sensor.pop(key, None)
    (dest / "gearset.toml").write_text(toml_text(tables))
    return [dest]


def _apply_time_shift(case: Path, out: Path, rng: np.random.Generator, **_: Any) -> list[Path]:
    record = _csv(case, "record")
    if record is None:
        raise NotApplicableError("no record")
    decl = DeclaredSet.of(read_tables(case))
    turns = float(rng.uniform(*SHIFT_TURNS))
    k = int(round(turns / decl.reference_hz * record.sample_rate_hz))
    shifted = record.sliced(slice(k, None))
    shifted.columns["time_s"] = shifted.columns["time_s"] - shifted.columns["time_s"][0]
    first = new_case(case, out / "time-shift", "time-shift",
                     {"dropped_samples": k, "turns": k / record.sample_rate_hz * decl.reference_hz})
    shifted.write(first / "record.csv")
    offset = new_case(case, out / "time-offset", "time-shift", {"time_offset_s": TIME_OFFSET_S})
    record.columns["time_s"] = record.columns["time_s"] + TIME_OFFSET_S
    record.write(offset / "record.csv")
    return [first, offset]


def _apply_halves(case: Path, out: Path, rng: np.random.Generator, **_: Any) -> list[Path]:
    record = _csv(case, "record")
    if record is None:
        raise NotApplicableError("no record")
    n = record.columns["time_s"].size
    truth = read_truth(case)
    outs = []
    for label, sl in (("first", slice(0, n // 2)), ("second", slice(n // 2, None))):
        half = record.sliced(sl)
        half.columns["time_s"] = half.columns["time_s"] - half.columns["time_s"][0]
        update = {k: truth[k] / 2.0 for k in ("duration_s", "carrier_revolutions") if k in truth}
        dest = new_case(case, out / f"half-{label}", "halves", {"half": label},
                        truth_update=update)
        half.write(dest / "record.csv")
        outs.append(dest)
    return outs


def _apply_known_line(case: Path, out: Path, rng: np.random.Generator, **_: Any) -> list[Path]:
    tables = read_tables(case)
    if "known_lines" in tables:
        raise NotApplicableError("the gear-set file declares known lines already")
    lines = unrelated_known_lines(tables, rng)
    if lines is None:
        raise NotApplicableError("no mains or bearing line clears every mesh band of this set")
    dest = new_case(case, out / "known-line", "known-line", lines)
    (dest / "gearset.toml").write_text(toml_text({**tables, "known_lines": lines}))
    return [dest]


def _apply_reseed(case: Path, out: Path, rng: np.random.Generator, *,
                  regenerate: Regenerate | None = None, **_: Any) -> list[Path]:
    if regenerate is None:
        raise NotApplicableError("no regenerate callback for this generator")
    seed = int(rng.integers(2**31))
    made = regenerate(case, seed)
    if made is None:
        raise NotApplicableError("the generator cannot regenerate this case")
    dest = new_case(made, out / "reseed", "reseed", {"noise_seed": seed})
    if made.resolve() != case.resolve() and made.resolve() != dest.resolve():
        shutil.rmtree(made, ignore_errors=True)
    return [dest]


# ------------------------------------------------------------------------------------------------
# the relations' expectations
# ------------------------------------------------------------------------------------------------
def _compare(name: str, original: Report, variants: Sequence[Report], *,
             planets: bool = True, labels: Sequence[str] = ()) -> Verdict:
    """Holds when every variant names the original's members (planet numbers compared unless
    ``planets`` is False, where a variant's null planet is accepted)."""
    if (msg := refusal(original)) is not None:
        return Verdict(name, "not-applicable", f"the original is not diagnosed: {msg}")
    want = members(original)
    problems = []
    for i, v in enumerate(variants):
        label = labels[i] if i < len(labels) else f"variant {i + 1}"
        if (msg := refusal(v)) is not None:
            problems.append(f"{label} refused: {msg}")
            continue
        got = members(v)
        same = got == want if planets else _same_sources(want, got)
        if not same:
            problems.append(f"{label} names {_fmt(got)}, the original {_fmt(want)}")
    if problems:
        return Verdict(name, "violated", "; ".join(problems))
    return Verdict(name, "holds", f"{_fmt(want)} in every variant")


def _same_sources(want: Sequence[Member], got: Sequence[Member]) -> bool:
    """Same sources; a planet number kept or null, never another one."""
    if [s for s, _ in want] != [s for s, _ in got]:
        return False
    return all(g is None or g == w or s != "planet" for (s, w), (_, g) in zip(want, got,
                                                                              strict=True))


def _labels(variants: Sequence[Report]) -> list[str]:
    return [str(v.get("_variant", f"variant {i + 1}")) for i, v in enumerate(variants)]


def _expect_same(name: str) -> Callable[[Report, list[Report], dict], Verdict]:
    def expect(original: Report, variants: list[Report], truth: dict) -> Verdict:
        return _compare(name, original, variants, labels=_labels(variants))
    return expect


def _expect_no_tachometer(original: Report, variants: list[Report], truth: dict) -> Verdict:
    """The member sources, a planet number kept or null; a member of the original that the
    variant lists as unjudged is not applicable (the held member without a tachometer on both
    records: only the lines' magnitudes can be compared, which do not show its run-out), and
    the relation is not applicable when that leaves nothing to compare. A member a variant
    names that the original does not is a violation still."""
    if refusal(original) is not None or any(refusal(v) is not None for v in variants):
        return _compare("no-tachometer", original, variants, planets=False,
                        labels=_labels(variants))
    unjudged = [{u.get("member"): u.get("reason") for u in v.get("unjudged", ())}
                for v in variants]
    excused = sorted({s for s, _ in members(original) if all(s in u for u in unjudged)})
    if not excused:
        return _compare("no-tachometer", original, variants, planets=False,
                        labels=_labels(variants))
    kept = {**original, "attributions": [a for a in original.get("attributions", ())
                                         if a.get("source") not in excused]}
    why = "; ".join(f"{s} unjudged in the variant ({unjudged[0][s]})" for s in excused)
    verdict = _compare("no-tachometer", kept, variants, planets=False, labels=_labels(variants))
    if verdict.status == "violated":
        return replace(verdict, reason=f"{verdict.reason}; {why}")
    if not members(kept):
        return Verdict("no-tachometer", "not-applicable", why)
    return replace(verdict, reason=f"{verdict.reason}; {why}")


def _is_short(report: Report) -> str | None:
    """Why a half cannot be expected to resolve the families: refused or warned for length."""
    msg = refusal(report)
    if msg is not None and SHORT_RECORD_TEXT in msg:
        return f"refused for length ({msg})"
    for w in report.get("warnings", ()):
        if SHORT_RECORD_TEXT in w:
            return f"warned short ({w})"
    return None


def _expect_halves(original: Report, variants: list[Report], truth: dict) -> Verdict:
    if (msg := refusal(original)) is not None:
        return Verdict("halves", "not-applicable", f"the original is not diagnosed: {msg}")
    healthy = not truth_members(truth)
    if not healthy:
        margin = visibility_margin(truth, HALF_LENGTH_DB)
        if margin is not None and margin < 0:
            return Verdict("halves", "not-applicable",
                           f"the truth's ideal figures less {HALF_LENGTH_DB:.0f} dB are "
                           f"{-margin:.1f} dB under the visibility thresholds")
    labelled = list(zip(_labels(variants), variants, strict=True))
    shorts = {label: _is_short(v) for label, v in labelled}
    # The halves hold the same revolutions: when one is short for the family separation, a
    # refusal of the other (the mesh-line check runs before the length check) may be its too.
    any_short = next((f"{label} {why}" for label, why in shorts.items() if why), None)
    judged, labels, skipped = [], [], []
    for label, v in labelled:
        short = shorts[label] or (any_short if refusal(v) is not None else None)
        if short is not None and not (healthy and refusal(v) is None):
            # A healthy record's half must stay healthy even when it is warned short.
            skipped.append(f"{label}: {short}")
            continue
        judged.append(v)
        labels.append(label)
    if not judged:
        return Verdict("halves", "not-applicable", "; ".join(skipped))
    verdict = _compare("halves", original, judged, labels=labels)
    if skipped:
        verdict = replace(verdict, reason=verdict.reason + " (not judged: " + "; ".join(skipped)
                          + ")")
    return verdict


def _expect_reseed(original: Report, variants: list[Report], truth: dict) -> Verdict:
    margin = visibility_margin(truth)
    if truth_members(truth) and margin is not None and abs(margin) < EDGE_DB:
        return Verdict("reseed", "not-applicable",
                       f"the truth is at the visibility edge ({margin:+.1f} dB from a threshold)")
    return _compare("reseed", original, variants, labels=_labels(variants))


@dataclass(frozen=True)
class Relation:
    """A change of a case and what it must leave unchanged in the diagnosis.

    ``apply(case_dir, out_dir, rng)`` writes the variant cases (same format, ``truth.json`` with
    ``variant`` set) under ``out_dir`` and returns their directories, or raises
    :class:`NotApplicableError`; ``expect(original_report, variant_reports, truth)`` judges them.
    """

    name: str
    description: str
    make: Callable[..., list[Path]] = field(repr=False)
    judge: Callable[[Report, list[Report], dict], Verdict] = field(repr=False)

    def apply(self, case_dir: Path, out_dir: Path, rng: np.random.Generator, *,
              regenerate: Regenerate | None = None) -> list[Path]:
        return self.make(Path(case_dir), Path(out_dir), rng, regenerate=regenerate)

    def expect(self, original_report: Report, variant_reports: list[Report],
               truth: dict) -> Verdict:
        return self.judge(original_report, variant_reports, truth)


RELATIONS: dict[str, Relation] = {r.name: r for r in (
    Relation("gain", "the acceleration multiplied by a factor drawn log-uniformly in x0.5..x2 (the "
             "baseline's too, when there is one): the same members",
             _apply_gain, _expect_same("gain")),
    Relation("no-tachometer", "the tachometer column removed (record and baseline), with the "
             "tachometer's facts in [sensor]; the declared mesh frequency stays: the same member "
             "sources, a planet number kept or null", _apply_no_tachometer,
             _expect_no_tachometer),
    Relation("time-shift", "the first samples dropped, 0.1-0.9 turn of the reference shaft, "
             "time restarted at 0; and the whole record's time moved by +1000 s: the same members",
             _apply_time_shift, _expect_same("time-shift")),
    Relation("halves", "the record cut into its first and second half: the same members in each "
             "half that resolves them (not refused or warned for length, the truth's ideal "
             "figures less 3 dB still visible); a healthy record's halves stay healthy",
             _apply_halves, _expect_halves),
    Relation("known-line", "an unrelated known line declared in gearset.toml (mains 50/60 Hz, 3 "
             "harmonics, or an input-shaft bearing order), > 3 orders from every mesh band: the "
             "same members", _apply_known_line, _expect_same("known-line")),
    Relation("reseed", "the record regenerated with another noise seed (the generator's "
             "regenerate callback): the same members, unless the truth is within 3 dB of the "
             "visibility thresholds", _apply_reseed, _expect_reseed),
)}


# ------------------------------------------------------------------------------------------------
# checking a case
# ------------------------------------------------------------------------------------------------
OnReport = Callable[[Path, str, Report], None]


def check(case_dir: Path | str, diagnose: Diagnose, relations: Iterable[str | Relation] | None = None,
          rng: np.random.Generator | None = None, *, regenerate: Regenerate | None = None,
          out_dir: Path | None = None, original: Report | None = None,
          on_report: OnReport | None = None) -> list[Verdict]:
    """Apply relations to one case, diagnose each variant and judge it.

    Parameters
    ----------
    case_dir : path
        A case directory (bench/populations.py's case format).
    diagnose : callable
        ``diagnose(case_dir) -> report dict``, or ``{"refused": message}`` for a refusal.
    relations : iterable of names or Relation, optional
        Default: every relation of :data:`RELATIONS`.
    rng : numpy Generator, optional
        Draws the relations' parameters; default seeded from the case's name.
    regenerate : callable, optional
        ``regenerate(case_dir, noise_seed) -> Path | None``: the case made again with another
        noise seed (for ``reseed``); without it ``reseed`` is not applicable.
    out_dir : path, optional
        Where the variants are written (kept); default a temporary directory, removed after.
    original : dict, optional
        The original's report when already diagnosed.
    on_report : callable, optional
        Called ``on_report(case_dir, variant_label, report)`` for every diagnosed record
        ("original" first).

    Returns
    -------
    list of Verdict
    """
    case = Path(case_dir)
    chosen = [RELATIONS[r] if isinstance(r, str) else r for r in (relations or RELATIONS)]
    rng = rng if rng is not None else np.random.default_rng(zlib.crc32(str(case).encode()))
    truth = read_truth(case)
    if original is None:
        original = diagnose(case)
    if on_report is not None:
        on_report(case, "original", original)
    scratch = Path(tempfile.mkdtemp(prefix="metamorphic-")) if out_dir is None else Path(out_dir)
    verdicts = []
    try:
        for rel in chosen:
            try:
                variants = rel.apply(case, scratch / rel.name, rng, regenerate=regenerate)
            except NotApplicableError as exc:
                verdicts.append(Verdict(rel.name, "not-applicable", str(exc), str(case)))
                continue
            reports = []
            for v in variants:
                report = dict(diagnose(v))
                label = f"{rel.name}:{v.name}" if v.name != rel.name else rel.name
                report["_variant"] = label
                if on_report is not None:
                    on_report(v, label, report)
                reports.append(report)
            verdict = rel.expect(original, reports, truth)
            verdicts.append(replace(verdict, case=str(case),
                                    variants=tuple(r["_variant"] for r in reports)))
    finally:
        if out_dir is None:
            shutil.rmtree(scratch, ignore_errors=True)
    return verdicts


def diagnose_case(case_dir: Path | str) -> Report:
    """The report of a case through ``service.usecases.diagnose_source`` (in process): the
    record, its ``gearset.toml`` and its baseline when there is one; ``{"refused": message}``
    for an input the diagnosis refuses, ``{"error": ...}`` for anything else."""
    from diagnostics.errors import InputError
    from service.usecases import diagnose_source

    case = Path(case_dir)
    record = _record_path(case, "record")
    baseline = _record_path(case, "baseline")
    try:
        tables = read_tables(case)
        diagnosis = diagnose_source(str(record), tables, baseline=None if baseline is None
                                    else str(baseline), where=str(case / "gearset.toml"))
        return diagnosis.report.model_dump(mode="json")
    except InputError as exc:
        return {"refused": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a crash is a result of the bench, not its end
        return {"error": f"{type(exc).__name__}: {exc}"}


def result_line(case: Path, variant: str, report: Report, truth: Mapping[str, Any]) -> dict[str, Any]:
    """One JSON line of the case format's results for a diagnosed record."""
    msg = refusal(report)
    status = "ok" if msg is None else ("refused" if "refused" in report else "error")
    out: dict[str, Any] = {
        "kind": "result", "case": str(case), "generator": truth.get("generator"),
        "population": truth.get("population"), "variant": variant, "truth": dict(truth),
        "status": status, "refusal": msg}
    if msg is None:
        out["attributions"] = [
            {k: v for k, v in a.items()
             if k in ("source", "planet", "confidence", "method", "modulation", "bearing",
                      "defect") or (isinstance(v, int | float) and not isinstance(v, bool))}
            for a in report.get("attributions", ())]
        out["unjudged"] = [u.get("member") for u in report.get("unjudged", ())]
        out["healthy"] = report.get("healthy")
        out["baseline"] = report.get("baseline")
        out["warnings"] = list(report.get("warnings", ()))
    return out


# ------------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------------
def find_cases(root: Path) -> list[Path]:
    """Every directory under ``root`` (itself included) that holds a truth.json and a record."""
    return sorted(p.parent for p in root.rglob("truth.json")
                  if _record_path(p.parent, "record") is not None)


def _run_case(args: tuple[str, list[str], int, str | None]) -> tuple[list[dict], list[dict]]:
    case_s, relations, seed, keep = args
    case = Path(case_s)
    lines: list[dict] = []

    def on_report(path: Path, label: str, report: Report) -> None:
        lines.append(result_line(case, label, report, read_truth(path)))

    rng = np.random.default_rng([seed, zlib.crc32(case.name.encode())])
    out = None if keep is None else Path(keep) / case.name
    verdicts = check(case, diagnose_case, relations, rng, regenerate=regenerate_case, out_dir=out,
                     on_report=on_report)
    return lines, [v.as_dict() for v in verdicts]


def summary(verdicts: Sequence[Mapping[str, Any]]) -> str:
    """The table per relation (holds / violated / not applicable) and the violations."""
    names = list(dict.fromkeys(v["relation"] for v in verdicts))
    rows = ["| relation | holds | violated | n.a. |", "| --- | --- | --- | --- |"]
    for n in names:
        sel = [v for v in verdicts if v["relation"] == n]
        c = {s: sum(v["status"] == s for v in sel) for s in ("holds", "violated", "not-applicable")}
        rows.append(f"| {n} | {c['holds']} | {c['violated']} | {c['not-applicable']} |")
    bad = [v for v in verdicts if v["status"] == "violated"]
    if bad:
        rows += ["", "Violations:"]
        rows += [f"- {v['relation']} on {v['case']}: {v['reason']}" for v in bad]
    return "\n".join(rows)


def _independent():
    saved = list(sys.path)
    sys.path.append(str(_BENCH))
    import independent
    import independent_generator

    # independent.py puts the bench folder first; bench/service.py must not hide the package.
    sys.path[:] = [*saved, str(_BENCH)]

    return independent, independent_generator


def write_independent_case(spec: Mapping[str, Any], dest: Path, population: str) -> Path:
    """One case of the independent generator (``bench/independent.py``'s spec) in the case
    format; the spec is kept in ``truth.json`` so that the case can be made again."""
    ind, gen = _independent()
    machine, fault, acq = ind.build(dict(spec))
    dest.mkdir(parents=True, exist_ok=True)
    rec = gen.generate(machine, fault, acq, snr_db=spec["snr_db"], with_baseline=spec["baseline"])
    if spec["baseline"]:
        base_acq = gen.Acquisition(**{**acq.__dict__, "seed": spec["baseline_seed"],
                                      "speed_drift": spec["baseline_drift"],
                                      "start_angle_rad": spec["baseline_start_rad"]})
        gen.write_csv(dest / "baseline.csv",
                      gen.generate(machine, None, base_acq, noise_rms=rec.truth["noise_rms_m_s2"]))
    gen.write_csv(dest / "record.csv", rec)
    gen.write_toml(dest / "gearset.toml", gen.gearset_tables(machine, acq))
    ideal = rec.truth["ideal"] or {}
    line, family = ideal.get("strongest_line_db"), ideal.get("family_power_db")
    truth = {
        "generator": "independent", "population": population,
        "members": [] if fault is None else [{"member": fault.member, "planet": fault.planet}],
        "kind": spec["kind"], "held_fault": rec.truth["held_fault"],
        "has_tachometer": acq.tachometer is not None,
        "visible": bool(fault is not None and ((line or -math.inf) >= LINE_VISIBLE_DB
                                               or (family or -math.inf) >= FAMILY_VISIBLE_DB)),
        "ideal_line_db": line, "ideal_family_db": family,
        "sample_rate_hz": acq.sample_rate_hz, "carrier_revolutions": spec["revolutions"],
        "duration_s": spec["revolutions"] / spec["carrier_hz"], "spec": dict(spec)}
    (dest / "truth.json").write_text(json.dumps(truth, indent=1, default=str))
    return dest


def regenerate_case(case_dir: Path, noise_seed: int) -> Path | None:
    """The case made again with another noise seed, for the generators that keep their spec:
    the independent generator (``truth.json`` ``spec``: its ``seed`` draws the record's noise)
    and the blind one (``write_case(spec, directory, noise_seed=...)``, the spec in
    ``truth.json`` or ``../cases.json``); None for any other."""
    case = Path(case_dir)
    truth = read_truth(case)
    dest = Path(tempfile.mkdtemp(prefix="reseed-"))
    if truth.get("generator") == "independent" and "spec" in truth:
        return write_independent_case({**truth["spec"], "seed": noise_seed}, dest,
                                      str(truth.get("population")))
    if truth.get("generator") == "blind":
        spec = truth.get("spec") or _blind_spec(case)
        module = _blind_generator()
        if spec is not None and module is not None:
            module.write_case(spec, dest, noise_seed=noise_seed)
            return dest
    shutil.rmtree(dest, ignore_errors=True)
    return None


def _blind_spec(case: Path) -> dict[str, Any] | None:
    listing = case.parent / "cases.json"
    if not listing.exists():
        return None
    specs = json.loads(listing.read_text())
    specs = specs.get("cases", specs) if isinstance(specs, dict) else specs
    for i, spec in enumerate(specs):
        names = {str(spec.get(k)) for k in ("directory", "name", "id") if isinstance(spec, dict)}
        if case.name in names or (case.name.isdigit() and int(case.name) == i):
            return spec
    return None


def _blind_generator() -> Any:
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "tests" / "oracles" / "blind_generator.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("blind_generator", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="apply the relations to every case under a directory")
    run.add_argument("cases", type=Path)
    run.add_argument("--relations", default=",".join(RELATIONS),
                     help=f"comma-separated, of {', '.join(RELATIONS)}")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--workers", type=int, default=1)
    run.add_argument("-o", "--out", type=Path, default=Path("metamorphic-results.jsonl"))
    run.add_argument("--keep", help="keep the variant cases under this directory")
    make = sub.add_parser("make-independent", help="write cases of the independent generator")
    make.add_argument("out", type=Path)
    make.add_argument("--count", type=int, default=4)
    make.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    if args.command == "make-independent":
        ind, _ = _independent()
        for spec in ind.draw_specs(args.seed, args.count):
            write_independent_case(spec, args.out / f"{spec['index']:06d}",
                                   f"independent-seed{args.seed}")
        return 0
    relations = [r.strip() for r in args.relations.split(",") if r.strip()]
    unknown = [r for r in relations if r not in RELATIONS]
    if unknown:
        p.error(f"unknown relations {unknown}; use {', '.join(RELATIONS)}")
    cases = find_cases(args.cases)
    jobs = [(str(c), relations, args.seed, args.keep) for c in cases]
    verdicts: list[dict] = []
    with args.out.open("w") as fh:
        if args.workers > 1:
            with ProcessPoolExecutor(args.workers) as pool:
                outcomes = pool.map(_run_case, jobs)
        else:
            outcomes = map(_run_case, jobs)
        for lines, case_verdicts in outcomes:
            for line in lines:
                fh.write(json.dumps(line, default=str) + "\n")
            for v in case_verdicts:
                fh.write(json.dumps({"kind": "verdict", **v}) + "\n")
            fh.flush()
            verdicts += case_verdicts
    print(f"{len(cases)} cases, results in {args.out}")
    print(summary(verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
