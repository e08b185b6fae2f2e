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
