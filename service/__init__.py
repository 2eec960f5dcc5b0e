"""The service: the use cases the command line and the HTTP routes share, and the command line.

Public names (the rest is internal)::

    from service import diagnose_source, simulate_to_bytes, modes_report

Names are imported on first use (PEP 562), so ``sidebands`` starts without loading the model or
the pipeline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostics.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from service.cli import main
    from service.report_text import format_report
    from service.usecases import (
        ModesReport,
        as_scenario,
        check_output_path,
        check_plot_path,
        diagnose_source,
        make_dataset,
        modes_report,
        simulate_to_bytes,
        simulate_to_path,
    )

#: Public name -> the module that defines it.
_SOURCES = {
    "ModesReport": "service.usecases",
    "as_scenario": "service.usecases",
    "check_output_path": "service.usecases",
    "check_plot_path": "service.usecases",
    "diagnose_source": "service.usecases",
    "make_dataset": "service.usecases",
    "modes_report": "service.usecases",
    "simulate_to_bytes": "service.usecases",
    "simulate_to_path": "service.usecases",
    "format_report": "service.report_text",
    "main": "service.cli",
}

__all__ = [
    "ModesReport",
    "as_scenario",
    "check_output_path",
    "check_plot_path",
    "diagnose_source",
    "format_report",
    "main",
    "make_dataset",
    "modes_report",
    "simulate_to_bytes",
    "simulate_to_path",
]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)
