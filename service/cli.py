"""The ``sidebands`` command line (contract: "Command line"), a thin layer over the use cases.

Exit status 0 on success, 2 on bad input (one line on stderr naming the file, key or value and
what would work), 1 on anything else, 130 on Ctrl-C and 143 on SIGTERM (a write in progress is
removed in both cases). The wording of the command line is added here: an error whose ``supply``
names an input gets the flag that gives it, and every warning is one line.

Only ``argparse`` and the error type are imported at start. Each command checks that its files
exist before it imports the model or the pipeline (1-3 s), so a mistyped path is reported at once.
See docs/cli.md.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from diagnostics.errors import InputError
from diagnostics.recordings.formats import format_extensions, format_titles

PROGRESS_AFTER_S = 2.0
#: Exit status after SIGTERM: 128 + the signal number, as a shell reports a terminated command.
EXIT_TERMINATED = 128 + signal.SIGTERM
EXIT_INTERRUPTED = 128 + signal.SIGINT

#: How the command line gives each input an error may ask for (``InputError.supply``).
FLAG_HINTS = {
    "gearset": "give --gearset FILE.toml with [gearset] and [operating]; a scenario works",
    "baseline": f"give --baseline HEALTHY{format_extensions()}, a healthy record of the same "
                "gearbox",
    "topic": "choose one with --topic",
    "axis": "choose one with --axis x|y|z",
    "duration": "from --duration, which overrides [sensor].duration_s",
    "channel": "choose one with --channel NAME|INDEX",
    "tachometer_channel": "choose one with --tachometer-channel NAME|INDEX",
    "sample_rate_hz": "give it with --sample-rate HZ",
    "units": "give --units m/s^2|g|mm/s^2 ...",
    "scheduler": "check --scheduler tcp://HOST:8786, or leave it out for a local cluster",
    "workers": "give --workers N with N >= 1",
}
#: What an interrupted command leaves, when it is not "nothing".
INTERRUPTED_LEAVES = {
    "dataset": "the recordings completed so far are kept; run the same command again to resume",
}


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that a write in progress removes its temporary file.

    A ``BaseException`` like ``KeyboardInterrupt``: no ``except Exception`` of the library takes it.
    """


class _Progress:
    """A one-line progress bar on stderr, shown only on a terminal and after a couple of seconds."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.start = time.monotonic()
        self.enabled = sys.stderr.isatty()
        self.shown = False

    def __call__(self, fraction: float) -> None:
        elapsed = time.monotonic() - self.start
        if not self.enabled or elapsed < PROGRESS_AFTER_S:
            return
        self.shown = True
        width = 30
        done = int(width * fraction)
        eta = elapsed / max(fraction, 1e-9) - elapsed
        sys.stderr.write(f"\r{self.label} [{'#' * done}{'.' * (width - done)}] "
                         f"{100 * fraction:5.1f} %  {eta:5.0f} s left ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def _require_file(path: str, what: str) -> None:
    """An existing file, checked before the heavy imports of a command."""
    if os.path.isdir(path):
        raise InputError(f"is a folder; give {what}", path)
    if not os.path.exists(path):
        raise InputError(f"no such file; give {what}", path)


def _cmd_modes(args: argparse.Namespace) -> int:
    _require_file(args.scenario, "a scenario .toml")
    from service.usecases import modes_report
    from simulator.scenario import load_scenario

    report = modes_report(load_scenario(args.scenario), name=args.scenario)
    if args.json:
        import json

        print(json.dumps(report.model_dump(), indent=2))
        return 0
    print(f"{'frequency (Hz)':>15}  {'type':<14} multiplicity")
    for m in report.modes:
        print(f"{m.frequency_hz:15.1f}  {m.type:<14} {m.multiplicity}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    _require_file(args.scenario, "a scenario .toml")
    from service.usecases import check_output_path, simulate_to_path
    from simulator.scenario import load_scenario

    check_output_path(args.output)
    scenario = load_scenario(args.scenario)
    progress = _Progress(f"simulating {os.path.basename(args.scenario)}")
    try:
        record = simulate_to_path(scenario, args.output, duration_s=args.duration,
                                  mesh_forces=args.mesh_forces, progress=progress,
                                  name=args.scenario)
    finally:
        progress.close()
    print(f"wrote {args.output} ({record.n_samples} samples, {record.duration_s:.3f} s at "
          f"{record.sample_rate_hz:g} Hz)")
    return 0


def _cmd_diagnose(args: argparse.Namespace) -> int:
    _require_file(args.record, f"a recording ({format_titles()})")
    if args.baseline:
        _require_file(args.baseline, f"a healthy recording ({format_titles()})")
    if args.gearset:
        _require_file(args.gearset, "a TOML with [gearset] and [operating]")
    from service import usecases

    if args.plot:
        usecases.check_plot_path(args.plot)
    tables = None
    if args.gearset:
        from simulator.scenario import read_tables

        tables = read_tables(args.gearset)
    result = usecases.diagnose_source(args.record, tables, baseline=args.baseline,
                                      topic=args.topic, axis=args.axis,
                                      sample_rate_hz=args.sample_rate, channel=args.channel,
                                      tachometer_channel=args.tachometer_channel,
                                      units=args.units, where=args.gearset)
    if args.plot:
        from diagnostics.plot import save_plot

        save_plot(result, args.plot)
    if args.json:
        print(result.report.model_dump_json(indent=2))
    else:
        from service.report_text import format_report

        print(format_report(result.report))
    return 0


def _cmd_dataset(args: argparse.Namespace) -> int:
    _require_file(args.spec, "a dataset SPEC .toml")
    from service.usecases import make_dataset
    from simulator.dataset.spec import load_dataset_spec

    spec = load_dataset_spec(args.spec)
    count = spec.dataset.count
    progress = _Progress(f"dataset {os.path.basename(args.spec)}: {count} recordings")
    try:
        result = make_dataset(spec, args.output, scheduler=args.scheduler, workers=args.workers,
                              progress=lambda done, total: progress(done / total))
    except ModuleNotFoundError as exc:
        print(f"sidebands dataset: {exc}", file=sys.stderr)
        return 1
    finally:
        progress.close()
    print(f"{args.output}: {count} recordings, {result.written} made, {result.skipped} already "
          f"complete, {result.failed} failed; manifest.csv, manifest.parquet, dataset.json")
    if result.failed:
        first = next(r for r in result.rows if r["status"] == "failed")
        print(f"sidebands dataset: warning: {result.failed} recordings failed (the first, "
              f"{first['file']}: {first['error']}); each error is in manifest.csv",
              file=sys.stderr)
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from service.http.server import serve

    try:
        serve(args.host, args.port, args.workers)
    except (Terminated, KeyboardInterrupt):
        # uvicorn has already shut down gracefully and re-raised the signal it caught: a
        # stopped service is a clean exit, not an interrupted write.
        pass
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from service.demo import run_demo

    return run_demo(print)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command, with a description line for each."""
    parser = argparse.ArgumentParser(
        prog="sidebands",
        description="Planetary gearbox sideband simulator and run-out diagnostics. "
                    "Exit status 0 on success, 2 on bad input, 1 on anything else.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    what = "run the dynamic model and write a fixed-sensor recording"
    p = sub.add_parser("simulate", help=what, description=(
        f"{what.capitalize()} (CSV with a JSON side file, or MCAP; the format from the "
        "extension of OUT). The output folder is checked before anything is simulated."))
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("-o", "--output", required=True, help="OUT.csv or OUT.mcap")
    p.add_argument("--duration", type=float, metavar="S",
                   help="kept record length in seconds; overrides [sensor].duration_s")
    p.add_argument("--mesh-forces", action="store_true", help="also record the mesh forces")
    p.set_defaults(func=_cmd_simulate)

    what = "order analysis and fault attribution of a recording"
    p = sub.add_parser("diagnose", help=what, description=(
        f"{what.capitalize()}: which member (sun, ring, planet) has a run-out, with confidence "
        "and evidence. A held member is judged only against --baseline."))
    p.add_argument("record", help=f"RECORD{format_extensions()}: {format_titles()} "
                                  "(docs/recordings.md)")
    p.add_argument("--gearset", metavar="FILE.toml",
                   help="TOML with [gearset] and [operating] (a scenario works); default: the "
                        "scenario the record carries")
    p.add_argument("--baseline", metavar="HEALTHY",
                   help=f"a healthy record of the same gearbox ({format_titles()})")
    p.add_argument("--json", action="store_true", help="print the contract's report as JSON")
    p.add_argument("--plot", metavar="OUT.png",
                   help="write the annotated order spectrum (any format matplotlib writes)")
    p.add_argument("--topic", help="MCAP topic to read (ROS 2 Imu or JSON channel)")
    p.add_argument("--axis", choices=("x", "y", "z"), help="Imu linear_acceleration axis")
    p.add_argument("--sample-rate", type=float, metavar="HZ",
                   help="MAT, TDMS, text: sample rate when the file does not store it")
    p.add_argument("--channel", metavar="NAME|INDEX",
                   help="MAT variable, TDMS group/channel, WAV channel or text column to read "
                        "as the acceleration (0-based index)")
    p.add_argument("--tachometer-channel", metavar="NAME|INDEX",
                   help="the once-per-carrier-revolution pulse channel (V), chosen likewise")
    p.add_argument("--units", metavar="UNITS",
                   help="units of the acceleration channel: m/s^2 (default), g, mm/s^2 ...")
    p.set_defaults(func=_cmd_diagnose)

    what = "natural frequencies and mode types of the LTI model"
    p = sub.add_parser("modes", help=what, description=(
        f"{what.capitalize()} (the mean mesh stiffness, no excitation), rigid-body modes at "
        "0 Hz, one line per distinct frequency."))
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--json", action="store_true", help="print the contract's JSON")
    p.set_defaults(func=_cmd_modes)

    what = "a labelled synthetic dataset on Dask (contract: Datasets)"
    p = sub.add_parser("dataset", help=what, description=(
        f"{what.capitalize()}: the recordings a SPEC draws (a scenario whose values may be "
        "{choice = [...]} or {range = [lo, hi]}, plus [dataset] count, seed, format, "
        "healthy_fraction), manifest.csv and manifest.parquet with every drawn value and label, "
        "and dataset.json. A second run skips complete recordings and resumes an interrupted "
        "one (docs/datasets.md)."))
    p.add_argument("spec", help="dataset SPEC TOML file")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="dataset folder (created if missing)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="tcp://HOST:8786 of a running Dask scheduler (`dask scheduler`); default "
                        "a local cluster")
    p.add_argument("--workers", type=int, metavar="K",
                   help="local cluster: worker processes (default one per core); with "
                        "--scheduler: wait for K workers")
    p.set_defaults(func=_cmd_dataset)

    what = "the HTTP service and its page (contract: HTTP)"
    p = sub.add_parser("serve", help=what, description=(
        f"{what.capitalize()} on uvicorn: POST /v1/diagnoses, /v1/simulations, /v1/modes, "
        "GET /v1/health and the page at /. It reports ready once every worker has loaded its "
        "compiled kernels; settings from the SIDEBANDS_* environment variables (docs/service.md)."))
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port to listen on (8000)")
    p.add_argument("--workers", type=int,
                   help="worker processes for the CPU-bound work (SIDEBANDS_WORKERS, else the "
                        "CPU count)")
    p.set_defaults(func=_cmd_serve)

    what = "the paper's example end to end (what `make demo` does)"
    p = sub.add_parser("demo", help=what, description=(
        "The paper's example end to end (what `make demo` does): natural frequencies beside the "
        "paper's, a simulated planet-1 run-out, its mesh-force and transducer lines beside the "
        "orders the paper reports, and its diagnosis."))
    p.set_defaults(func=_cmd_demo)
    return parser


def worded(exc: InputError) -> str:
    """The message of an input error with the command line's way to supply what it asks for."""
    hint = FLAG_HINTS.get(exc.supply or "")
    return f"{exc} ({hint})" if hint else str(exc)


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated


def _one_line_warnings(command: str) -> Callable[..., None]:
    """``warnings.showwarning`` that prints ``sidebands CMD: warning: MESSAGE`` and nothing else.

    The default shows the file and line of the code that warned (for a GeometryWarning, a line
    of pydantic's validator), which tells a user nothing.
    """
    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: Any = None, line: str | None = None) -> None:
        text = " ".join(str(message).split())
        print(f"sidebands {command}: warning: {text}", file=file or sys.stderr)

    return show


def main(argv: Sequence[str] | None = None,
         run: Callable[[argparse.Namespace], int] | None = None) -> int:
    """Entry point of the ``sidebands`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # Signal handlers belong to the main thread; a caller running main() elsewhere keeps its own.
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _one_line_warnings(args.command)
            return (run or args.func)(args)
    except InputError as exc:
        print(f"sidebands {args.command}: {worded(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        leaves = INTERRUPTED_LEAVES.get(args.command, "nothing was written")
        print(f"sidebands {args.command}: interrupted; {leaves}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Terminated:
        leaves = INTERRUPTED_LEAVES.get(args.command, "nothing was written")
        print(f"sidebands {args.command}: terminated; {leaves}", file=sys.stderr)
        return EXIT_TERMINATED
    except BrokenPipeError:
        # The reader of stdout left (`| head`): no traceback, and no second error at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
