"""Reading report pages back: their visible text and links (tests of every report page)."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path


class Page(HTMLParser):
    """The visible text and the links of an HTML page."""

    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []
        self.links: list[tuple[str, str]] = []
        self._skip = 0
        self._href: str | None = None
        self._label: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag in ("style", "script"):
            self._skip += 1
        if tag == "a":
            self._href, self._label = dict(attrs).get("href"), []

    def handle_endtag(self, tag):
        if tag in ("style", "script"):
            self._skip -= 1
        if tag == "a" and self._href is not None:
            self.links.append((self._href, "".join(self._label)))
            self._href = None

    def handle_data(self, data):
        if not self._skip:
            self.text.append(data)
            if self._href is not None:
                self._label.append(data)


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    return page


def check_page(path: Path) -> Page:
    """No Markdown left in the visible text; every relative link names a file of the report."""
    page = parse(path)
    text = "".join(page.text)
    for raw in ("](", "**", "`", "&lt;", "&gt;"):
        assert raw not in text, (path, raw, text[max(0, text.find(raw) - 80) : text.find(raw) + 80])
    for href, _ in page.links:
        if "://" not in href and not href.startswith(("#", "mailto:")):
            assert (path.parent / href).is_file(), (path, href)
    return page
