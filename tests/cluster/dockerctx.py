"""What ``docker build`` would send: ``.dockerignore`` read with Docker's (moby's patternmatcher) rules, so
the build context can be measured and checked without a Docker engine.

Rules: one pattern a line (``#`` comments), paths relative to the context root, ``*`` / ``?`` not crossing
``/``, ``**`` any number of directories, ``!`` re-includes; the last matching pattern wins and a pattern
matching a parent directory matches everything under it.
"""

from __future__ import annotations

import os
import posixpath
import re
from pathlib import Path
from typing import NamedTuple


class Pattern(NamedTuple):
    """One ``.dockerignore`` line: its regular expression, whether it re-includes, and its cleaned text."""

    regex: re.Pattern[str]
    exclusion: bool
    text: str


def _regex(pattern: str) -> re.Pattern[str]:
    out, i = "", 0
    while i < len(pattern):
        c = pattern[i]
        if pattern.startswith("**/", i):
            out, i = out + "(.*/)?", i + 3
        elif pattern.startswith("**", i):
            out, i = out + ".*", i + 2
        elif c == "*":
            out, i = out + "[^/]*", i + 1
        elif c == "?":
            out, i = out + "[^/]", i + 1
        else:
            out, i = out + re.escape(c), i + 1
    return re.compile(f"^{out}$")


def read_patterns(path: Path) -> list[Pattern]:
    """The patterns of a ``.dockerignore`` file."""
    patterns = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        exclusion = line.startswith("!")
        text = posixpath.normpath(line.removeprefix("!").strip()).lstrip("/")
        patterns.append(Pattern(_regex(text), exclusion, text))
    return patterns


def ignored(rel: str, patterns: list[Pattern]) -> bool:
    """Whether the context path ``rel`` (``/``-separated) is left out."""
    parts = rel.split("/")
    candidates = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    matched = False
    for p in patterns:
        if any(p.regex.match(c) for c in candidates):
            matched = not p.exclusion
    return matched


def context_files(root: Path, patterns: list[Pattern]) -> dict[str, int]:
    """Context-relative path -> size of every file ``docker build`` would send from ``root``; an ignored
    directory that no ``!`` pattern reaches into is not walked (a 2.4 GB ``.venv`` costs nothing)."""
    reincluded = [p.text for p in patterns if p.exclusion]
    files: dict[str, int] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = Path(dirpath).relative_to(root).as_posix()
        rel_dir = "" if rel_dir == "." else rel_dir + "/"
        dirnames[:] = [
            d
            for d in dirnames
            if not ignored(rel_dir + d, patterns) or any(t.startswith(rel_dir + d + "/") for t in reincluded)
        ]
        for name in filenames:
            rel = rel_dir + name
            if not ignored(rel, patterns):
                files[rel] = (Path(dirpath) / name).stat().st_size
    return files
