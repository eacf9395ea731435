"""A mkdocs hook (``mkdocs.yml``): the built site loads nothing from the network.

After the build, every page's ``<script src>``, ``<link href>`` (but for a
``rel`` that only names an address, such as ``canonical``), ``<img src>``,
``<iframe src>`` and every stylesheet's ``@import`` / ``url(...)`` must be a
path inside the site. An absolute URL (a CDN, web fonts, analytics) is a
warning, so ``mkdocs build --strict`` fails on it: the API reference is read
offline, as it is built (no intersphinx, no fetches).
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

log = logging.getLogger("mkdocs.hooks.offline_check")

_TAG = re.compile(r"<(script|link|img|iframe|source|audio|video|embed)\b[^>]*>", re.IGNORECASE)
_URL_ATTR = re.compile(r"\b(?:src|href)\s*=\s*[\"']((?:[a-z][a-z0-9+.-]*:)?//[^\"']*)", re.IGNORECASE)
_REL = re.compile(r"\brel\s*=\s*[\"']([^\"']*)", re.IGNORECASE)
# a <link> the browser only names (the page's canonical address, the next page), never loads
_NAMING_RELS = {"canonical", "alternate", "next", "prev", "author", "license", "help", "search", "bookmark"}
_CSS = re.compile(r"(?:@import\s+(?:url\()?|url\()\s*[\"']?((?:[a-z][a-z0-9+.-]*:)?//[^\"')\s]*)", re.IGNORECASE)


def external_assets(site_dir: Path) -> list[tuple[Path, str]]:
    """Every (file, URL) of the built site that would be fetched from the network when a page is opened."""
    found = []
    for path in sorted(site_dir.rglob("*")):
        if path.suffix == ".html":
            text = path.read_text("utf-8", "replace")
            found.extend((path.relative_to(site_dir), url) for url in _fetched_by_page(text))
        elif path.suffix == ".css":
            found.extend((path.relative_to(site_dir), url) for url in _CSS.findall(path.read_text("utf-8", "replace")))
    return found


def _fetched_by_page(text: str) -> list[str]:
    urls = []
    for tag in _TAG.finditer(text):
        if tag.group(1).lower() == "link":
            rel = _REL.search(tag.group(0))
            if rel and set(rel.group(1).lower().split()) <= _NAMING_RELS:
                continue
        urls.extend(_URL_ATTR.findall(tag.group(0)))
    return urls


def on_post_build(config: Any, **kwargs: Any) -> None:
    """Warn (an error under ``--strict``) about each external asset of the built site."""
    for path, url in external_assets(Path(config["site_dir"])):
        log.warning("%s loads %s from the network; the docs must work offline (vendor it or drop it)", path, url)
