"""The learned-baseline bench's populations: valid, distinct gear sets, judgeable faults only,
drawn by the project's dataset generator, with training and evaluation sharing no gear set."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from bench.learned import (
    CARRIER_RANGE_HZ,
    _revolutions_needed,
    dataset_dirs,
    draw_gearsets,
    main,
    manifest_gear_sets,
    population_specs,
    record_snr_db,
)
from diagnostics.errors import InputError


def _unit_reference(table: dict) -> float:
    """A pilot RMS of 1 m/s^2: the tests of the draws need no simulation."""
    return 1.0


def _write_manifests(root: Path, specs: list[tuple]) -> list[Path]:
    """Each spec's manifest as the generator writes it, from its draws (no recording made)."""
    from simulator.dataset import draw_recording
    from simulator.dataset.manifest import manifest_row, write_manifest
    from simulator.dataset.runner import recording_file

    folders = []
    for name, spec in specs:
        folder = root / name
        folder.mkdir(parents=True)
        rows = [manifest_row(draw_recording(spec, i), recording_file(spec, i))
                for i in range(spec.dataset.count)]
        write_manifest(folder, rows)
        folders.append(folder)
    return folders


def test_drawn_gear_sets_assemble_and_are_distinct() -> None:
    """Standard gears (Z_r = Z_s + 2 Z_p), equal spacing on the assembly grid ((Z_s + Z_r)/N
    whole), tip circles clear ((Z_s + Z_p) sin(pi/N) > Z_p + 2 modules), no two sets alike:
    the training and evaluation datasets are dealt from one such list, so they share none."""
    sets = draw_gearsets(np.random.default_rng(3), 6)
    keys = {(s["sun_teeth"], s["planet_teeth"], s["ring_teeth"], s["n_planets"]) for s in sets}
    assert len(keys) == 6
    for zs, zp, zr, n in keys:
        assert zr == zs + 2 * zp and (zs + zr) % n == 0 and zs != zp
        assert (zs + zp) * math.sin(math.pi / n) > zp + 2


def test_generator_draws_fault_only_members_whose_family_can_be_seen() -> None:
    """The held member's run-out moves no line off the healthy grid: without a baseline record
    it cannot be told from healthy, so no spec draws one (a ring fault only on sun-fixed sets);
    a quarter of each set's records are healthy; every record holds at least the revolutions
    its families need, at the slowest speed of the range."""
    from simulator.dataset import draw_recording
    from simulator.dataset.manifest import manifest_row

    specs = population_specs(5, quick=True, reference=_unit_reference)
    members = set()
    for name, spec in specs["train"] + specs["eval"]:
        rows = [manifest_row(draw_recording(spec, i), "x") for i in range(spec.dataset.count)]
        table = spec.template["gearset"]
        assert sum(r["fault_member"] == "healthy" for r in rows) == 1, name
        for r in rows:
            assert r["status"] == "ok", r["error"]
            assert r["fault_member"] != r["fixed"]
            assert r["carrier_hz"] >= CARRIER_RANGE_HZ[0] - 1e-9
            assert r["duration_s"] * r["carrier_hz"] >= _revolutions_needed(table) - 1e-6
            members.add(r["fault_member"])
    assert members >= {"healthy", "planet"} and members & {"sun", "ring"}


def test_training_and_evaluation_manifests_share_no_gear_set(tmp_path: Path) -> None:
    """Records of one gear set share every sideband order, so the bench deals whole gear sets
    to the two splits: the gear sets the generator's manifests list for the training specs and
    for the evaluation specs are disjoint, and each spec's records are of one gear set."""
    specs = population_specs(11, quick=True, reference=_unit_reference)
    train = _write_manifests(tmp_path / "train", specs["train"])
    evaluation = _write_manifests(tmp_path / "eval", specs["eval"])
    assert dataset_dirs([tmp_path / "train"]) == train
    train_sets, eval_sets = manifest_gear_sets(train), manifest_gear_sets(evaluation)
    assert len(train_sets) == len(specs["train"]) and len(eval_sets) == len(specs["eval"])
    assert not train_sets & eval_sets


def test_bench_refuses_a_shared_gear_set_from_the_manifests(tmp_path: Path) -> None:
    """An evaluation on a gear set of the training measures memory, not transfer: the bench
    refuses it from the manifests alone, before a recording is read (none exists here)."""
    specs = population_specs(11, quick=True, reference=_unit_reference)
    (folder,) = _write_manifests(tmp_path, specs["train"][:1])
    with pytest.raises(InputError, match="shares 1 gear set"):
        main(["--train", str(folder), "--eval", str(folder), "--work", str(tmp_path / "w")])


def test_measured_snr_is_clean_rms_over_noise_rms(tmp_path: Path) -> None:
    """White noise independent of the signal adds its variance: the SNR measured from the noisy
    record and its noise RMS matches the clean record's RMS over the noise RMS (dB) within the
    variance estimate's scatter (a few hundredths of a dB for 6400 samples at 10 dB)."""
    from diagnostics.recordings.file_io import write_recording
    from simulator.recording import simulate_recording
    from simulator.scenario import scenario_from_dict

    def recording(noise: float):
        data = {"gearset": {"sun_teeth": 36, "planet_teeth": 30, "ring_teeth": 96,
                            "n_planets": 4},
                "operating": {"mesh_frequency_hz": 500.0},
                "sensor": {"sample_rate_hz": 12800.0, "duration_s": 0.5, "noise_rms_m_s2": noise,
                           "seed": 3}}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return simulate_recording(scenario_from_dict(data))

    clean_rms = float(np.std(np.asarray(recording(0.0).acceleration_m_s2)))
    noise = clean_rms / 10.0 ** (10.0 / 20.0)
    path = tmp_path / "r.mcap"
    write_recording(recording(noise), path)
    assert record_snr_db(str(path), noise) == pytest.approx(10.0, abs=0.1)
    assert record_snr_db(str(path), 0.0) == math.inf
