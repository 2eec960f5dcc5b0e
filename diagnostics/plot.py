"""The annotated order spectrum of a diagnosis: each family's lines marked, the evidence labelled.

The plot is drawn on a :class:`matplotlib.figure.Figure` of its own (or into an Axes the caller
gives), never through ``matplotlib.pyplot`` and never by switching the backend: pyplot keeps one
global list of figures and one current backend for the whole process, so two threads of a web
server plotting at once would draw into each other's figures. A Figure and its Agg canvas belong
to the call that made them, and ``Figure.savefig`` picks the file format from the extension. No
text goes through mathtext either (the decade ticks are written ``10⁻³`` in plain Unicode):
matplotlib's mathtext parser is one object for the whole process, and two threads parsing at
once make it fail (``tests/diagnostics/test_plot.py`` renders in two threads).

What the figure shows, about the mesh order ``H_m`` (carrier orders; input-shaft orders when the
carrier is held):

* the Hann order spectrum of the record (:attr:`diagnostics.diagnosis.Diagnosis.spectrum`, peak
  amplitudes) on a log scale;
* in a strip of its own at the bottom of the axes, one row per judged member, a rug of the orders
  of that member's first-order sidebands ``l H_m +/- H_x/c + k`` (the family a run-out of the member
  would create, Inalpolat & Kahraman 2010, Section 3; McFadden & Smith 1985 for the ``+ k``
  shifts), the lines the fit found significant drawn darker;
* the known lines of the rest of the machine declared in the gear-set file (a further stage's
  mesh, shaft harmonics, the mains, bearings: the report's ``known_lines``), dotted grey across
  the axes: lines that are never evidence;
* the strongest evidence of every attribution labelled with its order and family. The labels sit
  in one row above the spectrum and are spread sideways until no two overlap, each tied to its
  line by a leader; labels that do not fit the width of the axes are left out, weakest first.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

from diagnostics.diagnosis import Diagnosis
from diagnostics.errors import InputError

FAMILY_COLOURS = {"sun": "tab:orange", "ring": "tab:green", "planet": "tab:red"}
#: Rug rows from the top of the strip down, in the members' order of the report.
MEMBERS = ("sun", "ring", "planet")
#: Evidence lines labelled per attribution (its list is strongest first).
LABELS_PER_ATTRIBUTION = 5
#: Size of a new figure: 11 in x 5 in at 110 dpi is 1210 x 550 pixels.
FIGURE_SIZE_IN = (11.0, 5.0)
FIGURE_DPI = 110
LABEL_FONT_PT = 7.0
#: Clear space between neighbouring labels and around the label row, pixels.
LABEL_GAP_PX = 6.0
#: Height of the leader's run between the label row and the highest line, axes fraction.
LEADER_FRACTION = 0.06
#: Room left above the highest line when there is nothing to label, axes fraction.
HEADROOM_FRACTION = 0.05
#: Height of one rug row, axes fraction (the ticks fill 70 % of it).
RUG_ROW_FRACTION = 0.045
#: Space between the rug strip and the spectrum's floor, axes fraction.
RUG_GAP_FRACTION = 0.02
#: Most decade ticks on the amplitude axis (thinned to every second, third ... decade above it).
MAX_DECADE_TICKS = 9


@dataclass(frozen=True)
class _Label:
    """One evidence line to label: where it is and what it says."""

    order: float
    amplitude: float
    text: str
    colour: str


def plot_diagnosis(diagnosis: Diagnosis, ax: Axes | None = None, *,
                   half_width_orders: float = 25.0) -> Figure:
    """Draw the order spectrum about the mesh order with the families and the evidence marked.

    Parameters
    ----------
    diagnosis : Diagnosis
        The result of :func:`diagnostics.diagnosis.diagnose`; its Hann order spectrum is
        computed on first use.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (its figure is returned). Default: a new 11 x 5 in Figure at 110 dpi
        with an Agg canvas, laid out before the labels are placed. The labels are spread for the
        Axes' size at the time of the call: lay out a figure of your own before calling.
    half_width_orders : float
        Orders shown either side of the mesh order ``H_m`` (> 0).

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on (save it with ``Figure.savefig``).

    Raises
    ------
    InputError
        ``half_width_orders`` is not a positive finite number.
    """
    if not (np.isfinite(half_width_orders) and half_width_orders > 0):
        raise InputError(f"half_width_orders = {half_width_orders!r}: give a positive number of "
                         "orders either side of the mesh order", supply="half_width_orders")
    if ax is None:
        fig = Figure(figsize=FIGURE_SIZE_IN, dpi=FIGURE_DPI)
        FigureCanvasAgg(fig)  # a renderer of this figure's own, for the text extents
        ax = fig.add_subplot()
        new_figure = True
    else:
        fig = ax.figure
        new_figure = False

    report, spec = diagnosis.report, diagnosis.spectrum
    hm = report.orders.mesh
    lo, hi = hm - half_width_orders, hm + half_width_orders
    band = (spec.orders > lo) & (spec.orders < hi)
    amp = spec.amplitude[band]
    # Empty bins of a clean record would stretch the log axis over hundreds of decades.
    floor = max(float(np.median(amp)) * 1e-2, float(amp.max()) * 1e-7, 1e-30)
    ax.semilogy(spec.orders[band], np.maximum(amp, floor), color="0.25", lw=0.8)
    # Plain-text decades from the start: the layout below already measures the tick labels.
    ax.yaxis.set_major_formatter(FuncFormatter(_decade))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.set_xlim(lo, hi)

    rows = [m for m in MEMBERS if m in diagnosis.families and diagnosis.families[m].judgeable]
    strip = len(rows) * RUG_ROW_FRACTION
    _draw_rug(ax, diagnosis, rows, lo, hi)
    known = [k.order for k in report.known_lines if lo < k.order < hi]
    if known:
        ax.vlines(known, 0.0, 1.0, transform=ax.get_xaxis_transform(), colors="0.55",
                  linestyles=":", lw=0.9, zorder=1.5, gid="known-lines")

    verdict = ", ".join(f"{a.source}{'' if a.planet is None else f' {a.planet}'} "
                        f"({a.modulation}, {100 * a.confidence:.0f} %)"
                        for a in report.attributions) or "healthy (no member judged faulty)"
    ax.set_title(f"{report.record.source or 'record'}: {verdict}", fontsize=10)
    ax.set_xlabel(f"order of the {report.record.reference_shaft} (H_m = {hm:g})\n"
                  "rug: each family's first-order sidebands l H_m +/- H_x/c + k, significant ones dark"
                  + ("; dotted: known lines of the machine, never evidence" if known else ""),
                  fontsize=9)
    ax.set_ylabel(f"amplitude (m/s^2, peak), {spec.window} window")
    ax.grid(True, which="major", alpha=0.25)
    if new_figure:
        fig.tight_layout()

    labels = _evidence_labels(diagnosis, lo, hi)
    band_fraction = _place_labels(ax, labels)
    _set_amplitude_axis(ax, floor, float(amp.max()), bottom=strip + RUG_GAP_FRACTION,
                        top=1.0 - (band_fraction or HEADROOM_FRACTION))
    return fig


def save_plot(diagnosis: Diagnosis, path: str | os.PathLike[str], *,
              half_width_orders: float = 25.0) -> Path:
    """Write :func:`plot_diagnosis` to a file, the format taken from its extension.

    Parameters
    ----------
    diagnosis : Diagnosis
    path : str or os.PathLike
        Output file: ``.png``, ``.svg``, ``.pdf`` or any other format ``Figure.savefig`` writes,
        in a folder that exists.
    half_width_orders : float
        Orders shown either side of the mesh order.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        The extension names no image format, or the folder does not exist
        (:func:`check_plot_path`; checked before anything is drawn).
    """
    out = check_plot_path(path)
    plot_diagnosis(diagnosis, half_width_orders=half_width_orders).savefig(out)
    return out


def check_plot_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if a plot can be written there, else a one-line :class:`InputError`.

    A caller with a slow diagnosis ahead of it (the command line) checks the target first, so
    a typo costs nothing.

    Raises
    ------
    InputError
        ``supply="plot"``: the extension is missing or names no format ``Figure.savefig``
        writes (the message lists those that work), or the folder does not exist.
    """
    out = Path(path)
    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = out.suffix.lower().lstrip(".")
    if suffix not in formats:
        known = ", ".join(f".{f}" for f in sorted(formats))
        what = f"extension '{out.suffix}'" if out.suffix else "no extension"
        raise InputError(f"{what} names no image format; use one of {known}", str(path),
                         supply="plot")
    folder = out.parent
    if not folder.is_dir():
        raise InputError(f"folder '{folder}' does not exist; create it or write the plot into an "
                         "existing folder", str(path), supply="plot")
    return out


# --- the family rug --------------------------------------------------------------------------------
def _draw_rug(ax: Axes, diagnosis: Diagnosis, rows: list[str], lo: float, hi: float) -> None:
    """One row of ticks per member at the bottom of the axes, clear of the spectrum.

    The rows are placed in axes fractions (``ax.get_xaxis_transform()``: x in orders, y in
    fractions of the axes height), so they keep their height whatever the amplitude scale is.
    """
    if not rows:
        return
    strip = len(rows) * RUG_ROW_FRACTION
    # The strip hides the grid behind it; the spectrum never reaches it (its floor sits above).
    ax.add_patch(Rectangle((0.0, 0.0), 1.0, strip, transform=ax.transAxes, facecolor="white",
                           edgecolor="none", zorder=2.5))
    ax.plot([0.0, 1.0], [strip, strip], transform=ax.transAxes, color="0.6", lw=0.6, zorder=2.6)
    blended = ax.get_xaxis_transform()
    for i, member in enumerate(rows):
        family = diagnosis.families[member]
        y0 = strip - (i + 1) * RUG_ROW_FRACTION + 0.15 * RUG_ROW_FRACTION
        y1 = y0 + 0.7 * RUG_ROW_FRACTION
        first = [r for r in family.readings if r.candidate.harmonic == 1 and r.candidate.n == 1
                 and lo < r.candidate.order < hi]
        significant = {id(r) for r in family.significant}
        colour = FAMILY_COLOURS[member]
        faint = [r.candidate.order for r in first if id(r) not in significant]
        strong = [r.candidate.order for r in first if id(r) in significant]
        ax.vlines(faint, y0, y1, transform=blended, color=colour, lw=0.6, alpha=0.35, zorder=3,
                  gid=f"rug-{member}")
        ax.vlines(strong, y0, y1, transform=blended, color=colour, lw=1.2, zorder=3,
                  gid=f"rug-{member}-significant")
        ax.text(1.006, (y0 + y1) / 2, member, transform=ax.transAxes, ha="left", va="center",
                fontsize=8, color=colour, gid=f"rug-label-{member}")


# --- evidence labels -------------------------------------------------------------------------------
def _evidence_labels(diagnosis: Diagnosis, lo: float, hi: float) -> list[_Label]:
    """The lines to label, most important first: the attributions' strongest evidence in turn.

    Taking the first line of every attribution before the second of any keeps every verdict
    labelled when the row is too narrow for all of them. A line two attributions share (sun and
    planet families that coincide) is labelled once.
    """
    per_attribution = [[ev for ev in a.evidence if lo < ev.order < hi][:LABELS_PER_ATTRIBUTION]
                       for a in diagnosis.report.attributions]
    colours = [FAMILY_COLOURS[a.source] for a in diagnosis.report.attributions]
    labels: list[_Label] = []
    seen: set[float] = set()
    for rank in range(LABELS_PER_ATTRIBUTION):
        for evidence, colour in zip(per_attribution, colours, strict=True):
            if rank < len(evidence) and round(evidence[rank].order, 6) not in seen:
                ev = evidence[rank]
                seen.add(round(ev.order, 6))
                labels.append(_Label(ev.order, ev.amplitude, f"{ev.order:.3f}\n{ev.family}", colour))
    return labels


def _place_labels(ax: Axes, labels: list[_Label]) -> float:
    """Annotate ``labels`` in one row at the top of ``ax`` without overlap; the row's height.

    The label widths are measured from the rendered text. Each label is centred on its line if
    it can be; overlapping neighbours are pushed apart by the least squared displacement that
    keeps them in order (so the leaders never cross), within the width of the axes. When the
    labels are wider than the axes together, the least important are left out.

    Returns
    -------
    float
        Height of the label row and its leaders, as a fraction of the axes height (0 without
        labels): the spectrum is scaled to stay below it.
    """
    if not labels:
        return 0.0
    box = ax.get_window_extent()
    blended = ax.get_xaxis_transform()
    texts = [ax.text(0.0, 0.0, lab.text, fontsize=LABEL_FONT_PT, ha="center", va="top",
                     transform=ax.transAxes) for lab in labels]
    extents = [t.get_window_extent() for t in texts]
    for t in texts:
        t.remove()
    widths = np.array([e.width for e in extents]) + LABEL_GAP_PX
    height = max(e.height for e in extents)

    keep = list(range(len(labels)))
    while keep and widths[keep].sum() > box.width:
        keep.pop()  # the least important label
    if not keep:
        return 0.0
    keep.sort(key=lambda i: labels[i].order)
    xdata = np.array([labels[i].order for i in keep])
    wanted = ax.transData.transform(np.column_stack([xdata, np.ones_like(xdata)]))[:, 0]
    centres = _spread(wanted - box.x0, widths[keep], box.width) + box.x0
    x_orders = ax.transData.inverted().transform(np.column_stack([centres, np.full_like(centres, box.y0)]))

    top = 1.0 - LABEL_GAP_PX / box.height
    for i, x_order in zip(keep, x_orders[:, 0], strict=True):
        lab = labels[i]
        ax.annotate(lab.text, xy=(lab.order, lab.amplitude), xycoords="data",
                    xytext=(x_order, top), textcoords=blended, ha="center", va="top",
                    fontsize=LABEL_FONT_PT, color=lab.colour, gid="evidence-label",
                    arrowprops={"arrowstyle": "-", "color": lab.colour, "lw": 0.6,
                                "shrinkA": 1.0, "shrinkB": 1.0})
    return (height + 2.0 * LABEL_GAP_PX) / box.height + LEADER_FRACTION


def _spread(wanted: np.ndarray, widths: np.ndarray, span: float) -> np.ndarray:
    """Centres of boxes of ``widths``, in order and not overlapping, closest to ``wanted``.

    Least squares under ``left[i + 1] >= left[i] + widths[i]`` and ``0 <= left``,
    ``left[-1] + widths[-1] <= span``. With ``left[i] = t[i] + C[i]`` (``C`` the summed widths
    before box ``i``) the constraints become ``t`` non-decreasing, so ``t`` is the isotonic
    regression of ``wanted - C - widths / 2`` (pool adjacent violators), clipped to the bounds
    (clipping keeps an isotonic solution optimal under box bounds).
    """
    offsets = np.concatenate([[0.0], np.cumsum(widths)[:-1]])
    target = wanted - offsets - widths / 2.0
    blocks: list[list[float]] = []  # [sum, count] of pooled targets
    for value in target:
        blocks.append([float(value), 1.0])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] > blocks[-1][0] / blocks[-1][1]:
            total, count = blocks.pop()
            blocks[-1][0] += total
            blocks[-1][1] += count
    t = np.concatenate([np.full(int(count), total / count) for total, count in blocks])
    t = np.clip(t, 0.0, span - offsets[-1] - widths[-1])
    return t + offsets + widths / 2.0


# --- amplitude axis --------------------------------------------------------------------------------
def _set_amplitude_axis(ax: Axes, floor: float, peak: float, *, bottom: float, top: float) -> None:
    """Scale the log axis so ``floor`` sits at axes fraction ``bottom`` and ``peak`` at ``top``.

    Below the floor lies the rug strip and above the peak the label row; the amplitude ticks
    are the decades between floor and peak, so none is printed beside the strip.
    """
    a, b = np.log10(floor), np.log10(max(peak, floor * 10.0))
    scale = (b - a) / (top - bottom)
    ax.set_ylim(10.0 ** (a - bottom * scale), 10.0 ** (b + (1.0 - top) * scale))
    decades = np.arange(np.ceil(a), np.floor(b) + 1.0)
    step = int(np.ceil(decades.size / MAX_DECADE_TICKS)) or 1
    ax.yaxis.set_major_locator(FixedLocator(10.0 ** decades[::step]))


_SUPERSCRIPT = str.maketrans("-0123456789",
                             "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def _decade(value: float, _position: int) -> str:
    """``10⁻³`` for 1e-3, in plain text (no mathtext, see the module docstring)."""
    return "10" + str(round(np.log10(value))).translate(_SUPERSCRIPT)
