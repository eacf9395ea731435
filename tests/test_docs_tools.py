"""The API reference's own tools (mkdocs.yml): the griffe extension and the offline hook.

``mkdocs build --strict`` in .ci/run exercises both on the real package;
these tests pin what they promise on small inputs, without a build: roles
resolve the way Sphinx resolves them, a role naming nothing is a warning (so
the strict build fails on a stale reference), and any asset a page would
fetch from the network is found.
"""

from __future__ import annotations

import importlib.util
import logging
from pathlib import Path

import griffe
import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ROLES = _load("griffe_sphinx_roles")
OFFLINE = _load("mkdocs_offline_check")

MODULES = {
    "__init__.py": '''
        """A registry (contract in :mod:`.base`); see :func:`register` and :class:`~pkg.base.Kind`."""
        from .base import Kind

        #: name -> its registered :class:`Kind`
        KINDS = {}


        def register(kind):
            """Add ``kind`` to :data:`KINDS`, or fail with :exc:`ValueError`."""
    ''',
    "base.py": '''
        """The contract.

        Layout::

            a | b
        """


        class Kind:
            """A kind.

            Parameters
            ----------
            size : int or :class:`Kind`
                How many, see :func:`helper`.
            """

            def __init__(self, size):
                self.size = size

            def run(self):
                """Run; :meth:`stop` ends it, :func:`_private` helps, :func:`h5py.File` opens."""

            def stop(self):
                """Stop."""


        def helper():
            """Help."""


        def _private():
            """Private."""
    ''',
}


def _visit(modules: dict[str, str]):
    import textwrap

    return griffe.temporary_visited_package(
        "pkg",
        {k: textwrap.dedent(v) for k, v in modules.items()},
        extensions=griffe.load_extensions(ROLES.SphinxRoles),
        docstring_parser="numpy",
    )


def _link(path: str, shown: str) -> str:
    return f'<autoref identifier="{path}" optional><code>{shown}</code></autoref>'


def test_roles_resolve_like_sphinx_and_become_links(caplog):
    with caplog.at_level(logging.WARNING, logger="griffe"), _visit(MODULES) as pkg:
        init = pkg.docstring.value
        assert _link("pkg.base", "base") in init  # relative to the package
        assert _link("pkg.register", "register()") in init  # a name of the same module
        assert _link("pkg.base.Kind", "Kind") in init  # ~ shows the last component
        assert _link("pkg.KINDS", "KINDS") in pkg["register"].docstring.value  # module attribute
        assert "<code>ValueError</code>" in pkg["register"].docstring.value  # a builtin: code, no link
        run = pkg["base.Kind.run"].docstring.value
        assert _link("pkg.base.Kind.stop", "stop()") in run  # a method of the same class
        assert _link("pkg.base._private", "_private()") in run  # resolved; shown as code if not rendered
        assert "<code>h5py.File()</code>" in run and 'identifier="h5py' not in run  # another library's: code
        # a numpydoc type line is shown as code by the renderer: the role becomes plain text there
        kind = pkg["base.Kind"].docstring.value
        assert "size : int or Kind\n" in kind and _link("pkg.base.helper", "helper()") in kind
        # Sphinx's #: comment documents the attribute, its roles resolved too
        assert pkg["KINDS"].docstring.value == "name -> its registered " + _link("pkg.base.Kind", "Kind")
        # reST "text::" before a literal block
        assert "Layout:\n\n    a | b" in pkg["base"].docstring.value
    assert not [r.getMessage() for r in caplog.records]  # every role resolved, or a builtin's or another library's


def test_a_role_naming_nothing_is_a_warning(caplog):
    modules = dict(MODULES)
    modules["extra.py"] = '"""Uses :func:`acceleration`, which no module defines."""\n'
    with caplog.at_level(logging.WARNING, logger="griffe"), _visit(modules):
        pass
    messages = [r.getMessage() for r in caplog.records]
    assert any(":func:`acceleration`" in m and "pkg.extra" in m and "names nothing" in m for m in messages)


@pytest.mark.parametrize(
    "html, found",
    [
        ('<script src="https://cdn.example.org/x.js"></script>', "https://cdn.example.org/x.js"),
        ('<link rel="stylesheet" href="//fonts.example.org/f.css">', "//fonts.example.org/f.css"),
        ("<img alt='x' src='http://example.org/a.png'>", "http://example.org/a.png"),
        (
            '<link rel="preload" as="font" href="https://fonts.example.org/f.woff2">',
            "https://fonts.example.org/f.woff2",
        ),
        ('<script src="js/local.js"></script><a href="https://example.org/">a link is not fetched</a>', None),
        ('<link rel="canonical" href="http://127.0.0.1:8000/api/">', None),  # mkdocs serve names its address
    ],
)
def test_the_offline_hook_finds_what_a_page_would_fetch(tmp_path, html, found):
    (tmp_path / "page.html").write_text(f"<html><head>{html}</head></html>")
    (tmp_path / "css").mkdir()
    (tmp_path / "css" / "a.css").write_text("body { background: url(img/local.png) }")
    assert OFFLINE.external_assets(tmp_path) == ([(Path("page.html"), found)] if found else [])


def test_the_offline_hook_reads_stylesheets(tmp_path):
    (tmp_path / "a.css").write_text(
        '@import url("https://fonts.example.org/css");\n.x { background: url(//cdn.x/y.png) }'
    )
    assert [url for _, url in OFFLINE.external_assets(tmp_path)] == ["https://fonts.example.org/css", "//cdn.x/y.png"]
