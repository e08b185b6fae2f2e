"""The one root of everything a command writes: ``runs/``, ``mlruns/`` and the corpus store ``corpus/``.

The project root is ``--root`` (every command takes it), else ``$RLPOMCP_ROOT``, else the current directory.
The command line exports the resolved root as ``RLPOMCP_ROOT`` before a command runs, so that what it starts
(the processes of an evaluation pool, the local Ray session's workers, a ``sim-robot`` child, whose own
working directories differ: Tune moves each trial into its trial folder) agrees with it. The corpus store is
``$RLPOMCP_STORE`` when set (a store shared by several roots), else ``<root>/corpus``.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Environment variable holding the project root (set by the command line for what it starts).
ROOT_ENV = "RLPOMCP_ROOT"
#: Environment variable moving the corpus store out of the project root.
STORE_ENV = "RLPOMCP_STORE"


def project_root(root: Path | str | None = None) -> Path:
    """``root`` if given, else ``$RLPOMCP_ROOT``, else the current directory; absolute."""
    chosen = root if root not in (None, "") else os.environ.get(ROOT_ENV, "").strip() or Path.cwd()
    return Path(chosen).expanduser().resolve()


def set_project_root(root: Path | str | None = None) -> Path:
    """Resolve the project root (as :func:`project_root`) and export it as ``$RLPOMCP_ROOT`` for the
    processes this one starts; returns it."""
    resolved = project_root(root)
    os.environ[ROOT_ENV] = str(resolved)
    return resolved


def store_path(root: Path | str | None = None) -> Path:
    """The corpus store: ``$RLPOMCP_STORE`` if set, else ``<project root>/corpus``."""
    env = os.environ.get(STORE_ENV, "").strip()
    if env:
        return Path(env).expanduser().resolve()
    return project_root(root) / "corpus"
