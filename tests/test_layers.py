"""The package's layers (docs/architecture.md "Layers") hold: no import reaches up, and no part imports in a cycle.

The layer table of docs/architecture.md is the one source: this test reads
it, so the page cannot drift from the code. Every import of an ailc module
counts, including those deferred into functions; only ``if TYPE_CHECKING:``
blocks are exempt (they never run). A deferred import must say why it is
deferred (a comment on its line or the line above, or a module-wide
``# Deferred imports: ...`` comment): the only good reason is start-up time.
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ailc_cli"
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def layer_table() -> list[tuple[str, list[str]]]:
    """(layer name, module prefixes) from the table under "## Layers", bottom row first (the lowest layer)."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    section = text.split("\n## Layers", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or not line.lstrip().startswith("|") or set(cells[0]) <= {"-", " "} or cells[0] == "layer":
            continue
        modules = re.findall(r"`([a-z_.]+)`", cells[1])
        rows.append((cells[0], modules))
    rows.reverse()  # the page lists the top layer first
    return rows


@dataclass(frozen=True)
class Import:
    source: str  # importing module, dotted
    target: str  # imported ailc module or name, dotted
    line: int
    deferred: bool
    explained: bool


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def package_imports() -> list[Import]:
    """Every import of an ailc module in the package (``if TYPE_CHECKING:`` blocks excepted)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path)
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        source = path.read_text(encoding="utf-8")
        lines = source.splitlines()
        module_wide = any(line.startswith("# Deferred imports:") for line in lines)
        tree = ast.parse(source)
        exempt: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                exempt.update(id(n) for n in ast.walk(node))
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if id(node) in exempt or not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif isinstance(node, ast.ImportFrom):
                target = node.module or ""
            else:
                target = node.names[0].name
            if not (target == "ailc_cli" or target.startswith("ailc_cli.")):
                continue
            names = [f"{target}.{a.name}" for a in node.names] if isinstance(node, ast.ImportFrom) else [target]
            deferred = id(node) not in top and not _at_module_level(tree, node)
            explained = module_wide or _commented(lines, node.lineno)
            for name in names:
                found.append(Import(module, name, node.lineno, deferred, explained))
    return found


def _commented(lines: list[str], lineno: int) -> bool:
    """A comment on the import's line, or above it across the imports (and block headers) that lead to it."""
    if "#" in lines[lineno - 1]:
        return True
    for line in reversed(lines[: lineno - 1]):
        text = line.strip()
        if text.startswith("#"):
            return True
        if not (not text or text.startswith(("from ", "import ", "if ", "else:", "try:")) or text.endswith("(")):
            return False
    return False


def _at_module_level(tree: ast.Module, node: ast.AST) -> bool:
    """An import inside a module-level ``try``/``if`` (not in a function or class) is not deferred."""
    for top in tree.body:
        if isinstance(top, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            continue
        if any(n is node for n in ast.walk(top)):
            return True
    return False


def _modules() -> set[str]:
    return {_module_name(p) for p in PACKAGE.rglob("*.py")}


def _layer_of(name: str, layers: list[tuple[str, list[str]]]) -> int | None:
    """Index of the layer a dotted module (or a name in it) belongs to: the longest matching prefix."""
    best, best_len = None, -1
    for i, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            full = "ailc_cli" if prefix == "ailc_cli" else f"ailc_cli.{prefix}"
            if (name == full or name.startswith(full + ".")) and len(full) > best_len:
                best, best_len = i, len(full)
    return best


def _resolve(target: str, modules: set[str]) -> str:
    """``ailc_cli.x.y.NAME`` -> the module ``ailc_cli.x.y`` (a name imported from a module belongs to it)."""
    while target not in modules and "." in target:
        target = target.rpartition(".")[0]
    return target


def test_every_module_has_a_layer():
    layers = layer_table()
    assert len(layers) >= 6, "the Layers table of docs/architecture.md was not read"
    missing = sorted(m for m in _modules() if _layer_of(m, layers) is None)
    assert not missing, f"modules in no layer of docs/architecture.md: {missing}"


def test_no_import_reaches_a_higher_layer():
    layers = layer_table()
    modules = _modules()
    upward = []
    for imp in package_imports():
        target = _resolve(imp.target, modules)
        src, dst = _layer_of(imp.source, layers), _layer_of(target, layers)
        if src is not None and dst is not None and dst > src:
            upward.append(
                f"{imp.source}:{imp.line} ({layers[src][0]}) imports {target} ({layers[dst][0]})"
                + (" [deferred]" if imp.deferred else "")
            )
    assert not upward, "imports that reach a higher layer:\n" + "\n".join(upward)


def _parts_graph() -> dict[str, set[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for imp in package_imports():
        target = _resolve(imp.target, modules)
        a, b = _part(imp.source), _part(target)
        if a != b and b != "ailc_cli":
            graph.setdefault(a, set()).add(b)
    return graph


def _part(module: str) -> str:
    """The top-level part of the package a module is in (``ailc_cli.sweep.plan`` -> ``sweep``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "ailc_cli"


def test_no_part_imports_in_a_cycle():
    graph = _parts_graph()
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        for nxt in sorted(graph.get(node, ())):
            if nxt in path:
                cycles.append(" -> ".join([*path[path.index(nxt) :], nxt]))
            elif len(path) < 20:
                visit(nxt, [*path, nxt])

    for start in sorted(graph):
        visit(start, [start])
    assert not cycles, "import cycles between parts of the package:\n" + "\n".join(sorted(set(cycles))[:20])


def test_every_deferred_import_says_why():
    silent = sorted({f"{i.source}:{i.line}" for i in package_imports() if i.deferred and not i.explained})
    assert not silent, (
        "imports inside functions without a comment saying why (start-up time is the only good reason; "
        "otherwise import at the top):\n" + "\n".join(sorted(set(silent)))
    )


def test_the_layer_check_finds_an_upward_import(tmp_path, monkeypatch):
    """The checks are not vacuous: a config module that imports the sweep is caught, deferred or not."""
    fake = tmp_path / "ailc_cli"
    (fake / "config").mkdir(parents=True)
    (fake / "sweep").mkdir()
    (fake / "__init__.py").write_text("")
    (fake / "config" / "__init__.py").write_text("")
    (fake / "sweep" / "__init__.py").write_text("from ..config import x\n")
    (fake / "config" / "bad.py").write_text("def f():\n    from ..sweep import plan\n    return plan\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    with pytest.raises(AssertionError, match=r"ailc_cli\.config\.bad:2 \(config\) imports ailc_cli\.sweep"):
        test_no_import_reaches_a_higher_layer()
    with pytest.raises(AssertionError, match="config -> sweep -> config"):
        test_no_part_imports_in_a_cycle()
    with pytest.raises(AssertionError, match=r"ailc_cli\.config\.bad:2"):
        test_every_deferred_import_says_why()
