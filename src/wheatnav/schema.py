"""One validator for every settings file: scenarios, vision profiles, navigation configs.

Each settings module keeps its own declarative table of keys; this module checks one value
against one entry (type, allowed range, unit) and words the one-line error the same way for
all of them: ``<label> = <value>: must be <what>``, e.g.
``scenario key 'field.length_m' = 1000: must be float in [2.0, 400.0] m``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any, NamedTuple

KINDS = ("float", "int", "bool", "str", "choice", "time", "date")

_TIME_RE = re.compile(r"^([01]\d|2[0-3]):[0-5]\d$")
_DATE_RE = re.compile(r"^(0[1-9]|1[0-2])-(0[1-9]|[12]\d|3[01])$")


class Spec(NamedTuple):
    """What one settings key accepts.

    Attributes
    ----------
    kind : str
        One of `KINDS`: ``float``, ``int``, ``bool``, ``str``, ``choice``, ``time`` ("HH:MM"),
        ``date`` ("MM-DD").
    range : tuple or None
        ``(lo, hi)`` inclusive for numbers (None: any finite number), the allowed values for
        ``choice``.
    unit : str
        Unit of a number, for the message ("m", "deg", ...).
    """

    kind: str
    range: tuple | None = None
    unit: str = ""


def describe(spec: Spec) -> str:
    """What a key accepts, in words: ``float in [0.0, 1.0] m``, ``one of 'a', 'b'``, ..."""
    if spec.kind in ("float", "int"):
        if spec.range is None:
            return f"a finite {spec.kind}" if spec.kind == "float" else "an int"
        lo, hi = spec.range
        return f"{spec.kind} in [{lo}, {hi}]" + (f" {spec.unit}" if spec.unit else "")
    if spec.kind == "bool":
        return "bool (true or false)"
    if spec.kind == "choice":
        return "one of " + ", ".join(repr(c) for c in spec.range)
    if spec.kind == "time":
        return 'a string "HH:MM" (00:00-23:59)'
    if spec.kind == "date":
        return 'a string "MM-DD"'
    return "a string"


def spec_of_default(default: Any) -> Spec:
    """The spec a typed default implies (no range): for tables that carry only defaults."""
    if isinstance(default, bool):
        return Spec("bool")
    if isinstance(default, int):
        return Spec("int")
    if isinstance(default, float):
        return Spec("float")
    return Spec("str")


def check_value(label: str, value: Any, spec: Spec,
                error: Callable[[str], Exception] = ValueError) -> Any:
    """Check one value; return it converted (int -> float for ``float`` keys).

    Parameters
    ----------
    label : str
        How the message names the key, e.g. ``"colour.hue_min_deg"``.
    value : object
        As parsed from TOML or given on the command line.
    spec : Spec
    error : callable
        Exception class (a ValueError subclass) raised with the one-line message.

    Raises
    ------
    error
        ``<label> = <value!r>: must be <describe(spec)>``.
    """
    if spec.kind not in KINDS:
        raise ValueError(f"spec kind {spec.kind!r}: must be one of {', '.join(KINDS)}")

    raw = value  # the message shows the value as the user wrote it

    def bad() -> Exception:
        return error(f"{label} = {raw!r}: must be {describe(spec)}")

    if spec.kind in ("float", "int"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad()
        if spec.kind == "int":
            if isinstance(value, float):
                if not value.is_integer():
                    raise bad()
                value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise bad()
        if spec.range is not None and not (spec.range[0] <= value <= spec.range[1]):
            raise bad()
        return value
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise bad()
        return value
    if spec.kind == "choice":
        if isinstance(value, bool) or value not in spec.range:
            raise bad()
        return value
    if not isinstance(value, str):
        raise bad()
    if spec.kind == "time" and not _TIME_RE.match(value):
        raise bad()
    if spec.kind == "date" and not _DATE_RE.match(value):
        raise bad()
    return value


def check_table(label: str, values: Any, specs: dict[str, Spec],
                error: Callable[[str], Exception] = ValueError) -> dict[str, Any]:
    """Check a table of settings (one TOML ``[section]``) against its specs.

    Parameters
    ----------
    label : str
        The section's name in messages (``"colour"``); keys are named ``<label>.<key>``.
    values : dict
        The parsed table.
    specs : dict
        Key -> Spec; keys not listed are unknown.

    Returns
    -------
    dict
        The checked, converted values (only the keys given).

    Raises
    ------
    error
        One line: not a table, an unknown key (with the known ones), or a bad value.
    """
    if not isinstance(values, dict):
        raise error(f"{label}: must be a table ([{label}] section)")
    out = {}
    for key, value in values.items():
        spec = specs.get(key)
        name = f"{label}.{key}" if label else key
        if spec is None:
            raise error(f"{name}: unknown key (known: {', '.join(specs)})")
        out[key] = check_value(name, value, spec, error)
    return out
