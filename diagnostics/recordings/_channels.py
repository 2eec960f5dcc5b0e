"""What the acquisition-format readers share: choosing a channel, units, the sample clock.

MATLAB, TDMS, WAV and plain-text files hold named (or numbered) channels of samples in the
acquisition system's units, and often no sample rate. Each reader lists its *candidates* (every
numeric vector long enough to be a record, with its name) and hands them here, with the options
the user gave where the file does not say (:class:`ReadOptions`): which channel is the
acceleration, which the tachometer, the sample rate and the units. The messages are the same for
every format; ``supply`` names the option that would fix them (``"channel"``,
``"tachometer_channel"``, ``"sample_rate_hz"``, ``"units"``) so that the command line and the
HTTP service add their own wording.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from diagnostics.errors import RecordingError
from diagnostics.recordings._pieces import piece_bounds
from diagnostics.recordings.recording import Recording
from diagnostics.recordings.sources import Source, buffer_of, is_bytes, is_path

#: Standard gravity, m/s^2 (CGPM 1901, the conventional value of g_n).
STANDARD_GRAVITY = 9.80665
#: Acceleration units the readers convert to m/s^2, by the spellings accepted, and the factor.
UNITS: dict[str, float] = {
    "m/s^2": 1.0, "m/s2": 1.0, "m/s**2": 1.0,
    "mm/s^2": 1e-3, "mm/s2": 1e-3,
    "g": STANDARD_GRAVITY,
    "mg": 1e-3 * STANDARD_GRAVITY,
    "ft/s^2": 0.3048, "ft/s2": 0.3048,
    "in/s^2": 0.0254, "in/s2": 0.0254,
}
#: At most this many characters of a cell, name or library message are quoted in a message.
QUOTE_CHARS = 40
#: Candidates listed in a "choose a channel" message (a TDMS file may hold hundreds).
LISTED = 12


@dataclass(frozen=True)
class ReadOptions:
    """What the user says about a file that does not say it itself.

    Parameters
    ----------
    sample_rate_hz : float, optional
        Sampling rate, Hz; required when the file stores neither a rate nor a time channel.
    channel : str or int, optional
        The acceleration channel: a variable (MATLAB), ``group/channel`` (TDMS), column (text,
        by header name) or, for all, a 0-based index; a string of digits that is no channel's
        name is an index. Default: the only candidate.
    tachometer_channel : str or int, optional
        The once-per-carrier-revolution pulse channel (V), chosen the same way. Default: none.
    units : str, optional
        Units of the acceleration channel (:data:`UNITS`); default m/s^2.
    """

    sample_rate_hz: float | None = None
    channel: str | int | None = None
    tachometer_channel: str | int | None = None
    units: str | None = None

    def given(self) -> list[str]:
        """The names of the options that are set."""
        return [k for k in ("sample_rate_hz", "channel", "tachometer_channel", "units")
                if getattr(self, k) is not None]


def quoted(text: object) -> str:
    """``repr`` of ``text`` cut to :data:`QUOTE_CHARS` characters (a cell may be megabytes)."""
    text = str(text)
    if len(text) <= QUOTE_CHARS:
        return repr(text)
    return repr(text[:QUOTE_CHARS]) + f"... ({len(text)} characters)"


def unit_factor(units: str | None, where: str) -> float:
    """The factor from ``units`` to m/s^2 (1 for None).

    Raises
    ------
    RecordingError
        Units not in :data:`UNITS` (the message lists them), ``supply="units"``.
    """
    if units is None:
        return 1.0
    key = str(units).strip().replace(" ", "")
    factor = UNITS.get(key, UNITS.get(key.lower()))
    if factor is None:
        names = [u for u in UNITS if "^" in u or u in ("g", "mg")]
        raise RecordingError(f"unknown acceleration units {quoted(units)}; the known units are "
                             f"{', '.join(names)} (also written m/s2 ...; g = "
                             f"{STANDARD_GRAVITY} m/s^2)", where,
                             supply="units")
    return factor


def check_rate(value: object, where: str) -> float:
    """A user-given sample rate as a positive finite float (``supply="sample_rate_hz"``)."""
    try:
        rate = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise RecordingError(f"sample_rate_hz must be a positive finite number, Hz (given "
                             f"{quoted(value)})", where, supply="sample_rate_hz")
    return rate


def listing(candidates: Mapping[str, int]) -> str:
    """``'a' (1000 samples), 'b' (1000 samples)`` for at most :data:`LISTED` candidates."""
    items = [f"{i}: {quoted(n)} ({size} samples)" for i, (n, size) in enumerate(candidates.items())]
    more = len(items) - LISTED
    return ", ".join(items[:LISTED]) + (f" and {more} more" if more > 0 else "")


def choose(candidates: Mapping[str, int], wanted: str | int | None, option: str,
           what: str, where: str) -> str | None:
    """The candidate named or numbered by ``wanted``.

    Parameters
    ----------
    candidates : mapping of str to int
        Channel name -> sample count, in the file's order.
    wanted : str, int or None
        The user's choice; None takes the only candidate (``option="channel"``) or none.
    option : {"channel", "tachometer_channel"}
        The option ``wanted`` came from (the error's ``supply``).
    what : str
        What the file calls a channel, for messages: ``"variable"``, ``"channel"``, ``"column"``.

    Raises
    ------
    RecordingError
        No candidate, several and no choice, or a choice that is none of them; the message
        lists the candidates with their lengths and indices.
    """
    if not candidates:
        raise RecordingError(f"the file holds no numeric {what} of at least 2 samples", where)
    if wanted is None:
        if option != "channel":
            return None
        if len(candidates) == 1:
            return next(iter(candidates))
        raise RecordingError(f"the file holds {len(candidates)} candidate {what}s: "
                             f"{listing(candidates)}; choose the acceleration by name or index",
                             where, supply="channel")
    if isinstance(wanted, str) and wanted in candidates:
        return wanted
    index: int | None = None
    if isinstance(wanted, int | np.integer) and not isinstance(wanted, bool):
        index = int(wanted)
    elif isinstance(wanted, str) and wanted.strip().isdigit():
        index = int(wanted.strip())
    if index is not None and 0 <= index < len(candidates):
        return list(candidates)[index]
    label = "tachometer_channel" if option == "tachometer_channel" else "channel"
    raise RecordingError(f"{label} {quoted(wanted)} is not a {what} of the file; its candidate "
                         f"{what}s are {listing(candidates)}", where, supply=option)


def finite_samples(values: np.ndarray, name: str, where: str, *, row_offset: int | None = None,
                   what: str = "channel", first: int = 0) -> np.ndarray:
    """``values`` as 1-D float64, refusing NaN and infinities by channel name and position.

    ``row_offset`` (text files) turns a sample index into a line number in the message;
    ``first`` is the index of ``values[0]`` in the channel (a piece of it).
    """
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    finite = np.isfinite(arr)
    if not finite.all():
        i = int(np.argmin(finite))
        at = f"line {first + i + row_offset}" if row_offset is not None \
            else f"sample index {first + i}"
        raise RecordingError(f"{what} {quoted(name)} has a non-finite value ({float(arr[i])!r}) "
                             f"at {at}; every sample must be a finite number", where)
    return arr


def rate_from_time(time: np.ndarray, name: str, given: float | None, where: str) -> float:
    """The sample rate a time channel shows, checked against a given one.

    A time channel must increase in uniform steps (no step more than half a step from the
    mean: gaps and repeated rows are refused, rounding of printed times is not). Its unit is
    seconds unless its name says ``ms``; a step that gives a rate below 1 kHz in seconds but
    1 kHz .. 10 MHz in milliseconds is taken for milliseconds only when ``given`` agrees, and
    otherwise named in the error.

    Raises
    ------
    RecordingError
        Non-uniform time, a rate that disagrees with ``given``, or time that looks like
        milliseconds with no rate given (``supply="sample_rate_hz"``).
    """
    steps = np.diff(time)
    return rate_from_steps(StepStats.of(time), name, given, where, steps)


@dataclass
class StepStats:
    """What :func:`rate_from_time` needs of a time channel, gathered block by block: the
    count, first and last values, and the smallest and largest step with where they are
    first reached (a NaN step is the worst)."""

    n: int = 0
    first: float = math.nan
    last: float = math.nan
    first_step: float = math.nan
    min_step: float = math.inf
    min_at: int = -1
    max_step: float = -math.inf
    max_at: int = -1
    nan_at: int = -1

    @classmethod
    def of(cls, values: np.ndarray) -> StepStats:
        stats = cls()
        stats.add(values)
        return stats

    def add(self, values: np.ndarray) -> None:
        """Take the next values of the channel."""
        if values.size == 0:
            return
        before = self.n
        joined = values if before == 0 else np.concatenate([[self.last], values])
        offset = 0 if before == 0 else before - 1  # index of joined's first step
        if before == 0:
            self.first = float(values[0])
        self.n += values.size
        self.last = float(values[-1])
        steps = np.diff(joined)
        if steps.size == 0:
            return
        if offset == 0:
            self.first_step = float(steps[0])
        nan = np.isnan(steps)
        if nan.any() and self.nan_at < 0:
            self.nan_at = offset + int(np.argmax(nan))
        if nan.all():
            return
        i = int(np.nanargmin(steps))
        if steps[i] < self.min_step:
            self.min_step, self.min_at = float(steps[i]), offset + i
        i = int(np.nanargmax(steps))
        if steps[i] > self.max_step:
            self.max_step, self.max_at = float(steps[i]), offset + i

    @property
    def mean_step(self) -> float:
        return (self.last - self.first) / (self.n - 1)

    def uniform(self, within: float) -> bool:
        """Whether every step is within ``within`` of the mean step, and that is > 0."""
        mean = self.mean_step
        return bool(mean > 0 and self.nan_at < 0 and self.max_step - mean <= within * mean
                    and mean - self.min_step <= within * mean)

    def worst(self) -> tuple[int, float]:
        """(index, value) of the step farthest from the mean (the first such; ``np.argmax``
        of the deviations), or of the first step when the mean is not positive."""
        mean = self.mean_step
        if not mean > 0:
            return 0, self.first_step
        if self.nan_at >= 0:
            return self.nan_at, math.nan
        up, down = self.max_step - mean, mean - self.min_step
        if up > down or (up == down and self.max_at < self.min_at):
            return self.max_at, self.max_step
        return self.min_at, self.min_step


def rate_from_steps(stats: StepStats, name: str, given: float | None, where: str,
                    steps: np.ndarray | None = None) -> float:
    """:func:`rate_from_time` of a time channel known by its :class:`StepStats`."""
    if stats.n < 2:
        raise RecordingError(f"time {quoted(name)} has {stats.n} value(s); a record needs at "
                             "least 2 samples", where)
    mean_step = stats.mean_step
    if not stats.uniform(0.5):
        i, step = stats.worst()
        if steps is not None and mean_step > 0:  # the array is there: numpy's own argmax
            i = int(np.argmax(np.abs(steps - mean_step)))
            step = float(steps[i])
        raise RecordingError(f"time {quoted(name)} does not increase in uniform steps (step "
                             f"{step!r} after sample index {i}, mean step {mean_step!r}); "
                             "a record needs one uniform sample clock", where)
    in_ms = re.search(r"(^|[^a-z])ms([^a-z]|$)", name.lower()) is not None
    rate = (1000.0 if in_ms else 1.0) / mean_step
    if given is not None:
        if math.isclose(rate, given, rel_tol=1e-3):
            return given
        if not in_ms and math.isclose(1000.0 * rate, given, rel_tol=1e-3):
            return given  # time in milliseconds, as the given rate confirms
        raise RecordingError(f"time {quoted(name)} has steps of {mean_step:.6g}, i.e. {rate:.6g} "
                             f"Hz, but sample_rate_hz is {given:g}", where,
                             supply="sample_rate_hz")
    if not in_ms and rate < 1e3 <= 1000.0 * rate <= 1e7:
        raise RecordingError(f"time {quoted(name)} looks like milliseconds: its step "
                             f"{mean_step:.6g} gives {rate:.6g} Hz in seconds, {1000 * rate:.6g} "
                             f"Hz in milliseconds; give sample_rate_hz (e.g. {1000 * rate:.6g})",
                             where, supply="sample_rate_hz")
    return rate


@dataclass(frozen=True)
class Choice:
    """The channels of a file chosen for a record, and its checked rate and unit factor."""

    accel: str
    tach: str | None
    rate: float
    factor: float
    n_samples: int


def choose_channels(where: str, rate: float | None, sizes: Mapping[str, int],
                    options: ReadOptions, *, what: str) -> Choice:
    """The acceleration and tachometer among the candidates, the rate and the unit factor,
    checked before any sample is read (:func:`build`'s checks but finiteness).

    Raises
    ------
    RecordingError
        As :func:`build`: no or several candidates, an unknown choice, unknown units, no rate,
        the same channel chosen twice, channels of different lengths, fewer than 2 samples.
    """
    accel = choose(sizes, options.channel, "channel", what, where)
    tach = choose(sizes, options.tachometer_channel, "tachometer_channel", what, where)
    factor = unit_factor(options.units, where)
    if rate is None:
        if options.sample_rate_hz is None:
            raise RecordingError(f"the file does not say its sample rate; give sample_rate_hz "
                                 f"for {what} {quoted(accel)}", where,
                                 supply="sample_rate_hz")
        rate = check_rate(options.sample_rate_hz, where)
    assert accel is not None
    if tach is not None:
        if tach == accel:
            raise RecordingError(f"{what} {quoted(accel)} is chosen as both the acceleration "
                                 "and the tachometer", where, supply="tachometer_channel")
        if sizes[tach] != sizes[accel]:
            raise RecordingError(f"tachometer {what} {quoted(tach)} has {sizes[tach]} samples "
                                 f"but {quoted(accel)} has {sizes[accel]}; they must share "
                                 "one sample clock", where, supply="tachometer_channel")
    if sizes[accel] < 2:
        raise RecordingError(f"{what} {quoted(accel)} has {sizes[accel]} sample(s); a record "
                             "needs at least 2 samples", where)
    return Choice(accel, tach, rate, factor, sizes[accel])


def build(where: str, fmt: str, rate: float | None, channels: Mapping[str, np.ndarray],
          options: ReadOptions, *, what: str, label: str | None = None,
          row_offset: int | None = None, start_time_s: float = 0.0) -> Recording:
    """The :class:`Recording` of the chosen channels of a file.

    Parameters
    ----------
    where : str
        The file, for messages.
    fmt : str
        :attr:`Recording.format` (``"mat"``, ``"tdms"``, ``"wav"``, ``"text"``).
    rate : float or None
        What the file says the rate is (already checked against ``options``), or None.
    channels : mapping of str to numpy.ndarray
        Every candidate channel by name, in the file's order (arrays may be lazy-loaded views).
    options : ReadOptions
    what : str
        What the format calls a channel (``"variable"``, ``"channel"``, ``"column"``).
    label : str, optional
        :attr:`Recording.source` (None for a path: ``where``).
    """
    sizes = {name: int(np.size(values)) for name, values in channels.items()}
    choice = choose_channels(where, rate, sizes, options, what=what)
    return piece_of_choice(where, fmt, choice, channels[choice.accel],
                           None if choice.tach is None else channels[choice.tach], 0, what=what,
                           label=label, row_offset=row_offset, start_time_s=start_time_s)


def build_pieces(where: str, fmt: str, rate: float | None, sizes: Mapping[str, int],
                 load: Callable[[str, int, int], np.ndarray], options: ReadOptions,
                 max_samples: int, *, what: str, label: str | None = None,
                 start_time_s: float = 0.0,
                 length_only: bool = False) -> Iterator[Recording | tuple[int, float]]:
    """The record of the chosen channels as consecutive pieces, each loaded when reached.

    With ``length_only`` the one item is (samples, rate) of the chosen channels: nothing is
    loaded.

    Parameters
    ----------
    sizes : mapping of str to int
        Every candidate channel's length, in the file's order.
    load : callable
        ``load(name, first, stop)``: samples ``first:stop`` of a channel (any numeric dtype;
        integer PCM already scaled).
    max_samples : int
        Samples per piece (:func:`~diagnostics.recordings._pieces.piece_bounds`).
    where, fmt, rate, options, what, label, start_time_s
        As for :func:`build`, whose checks and messages these are (finiteness piece by
        piece, the sample index counted from the start of the record).
    """
    choice = choose_channels(where, rate, sizes, options, what=what)
    if length_only:
        yield choice.n_samples, choice.rate
        return
    for first, stop in piece_bounds(choice.n_samples, max_samples):
        tach = None if choice.tach is None else load(choice.tach, first, stop)
        yield piece_of_choice(where, fmt, choice, load(choice.accel, first, stop), tach, first,
                              what=what, label=label, row_offset=None,
                              start_time_s=start_time_s)


def piece_of_choice(where: str, fmt: str, choice: Choice, accel_values: np.ndarray,
                    tach_values: np.ndarray | None, first: int, *, what: str, label: str | None,
                    row_offset: int | None, start_time_s: float) -> Recording:
    """The record (or the piece from sample ``first``) of the chosen channels' samples."""
    accel = finite_samples(accel_values, choice.accel, where, row_offset=row_offset,
                           what=what, first=first) * choice.factor
    tach = None
    if tach_values is not None:
        assert choice.tach is not None
        tach = finite_samples(tach_values, choice.tach, where, row_offset=row_offset,
                              what=what, first=first)
        tach.flags.writeable = False
    accel.flags.writeable = False
    start = start_time_s if first == 0 else start_time_s + first / choice.rate
    return Recording(choice.rate, start, accel, tach, {}, None, None,
                     where if label is None else label, fmt)


def given_rate(options: ReadOptions, where: str) -> float | None:
    """The checked ``options.sample_rate_hz``, or None."""
    return None if options.sample_rate_hz is None else check_rate(options.sample_rate_hz, where)


def agree_rate(stored: float, options: ReadOptions, where: str, what: str) -> float:
    """The rate the file stores, refusing a given ``sample_rate_hz`` that differs by > 0.1 %."""
    given = given_rate(options, where)
    if given is not None and not math.isclose(stored, given, rel_tol=1e-3):
        raise RecordingError(f"the file's {what} says {stored:g} Hz but sample_rate_hz is "
                             f"{given:g}", where, supply="sample_rate_hz")
    return stored


def as_file(source: Source, where: str) -> Any:
    """What a format library opens: a path as it is, else a seekable binary file whose content
    starts at offset 0 (bytes wrapped in :class:`io.BytesIO`; a file object not at its start
    has the rest of its content read).
    """
    if is_path(source):
        return source
    if is_bytes(source):
        return io.BytesIO(memoryview(source).cast("B"))  # type: ignore[arg-type]
    try:
        at_start = source.tell() == 0  # type: ignore[union-attr]
    except (AttributeError, OSError):
        at_start = False
    return source if at_start else io.BytesIO(buffer_of(source, where))  # type: ignore[arg-type]


def library_error(exc: BaseException, where: str, what: str) -> RecordingError:
    """A :class:`RecordingError` for a file its format's library cannot parse (truncated,
    corrupt), with the library's reason cut to a bounded length."""
    reason = str(exc) or type(exc).__name__
    if len(reason) > 2 * QUOTE_CHARS:
        reason = reason[:2 * QUOTE_CHARS] + "..."
    return RecordingError(f"not a readable {what} file (truncated or corrupt?): {reason}", where)
