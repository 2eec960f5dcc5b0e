"""`sidebands dataset`: bad input exits 2 before any work, a killed run resumes and completes."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from service.cli import main
from simulator.dataset import runner
from tests.conftest import SMALL_SPEC, WORKER_ENV

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

RECORDING = re.compile(r"^\d{6}\.mcap$")


def _recordings(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if RECORDING.match(p.name))


def test_a_bad_spec_value_exits_2_naming_its_key_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An unknown fault member: exit 2, one line naming the file and the key, and the output
    folder is not even created (validation comes before the cluster and every recording)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL_SPEC.replace('{choice = ["sun", "ring"]}', '{choice = ["sun", "moon"]}'))
    out = tmp_path / "out"
    assert main(["dataset", str(spec), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"sidebands dataset: {spec}: faults[1].member: ")
    assert "moon" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_missing_spec_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A mistyped SPEC path is reported at once, with what to give."""
    assert main(["dataset", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "out")]) == 2
    assert "no such file; give a dataset SPEC .toml" in capsys.readouterr().err


def test_zero_workers_exit_2_naming_the_flag(small_spec: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """--workers 0 cannot run anything: exit 2, and the message says which flag to fix."""
    assert main(["dataset", str(small_spec), "-o", str(tmp_path / "out"), "--workers", "0"]) == 2
    assert "--workers N with N >= 1" in capsys.readouterr().err


def test_an_unreachable_scheduler_exits_2(small_spec: Path, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """No scheduler listens on the given port: exit 2 with how to start one (the connection
    timeout shortened to 1 s to keep the test short)."""
    from tests.conftest import free_port

    monkeypatch.setattr(runner, "CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{free_port()}"
    assert main(["dataset", str(small_spec), "-o", str(tmp_path / "out"),
                 "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert address in err and "dask scheduler" in err


def test_a_run_killed_mid_way_resumes_and_completes(small_spec: Path, dask_scheduler: str,
                                                    reference_dataset: Path,
                                                    tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """SIGKILL to the whole job (the command and its local cluster's workers, one process
    group) once two recordings exist, so that at least one write is cut short: the next run
    keeps every completed recording, makes the rest (the interrupted one again, its temporary
    removed), and the folder ends identical, byte for byte, to a run never interrupted."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "service.cli", "dataset", str(small_spec),
                             "-o", str(out), "--workers", "2"], env=WORKER_ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while not (out.is_dir() and len(_recordings(out)) >= 2):
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    kept = _recordings(out)
    assert 2 <= len(kept) < 12
    assert not (out / "manifest.csv").exists()
    assert main(["dataset", str(small_spec), "-o", str(out), "--scheduler", dask_scheduler]) == 0
    line = capsys.readouterr().out
    made = int(re.search(r"(\d+) made", line).group(1))
    complete = int(re.search(r"(\d+) already complete", line).group(1))
    assert made + complete == 12 and complete >= len(kept) - 2 and "0 failed" in line
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
             if p.is_file()}
    reference = {str(p.relative_to(reference_dataset)): p.read_bytes()
                 for p in sorted(reference_dataset.rglob("*")) if p.is_file()}
    assert files == reference
