"""YAML that people write, read within a bounded cost (issue 20).

Every YAML text ailc parses (experiment, sweep and robot files, ``--set``,
``--grid`` and ``--zip`` values, the config text stored in results files,
sweep manifests) goes through :func:`load_yaml`, which refuses, before the
work and with the line to look at:

- a text longer than :data:`MAX_YAML_BYTES` (a file is refused by its size,
  before it is read);
- a document that expands to more than :data:`MAX_NODES` values. PyYAML
  shares an aliased node, so loading an alias bomb is cheap; the cost comes
  later, when validation, a JSON round trip or a deep copy walks every copy.
  So the expanded size is counted over the event stream (an alias counts the
  whole size of its anchor, memoised per anchor), and the count stops at the
  limit, naming the alias that crossed it;
- nesting deeper than :data:`MAX_DEPTH` (PyYAML composes recursively);
- a scalar that Python cannot convert (an integer of more than 4300 digits).

The limits are far above any config ailc ships (the largest is 4 KB and a
few hundred values) and low enough that the refusal takes well under a
second. ``docs/configs.md`` ("Limits") states them.

libyaml's parser (``yaml.CSafeLoader``) is used where PyYAML has it, the pure
Python one otherwise; both construct the same data (the constructor is
PyYAML's ``SafeConstructor`` in both).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError, ConfigIssue, shortened

#: The largest YAML text (file or value) read, in bytes: 1 MiB (the largest shipped config is 4 KB).
MAX_YAML_BYTES = 1 << 20
#: The most values (scalars, lists and mappings, counting every copy an alias makes) a document may expand to.
MAX_NODES = 100_000
#: The deepest nesting of lists and mappings (a config nests about 5 deep).
MAX_DEPTH = 64

_Loader: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def yaml_error(exc: yaml.YAMLError, source: str | None) -> ConfigError:
    """A PyYAML error as one issue naming the line and column."""
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or str(exc)
    return ConfigError(ConfigIssue("", f"malformed YAML{where}: {problem}.", "correct the YAML syntax there."), source)


def _refuse(message: str, fix: str, source: str | None) -> ConfigError:
    return ConfigError(ConfigIssue("", message, fix), source)


def check_size(path: Path, source: str | None = None) -> None:
    """Refuse a file larger than :data:`MAX_YAML_BYTES` before reading it."""
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise _refuse(
            f"'{shortened(path)}' is {size / 2**20:.1f} MiB; a YAML config may be at most {MAX_YAML_BYTES >> 20} MiB.",
            "name the config file itself (the largest shipped one is 4 KB); put long data in a table file "
            "(reference: {kind: table, path: ...}).",
            source or str(path),
        )


def _line(event: Any) -> str:
    mark = getattr(event, "start_mark", None)
    return f" at line {mark.line + 1}" if mark is not None else ""


def check_expansion(text: str, source: str | None = None, max_nodes: int = MAX_NODES) -> None:
    """Count the values ``text`` expands to, aliases included, and its depth; refuse past the limits.

    Raises
    ------
    ConfigError
        Naming the line of the alias (or value) that crossed :data:`MAX_NODES`, or of the
        collection deeper than :data:`MAX_DEPTH`; or the YAML syntax error.
    """
    sizes: dict[str, int] = {}  # anchor -> expanded size of its node
    stack: list[tuple[str | None, int]] = []  # open collections: (anchor, total before it opened)
    total = 0
    try:
        for event in yaml.parse(text, Loader=_Loader):
            if isinstance(event, yaml.AliasEvent):
                anchor = str(event.anchor)
                total += sizes.get(anchor, 1)
                if total > max_nodes:
                    raise _refuse(
                        f"the alias *{shortened(anchor, 40)}{_line(event)} expands the document past "
                        f"{max_nodes:,} values (its anchor alone is {sizes.get(anchor, 1):,}).",
                        "write the values out once instead of nesting aliases of aliases.",
                        source,
                    )
            elif isinstance(event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                total += 1
                if total > max_nodes:
                    raise _refuse(
                        f"the document has more than {max_nodes:,} values (the count passes it{_line(event)}).",
                        "a config holds a few hundred values; put long data in a table file.",
                        source,
                    )
                if isinstance(event, yaml.ScalarEvent):
                    if event.anchor is not None:
                        sizes[event.anchor] = 1
                else:
                    stack.append((event.anchor, total - 1))
                    if len(stack) > MAX_DEPTH:
                        raise _refuse(
                            f"lists and mappings nest more than {MAX_DEPTH} deep{_line(event)}.",
                            "a config nests about 5 deep; flatten the value.",
                            source,
                        )
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                opened, before = stack.pop()
                if opened is not None:
                    sizes[opened] = total - before
    except yaml.YAMLError as exc:
        raise yaml_error(exc, source) from None


def load_yaml(text: str, source: str | None = None, *, written_by_ailc: bool = False) -> Any:
    """Parse one YAML document within the limits above (module docstring).

    Parameters
    ----------
    text : str
        The YAML text.
    source : str, optional
        Where it came from, for messages (a file name, ``--set``).
    written_by_ailc : bool
        A file ailc writes itself (a sweep manifest): no size limit, and a value budget of one value per
        character of the text, which only an alias can exceed. The depth limit holds.

    Raises
    ------
    ConfigError
        For a text past a limit, malformed YAML, or a scalar Python cannot convert.
    """
    if not written_by_ailc and len(text) > MAX_YAML_BYTES:
        raise _refuse(
            f"the YAML text is {len(text) / 2**20:.1f} MiB; at most {MAX_YAML_BYTES >> 20} MiB is read.",
            "give a shorter value; put long data in a table file.",
            source,
        )
    check_expansion(text, source, max(MAX_NODES, len(text)) if written_by_ailc else MAX_NODES)
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise yaml_error(exc, source) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # int('1' * 5000): Python's digit limit
        raise _refuse(
            f"a value cannot be read: {shortened(str(exc), 100)}.",
            "give numbers of at most a few dozen digits.",
            source,
        ) from None
