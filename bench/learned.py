"""A learned baseline beside the rule-based attribution, on gear sets the model has never seen.

Run: ``.venv/bin/python bench/learned.py [--train DIR ... --eval DIR ...] [--work DIR] [--quick]``.

With ``--train`` and ``--eval`` it reads dataset directories, each the output of ``sidebands
dataset`` (recordings and their manifest) or a folder of such outputs, and takes every label
from their manifests. Without them it writes its own through the same generator
(``simulator.dataset.generate_dataset``, the code ``sidebands dataset`` runs), on one local Dask
cluster of ``--workers`` processes, under ``--work`` (default ``/tmp/sidebands-learned``): one
dataset spec per gear set (``gearset_spec``), written to ``WORK/full/train/NN-ZS-ZP-ZR-N`` and
``WORK/full/eval/...``. A second run reuses the recordings (the generator's done markers) and the
cached features.

Population (``population_specs``): random gear sets, drawn once and dealt out so that the
training and the evaluation datasets share none (``TRAIN_SETS`` and ``EVAL_SETS`` of them,
``PER_SET`` records each). Each gear set: ``Z_p`` in 17-35, ``Z_s`` in 19-80 (``Z_s != Z_p``),
``Z_r = Z_s + 2 Z_p``, ``N`` in 3-6 equally spaced with ``(Z_s + Z_r)/N`` whole and the planets'
tip circles clear of each other, no two families on the same fractional order; ring fixed (70 %)
or sun fixed; families separable in at most ``MAX_REVOLUTIONS`` revolutions and a quasi-static
speed limit (below) of at least ``MIN_SPEED_CAP_HZ`` (else redrawn: short records). Its spec
fixes the gear set and draws, per record: healthy for exactly a quarter (``healthy_fraction``),
the others a run-out of a member whose run-out shows as a family of its own (two fault kinds of
equal weight: the sun or the ring, whichever turns, and a planet, any of them; a held member's
run-out needs a baseline record and is left out, as in the attribution benchmark's judgeable
set); run-out 5-40 um ("am+fm", the physical run-out), run-out angle uniform; carrier speed
uniform between 4 rev/s and the lower of 8 rev/s and the speed that puts the mesh frequency at
half the set's first natural frequency (the quasi-static regime of ``bench/attribution.py``);
speed drift up to 2 %; tachometer on; 12.8 kHz; a duration that holds, at 4 rev/s, as many
revolutions as the resolution check asks (times 1.25, at least 24), so every record holds at
least those (short records: the benchmark runs in minutes); white noise of an RMS drawn from 31
levels 0, 1, ..., 30 dB below the RMS of a noise-free pilot record of the set at the geometric
middle of its speed range (``pilot_rms``). The acceleration grows about as the square of the
speed, so a record's SNR spreads up to 6 dB either side of its drawn level; the tables use each
record's measured SNR, the RMS of its acceleration without the noise over the noise RMS
(``record_snr_db``: ``var(x) - sigma^2`` over ``sigma^2``, the manifest's ``noise_rms_m_s2``),
which needs no pilot and works on any dataset.

The model (:class:`diagnostics.learned.model.LearnedAttributor`) is trained on the training
datasets' features and evaluated on the evaluation datasets; the manifests' gear sets are checked
to be disjoint before any record is diagnosed, and the model refuses an evaluation on a gear set
it was trained on. The rule-based verdict on the same evaluation records is the report's top
attribution (``healthy`` without one). Prints the counts, both accuracies and confusion matrices,
the per-class recall of each, a cross-validation by record against one by gear set, the model's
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
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor  # noqa: E402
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
#: Noise levels below the pilot record's RMS, dB (one drawn per record).
NOISE_LEVELS_DB = tuple(float(v) for v in range(0, 31))
RUNOUT_RANGE_UM = (5.0, 40.0)
DRIFT_MAX = 0.02
CARRIER_RANGE_HZ = (4.0, 8.0)
MIN_REVOLUTIONS = 24
#: Gear sets whose records would need more revolutions than this (the 1.25 margin included), or
#: whose quasi-static speed limit is below ``MIN_SPEED_CAP_HZ``, are redrawn: their records
#: would cost the benchmark most of its time.
MAX_REVOLUTIONS = 60
MIN_SPEED_CAP_HZ = 5.0
#: The pilot record's length (s): long enough for a stable RMS, short enough to cost nothing.
PILOT_DURATION_S = 0.5
WORKERS = 2
CLASSES = ("healthy", "sun", "ring", "planet")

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


# ------------------------------------------------------------------------------------------------
# the population: one dataset spec per gear set, through the project's generator
# ------------------------------------------------------------------------------------------------
def _group_seed(seed: int, *path: int) -> int:
    """The dataset seed of one gear set's spec (split 0 training, 1 evaluation; the set's
    position), independent of the other specs."""
    return int(np.random.SeedSequence([seed, *path]).generate_state(2, np.uint64)[0] >> 1)


def _carrier_range_hz(table: dict) -> tuple[float, float]:
    """The set's carrier-speed range, rev/s: 4 rev/s to the lower of 8 rev/s and the cap."""
    return CARRIER_RANGE_HZ[0], min(CARRIER_RANGE_HZ[1], _speed_cap_hz(table))


def pilot_rms(table: dict) -> float:
    """RMS of a noise-free healthy record of the set at the geometric middle of its speed
    range (m/s^2, mean removed): the reference of its noise levels."""
    from simulator.recording import simulate_recording
    from simulator.scenario import scenario_from_dict

    lo, hi = _carrier_range_hz(table)
    data = {"gearset": table,
            "operating": {"mesh_frequency_hz": math.sqrt(lo * hi)
                          * _gearset(table).orders("carrier").mesh},
            "model": {"convention": "physical", "fm_form": "phase"}, "faults": [],
            "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ, "duration_s": PILOT_DURATION_S,
                       "noise_rms_m_s2": 0.0, "tachometer": True}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = scenario_from_dict(data)
    return float(np.std(np.asarray(simulate_recording(scenario).acceleration_m_s2)))


def gearset_spec(table: dict, count: int, seed: int, reference_rms: float):
    """The dataset spec of ``count`` records of one gear set (module docstring), validated by
    ``simulator.dataset.dataset_spec_from_dict``: the gear set fixed, the rest drawn."""
    from simulator.dataset import dataset_spec_from_dict

    lo, hi = _carrier_range_hz(table)
    mesh_order = _gearset(table).orders("carrier").mesh
    central = next(m for m in ("sun", "ring") if m != table["fixed"])
    runout = {"runout_um": {"range": list(RUNOUT_RANGE_UM)},
              "phase_deg": {"range": [0.0, 360.0]}, "modulation": "am+fm"}
    data = {
        "dataset": {"count": count, "seed": seed, "healthy_fraction": HEALTHY_SHARE},
        "gearset": dict(table),
        "operating": {"mesh_frequency_hz": {"range": [lo * mesh_order, hi * mesh_order]}},
        "model": {"convention": "physical", "fm_form": "phase"},
        "faults": [{"member": central, **runout}, {"member": "planet", "planet": "any", **runout}],
        "sensor": {"sample_rate_hz": SAMPLE_RATE_HZ,
                   "duration_s": _revolutions_needed(table) / CARRIER_RANGE_HZ[0],
                   "speed_drift": {"range": [-DRIFT_MAX, DRIFT_MAX]},
                   "noise_rms_m_s2": {"choice": [reference_rms * 10.0 ** (-db / 20.0)
                                                 for db in NOISE_LEVELS_DB]},
                   "tachometer": True},
    }
    return dataset_spec_from_dict(data, f"gear set {_set_name(table)}")


def _set_name(table: dict) -> str:
    return "-".join(str(table[k]) for k in ("sun_teeth", "planet_teeth", "ring_teeth",
                                            "n_planets"))


def population_specs(seed: int, quick: bool, reference=pilot_rms) -> dict[str, list[tuple]]:
    """``{"train": [(name, spec), ...], "eval": [...]}``: the gear sets drawn once from ``seed``
    and dealt out, so the two splits share none; ``reference(table)`` gives a set's pilot RMS."""
    n_train, n_eval, per = ((QUICK_TRAIN_SETS, QUICK_EVAL_SETS, QUICK_PER_SET) if quick
                            else (TRAIN_SETS, EVAL_SETS, PER_SET))
    sets = draw_gearsets(np.random.default_rng(seed), n_train + n_eval)
    out: dict[str, list[tuple]] = {"train": [], "eval": []}
    for i, table in enumerate(sets):
        split = 0 if i < n_train else 1
        name = f"{i:02d}-{_set_name(table)}"
        spec = gearset_spec(table, per, _group_seed(seed, split, i), reference(table))
        out["train" if split == 0 else "eval"].append((name, spec))
    return out


def write_datasets(jobs: list[tuple[object, Path]], workers: int) -> tuple[int, int]:
    """Make (or complete) every ``(spec, directory)`` with the generator on one local Dask
    cluster of ``workers`` processes, several specs at a time so no worker waits on another's
    last record. Returns (recordings written by this run, recordings failed)."""
    from simulator.dataset import dask_client, generate_dataset

    t0 = time.perf_counter()
    written = failed = 0
    with dask_client(workers=workers) as client, ThreadPoolExecutor(workers + 1) as pool:
        futures = [pool.submit(generate_dataset, spec, directory, client=client)
                   for spec, directory in jobs]
        for i, future in enumerate(futures, 1):
            result = future.result()
            written += result.written
            failed += result.failed
            print(f"  {result.directory.parent.name}/{result.directory.name}: "
                  f"{result.written} written, {result.skipped} reused, {result.failed} failed "
                  f"({i}/{len(jobs)} datasets, {time.perf_counter() - t0:.0f} s)", flush=True)
    return written, failed


# ------------------------------------------------------------------------------------------------
# reading datasets: labels from the manifests, features from the diagnosis
# ------------------------------------------------------------------------------------------------
def dataset_dirs(paths: list[Path]) -> list[Path]:
    """The dataset directories of ``paths``: each one that has a manifest, or, for a folder of
    datasets, its sub-folders that do (sorted)."""
    from diagnostics.errors import InputError

    out: list[Path] = []
    for path in paths:
        if (path / "manifest.csv").is_file():
            out.append(path)
            continue
        subs = sorted(p for p in path.iterdir() if (p / "manifest.csv").is_file()) \
            if path.is_dir() else []
        if not subs:
            raise InputError("neither a dataset (no manifest.csv) nor a folder of datasets: give "
                             "the output of `sidebands dataset`", str(path))
        out.extend(subs)
    return out


def manifest_gear_sets(directories: list[Path]) -> set[tuple[int, ...]]:
    """The gear sets ``(sun, planet, ring teeth, planets)`` the manifests list (rows ``ok``)."""
    from diagnostics.learned.dataset import gear_set_of, read_manifest

    return {gear_set_of(row) for d in directories for row in read_manifest(d)
            if row["status"] == "ok"}


def record_snr_db(path: str, noise_rms_m_s2: float) -> float:
    """A record's SNR, dB: the RMS of its acceleration without the added white noise over the
    noise RMS, ``10 log10((var(x) - sigma^2) / sigma^2)`` (the noise is independent of the
    signal, so their variances add). ``inf`` without noise; ``-inf`` when the record's variance
    is not above the noise's."""
    from diagnostics.recordings.file_io import read_recording

    if noise_rms_m_s2 <= 0.0:
        return math.inf
    var = float(np.var(np.asarray(read_recording(path).acceleration_m_s2)))
    signal = var - noise_rms_m_s2 ** 2
    return 10.0 * math.log10(signal / noise_rms_m_s2 ** 2) if signal > 0.0 else -math.inf


def read_features(directories: list[Path], cache: Path, workers: int):
    """Features of every ``ok`` recording of the datasets, on ``workers`` processes, and each
    usable record's measured SNR (``record_snr_db``), in the order of the features."""
    from diagnostics.learned.dataset import DatasetFeatures, dataset_records, read_manifest

    jobs = []
    for directory in directories:
        noise = {str(directory / r["file"]): float(r["noise_rms_m_s2"] or 0.0)
                 for r in read_manifest(directory)}
        jobs += [(str(p), lab, key, str(cache), noise[str(p)])
                 for p, lab, key in dataset_records(directory)]
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(_features_job, jobs))
    data = DatasetFeatures.of([r for r, _ in results])
    snr = dict((r.file, s) for r, s in results)
    return data, [snr[f] for f in data.files]


def _features_job(job: tuple) -> tuple:
    from diagnostics.learned.dataset import record_features

    path, label, key, cache, noise = job
    return record_features(path, label, tuple(key), cache_dir=cache), record_snr_db(path, noise)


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
    parser.add_argument("--train", type=Path, nargs="+",
                        help="training datasets (`sidebands dataset` outputs, or folders of them)")
    parser.add_argument("--eval", type=Path, nargs="+", help="evaluation datasets (the same)")
    parser.add_argument("--work", type=Path, default=Path("/tmp/sidebands-learned"))
    parser.add_argument("--quick", action="store_true", help="a few records, for a smoke run")
    parser.add_argument("--workers", type=int, default=WORKERS)
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--output", type=Path, default=None,
                        help=f"write the tables there too (default: {RESULTS_MD.name} beside this "
                        "script, except with --quick)")
    args = parser.parse_args(argv)

    from diagnostics.learned.dataset import check_disjoint
    from diagnostics.learned.model import LearnedAttributor

    t0 = time.perf_counter()
    cache = args.work / "feature-cache"
    if (args.train is None) != (args.eval is None):
        parser.error("give both --train and --eval, or neither")
    if args.train is None:
        root = args.work / ("quick" if args.quick else "full")
        specs = population_specs(args.seed, args.quick)
        jobs = [(spec, root / split / name) for split in ("train", "eval")
                for name, spec in specs[split]]
        print(f"writing the datasets under {root} with the dataset generator "
              f"({len(specs['train'])} training and {len(specs['eval'])} evaluation gear sets, "
              f"one spec each, {jobs[0][0].dataset.count} records each)", flush=True)
        simulated, failed = write_datasets(jobs, args.workers)
        train_paths, eval_paths = [root / "train"], [root / "eval"]
    else:
        train_paths, eval_paths = args.train, args.eval
        simulated = failed = 0
    train_dirs, eval_dirs = dataset_dirs(train_paths), dataset_dirs(eval_paths)
    # The split by gear set, from the manifests, before any record is diagnosed.
    check_disjoint(sorted(manifest_gear_sets(train_dirs)), sorted(manifest_gear_sets(eval_dirs)),
                   "the training and evaluation manifests")
    t_made = time.perf_counter() - t0
    train, _ = read_features(train_dirs, cache, args.workers)
    evaluation, snr = read_features(eval_dirs, cache, args.workers)
    t_data = time.perf_counter() - t0

    model = LearnedAttributor.train(train.features, train.labels, train.gear_sets, seed=args.seed)
    model.check_unseen(evaluation.gear_sets, ", ".join(map(str, eval_paths)))
    args.work.mkdir(parents=True, exist_ok=True)
    model.save(args.work / "model.zip")
    model = LearnedAttributor.load(args.work / "model.zip")
    learned = model.predict(evaluation.features)
    truth, rule = list(evaluation.labels), list(evaluation.rule)

    def sets_of(d) -> str:
        return ", ".join("/".join(str(v) for v in g[:3]) + f" N={g[3]}"
                         for g in sorted(set(d.gear_sets)))

    def where(paths: list[Path], dirs: list[Path]) -> str:
        return f"{len(dirs)} dataset(s) under {', '.join(map(str, paths))}"

    out = ["# Learned baseline\n",
           f"Training: {len(train.labels)} records of {len(set(train.gear_sets))} gear sets "
           f"({dict(sorted(Counter(train.labels).items()))}; {len(train.refused)} refused by the "
           f"diagnosis) from {where(train_paths, train_dirs)}: {sets_of(train)}.\n",
           f"Evaluation: {len(truth)} records of {len(set(evaluation.gear_sets))} other gear sets "
           f"({dict(sorted(Counter(truth).items()))}; {len(evaluation.refused)} refused) from "
           f"{where(eval_paths, eval_dirs)}: {sets_of(evaluation)}. No evaluation gear set is "
           "in the training (checked on the manifests and by the model).\n",
           f"Wall time {time.perf_counter() - t0:.0f} s with {args.workers} workers ("
           + (f"{t_made:.0f} s making the datasets with the generator, {simulated} recordings "
              f"simulated in this run and {failed} failed, the others reused; "
              if args.train is None else "the datasets given; ")
           + f"{t_data - t_made:.0f} s diagnosing them, features from the cache where it had "
           "them).\n",
           f"Accuracy on the evaluation records: rules "
           f"{pct(sum(map(str.__eq__, truth, rule)), len(truth))}, "
           f"learned {pct(sum(map(str.__eq__, truth, learned)), len(truth))}.\n",
           "## Rule-based attribution (top attribution, or healthy)\n",
           confusion_table(truth, rule) + "\n",
           "## Learned model (gradient boosting on the diagnosis features)\n",
           confusion_table(truth, learned) + "\n",
           "## Recall by class\n",
           table(["class", "rules", "learned"],
                 [[c, pct(*recall(truth, rule, c)), pct(*recall(truth, learned, c))]
                  for c in CLASSES if c in truth]) + "\n"]
    edges = [-math.inf, 0.0, 10.0, 20.0, 30.0, math.inf]
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        idx = [i for i, s in enumerate(snr) if lo <= s < hi]
        if idx:
            label = (f"below {hi:g} dB" if lo == -math.inf else f"{lo:g} dB and above"
                     if hi == math.inf else f"{lo:g}-{hi:g} dB")
            rows.append([label, pct(sum(truth[i] == rule[i] for i in idx), len(idx)),
                         pct(sum(truth[i] == learned[i] for i in idx), len(idx))])
    out += ["## Accuracy by SNR band\n",
            "Each record's measured SNR (the RMS of its acceleration without the noise over the "
            "noise RMS of its manifest row):\n",
            table(["SNR", "rules", "learned"], rows) + "\n"]
    ranked = importance(model, evaluation.features, truth, args.seed)
    cv = cross_validation(train, args.seed)
    in_sample = 100 * np.mean(np.array(model.predict(train.features)) == np.array(train.labels))
    if cv is None:
        out += ["## Split by record against split by gear set\n",
                "Too few training gear sets or records per class for a cross-validation "
                f"(in-sample accuracy {in_sample:.1f} %).\n"]
    else:
        by_record, by_set, folds = cv
        spread = 100 * math.sqrt(by_set * (1 - by_set) / max(len(train.labels), 1))
        noise = f"the folds' sampling noise (+/- {spread:.1f} points)"
        if abs(by_record - by_set) * 100 < 2 * spread:
            verdict = (f"within {noise}: these features carry little of a gear set's identity, "
                       "so the split guards against a leak this feature set does not show")
        else:
            verdict = f"more than {noise}: records of one gear set are not independent examples"
        out += ["## Split by record against split by gear set\n",
                f"{folds}-fold cross-validation of the same model on the training datasets: "
                f"{100 * by_record:.1f} % when the folds are drawn by record (a gear set's records "
                f"on both sides of a fold), {100 * by_set:.1f} % when they are drawn by gear set "
                f"(scikit-learn's `GroupKFold`); in-sample accuracy {in_sample:.1f} %. "
                f"The difference is {verdict}.\n"]
    out += ["## What the model leans on\n",
            "Permutation importance on the evaluation records (scikit-learn's "
            "`permutation_importance`, 20 repeats: the accuracy lost when one feature's values "
            "are shuffled among the records), the eight largest:\n",
            table(["feature", "accuracy lost"],
                  [[n, f"{m:+.3f} +/- {s:.3f}"] for n, m, s in
                   ranked[:8]]) + "\n"]
    out += ["## Where each wins\n", explain(truth, rule, learned, snr,
                                             [n for n, _, _ in ranked[:3]])
            + "\n"]
    text = "\n".join(out)
    print(text)
    output = args.output or (None if args.quick else RESULTS_MD)
    if output is not None:
        output.write_text(text)
    return 0


def cross_validation(train, seed: int) -> tuple[float, float, int] | None:
    """Mean accuracy of k-fold cross-validation by record and by gear set, and k: five folds,
    fewer when the training has fewer gear sets or a class fewer records (None below two)."""
    from sklearn.model_selection import GroupKFold, StratifiedKFold

    from diagnostics.learned.model import LearnedAttributor

    x, y = train.features, np.asarray(train.labels, dtype=object)
    groups = [str(g) for g in train.gear_sets]
    folds = min(5, len(set(groups)), min(Counter(train.labels).values(), default=0))
    if folds < 2:
        return None

    def score(splits) -> float:
        right = 0
        for tr, te in splits:
            m = LearnedAttributor.train(x[tr], y[tr], [train.gear_sets[i] for i in tr], seed=seed)
            right += int(np.sum(np.array(m.predict(x[te]), dtype=object) == y[te]))
        return right / len(y)

    by_record = score(StratifiedKFold(folds, shuffle=True, random_state=seed).split(x, y))
    by_set = score(GroupKFold(folds).split(x, y, groups))
    return by_record, by_set, folds


def importance(model, features: np.ndarray, truth: list[str], seed: int) -> list[tuple]:
    """``(feature, mean, std)`` of the permutation importance, largest first."""
    from sklearn.inspection import permutation_importance

    result = permutation_importance(model.estimator, features, np.asarray(truth, dtype=object),
                                    n_repeats=20, random_state=seed, scoring="accuracy")
    order = np.argsort(result.importances_mean)[::-1]
    return [(model.feature_names[i], float(result.importances_mean[i]),
             float(result.importances_std[i])) for i in order]



if __name__ == "__main__":
    raise SystemExit(main())
