"""The README stays a newcomer's page: short, its two commands the ones CI follows, its links and example good.

`mkdocs build --strict` (CI) checks the links of the pages in docs/, anchors included. The README lies
outside the site, so its links, its length, the two commands CI follows and its config example are
checked here. Nothing here runs a simulation.
"""

from __future__ import annotations

import re
from pathlib import Path

from conftest import ROOT

from ailc_cli.config.loader import check_runnable, load_config

README = ROOT / "README.md"
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _github_slug(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    return {_github_slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", text, re.MULTILINE)}


def test_the_readme_is_at_most_300_lines():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 300


def test_the_readme_opens_with_the_two_commands_and_ci_follows_the_second():
    lines = README.read_text(encoding="utf-8").splitlines()
    block = lines[lines.index("```bash") + 1 : lines.index("```")]
    assert lines.index("```bash") < 6  # the first thing a reader sees, after the title and one line
    assert block[0].startswith("# the paper's experiment") and block[2] == "# the test suite"
    assert block[1].startswith("python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/ailc run ")
    assert "&& .venv/bin/ailc report " in block[1]
    install, run_tests = block[3].rsplit(" && ", 1)
    assert run_tests == ".venv/bin/pytest"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert install in ci and run_tests in ci  # .ci/run installs and tests exactly as the README says


def test_every_relative_link_of_the_readme_resolves_inside_the_repository():
    text = README.read_text(encoding="utf-8")
    links = [u for u in LINK.findall(text) if not re.match(r"[a-z]+:", u)]
    assert len(links) > 20  # the README is mostly a map of the docs pages
    for url in links:
        target, _, anchor = url.partition("#")
        path = (README.parent / target).resolve() if target else README
        assert path.is_relative_to(ROOT) and path.exists(), f"README links to {url}, which does not exist"
        if anchor:
            assert path.suffix == ".md", url
            assert anchor in _anchors(path), f"README links to {url}: no heading {anchor!r} in {target or 'README'}"


def test_every_docs_page_the_readme_should_name_is_linked_from_it():
    linked = {u.partition("#")[0] for u in LINK.findall(README.read_text(encoding="utf-8"))}
    pages = {f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md") if p.name != "index.md"}
    assert pages <= linked, f"pages the README does not link to: {sorted(pages - linked)}"


def test_the_readmes_config_example_is_runnable(tmp_path):
    text = README.read_text(encoding="utf-8")
    (example,) = [body for lang, body in FENCE.findall(text) if lang == "yaml"]
    path = tmp_path / "my.yaml"
    path.write_text(example, encoding="utf-8")
    cfg = check_runnable(load_config(path))
    assert cfg.name == "matched-tanh-payload" and cfg.controller.robust.switching == "tanh"
