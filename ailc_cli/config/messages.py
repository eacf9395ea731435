"""How a config error reads: pydantic's validation errors as one issue per field, with the fix.

Both the loader (a file, ``--set``) and the schema (an assignment from
Python) turn a :class:`pydantic.ValidationError` into a
:class:`~ailc_cli.errors.ConfigError` here, so that both say the same thing:
the dotted field, what was expected, what was given (:func:`shown`) and how
to fix it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from ..errors import ConfigError, ConfigIssue

#: The most characters of a value a message quotes (issue 20): a 40-million-number value is not repeated.
MAX_SHOWN = 100


def shown(value: Any) -> str:
    """A value as messages show it: booleans (Python's and NumPy's) as YAML writes them, in lists too.

    YAML reads ``off`` and ``no`` as false; a message saying ``(got False)`` or ``(got np.False_)`` would
    show neither what was typed nor its YAML form. Lists, tuples and arrays are shown as YAML lists.
    At most :data:`MAX_SHOWN` characters are shown, the rest as ``...``; a long list or string is
    measured only as far as that.
    """
    text = _shown(value, MAX_SHOWN + 1)
    return text if len(text) <= MAX_SHOWN else f"{text[: MAX_SHOWN - 3]}..."


def _shown(value: Any, budget: int) -> str:
    """:func:`shown` without the cut, stopping once ``budget`` characters are written (a huge list costs little)."""
    if isinstance(value, str) and len(value) > budget:
        return repr(value[:budget])
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value)).lower()
    if isinstance(value, np.ndarray):
        small = value.size <= budget  # a 0-d array is its scalar
        return _shown(value.tolist() if small else value.ravel()[:budget].tolist(), budget)
    if isinstance(value, (list, tuple, dict)):  # item by item, until the budget is spent
        items = value.items() if isinstance(value, dict) else value
        parts: list[str] = []
        used = 1
        for item in items:
            if used > budget:
                parts.append("...")
                break
            if isinstance(value, dict):
                key = _shown(item[0], budget - used)
                parts.append(f"{key}: {_shown(item[1], budget - used - len(key) - 2)}")
            else:
                parts.append(_shown(item, budget - used))
            used += len(parts[-1]) + 2
        return ("{%s}" if isinstance(value, dict) else "[%s]") % ", ".join(parts)
    if isinstance(value, int) and value.bit_length() > 4 * budget:  # str() of a huge int is quadratic
        return f"<an integer of {value.bit_length()} bits>"
    return repr(value)[: budget + 1]


#: pydantic's names of union members and validators in an error's location (a config key is never one of them,
#: but may contain a hyphen: a typo like ``t-settle`` must still be named)
_PYDANTIC_TAGS = frozenset(
    {
        "constrained-float",
        "constrained-int",
        "constrained-str",
        "function-after",
        "function-before",
        "function-wrap",
        "function-plain",
        "lax-or-strict",
        "json-or-python",
        "nullable",
        "tagged-union",
    }
)


def _model_names() -> set[str]:
    """Class names of every pydantic model (the config blocks, also kinds registered later): pydantic names a
    union's model member by its class in an error's location (``boundary_layer.BoundaryLayer.width``)."""
    names: set[str] = set()
    todo = list(BaseModel.__subclasses__())
    while todo:
        cls = todo.pop()
        if cls.__name__ not in names:
            names.add(cls.__name__)
            todo.extend(cls.__subclasses__())
    return names


def format_location(loc: tuple[Any, ...]) -> str:
    """A pydantic error location as a dotted config path, e.g. ``initial_conditions.positions[0][1]``."""
    # pydantic puts union-member tags (e.g. 'list[float]', 'literal[...]') into
    # the location; keep only the real keys and list indices.
    out: list[str] = []
    models = _model_names()
    for item in loc:
        if isinstance(item, int):
            out.append(f"[{item}]")
        elif isinstance(item, str) and ("[" in item or item in _PYDANTIC_TAGS or item in models):
            continue  # a union member (a type, a validator, a model class), not a key
        else:
            out.append(("." if out else "") + str(item))
    return "".join(out)


def _fix_for(kind: str) -> str:
    """A fix for a pydantic error type (the message already says what was expected)."""
    if kind.endswith(("_parsing", "_type")) or kind in {"list_type", "dict_type"}:
        return "write a value of that type; docs/configs.md (Every key) lists every key with its default."
    if kind in {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}:
        return "choose a value inside that range."
    if kind == "finite_number":
        return "give a finite number (not .inf or .nan)."
    if kind == "literal_error":
        return "use one of the listed values."
    if kind in {"too_short", "too_long"}:
        return "give the number of entries the message names."
    return "correct the value as the message says."


def issues_from_validation(exc: ValidationError) -> list[ConfigIssue]:
    """One issue per field, in the order pydantic reports them.

    A union (``q_cutoff: float | 'none'``, ``boundary_layer: 'auto' | {...}``)
    reports one error per member: the members' expectations are said together
    (``Input should be a valid number, or 'none'``), and a member that failed
    only because the value is a mapping gives way to the errors inside that
    mapping (``boundary_layer.widht: unknown key``).
    """
    found: dict[str, list[tuple[str, str, str]]] = {}  # field -> [(message, got, fix)]
    for err in exc.errors():
        field = format_location(tuple(err["loc"]))
        if err["type"] == "extra_forbidden":
            entry = ("unknown key", "", "remove it or check its spelling against docs/configs.md (Every key).")
        elif err["type"] == "missing":
            entry = ("is required", "", "add it.")
        else:
            got = err.get("input")
            msg = err["msg"].removeprefix("Value error, ")  # a validator's own message
            msg, said, fix = msg.partition(" Fix: ")  # a message that names its fix (the URDF reader's)
            if said:
                entry = (msg.rstrip("."), "", fix)
            else:
                got_txt = f" (got {shown(got)})" if not isinstance(got, dict) and "(got " not in msg else ""
                entry = (msg, got_txt, _fix_for(err["type"]))
        if entry not in found.setdefault(field, []):
            found[field].append(entry)
    issues = []
    for field, entries in found.items():
        if any(other.startswith(f"{field}.") for other in found):
            continue  # the value was a mapping: what is wrong inside it says more than "should be 'auto'"
        messages = [m for m, _, _ in entries]
        if len(messages) > 1 and all(m.startswith("Input should be ") for m in messages):
            message = "Input should be " + ", or ".join(m.removeprefix("Input should be ") for m in messages)
        else:
            message = "; or ".join(messages)
        issues.append(ConfigIssue(field, f"{message}{entries[0][1]}.", entries[0][2]))
    return issues


def assignment_error(block: str, exc: ValidationError) -> ConfigError:
    """A rejected assignment to a config block from Python, as the :class:`ConfigError` a file would give."""
    issues = [
        ConfigIssue(f"{block}.{i.field}" if i.field else block, i.message, i.fix) for i in issues_from_validation(exc)
    ]
    return ConfigError(issues, "(assignment)")
