"""A config mistake that still reaches a trial is one line naming it plus the trial's log, not a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.tiny import TINY_ENV, TINY_SCALE
from rlpomcp.errors import UsageError
from rlpomcp.experiments.check import check_experiment
from rlpomcp.experiments.config import parse_experiment

BAD_MODEL = {
    "methods": ["metadata-rl-pomcp"],
    "env": TINY_ENV,
    "model": {"metadata-rl-pomcp": {"hiddn": [8]}},
    "scale": TINY_SCALE,
    "run": {"iterations": 1, "checkpoint_every": 0, "max_failures": 0},
    "evaluation": {"enabled": False},
}


def test_check_names_the_unknown_model_key_before_ray():
    with pytest.raises(UsageError, match="hiddn"):
        check_experiment(parse_experiment(BAD_MODEL, "badmodel"))


def test_a_config_error_inside_a_trial_is_one_line_with_the_log_path(ray_session, tmp_path, capfd):
    from rlpomcp.experiments.runner import run_experiment

    exp = parse_experiment(BAD_MODEL, "badmodel")  # run without the check, as a stale config would be
    report = run_experiment(exp, tmp_path, tracking_uri=f"sqlite:///{tmp_path / 'm.db'}", progress=False)
    (outcome,) = report.trials
    assert outcome.checkpoint is None and outcome.error is not None
    assert "\n" not in outcome.error and "hiddn" in outcome.error
    log = Path(outcome.error.rsplit("(full log: ", 1)[1].rstrip(")"))
    assert log.name == "error.txt" and log.exists() and "UsageError" in log.read_text()
    err = capfd.readouterr().err
    assert "Trial task failed" not in err and "Traceback" not in err and "did not complete" not in err


def _stalling(name: str, run: dict) -> object:
    """A tiny experiment with one remote env runner (so sampling can time out or lose its runner)."""
    return parse_experiment(
        {
            "methods": ["metadata-rl-pomcp"],
            "env": TINY_ENV,
            "scale": TINY_SCALE | {"num_env_runners": 1, "num_cpus_per_env_runner": 0.5},
            "run": {"checkpoint_every": 0, "max_failures": 0, **run},
            "evaluation": {"enabled": False},
        },
        name,
    )


def _run_status(uri: str, experiment: str) -> list[str]:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    found = client.get_experiment_by_name(experiment)
    return [r.info.status for r in client.search_runs([found.experiment_id])]


def test_updates_that_hit_the_sample_timeout_fail_the_trial_in_one_line(ray_session, tmp_path, capfd):
    from rlpomcp.experiments.runner import run_experiment

    exp = _stalling("stalled", {"iterations": 3, "sample_timeout_s": 0.001})
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    report = run_experiment(exp, tmp_path, tracking_uri=uri, progress=False)
    (outcome,) = report.trials
    assert outcome.error is not None and "\n" not in outcome.error
    assert outcome.error.startswith("update 1 sampled no env step: sample timeout")
    assert "run.sample_timeout_s=0.001" in outcome.error
    assert _run_status(uri, "rlpomcp/stalled") == ["FAILED"]
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Trial task failed" not in err


def _env_runner_pids() -> list[int]:
    """This test run's own env runner processes (descendants of this process: its Ray session)."""
    import psutil

    found = []
    for proc in psutil.Process().children(recursive=True):
        try:
            if "SingleAgentEnvRunner" in " ".join(proc.cmdline()):
                found.append(proc.pid)
        except psutil.Error:
            continue
    return found


def test_env_runners_killed_for_good_fail_the_trial_with_dead_runners(ray_session, tmp_path, capfd):
    """The issue's finding: ``kill -9`` of the env runner (and of each one RLlib brings back) once training
    has started; the trial must end FAILED with the cause, not FINISHED after updates that sampled nothing."""
    import os
    import signal
    import threading
    import time

    from rlpomcp.experiments.runner import run_experiment

    exp = _stalling("deadrunners", {"iterations": 400})
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    stop = threading.Event()
    killed: list[int] = []

    def killer() -> None:
        while not stop.is_set() and not list((tmp_path / "runs").glob("deadrunners/*/result.json")):
            time.sleep(0.05)
        while not stop.is_set():
            for pid in _env_runner_pids():
                try:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                except ProcessLookupError:
                    pass
            time.sleep(0.02)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    try:
        report = run_experiment(exp, tmp_path, tracking_uri=uri, progress=False)
    finally:
        stop.set()
        thread.join(timeout=10)
    (outcome,) = report.trials
    assert killed, "the env runner was never seen, so never killed"
    assert outcome.error is not None and "\n" not in outcome.error, outcome.error
    assert "sampled no env step: dead env runners" in outcome.error
    assert outcome.metrics.get("iterations", 0) < 400
    assert _run_status(uri, "rlpomcp/deadrunners") == ["FAILED"]
    assert "Traceback" not in capfd.readouterr().err
