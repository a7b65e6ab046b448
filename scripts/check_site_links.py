"""Every internal link of the built documentation site leads somewhere.

``sphinx-build -b linkcheck`` checks only external URLs (it reports links inside the site as
"unchecked"), and the network here reaches none; Sphinx's HTML build with ``-W`` and
``nitpicky`` already fails on a cross-reference it cannot resolve. What is left is the built
pages' own ``href`` and ``src`` attributes: each relative one must name a file of the site,
and its ``#fragment`` an ``id`` in that file.

Usage: ``python scripts/check_site_links.py docs/_build/html``; exit status 1 with one line per
broken link, 0 with a count.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    """The ids and the relative links (href, src) of one HTML page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.ids: set[str] = set()
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name"):
                self.ids.add(value)
            elif name in ("href", "src") and not urlsplit(value).scheme:
                self.links.append(value)


def broken_links(site: Path) -> tuple[list[str], int]:
    """The broken internal links of the site at ``site`` ("page: link (why)"), and how many
    links were checked."""
    pages: dict[Path, _Page] = {}
    # the pages, not the theme's templates copied under _static
    for path in sorted(p for p in site.rglob("*.html") if "_static" not in p.parts):
        page = _Page()
        page.feed(path.read_text(encoding="utf-8"))
        pages[path.resolve()] = page
    broken, checked = [], 0
    for path, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            if link.startswith("//"):
                continue
            checked += 1
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if target.is_dir():
                target = target / "index.html"
            where = f"{path.relative_to(site.resolve())}: {link}"
            if not target.is_file():
                broken.append(f"{where} (no file {target.relative_to(site.resolve().parent)})")
            elif parts.fragment and target.suffix == ".html":
                if unquote(parts.fragment) not in pages[target].ids:
                    broken.append(f"{where} (no id {parts.fragment!r} in {target.name})")
    return broken, checked


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        usage = "usage: python scripts/check_site_links.py SITE_DIR (the built HTML)"
        print(usage, file=sys.stderr)
        return 2
    broken, checked = broken_links(Path(argv[0]))
    for line in broken:
        print(line, file=sys.stderr)
    print(f"{checked} internal links checked, {len(broken)} broken", file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
