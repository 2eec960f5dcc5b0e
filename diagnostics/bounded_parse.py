"""JSON and TOML text parsed with bounded nesting and bounded numbers, or refused by name.

Python's ``json`` and ``tomllib`` recurse once per nesting level (``[[[[...`` 5000 deep raises
``RecursionError``) and build an ``int`` of any number of digits, which Python refuses past
4300 digits (``ValueError``, ``sys.int_max_str_digits``). Neither parser has an option for either
bound, and the process-wide digit limit would change every other ``int()`` of the process. So
the text is scanned once before it is parsed (:func:`check_text`): a linear pass that counts the
bracket depth outside strings (and comments, for TOML) and the length of every run of digits,
and refuses the first place past :attr:`~diagnostics.settings.DiagnosisSettings.max_nesting_depth`
or :attr:`~diagnostics.settings.DiagnosisSettings.max_number_digits`. No library offers such a
scan: a parser that took the bounds would need the same counting, which is all this is.

TOML can also nest without brackets (dotted keys ``a.b.c = 1`` and table headers), so the
parsed value's depth is measured again (:func:`check_depth`, iterative); and ``RecursionError``
and ``ValueError`` from the parsers are caught as a backstop. Every refusal is an
:class:`~diagnostics.errors.InputError` naming ``where``.
"""

from __future__ import annotations

import json
import tomllib
from typing import Any

from diagnostics.errors import InputError
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

_OPEN = frozenset("[{")
_CLOSE = frozenset("]}")
_DIGITS = frozenset("0123456789")


def check_text(text: str, where: str | None, *, toml: bool = False,
               settings: DiagnosisSettings = DEFAULT_SETTINGS) -> None:
    """Refuse JSON (or TOML) text nested too deep or holding a number with too many digits.

    One pass over the characters, outside strings: ``[`` and ``{`` open a level, ``]`` and
    ``}`` close one; a run of digits (TOML: with ``_`` separators) is counted. Unbalanced or
    malformed text is left to the parser.

    Parameters
    ----------
    text : str
    where : str or None
        What the message calls the text (a form field, ``body``, an MCAP metadata record).
    toml : bool
        TOML rules for strings (``'literal'``, ``\"\"\"multi-line\"\"\"``) and ``#`` comments.
    settings : DiagnosisSettings
        ``max_nesting_depth`` and ``max_number_digits``.

    Raises
    ------
    InputError
        The depth or a digit run past its bound, with the character offset.
    """
    max_depth, max_digits = settings.max_nesting_depth, settings.max_number_digits
    depth = run = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in _DIGITS or (toml and c == "_" and run):
            run += 1
            if run > max_digits:
                raise InputError(f"a number at character {i - run + 1} has more than "
                                 f"{max_digits} digits; a measured value has at most 17 "
                                 "significant digits", where)
            i += 1
            continue
        run = 0
        if c in _OPEN:
            depth += 1
            if depth > max_depth:
                raise InputError(f"the text nests more than {max_depth} levels deep (at "
                                 f"character {i}); a scenario or gear set nests 3 deep", where)
        elif c in _CLOSE:
            depth = max(depth - 1, 0)
        elif c == '"' or (toml and c == "'"):
            i = _string_end(text, i, toml)
            continue
        elif toml and c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        i += 1


def _string_end(text: str, i: int, toml: bool) -> int:
    """The index just after the string starting at ``text[i]`` (its end when unterminated)."""
    quote = text[i]
    if toml and text.startswith(quote * 3, i):
        end = text.find(quote * 3, i + 3)
        while quote == '"' and end > 0 and _escaped(text, end):
            end = text.find(quote * 3, end + 1)
        return len(text) if end < 0 else end + 3
    j = i + 1
    n = len(text)
    while j < n:
        c = text[j]
        if c == "\\" and quote == '"':
            j += 2
            continue
        if c == quote or (toml and c == "\n"):
            return j + 1
        j += 1
    return n


def _escaped(text: str, at: int) -> bool:
    """Whether ``text[at]`` follows an odd number of backslashes."""
    k = at - 1
    while k >= 0 and text[k] == "\\":
        k -= 1
    return (at - 1 - k) % 2 == 1


def check_depth(value: Any, where: str | None, *,
                settings: DiagnosisSettings = DEFAULT_SETTINGS) -> None:
    """Refuse a parsed value (dicts and lists) nested deeper than ``max_nesting_depth``.

    Iterative (an explicit stack), so a value too deep for recursion is measured too.
    """
    limit = settings.max_nesting_depth
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        if depth > limit:
            raise InputError(f"the value nests more than {limit} levels deep; a scenario or "
                             "gear set nests 3 deep", where)
        stack.extend((child, depth + 1) for child in children)


def loads_json(text: str | bytes, where: str | None, *,
               settings: DiagnosisSettings = DEFAULT_SETTINGS) -> Any:
    """``json.loads`` after :func:`check_text`.

    Raises
    ------
    InputError
        Too deep, too many digits, or not JSON (the parser's reason).
    """
    if isinstance(text, bytes | bytearray | memoryview):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError:
            raise InputError("not valid JSON: not UTF-8 text", where) from None
    check_text(text, where, settings=settings)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise InputError(f"not valid JSON: {_reason(exc)}", where) from None


def loads_toml(text: str, where: str | None, *,
               settings: DiagnosisSettings = DEFAULT_SETTINGS) -> dict[str, Any]:
    """``tomllib.loads`` after :func:`check_text`, and :func:`check_depth` of the result.

    Raises
    ------
    InputError
        Too deep, too many digits, or not TOML (the parser's reason).
    """
    check_text(text, where, toml=True, settings=settings)
    try:
        data = tomllib.loads(text)
    except (ValueError, RecursionError) as exc:  # TOMLDecodeError is a ValueError
        raise InputError(f"not valid TOML: {_reason(exc)}", where) from None
    check_depth(data, where, settings=settings)
    return data


def _reason(exc: BaseException) -> str:
    """A parser's reason, at most 80 characters (it may quote the text)."""
    reason = str(exc) or type(exc).__name__
    return reason if len(reason) <= 80 else reason[:80] + "..."
