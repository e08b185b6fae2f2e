"""Experiment fixtures: one tiny real experiment per test run (the Ray session is in tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def smoke_run(ray_session, tmp_path_factory):
    """``tune_configs/smoke.yaml`` trained and evaluated in a temporary project root."""
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.runner import run_experiment

    root: Path = tmp_path_factory.mktemp("project")
    uri = f"sqlite:///{root / 'mlruns' / 'mlflow.db'}"
    (root / "mlruns").mkdir()
    report = run_experiment(load_experiment("smoke"), root, tracking_uri=uri, progress=False)
    return report, root
