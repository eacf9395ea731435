"""A griffe extension for the API reference (``mkdocs.yml``): Sphinx roles in docstrings become links.

The docstrings are numpydoc and cross-reference with Sphinx roles
(``:func:`load_config```, ``:class:`~.base.PlantKind```, ``:mod:`.stepper```),
which mkdocstrings does not read: they would show as raw text. Once griffe has
loaded the package, every role is resolved the way Sphinx resolves it (the
object's own class, its module, the enclosing packages, then a unique suffix
match anywhere in ``ailc_cli``) and replaced by an optional autorefs link; a
resolved object that the site does not render (a private helper) shows as
code. reST's ``text::`` before a literal block becomes ``text:`` (the
indented block is a Markdown code block as it stands), and Sphinx's ``#:``
comments above an attribute become its docstring. A role whose target names nothing in the package and is not another
library's (``h5py.File``, ``numpy.random.default_rng``) is a warning, so
``mkdocs build --strict`` fails on a stale reference.
"""

from __future__ import annotations

import builtins
import html
import importlib.util
import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(mod|class|func|data|meth|attr|exc|obj|const):`(~?)([^`<>]+?)`")
_LITERAL = re.compile(r"^(.*?)\s*::$(?=\n\s*\n)", re.MULTILINE)  # reST "text::" before a literal block
_TYPE_LINE = re.compile(r"^\s*\**[A-Za-z_][\w, *]*\s:\s")
_ALIASES = {"np": "numpy", "mpl": "matplotlib", "plt": "matplotlib"}  # how the docstrings abbreviate


def _walk(obj: griffe.Object, out: dict[str, griffe.Object | griffe.Alias]) -> None:
    out[obj.path] = obj
    for member in obj.members.values():
        if member.is_alias:
            out.setdefault(member.path, member)
        else:
            _walk(member, out)


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring of a package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        """Resolve and rewrite every role in ``pkg``'s docstrings (griffe calls this once per package)."""
        objects: dict[str, griffe.Object | griffe.Alias] = {}
        _walk(pkg, objects)
        for obj in list(objects.values()):
            if not obj.is_alias and obj.is_attribute and obj.docstring is None:
                _comment_docstring(obj, loader)
            if obj.is_alias or obj.docstring is None:
                continue
            lines = obj.docstring.value.split("\n")
            for i, line in enumerate(lines):
                # a numpydoc ``name : type`` line: its type is shown as code, where a link cannot go
                as_text = _TYPE_LINE.match(line) is not None
                lines[i] = _ROLE.sub(lambda m, obj=obj, as_text=as_text: self._replace(m, obj, objects, as_text), line)
            obj.docstring.value = _LITERAL.sub(
                lambda m: m.group(1) + (":" if m.group(1).strip() else ""), "\n".join(lines)
            )

    def _replace(self, match: re.Match[str], obj: griffe.Object, objects: dict[str, Any], as_text: bool) -> str:
        role, short, target = match.groups()
        target = target.strip()
        shown = target.lstrip(".").rsplit(".", 1)[-1] if short else target.lstrip(".")
        if role in ("func", "meth"):
            shown += "()"
        path = _resolve(target, obj, objects)
        code = shown if as_text else f"<code>{html.escape(shown)}</code>"
        if path is None:
            if not _elsewhere(target):
                where = obj.relative_filepath if obj.filepath else obj.path
                griffe.logger.warning(
                    f"{where}:{obj.docstring.lineno}: {match.group(0)} in the docstring of "
                    f"{obj.path} names nothing in the package"
                )
        if path is None or as_text:
            return code
        return f'<autoref identifier="{html.escape(path)}" optional>{code}</autoref>'


def _comment_docstring(attr: griffe.Attribute, loader: griffe.GriffeLoader) -> None:
    """Sphinx's ``#:`` comments on the lines above an attribute become its docstring (griffe reads none)."""
    if not attr.lineno or attr.filepath is None:
        return
    lines = attr.lines_collection[attr.filepath] if attr.filepath in attr.lines_collection else []
    i, comment = attr.lineno - 2, []
    while i >= 0 and lines[i].strip().startswith("#:"):
        comment.insert(0, lines[i].strip()[2:].strip())
        i -= 1
    if comment:
        attr.docstring = griffe.Docstring(
            "\n".join(comment),
            lineno=i + 2,
            endlineno=attr.lineno - 1,
            parent=attr,
            parser=loader.docstring_parser,
            parser_options=loader.docstring_options,
        )


def _elsewhere(target: str) -> bool:
    """Whether ``target`` names a builtin or another library's object (``h5py.File``, ``np.ndarray``)."""
    first = target.split(".", 1)[0]
    if target.startswith(".") or not first.isidentifier():
        return False
    if "." not in target and hasattr(builtins, target):
        return True
    try:
        return importlib.util.find_spec(_ALIASES.get(first, first)) is not None
    except (ImportError, ValueError):
        return False


def _scopes(obj: griffe.Object) -> list[str]:
    """Where a name in ``obj``'s docstring is looked up, innermost first (Sphinx's order)."""
    scopes = []
    cur: griffe.Object | None = obj
    while cur is not None:
        if not cur.is_function and not cur.is_attribute:
            scopes.append(cur.path)
        cur = cur.parent
    return scopes


def _canonical(path: str, objects: dict[str, Any]) -> str:
    found = objects[path]
    if found.is_alias:
        try:
            return found.final_target.path
        except (griffe.AliasResolutionError, griffe.CyclicAliasError):
            return found.target_path
    return path


def _resolve(target: str, obj: griffe.Object, objects: dict[str, Any]) -> str | None:
    name = target.lstrip(".")
    if not target.startswith(".") and target in objects:
        return _canonical(target, objects)
    for scope in _scopes(obj):
        if f"{scope}.{name}" in objects:
            return _canonical(f"{scope}.{name}", objects)
    matches = {_canonical(p, objects) for p in objects if p.endswith(f".{name}")}
    return matches.pop() if len(matches) == 1 else None
