"""The Markdown files' relative links: every file they name exists, every #anchor is a heading."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _markdown_files() -> list[Path]:
    """The Markdown files the repository tracks (not those of virtualenvs or builds), or,
    outside a git checkout, those outside hidden and build folders.
    """
    try:
        listed = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, capture_output=True,
                                text=True, timeout=30, check=True).stdout.split()
    except (OSError, subprocess.SubprocessError):
        return sorted(p for p in ROOT.rglob("*.md")
                      if not any(part.startswith(".") or part in ("build", "target", "runs")
                                 for part in p.relative_to(ROOT).parts[:-1]))
    return sorted(ROOT / name for name in listed)


def _anchors(md: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces as hyphens."""
    out = set()
    for line in md.read_text(encoding="utf-8").splitlines():
        if m := re.match(r"^#+\s+(.*)", line):
            out.add(re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-"))
    return out


def _broken(md: Path) -> list[str]:
    bad = []
    for link in LINK.findall(md.read_text(encoding="utf-8")):
        if link.startswith(("http://", "https://", "mailto:")):
            continue
        path, _, anchor = link.partition("#")
        target = (md.parent / path).resolve() if path else md
        if not target.exists():
            bad.append(f"{link}: no such file")
        elif anchor and target.suffix == ".md" and anchor not in _anchors(target):
            bad.append(f"{link}: no such heading")
    return bad


def test_the_docs_have_markdown_files():
    names = {p.relative_to(ROOT).as_posix() for p in _markdown_files()}
    assert {"README.md", "docs/service.md", "docs/measurements.md"} <= names


@pytest.mark.parametrize("md", _markdown_files(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(md: Path):
    assert _broken(md) == []
