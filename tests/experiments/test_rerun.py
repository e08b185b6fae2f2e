"""Running an experiment again in the same folder: ``rlpomcp experiment smoke`` twice (what a second
``make experiment NAME=smoke`` runs) both exit 0, the second replacing the evaluation of the first run's
checkpoints and saying so; ``rlpomcp report smoke`` after each, and once more, exits 0 too."""

from __future__ import annotations

import json
from pathlib import Path

from rlpomcp.cli import main


def _evaluated(folder: Path) -> list[str]:
    methods = json.loads((folder / "evaluation.json").read_text())["methods"]
    return [checkpoint for _, _, checkpoint in methods if checkpoint]


def test_the_smoke_experiment_and_its_report_run_twice_in_one_folder(
    ray_session, tmp_path, capsys, monkeypatch
):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    experiment = ["experiment", "smoke", "--root", str(tmp_path), "--quiet"]
    report = ["report", "smoke", "--root", str(tmp_path), "--size", "quick", "--environments", "ocean-ctd"]
    report += ["--worlds", "1", "--objectives", "ei", "--steps", "4", "--workers", "1", "--quiet"]
    evaluation = tmp_path / "runs" / "smoke" / "eval"
    reported = tmp_path / "runs" / "smoke" / "report-quick"

    assert main(experiment) == 0
    first = _evaluated(evaluation)
    assert main(report) == 0
    assert _evaluated(reported) == first
    capsys.readouterr()

    assert main(experiment) == 0
    out, err = capsys.readouterr()
    assert f"TensorBoard: tensorboard --logdir {tmp_path.resolve() / 'runs' / 'smoke'}" in out
    assert "/tmp/ray/session" not in out + err  # Tune's own hint names its temporary session
    second = _evaluated(evaluation)
    assert len(second) == 1 and second != first  # this run's own trial
    assert "replacing it with this run's" in err and Path(first[0]).parent.name in err

    assert main(report) == 0  # every trained policy now: both runs' trials
    assert sorted(_evaluated(reported)) == sorted(first + second)
    assert "replacing it with this run's" in capsys.readouterr().err
    assert main(report) == 0  # the same policies again: it resumes, nothing is replaced
    assert "replacing" not in capsys.readouterr().err

    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("rlpomcp/smoke")
    runs = client.search_runs([exp.experiment_id])
    trials = [r for r in runs if "method" in r.data.tags]
    assert len(trials) == 2 and all("eval/change_pct_vs_naive" in r.data.metrics for r in trials)
