"""mkdocs hook for the docs site (`mkdocs build --strict`; see mkdocs.yml).

The pages are written to be read on GitHub, from the checkout, so their links are paths in
the repository. The hook makes them work in the site without editing the pages:

- README.md becomes the site's index page, and CHANGELOG.md and CONTRIBUTING.md (where it
  exists) the pages ``changelog.md`` and ``contributing.md`` (mkdocs only builds pages inside
  ``docs_dir``); one of them that the nav does not list is added at its end. Their links,
  and every link to them from docs/, are rewritten to the site's pages (``docs/TASK.md`` ->
  ``TASK.md``).
- A link to a file outside docs/ (``../train/run.py``), or to a folder of docs/ that has no
  page, has nothing in the site to point at: it becomes a link to the file in the repository
  when ``repo_url`` is set in mkdocs.yml (``<repo_url>/blob/<branch>/<path>``), otherwise plain
  text, the link's text followed by the path in code.
- A link to a file that does not exist is left alone, so strict mode fails on it (the study
  reports under docs/results/ list only the figures kept in git).
- Docstrings use Sphinx roles (``:func:`load```); in the API pages they are shown as code
  (the role and a leading ``~`` dropped).
"""

from __future__ import annotations

import logging
import posixpath
import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # tests/test_docs_site.py imports this module without mkdocs
    from mkdocs.structure.files import Files

log = logging.getLogger("mkdocs.hooks.mjdrive")

# Pages generated from files outside docs_dir: site path -> repository path.
GENERATED = {
    "index.md": "README.md",
    "changelog.md": "CHANGELOG.md",
    "contributing.md": "CONTRIBUTING.md",
}
TITLES = {"index.md": "Home", "changelog.md": "Changelog", "contributing.md": "Contributing"}
REPO_TO_SITE = {repo: site for site, repo in GENERATED.items()}
BRANCH = "main"

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.M | re.S)
_CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
_LINK = re.compile(r"(?P<bang>!?)\[(?P<text>[^\]\n]*)\]\((?P<target>[^)\s]+)(?P<title>[^)]*)\)")
_ROLE = re.compile(
    r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const):<code>~?([^<]*)</code>"
)


def on_config(config):
    listed = set(_nav_paths(config["nav"] or []))
    for site_path, repo_path in GENERATED.items():
        if site_path not in listed and (_repo_root(config) / repo_path).is_file():
            config["nav"] = [*(config["nav"] or []), {TITLES[site_path]: site_path}]
    return config


def _nav_paths(nav):
    for item in nav:
        if isinstance(item, str):
            yield item
        elif isinstance(item, dict):
            for value in item.values():
                yield from _nav_paths(value) if isinstance(value, list) else [value]
        elif isinstance(item, list):
            yield from _nav_paths(item)


def on_files(files: Files, config) -> Files:
    from mkdocs.structure.files import File

    root = _repo_root(config)
    for site_path, repo_path in GENERATED.items():
        source = root / repo_path
        if source.is_file():
            files.append(File.generated(config, site_path, content=source.read_text("utf-8")))
    return files


def on_page_markdown(markdown: str, page, config, files: Files) -> str:
    src = page.file.src_uri
    repo_page = GENERATED.get(src, "docs/" + src)
    docs_root = _repo_root(config) / "docs"
    site_files = {f.src_uri for f in files}

    def fix(m: re.Match) -> str:
        target = m.group("target")
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith(("#", "/")):
            return m.group(0)  # a URL, an anchor on this page or a site-absolute path
        path, sep, anchor = target.partition("#")
        repo_target = posixpath.normpath(posixpath.join(posixpath.dirname(repo_page), path))
        site_target = _site_path(repo_target)
        if site_target in site_files:
            if repo_target.startswith("docs/") and repo_page.startswith("docs/"):
                return m.group(0)  # an ordinary link between two pages of docs/
            rel = posixpath.relpath(site_target, posixpath.dirname(src) or ".")
            return _link(m, rel + sep + anchor)
        full = _repo_root(config) / repo_target
        if not full.exists():
            return m.group(0)  # dangling: strict mode reports it
        if site_target is not None and full.is_file():
            return m.group(0)  # a file in docs/ that mkdocs copies (images, csv, mp4)
        if full.is_dir() and site_target is not None and (docs_root / site_target).is_dir():
            index = posixpath.join(site_target, "index.md")
            if index in site_files:
                return m.group(0)
        return _outside(m, repo_target, full.is_dir(), config)

    parts, last = [], 0
    for fence in _FENCE.finditer(markdown):
        parts.append(_fix_text(markdown[last : fence.start()], fix))
        parts.append(fence.group(0))
        last = fence.end()
    parts.append(_fix_text(markdown[last:], fix))
    return "".join(parts)


def on_page_content(html: str, page, config, files: Files) -> str:
    if page.file.src_uri.startswith("api/"):
        html = _ROLE.sub(r"<code>\1</code>", html)
    return html


def _fix_text(text: str, fix) -> str:
    """Rewrites links in text outside fenced code blocks, leaving code spans alone."""
    out, last = [], 0
    for span in _CODE_SPAN.finditer(text):
        out.append(_LINK.sub(fix, text[last : span.start()]))
        out.append(span.group(0))
        last = span.end()
    out.append(_LINK.sub(fix, text[last:]))
    return "".join(out)


def _site_path(repo_path: str) -> str | None:
    if repo_path in REPO_TO_SITE:
        return REPO_TO_SITE[repo_path]
    if repo_path.startswith("docs/"):
        return repo_path[len("docs/") :]
    return None


def _link(m: re.Match, target: str) -> str:
    return f"{m.group('bang')}[{m.group('text')}]({target}{m.group('title')})"


def _outside(m: re.Match, repo_path: str, is_dir: bool, config) -> str:
    repo_url = (config.get("repo_url") or "").rstrip("/")
    if repo_url:
        kind = "tree" if is_dir else "blob"
        return _link(m, f"{repo_url}/{kind}/{BRANCH}/{repo_path}")
    text = m.group("text")
    shown = repo_path + ("/" if is_dir else "")
    if text.strip("`") in (shown, repo_path, posixpath.basename(repo_path)):
        return f"`{shown}`"
    return f"{text} (`{shown}`)"


def _repo_root(config) -> Path:
    return Path(config["config_file_path"]).resolve().parent
