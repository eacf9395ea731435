"""A mkdocs hook (``mkdocs.yml``): the built site loads nothing from the network.

After the build, every page's ``<script src>``, ``<link href>``, ``<img src>``,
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

_HTML = re.compile(r"<(?:script|link|img|iframe|source)\b[^>]*?\b(?:src|href)\s*=\s*[\"']((?:[a-z][a-z0-9+.-]*:)?//[^\"']*)",
                   re.IGNORECASE)
_CSS = re.compile(r"(?:@import\s+(?:url\()?|url\()\s*[\"']?((?:[a-z][a-z0-9+.-]*:)?//[^\"')\s]*)", re.IGNORECASE)


def external_assets(site_dir: Path) -> list[tuple[Path, str]]:
    """Every (file, URL) of the built site that would be fetched from the network when a page is opened."""
    found = []
    for path in sorted(site_dir.rglob("*")):
        pattern = _HTML if path.suffix == ".html" else _CSS if path.suffix == ".css" else None
        if pattern is not None:
            text = path.read_text(encoding="utf-8", errors="replace")
            found.extend((path.relative_to(site_dir), url) for url in pattern.findall(text))
    return found


def on_post_build(config: Any, **kwargs: Any) -> None:
    """Warn (an error under ``--strict``) about each external asset of the built site."""
    for path, url in external_assets(Path(config["site_dir"])):
        log.warning("%s loads %s from the network; the docs must work offline (vendor it or drop it)", path, url)
