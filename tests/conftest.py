"""Shared fixtures. One Ray session per test run lives in tests/rl/conftest.py."""

from __future__ import annotations

import os

os.environ.setdefault("RAY_AUTH_MODE", "disabled")
os.environ.setdefault("MPLBACKEND", "Agg")



def pytest_configure(config) -> None:
    """Point the corpus store at a per-run temporary directory (removed at exit).

    The default store is ``<checkout>/corpus``; a corpus a developer fetched must not change what the
    tests see, and the tests must not write into it.
    """
    import atexit
    import shutil
    import tempfile

    store = tempfile.mkdtemp(prefix="rlpomcp-test-store-")
    os.environ["RLPOMCP_STORE"] = store
    atexit.register(shutil.rmtree, store, ignore_errors=True)
