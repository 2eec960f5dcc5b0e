"""A learned baseline beside the rule-based attribution, on gear sets the model has never seen.

Run: ``.venv/bin/python bench/learned.py [--train DIR --eval DIR] [--work DIR] [--quick]``.

With ``--train`` and ``--eval`` it reads two dataset directories (``sidebands dataset`` output:
recordings and ``manifest.csv``). Without them it writes two itself, in the same layout, under
``--work`` (default ``/tmp/sidebands-learned``; a second run reuses the recordings and the
cached features): random gear sets, drawn once and dealt out so that the training and the
evaluation datasets share none (``TRAIN_SETS`` and ``EVAL_SETS`` of them, ``PER_SET`` records
each, about a quarter healthy, the rest run-outs of every member whose run-out shows as a family
of its own: the sun and the planets with the ring fixed, the ring and the planets with the sun
fixed; a held member's run-out needs a baseline record and is left out, as in the attribution
benchmark's judgeable set).

Each gear set: ``Z_p`` in 17-35, ``Z_s`` in 19-80 (``Z_s != Z_p``), ``Z_r = Z_s + 2 Z_p``, ``N`` in
3-6 equally spaced with ``(Z_s + Z_r)/N`` whole and the planets' tip circles clear of each other,
no two families on the same fractional order; ring fixed (70 %) or sun fixed; families separable
in at most ``MAX_REVOLUTIONS`` revolutions and a quasi-static speed limit (below) of at least
``MIN_SPEED_CAP_HZ`` (else redrawn: short records). Each record: carrier speed uniform between
4 rev/s and the lower of 8 rev/s and the speed that puts the mesh frequency at half the set's
first natural frequency (the quasi-static regime of ``bench/attribution.py``),
run-out 5-40 um ("am+fm", the physical run-out), run-out angle uniform, white noise at an SNR
uniform in 0-30 dB, speed drift up to 2 %, tachometer on, 12.8 kHz, and as many revolutions as
the resolution check asks (times 1.25, at least 24): short records, so the benchmark runs in
minutes.

The model (:class:`diagnostics.learned.model.LearnedAttributor`) is trained on the training
dataset's features and evaluated on the evaluation dataset, which it refuses if a gear set is
shared; the rule-based verdict on the same evaluation records is the report's top attribution
(``healthy`` without one). Prints the counts, both accuracies and confusion matrices, the
per-class recall of each, a cross-validation by record against one by gear set, the model's
permutation importances and a paragraph computed from them; writes them to
``bench/learned-results.md`` (not with ``--quick``) and the model to ``WORK/model.zip``. Exits 0
whatever the outcome.
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    # One thread per worker process (set before numpy loads); not when a test imports this.
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RESULTS_MD = ROOT / "bench" / "learned-results.md"
SEED = 20261217
TRAIN_SETS, EVAL_SETS, PER_SET = 10, 6, 14
QUICK_TRAIN_SETS, QUICK_EVAL_SETS, QUICK_PER_SET = 3, 2, 4
HEALTHY_SHARE = 0.25
SAMPLE_RATE_HZ = 12_800.0
SNR_RANGE_DB = (0.0, 30.0)
RUNOUT_RANGE_UM = (5.0, 40.0)
DRIFT_MAX = 0.02
CARRIER_RANGE_HZ = (4.0, 8.0)
MIN_REVOLUTIONS = 24
#: Gear sets whose records would need more revolutions than this (the 1.25 margin included), or
#: whose quasi-static speed limit is below ``MIN_SPEED_CAP_HZ``, are redrawn: their records
#: would cost the benchmark most of its time.
MAX_REVOLUTIONS = 60
MIN_SPEED_CAP_HZ = 5.0
WORKERS = 2
CLASSES = ("healthy", "sun", "ring", "planet")
MANIFEST_FIELDS = ("index", "file", "status", "error", "fault_member", "fault_planet",
                   "runout_um", "sun_teeth", "planet_teeth", "ring_teeth", "n_planets", "fixed",
                   "carrier_hz", "duration_s", "snr_db", "speed_drift", "phase_deg", "seed")


# ------------------------------------------------------------------------------------------------
# gear sets and record specifications
# ------------------------------------------------------------------------------------------------
def _gearset(table: dict):
    from diagnostics.kinematics import GearSet

    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a tip interference is not a set to draw
        return GearSet(**table)


def _usable(table: dict) -> bool:
    """Assembles, tips clear, every judgeable family on its own fractional order."""
    from diagnostics.attribution.families import MemberOrders, coinciding

    try:
        gs = _gearset(table)
    except Exception:  # noqa: BLE001 - an impossible draw is redrawn
        return False
    orders = MemberOrders.of(gs)
    judge = orders.judgeable
    if "planet" not in judge or len(judge) < 2:
        return False
    fracs = [orders.members[m] % 1.0 for m in judge]
    if any(min(f, 1.0 - f) < 0.02 for f in fracs):
        return False
    return not any(coinciding(orders.members, a, b) for a in judge for b in judge if a < b)


def draw_gearsets(rng: np.random.Generator, count: int) -> list[dict]:
    """``count`` distinct usable gear sets (module docstring)."""
    out: list[dict] = []
    keys = set()
    while len(out) < count:
        zp = int(rng.integers(17, 36))
        zs = int(rng.integers(19, 81))
        n = int(rng.integers(3, 7))
        zr = zs + 2 * zp
        fixed = "ring" if rng.random() < 0.7 else "sun"
        key = (zs, zp, zr, n)
        if zs == zp or (zs + zr) % n or key in keys:
            continue
        table = {"sun_teeth": zs, "planet_teeth": zp, "ring_teeth": zr, "n_planets": n,
                 "fixed": fixed}
        if _usable(table) and _revolutions_needed(table) <= MAX_REVOLUTIONS \
                and _speed_cap_hz(table) >= MIN_SPEED_CAP_HZ:
            keys.add(key)
            out.append(table)
    return out


def _speed_cap_hz(table: dict) -> float:
    """Carrier speed that puts the mesh frequency at half the first natural frequency."""
    from simulator.modes import natural_modes
    from simulator.parameters import resolve_physics

    gs = _gearset(table)
    first = min(m.frequency_hz for m in natural_modes(gs, resolve_physics(gs)) if m.frequency_hz > 0)
    return 0.5 * first / gs.orders("carrier").mesh


def _revolutions_needed(table: dict) -> int:
    """The resolution check of the diagnosis (``check_record_length``) for a gear set."""
    from diagnostics.attribution.families import MemberOrders
    from diagnostics.orders.order_spectrum import required_revolutions
    from diagnostics.settings import DEFAULT_SETTINGS

    orders = MemberOrders.of(_gearset(table))
    fractions = {m: [orders.members[m] % 1.0, (1.0 - orders.members[m] % 1.0) % 1.0]
                 for m in orders.judgeable}
    need = required_revolutions({"healthy grid": [0.0], **fractions}, period=1.0,
                                separation_bins=DEFAULT_SETTINGS.separation_bins)
    return max(MIN_REVOLUTIONS, math.ceil(1.25 * need.whole_revolutions))


def make_specs(rng: np.random.Generator, gearsets: list[dict], per_set: int) -> list[dict]:
    """The labelled records of one dataset (deterministic for the generator's state)."""
    specs: list[dict] = []
    for table in gearsets:
        gs = _gearset(table)
        members = [m for m in ("sun", "ring", "planet") if m != table["fixed"]]
        cap = min(CARRIER_RANGE_HZ[1], _speed_cap_hz(table))
        lo = CARRIER_RANGE_HZ[0]
        revs = _revolutions_needed(table)
        healthy = max(1, round(per_set * HEALTHY_SHARE))
        labels = ["healthy"] * healthy + [members[i % len(members)] for i in range(per_set - healthy)]
        for label in labels:
            fc = float(rng.uniform(lo, cap))
            spec = {"index": len(specs), "gearset": table, "fault_member": label,
                    "fault_planet": int(rng.integers(1, gs.n_planets + 1)) if label == "planet"
                    else None,
                    "runout_um": float(rng.uniform(*RUNOUT_RANGE_UM)) if label != "healthy" else 0.0,
                    "phase_deg": float(rng.uniform(0.0, 360.0)),
                    "carrier_hz": fc, "duration_s": revs / fc,
                    "snr_db": float(rng.uniform(*SNR_RANGE_DB)),
                    "speed_drift": float(rng.uniform(-DRIFT_MAX, DRIFT_MAX)),
                    "seed": int(rng.integers(1, 2**31 - 1))}
            specs.append(spec)
    return specs


# ------------------------------------------------------------------------------------------------
# one record (worker): simulate, add noise, write, diagnose
# ------------------------------------------------------------------------------------------------
def _scenario(spec: dict):
    from simulator.scenario import scenario_from_dict

    gs = _gearset(spec["gearset"])
    faults = []
    if spec["fault_member"] != "healthy":
        fault = {"member": spec["fault_member"], "runout_um": spec["runout_um"],
                 "phase_deg": spec["phase_deg"], "modulation": "am+fm"}
        if spec["fault_planet"] is not None:
            fault["planet"] = spec["fault_planet"]
        faults.append(fault)
    data = {"gearset": spec["gearset"],
            "operating": {"mesh_frequency_hz": spec["carrier_hz"] * gs.orders("carrier").mesh},
            "model": {"convention": "physical", "fm_form": "phase"}, "faults": faults,
            "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": spec["duration_s"],
                       "speed_drift": spec["speed_drift"], "noise_rms_m_s2": 0.0,
                       "tachometer": True}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scenario_from_dict(data)


def file_name(spec: dict) -> str:
    return f"{spec['index']:06d}.mcap"


def run_one(job: tuple[dict, str, str]) -> dict:
    """Write the record (unless it exists) and return its manifest row and its features."""
    import dataclasses

    from diagnostics.learned.dataset import record_features
    from diagnostics.recordings.file_io import write_recording
    from simulator.recording import simulate_recording
    from simulator.sensor import add_noise

    spec, directory, cache = job
    path = Path(directory) / file_name(spec)
    row = {k: spec.get(k) for k in MANIFEST_FIELDS}
    row.update({k: spec["gearset"][k] for k in ("sun_teeth", "planet_teeth", "ring_teeth",
                                                  "n_planets", "fixed")},
               file=path.name, status="ok", error="")
    t0 = time.perf_counter()
    simulated = False
    try:
        scenario = _scenario(spec)
        if not _written(path, scenario):
            clean = simulate_recording(scenario)
            x = np.asarray(clean.acceleration_m_s2)
            noise = float(np.std(x)) / 10.0 ** (spec["snr_db"] / 20.0)
            # The noise is added after the simulation, at an SNR against the clean record's RMS
            # (as bench/attribution.py does); the written scenario says how much.
            table = dict(clean.scenario)
            table["sensor"] = {**table["sensor"], "noise_rms_m_s2": noise}
            write_recording(dataclasses.replace(clean, acceleration_m_s2=add_noise(
                x, noise, spec["seed"]), scenario=table), path)
            simulated = True
    except Exception as exc:  # noqa: BLE001 - a failed record is reported, not fatal
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
        return {"row": row, "result": None, "t": time.perf_counter() - t0, "simulated": simulated}
    key = (row["sun_teeth"], row["planet_teeth"], row["ring_teeth"], row["n_planets"])
    result = record_features(path, spec["fault_member"], key, cache_dir=cache)
    return {"row": row, "result": result, "t": time.perf_counter() - t0, "simulated": simulated}


def _written(path: Path, scenario) -> bool:
    """Whether ``path`` holds the record of ``scenario`` already (a rerun reuses it; a changed
    design, whose index now names another record, is simulated again)."""
    from diagnostics.recordings.file_io import read_recording

    if not path.exists():
        return False
    try:
        written = dict(read_recording(path).scenario or {})
    except Exception:  # noqa: BLE001 - a damaged file is written again
        return False
    wanted = json.loads(scenario.model_dump_json())
    for table in (written, wanted):
        table["sensor"] = {k: v for k, v in (table.get("sensor") or {}).items()
                           if k != "noise_rms_m_s2"}
    return json.dumps(written, sort_keys=True) == json.dumps(wanted, sort_keys=True)


def write_dataset(directory: Path, specs: list[dict], cache: Path, workers: int) -> int:
    """Write (or complete) a dataset directory: recordings and ``manifest.csv``; returns the
    number of recordings simulated (the others were there already)."""
    directory.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    simulated = 0
    t0 = time.perf_counter()
    jobs = [(s, str(directory), str(cache)) for s in specs]
    with ProcessPoolExecutor(workers) as pool:
        for i, out in enumerate(pool.map(run_one, jobs), 1):
            rows.append(out["row"])
            simulated += out["simulated"]
            if i % 10 == 0 or i == len(jobs):
                print(f"  {directory.name}: {i}/{len(jobs)} records, "
                      f"{time.perf_counter() - t0:.0f} s", flush=True)
    rows.sort(key=lambda r: r["index"])
    tmp = directory / "manifest.csv.tmp"
    with tmp.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, MANIFEST_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(directory / "manifest.csv")
    return simulated


def read_features(directory: Path, cache: Path, workers: int):
    """Features of every recording of a dataset directory, on ``workers`` processes."""
    from diagnostics.learned.dataset import DatasetFeatures, dataset_records

    records = dataset_records(directory)
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(_features_job, [(str(p), lab, key, str(cache))
                                                for p, lab, key in records]))
    return DatasetFeatures.of(results)


def _features_job(job: tuple) -> object:
    from diagnostics.learned.dataset import record_features

    path, label, key, cache = job
    return record_features(path, label, tuple(key), cache_dir=cache)


# ------------------------------------------------------------------------------------------------
# scoring
# ------------------------------------------------------------------------------------------------
def confusion(truth: list[str], predicted: list[str]) -> dict[tuple[str, str], int]:
    return Counter(zip(truth, predicted, strict=True))


def table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    fmt = "| " + " | ".join(f"{{:{w}}}" for w in widths) + " |"
    lines = [fmt.format(*header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    lines += [fmt.format(*[str(c) for c in r]) for r in rows]
    return "\n".join(lines)


def confusion_table(truth: list[str], predicted: list[str]) -> str:
    cm = confusion(truth, predicted)
    cols = list(CLASSES) + (["refused"] if "refused" in predicted else [])
    rows = [[t] + [str(cm.get((t, p), 0)) for p in cols] for t in CLASSES if t in truth]
    return table(["true \\ predicted"] + cols, rows)


def recall(truth: list[str], predicted: list[str], cls: str) -> tuple[int, int]:
    sel = [p for t, p in zip(truth, predicted, strict=True) if t == cls]
    return sum(p == cls for p in sel), len(sel)


def pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:5.1f} % ({k}/{n})" if n else "  -  (0/0)"


def explain(truth: list[str], rule: list[str], learned: list[str], snr: list[float],
            leaning: list[str]) -> str:
    """Where each wins, by class and by SNR band, and the likely reason, from the numbers."""
    parts = []
    for cls in CLASSES:
        kr, n = recall(truth, rule, cls)
        kl, _ = recall(truth, learned, cls)
        if not n:
            continue
        if kr == kl:
            parts.append(f"{cls}: a tie ({kr}/{n})")
        else:
            who = "the rules" if kr > kl else "the learned model"
            parts.append(f"{cls}: {who} ({kr}/{n} rules, {kl}/{n} learned)")
    # Where the wins fall: records one gets right and the other wrong, by SNR band.
    only_rule = [s for t, r, lab, s in zip(truth, rule, learned, snr, strict=True)
                 if r == t and lab != t]
    only_learned = [s for t, r, lab, s in zip(truth, rule, learned, snr, strict=True)
                    if lab == t and r != t]
    fa_rule = sum(t == "healthy" and r != "healthy" for t, r in zip(truth, rule, strict=True))
    fa_learned = sum(t == "healthy" and p != "healthy" for t, p in zip(truth, learned, strict=True))
    miss_rule = sum(t != "healthy" and r == "healthy" for t, r in zip(truth, rule, strict=True))
    miss_learned = sum(t != "healthy" and p == "healthy" for t, p in zip(truth, learned,
                                                                       strict=True))
    swap_rule = sum(t != "healthy" and r not in ("healthy", t) for t, r in zip(truth, rule,
                                                                               strict=True))
    swap_learned = sum(t != "healthy" and p not in ("healthy", t) for t, p in zip(truth, learned,
                                                                                  strict=True))

    def median(v: list[float]) -> str:
        return f"median SNR {np.median(v):.1f} dB" if v else "none"

    text = ("Per class (recall): " + "; ".join(parts) + ". "
            f"Records only the rules get right: {len(only_rule)} ({median(only_rule)}); "
            f"only the learned model: {len(only_learned)} ({median(only_learned)}). "
            f"False alarms on healthy records: rules {fa_rule}, learned {fa_learned}; "
            f"faults missed (called healthy): rules {miss_rule}, learned {miss_learned}; "
            f"faults given to the wrong member: rules {swap_rule}, learned {swap_learned}. ")
    if miss_rule > miss_learned:
        text += ("The learned model finds faults the rules' detector leaves below its threshold: "
                 "it draws its own boundary in the features it leans on most ("
                 + ", ".join(leaning) + "), below the thresholds the rules require of every "
                 "family. ")
    if fa_learned > fa_rule:
        text += ("That sensitivity costs false alarms: the rules' threshold is set from the "
                 "noise statistics (a false-alarm rate by design), the model's only from the "
                 "training examples, which do not cover these gear sets' noise floors. ")
    if swap_learned > swap_rule:
        text += ("The model confuses members more often: which member's family a line belongs "
                 "to is set by the tooth counts, and the rules compute it exactly for any gear "
                 "set, while the model learned the member features of a handful of gear sets. ")
    if miss_learned > miss_rule:
        text += ("The model misses faults the rules detect: a detection threshold transfers "
                 "across gear sets, a learned boundary fitted on other gear sets may not. ")
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, help="a training dataset directory")
    parser.add_argument("--eval", type=Path, help="an evaluation dataset directory")
    parser.add_argument("--work", type=Path, default=Path("/tmp/sidebands-learned"))
    parser.add_argument("--quick", action="store_true", help="a few records, for a smoke run")
    parser.add_argument("--workers", type=int, default=WORKERS)
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--output", type=Path, default=None,
                        help=f"write the tables there too (default: {RESULTS_MD.name} beside this "
                        "script, except with --quick)")
    args = parser.parse_args(argv)

    from diagnostics.learned.model import LearnedAttributor

    t0 = time.perf_counter()
    cache = args.work / "feature-cache"
    if (args.train is None) != (args.eval is None):
        parser.error("give both --train and --eval, or neither")
    if args.train is None:
        n_train, n_eval, per = ((QUICK_TRAIN_SETS, QUICK_EVAL_SETS, QUICK_PER_SET) if args.quick
                                else (TRAIN_SETS, EVAL_SETS, PER_SET))
        rng = np.random.default_rng(args.seed)
        sets = draw_gearsets(rng, n_train + n_eval)
        tag = "quick" if args.quick else "full"
        train_dir, eval_dir = args.work / f"{tag}-train", args.work / f"{tag}-eval"
        print(f"writing the datasets under {args.work} ({n_train} training and {n_eval} "
              f"evaluation gear sets, {per} records each)", flush=True)
        simulated = write_dataset(train_dir, make_specs(rng, sets[:n_train], per), cache,
                                  args.workers)
        simulated += write_dataset(eval_dir, make_specs(rng, sets[n_train:], per), cache,
                                   args.workers)
    else:
        train_dir, eval_dir = args.train, args.eval
        simulated = 0
    train = read_features(train_dir, cache, args.workers)
    evaluation = read_features(eval_dir, cache, args.workers)
    t_data = time.perf_counter() - t0

    model = LearnedAttributor.train(train.features, train.labels, train.gear_sets, seed=args.seed)
    model.check_unseen(evaluation.gear_sets, str(eval_dir))
    args.work.mkdir(parents=True, exist_ok=True)
    model.save(args.work / "model.zip")
    model = LearnedAttributor.load(args.work / "model.zip")
    learned = model.predict(evaluation.features)
    truth, rule = list(evaluation.labels), list(evaluation.rule)
    snr = _snr_of(eval_dir, evaluation.files)

    def sets_of(d) -> str:
        return ", ".join("/".join(str(v) for v in g[:3]) + f" N={g[3]}" for g in sorted(set(d.gear_sets)))

    out = ["# Learned baseline\n",
           f"Training: {len(train.labels)} records of {len(set(train.gear_sets))} gear sets "
           f"({dict(sorted(Counter(train.labels).items()))}; {len(train.refused)} refused by the "
           f"diagnosis) from {train_dir}: {sets_of(train)}.\n",
           f"Evaluation: {len(truth)} records of {len(set(evaluation.gear_sets))} other gear sets "
           f"({dict(sorted(Counter(truth).items()))}; {len(evaluation.refused)} refused) from "
           f"{eval_dir}: {sets_of(evaluation)}. No evaluation gear set is in the training "
           "(checked).\n",
           f"Wall time {time.perf_counter() - t0:.0f} s with {args.workers} workers ({t_data:.0f} s "
           f"of it making and reading the datasets; {simulated} recordings simulated in this "
           "run, the others and their features reused from the work folder).\n",
           f"Accuracy on the evaluation records: rules {pct(sum(map(str.__eq__, truth, rule)), len(truth))}, "
           f"learned {pct(sum(map(str.__eq__, truth, learned)), len(truth))}.\n",
           "## Rule-based attribution (top attribution, or healthy)\n",
           confusion_table(truth, rule) + "\n",
           "## Learned model (gradient boosting on the diagnosis features)\n",
           confusion_table(truth, learned) + "\n",
           "## Recall by class\n",
           table(["class", "rules", "learned"],
                 [[c, pct(*recall(truth, rule, c)), pct(*recall(truth, learned, c))]
                  for c in CLASSES if c in truth]) + "\n"]
    if snr:
        edges = [0.0, 10.0, 20.0, 30.0]
        rows = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            idx = [i for i, s in enumerate(snr) if lo <= s < hi or (hi == edges[-1] and s == hi)]
            rows.append([f"{lo:g}-{hi:g} dB",
                         pct(sum(truth[i] == rule[i] for i in idx), len(idx)),
                         pct(sum(truth[i] == learned[i] for i in idx), len(idx))])
        out += ["## Accuracy by SNR band\n", table(["SNR", "rules", "learned"], rows) + "\n"]
    ranked = importance(model, evaluation.features, truth, args.seed)
    by_record, by_set = cross_validation(train, args.seed)
    spread = 100 * math.sqrt(by_set * (1 - by_set) / max(len(train.labels), 1))
    noise = f"the folds' sampling noise (+/- {spread:.1f} points)"
    if abs(by_record - by_set) * 100 < 2 * spread:
        verdict = (f"within {noise}: these features carry little of a gear set's identity, so the "
                   "split guards against a leak this feature set does not show")
    else:
        verdict = f"more than {noise}: records of one gear set are not independent examples"
    out += ["## Split by record against split by gear set\n",
            f"Five-fold cross-validation of the same model on the training dataset: "
            f"{100 * by_record:.1f} % when the folds are drawn by record (a gear set's records on "
            f"both sides of a fold), {100 * by_set:.1f} % when they are drawn by gear set "
            f"(scikit-learn's `GroupKFold`); in-sample accuracy "
            f"{100 * np.mean(np.array(model.predict(train.features)) == np.array(train.labels)):.1f} %. "
            f"The difference is {verdict}.\n"]
    out += ["## What the model leans on\n",
            "Permutation importance on the evaluation records (scikit-learn's "
            "`permutation_importance`, 20 repeats: the accuracy lost when one feature's values "
            "are shuffled among the records), the eight largest:\n",
            table(["feature", "accuracy lost"],
                  [[n, f"{m:+.3f} +/- {s:.3f}"] for n, m, s in
                   ranked[:8]]) + "\n"]
    out += ["## Where each wins\n", explain(truth, rule, learned, snr or [math.nan] * len(truth),
                                             [n for n, _, _ in ranked[:3]])
            + "\n"]
    text = "\n".join(out)
    print(text)
    output = args.output or (None if args.quick else RESULTS_MD)
    if output is not None:
        output.write_text(text)
    return 0


def cross_validation(train, seed: int) -> tuple[float, float]:
    """Mean accuracy of five-fold cross-validation by record and by gear set."""
    from sklearn.model_selection import GroupKFold, StratifiedKFold

    from diagnostics.learned.model import LearnedAttributor

    x, y = train.features, np.asarray(train.labels, dtype=object)
    groups = [str(g) for g in train.gear_sets]

    def score(splits) -> float:
        right = 0
        for tr, te in splits:
            m = LearnedAttributor.train(x[tr], y[tr], [train.gear_sets[i] for i in tr], seed=seed)
            right += int(np.sum(np.array(m.predict(x[te]), dtype=object) == y[te]))
        return right / len(y)

    by_record = score(StratifiedKFold(5, shuffle=True, random_state=seed).split(x, y))
    by_set = score(GroupKFold(5).split(x, y, groups))
    return by_record, by_set


def importance(model, features: np.ndarray, truth: list[str], seed: int) -> list[tuple]:
    """``(feature, mean, std)`` of the permutation importance, largest first."""
    from sklearn.inspection import permutation_importance

    result = permutation_importance(model.estimator, features, np.asarray(truth, dtype=object),
                                    n_repeats=20, random_state=seed, scoring="accuracy")
    order = np.argsort(result.importances_mean)[::-1]
    return [(model.feature_names[i], float(result.importances_mean[i]),
             float(result.importances_std[i])) for i in order]


def _snr_of(directory: Path, files: tuple[str, ...]) -> list[float]:
    """Each evaluation record's SNR from the manifest (``snr_db``), when it has that column."""
    with (directory / "manifest.csv").open(newline="") as fh:
        rows = {str(directory / r["file"]): r for r in csv.DictReader(fh)}
    try:
        return [float(rows[f]["snr_db"]) for f in files]
    except (KeyError, ValueError):
        return []


if __name__ == "__main__":
    raise SystemExit(main())
