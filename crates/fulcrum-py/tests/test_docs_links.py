"""The documentation's links hold: every relative link and image in README.md, ARCHITECTURE.md
and docs/*.md names a file that exists (and, for `file.md#anchor`, a heading of that file that
makes the anchor, as GitHub makes it), every repository path ARCHITECTURE.md names in backticks
exists, and the README stays a page a newcomer reads in ten minutes.

Standard library only: it needs neither the built extension nor numpy (run it with
`python3 -m pytest crates/fulcrum-py/tests/test_docs_links.py --noconftest`)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
README_MAX_LINES = 250

# Folders that are not the repository's own files (build output, caches, environments).
SKIP_DIRS = {".git", "target", "node_modules", "__pycache__", ".venv", "venv", ".pytest_cache"}


def doc_files() -> list[Path]:
    return [REPO / "README.md", REPO / "ARCHITECTURE.md", *sorted((REPO / "docs").glob("*.md"))]


def strip_code(text: str) -> str:
    """The Markdown without fenced code blocks and inline code spans (links there are examples,
    not links). Fences are replaced by blank lines so that line numbers stay right."""
    out, fence = [], None
    for line in text.split("\n"):
        m = re.match(r"\s*(`{3,}|~{3,})", line)
        if fence is None and m:
            fence = m.group(1)[0] * 3
            out.append("")
            continue
        if fence is not None:
            if line.strip().startswith(fence):
                fence = None
            out.append("")
            continue
        out.append(line)
    return re.sub(r"(`+)(?:(?!\1).)+?\1", "", "\n".join(out))


# [text](target) and ![alt](target); the text may span lines, the target may carry a title.
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)", re.S)


def links(path: Path) -> list[tuple[int, str]]:
    text = strip_code(path.read_text())
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in LINK.finditer(text)]


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped (word characters, spaces
    and hyphens kept), spaces to hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", heading.strip())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link in a heading: its text
    text = re.sub(r"[*_]{1,3}([^*_]+)[*_]{1,3}", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every anchor the headings of a Markdown file make (repeats get -1, -2, … as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    fence = None
    for line in path.read_text().split("\n"):
        m = re.match(r"\s*(`{3,}|~{3,})", line)
        if fence is None and m:
            fence = m.group(1)[0] * 3
            continue
        if fence is not None:
            if line.strip().startswith(fence):
                fence = None
            continue
        h = re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if h:
            s = slug(h.group(1))
            n = seen.get(s, 0)
            out.add(s if n == 0 else f"{s}-{n}")
            seen[s] = n + 1
    return out


def test_the_slugs_are_githubs():
    assert slug("The haptic virtual wall (Fig. 3e–f)") == "the-haptic-virtual-wall-fig-3ef"
    assert slug("What happens on bad input, on a signal, on a full disk") == (
        "what-happens-on-bad-input-on-a-signal-on-a-full-disk"
    )
    assert slug("What `.ci/run` runs") == "what-cirun-runs"
    assert slug("Set-up: two commands") == "set-up-two-commands"


@pytest.mark.parametrize("doc", doc_files(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(doc: Path):
    assert doc.is_file(), f"{doc} is missing"
    broken = []
    for line, target in links(doc):
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):  # http(s), mailto, …
            continue
        file_part, _, anchor = target.partition("#")
        dest = doc if file_part == "" else (doc.parent / file_part).resolve()
        where = f"{doc.relative_to(REPO)}:{line}: {target}"
        if file_part and not dest.exists():
            broken.append(f"{where}: no such file")
            continue
        if anchor and dest.suffix == ".md" and dest.is_file() and anchor not in anchors(dest):
            broken.append(f"{where}: no heading makes #{anchor} in {dest.relative_to(REPO)}")
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_the_readme_is_short():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move detail into docs/"


def test_the_readmes_python_is_docs_python_md():
    """The README's Python sample is run by test_readme.py only through docs/python.md: each of
    its lines must be a line of docs/python.md's examples."""
    block = re.compile(r"```python\n(.*?)```", re.S)
    tested = {line.strip() for b in block.findall((REPO / "docs" / "python.md").read_text()) for line in b.splitlines()}
    untested = [
        line
        for b in block.findall((REPO / "README.md").read_text())
        for line in b.splitlines()
        if line.strip() and line.strip() not in tested
    ]
    assert not untested, "README.md's Python lines not in docs/python.md's examples: " + repr(untested)


PATH_LIKE = re.compile(r"[\w.+-]+(?:/[\w.+-]+)*(?:\.(?:rs|py|toml|md|csv|urdf)|/)")


def repository_files() -> list[str]:
    out = []
    for root, dirs, files in os.walk(REPO):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS]
        rel = Path(root).relative_to(REPO).as_posix()
        prefix = "" if rel == "." else rel + "/"
        out.append(prefix)
        out.extend(prefix + f for f in files)
    return out


def test_every_path_architecture_names_exists():
    """A backticked path that starts at a top-level entry of the repository (`crates/…`,
    `tests/`, `fuzz/`; a file or a folder, `crates/fulcrum-sim`) must exist there; a shorter one (`body_wall/mod.rs`, `haptic/trial.rs`,
    written in the context of its crate) must be the end of some path in the repository."""
    text = (REPO / "ARCHITECTURE.md").read_text()
    top = {p.name for p in REPO.iterdir()}
    everything = repository_files()
    missing = []
    for span in re.findall(r"`([^`\n]+)`", text):
        if "/" not in span:
            continue
        rooted = span.split("/")[0] in top and re.fullmatch(r"[\w.+/-]+", span) is not None
        if not rooted and not PATH_LIKE.fullmatch(span):
            continue
        if rooted:
            if not (REPO / span).exists():
                missing.append(span)
        elif not any(f == span or f.endswith("/" + span) for f in everything):
            missing.append(span)
    assert not missing, "ARCHITECTURE.md names paths that do not exist: " + ", ".join(sorted(set(missing)))
