"""mkdocs hooks of the documentation site (mkdocs.yml).

- The home page is README.md itself, generated as ``index.md`` at build time, so the site never
  drifts from the README; its bare mentions of ``docs/NAME.md`` become links to those pages.
- A page's link to a repository file outside docs/ (a figure under results/, a file under src/
  or examples/) is served from the repository: the file is added to the site under ``repo/``
  and the link points there, so ``mkdocs build --strict`` checks that every such file exists.
- Sphinx-style roles in docstrings (``:class:`Teacher```, ``:func:`~utsd.x.y```), which the
  API reference shows as text, are rendered as plain code.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: Where files linked from outside docs/ go in the site.
REPO_PREFIX = "repo"

#: ``[text](target)`` and ``![alt](target)``; the target has no spaces or parentheses.
LINK = re.compile(r"(!?\[[^\]]*\])\(([^()\s]+)\)")
FENCE = re.compile(r"^(```|~~~)")
#: A bare ``docs/NAME.md`` in the README's prose (not in code, a link or a path).
DOC_MENTION = re.compile(r"(?<![\w/`(\[.-])docs/([\w-]+)\.md(?![\w/`])")
ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):<code>~?([^<]*)</code>")


def _source_of(src_uri: str, docs_dir: Path) -> Path:
    """The file a page's markdown comes from (the README for the generated home page)."""
    return README if src_uri == "index.md" else docs_dir / src_uri


def _outside_target(target: str, source: Path, docs_dir: Path) -> Path | None:
    """The repository file a relative link of ``source`` names when it lies outside docs/."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith(("#", "/")):
        return None
    path = (source.parent / target.split("#", 1)[0]).resolve()
    try:
        path.relative_to(docs_dir)
        return None
    except ValueError:
        pass
    try:
        path.relative_to(REPO)
    except ValueError:
        return None
    return path if path.is_file() else None


def _code_free(markdown: str) -> list[tuple[bool, str]]:
    """The markdown as (in a code fence, line) pairs."""
    out, fenced = [], False
    for line in markdown.splitlines(keepends=True):
        if FENCE.match(line.lstrip()):
            fenced = not fenced
            out.append((True, line))
        else:
            out.append((fenced, line))
    return out


def _readme_markdown(docs_dir: Path) -> str:
    lines = []
    for fenced, line in _code_free(README.read_text(encoding="utf-8")):
        if not fenced:
            line = LINK.sub(lambda m: _readme_link(m, docs_dir), line)
            line = DOC_MENTION.sub(
                lambda m: (
                    f"[docs/{m.group(1)}.md]({m.group(1)}.md)"
                    if (docs_dir / f"{m.group(1)}.md").is_file()
                    else m.group(0)
                ),
                line,
            )
        lines.append(line)
    return "".join(lines)


def _readme_link(match: re.Match, docs_dir: Path) -> str:
    """A README link to docs/X points at the page X (the README sits above docs/)."""
    label, target = match.groups()
    if target.startswith("docs/") and (REPO / target.split("#", 1)[0]).is_file():
        return f"{label}({target[len('docs/') :]})"
    return match.group(0)


def on_files(files: Files, config) -> Files:
    docs_dir = Path(config["docs_dir"]).resolve()
    if files.get_file_from_path("index.md") is None and README.is_file():
        files.append(File.generated(config, "index.md", content=_readme_markdown(docs_dir)))
    for page in list(files.documentation_pages()):
        source = _source_of(page.src_uri, docs_dir)
        markdown = page.content_string if page.generated_by else source.read_text("utf-8")
        for fenced, line in _code_free(markdown):
            if fenced:
                continue
            for _, target in LINK.findall(line):
                path = _outside_target(target, source, docs_dir)
                uri = None if path is None else f"{REPO_PREFIX}/{path.relative_to(REPO).as_posix()}"
                if uri is not None and files.get_file_from_path(uri) is None:
                    files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files


def on_page_markdown(markdown: str, page, config, files: Files) -> str:
    docs_dir = Path(config["docs_dir"]).resolve()
    source = _source_of(page.file.src_uri, docs_dir)
    here = posixpath.dirname(page.file.src_uri)

    def relink(match: re.Match) -> str:
        label, target = match.groups()
        path = _outside_target(target, source, docs_dir)
        if path is None:
            return match.group(0)
        anchor = "#" + target.split("#", 1)[1] if "#" in target else ""
        uri = f"{REPO_PREFIX}/{path.relative_to(REPO).as_posix()}"
        return f"{label}({posixpath.relpath(uri, here or '.')}{anchor})"

    return "".join(
        line if fenced else LINK.sub(relink, line) for fenced, line in _code_free(markdown)
    )


def on_page_content(html: str, page, config, files: Files) -> str:
    return ROLE.sub(lambda m: f"<code>{m.group(1)}</code>", html)
