"""JSON and TOML with bounded nesting and numbers (diagnostics.bounded_parse): the bounds are
exact, strings and comments do not count, and what is refused never reaches the parser."""

from __future__ import annotations

import pytest

from diagnostics.bounded_parse import check_text, loads_json, loads_toml
from diagnostics.errors import InputError
from diagnostics.settings import DEFAULT_SETTINGS

DEPTH = DEFAULT_SETTINGS.max_nesting_depth
DIGITS = DEFAULT_SETTINGS.max_number_digits


def test_json_nesting_up_to_the_bound_is_parsed_one_more_is_refused() -> None:
    assert loads_json("[" * DEPTH + "]" * DEPTH, "f") == eval("[" * DEPTH + "]" * DEPTH)
    with pytest.raises(InputError, match=f"nests more than {DEPTH} levels deep"):
        loads_json("[" * (DEPTH + 1) + "]" * (DEPTH + 1), "f")


def test_mixed_objects_and_arrays_count_alike() -> None:
    half = DEPTH // 2
    text = '{"a": [' * half + "1" + "]}" * half
    assert loads_json(text, "f") is not None
    with pytest.raises(InputError, match="nests more than"):
        loads_json('{"a": [' * half + '{"b": 1}' + "]}" * half, "f")


def test_a_5000_deep_array_is_refused_at_its_65th_bracket_not_by_recursion() -> None:
    with pytest.raises(InputError, match=f"at character {DEPTH}"):
        loads_json("[" * 5000 + "]" * 5000, "gearset")


def test_digit_runs_up_to_the_bound_are_parsed_one_more_is_refused() -> None:
    assert loads_json("[" + "7" * DIGITS + "]", "f") == [int("7" * DIGITS)]
    with pytest.raises(InputError, match=f"more than {DIGITS} digits"):
        loads_json("[" + "7" * (DIGITS + 1) + "]", "f")
    with pytest.raises(InputError, match=f"more than {DIGITS} digits"):
        loads_json('{"sun_teeth": 1' + "0" * 5000 + "}", "gearset")  # Python's limit is 4300


def test_brackets_and_digits_inside_strings_do_not_count() -> None:
    text = '{"a": "' + "[" * 1000 + "9" * 1000 + '\\"[[[", "b": "\\\\"}'
    assert loads_json(text, "f")["a"].startswith("[[[")


def test_errors_name_where() -> None:
    with pytest.raises(InputError) as caught:
        loads_json("[" * 100, "form field `gearset`")
    assert caught.value.where == "form field `gearset`"
    with pytest.raises(InputError, match="not valid JSON"):
        loads_json("{", "f")


def test_toml_strings_and_comments_do_not_count() -> None:
    text = ("[gearset]\n# " + "[" * 500 + "\n"
            "a = '" + "[" * 500 + "'\n"
            'b = """' + "[" * 500 + '\\""" still"""\n'
            "c = '''" + "{" * 500 + "'''\n"
            "d = 1_000_000\n")
    data = loads_toml(text, "f")
    assert data["gearset"]["d"] == 1_000_000 and data["gearset"]["c"] == "{" * 500


def test_toml_nesting_by_brackets_and_by_dotted_keys_is_bounded() -> None:
    with pytest.raises(InputError, match="nests more than"):
        loads_toml("a = " + "[" * 50_000 + "]" * 50_000, "f")
    dotted = "a" + ".a" * DEPTH + " = 1\n"  # DEPTH + 1 tables: no bracket at all
    with pytest.raises(InputError, match="the value nests more than"):
        loads_toml(dotted, "f")
    assert loads_toml("a" + ".a" * (DEPTH - 2) + " = 1\n", "f")


def test_toml_digit_runs_count_underscores() -> None:
    with pytest.raises(InputError, match="digits"):
        loads_toml("a = 1" + "_000" * 40 + "\n", "f")


def test_check_text_is_linear_on_long_flat_text() -> None:
    """A megabyte of flat JSON passes (the scan is one loop over the characters)."""
    check_text("[" + "1," * 500_000 + "1]", "f")
