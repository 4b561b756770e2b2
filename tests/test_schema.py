"""The shared settings validator: exact results and messages per kind."""

import pytest

from wheatnav.schema import Spec, check_table, check_value, describe, spec_of_default


@pytest.mark.parametrize("value,spec,expected", [
    (3, Spec("float", (0.0, 5.0), "m"), 3.0),
    (5.0, Spec("float", (0.0, 5.0)), 5.0),          # inclusive upper bound
    (4.0, Spec("int", (1, 8)), 4),                  # an integral float is an int
    (-1e9, Spec("float"), -1e9),                    # no range: any finite number
    (True, Spec("bool"), True),
    ("below", Spec("choice", ("above", "below")), "below"),
    ("23:59", Spec("time"), "23:59"),
    ("02-29", Spec("date"), "02-29"),
    ("x", Spec("str"), "x"),
])
def test_accepts_and_converts(value, spec, expected):
    out = check_value("k", value, spec)
    assert out == expected and type(out) is type(expected)


@pytest.mark.parametrize("value,spec,message", [
    (5.01, Spec("float", (0.0, 5.0), "m"), "k = 5.01: must be float in [0.0, 5.0] m"),
    (True, Spec("float", (0.0, 5.0)), "k = True: must be float in [0.0, 5.0]"),   # bool is no number
    (float("nan"), Spec("float"), "k = nan: must be a finite float"),
    (2.5, Spec("int", (1, 8)), "k = 2.5: must be int in [1, 8]"),
    ("3", Spec("int", (1, 8)), "k = '3': must be int in [1, 8]"),
    (1, Spec("bool"), "k = 1: must be bool (true or false)"),
    ("left", Spec("choice", ("above", "below")), "k = 'left': must be one of 'above', 'below'"),
    ("24:00", Spec("time"), 'k = \'24:00\': must be a string "HH:MM" (00:00-23:59)'),
    ("13-01", Spec("date"), 'k = \'13-01\': must be a string "MM-DD"'),
    (3, Spec("str"), "k = 3: must be a string"),
])
def test_rejects_with_one_line(value, spec, message):
    class MyError(ValueError):
        pass

    with pytest.raises(MyError) as ei:
        check_value("k", value, spec, MyError)
    assert str(ei.value) == message


def test_bad_spec_kind_is_misuse():
    with pytest.raises(ValueError, match="spec kind 'number'"):
        check_value("k", 1, Spec("number"))


def test_table_unknown_key_and_not_a_table():
    specs = {"a": Spec("int", (0, 3)), "b": Spec("bool")}
    assert check_table("s", {"a": 2.0}, specs) == {"a": 2}
    with pytest.raises(ValueError, match=r"^s\.c: unknown key \(known: a, b\)$"):
        check_table("s", {"c": 1}, specs)
    with pytest.raises(ValueError, match=r"^s: must be a table"):
        check_table("s", 3, specs)
    with pytest.raises(ValueError, match=r"^s\.a = 4: must be int in \[0, 3\]$"):
        check_table("s", {"a": 4}, specs)


def test_spec_of_default_and_describe():
    assert spec_of_default(True) == Spec("bool")
    assert spec_of_default(3) == Spec("int")
    assert spec_of_default(0.5) == Spec("float")
    assert spec_of_default("edge") == Spec("str")
    assert describe(Spec("float", (0.0, 1.0), "m")) == "float in [0.0, 1.0] m"
