"""Shared fixtures: the one local Ray session of a test run, and a private corpus store."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("RAY_AUTH_MODE", "disabled")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config) -> None:
    """Point the corpus store at a per-run temporary directory (removed at exit).

    The default store is ``<root>/corpus``; a corpus a developer fetched must not change what the
    tests see, and the tests must not write into it.
    """
    import atexit
    import shutil
    import tempfile

    store = tempfile.mkdtemp(prefix="rlpomcp-test-store-")
    os.environ["RLPOMCP_STORE"] = store
    atexit.register(shutil.rmtree, store, ignore_errors=True)


@pytest.fixture(scope="session")
def ray_session():
    """The local Ray session every test that needs Ray shares: started once per run (2 CPUs, no dashboard)."""
    import ray

    from rlpomcp.rl.envs import register_envs

    if not ray.is_initialized():  # a session of its own: a plain ray.init() joins a cluster `ray start` left
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    register_envs()
    yield ray
    ray.shutdown()
