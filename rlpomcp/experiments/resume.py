"""Records that survive a killed driver: one MLflow run per trial across resumes, no iteration twice.

Tune's stock loggers assume the driver lives: after a SIGKILL and ``--resume`` they open a second MLflow run
and log the iterations between the last checkpoint and the kill twice. :class:`ResumableMLflowLoggerCallback`
keeps each trial's run id in ``<trial dir>/mlflow_run_id`` and continues that run without logging an
iteration again (re-run ones are listed in the tag ``rlpomcp.rerun_iterations``); :func:`close_stale_runs`
marks a dead driver's RUNNING runs KILLED before a resume. :class:`LineageCSVLoggerCallback` and
:class:`LineageJsonLoggerCallback` replace Tune's ``progress.csv`` and ``result.json`` writers and drop the
rows of a lost branch, so each iteration appears once. More: docs/design/experiments.md ("Resume")."""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path
from typing import Any

from ray.tune.logger import CSVLoggerCallback, JsonLoggerCallback

from rlpomcp.experiments.tracking import ExperimentMLflowCallback

logger = logging.getLogger(__name__)

#: File in each trial directory holding the trial's MLflow run id.
RUN_ID_FILE = "mlflow_run_id"
#: Tag counting how many times a run was continued after its driver stopped.
RESUMES_TAG = "rlpomcp.resumes"
RERUN_TAG = "rlpomcp.rerun_iterations"


def _iteration(result: dict[str, Any]) -> int | None:
    value = result.get("training_iteration")
    return int(value) if isinstance(value, (int, float)) else None


class ResumableMLflowLoggerCallback(ExperimentMLflowCallback):
    """The experiment's MLflow logger, continuing a trial's run across driver restarts (module docstring)."""

    def setup(self, *args, **kwargs) -> None:
        super().setup(*args, **kwargs)
        self._logged: dict[Any, int] = {}
        self._skipped: dict[Any, list[int]] = {}

    def _stored_run(self, trial: Any) -> str | None:
        path = _run_id_path(trial)
        if path is None or not path.exists():
            return None
        run_id = path.read_text().strip()
        try:
            self._client().get_run(run_id)
        except Exception:  # the store was moved or wiped: start a new run rather than fail the trial
            logger.warning("MLflow run %s of trial %s not found; starting a new run", run_id, trial)
            return None
        return run_id

    def log_trial_start(self, trial: Any) -> None:
        if trial in self._trial_runs:
            self._client().update_run(self._trial_runs[trial], status="RUNNING")
            return
        run_id = self._stored_run(trial)
        if run_id is None:
            super().log_trial_start(trial)
            path = _run_id_path(trial)
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(self._trial_runs[trial] + "\n")
            self._logged[trial] = 0
            return
        client = self._client()
        self._trial_runs[trial] = run_id
        history = client.get_metric_history(run_id, "training_iteration")
        self._logged[trial] = int(max((m.value for m in history), default=0))
        run = client.get_run(run_id)
        resumes = int(run.data.tags.get(RESUMES_TAG, "0")) + 1
        client.set_tag(run_id, RESUMES_TAG, str(resumes))
        client.update_run(run_id, status="RUNNING")
        logger.info("trial %s continues MLflow run %s after iteration %d", trial, run_id, self._logged[trial])

    def log_trial_result(self, iteration: int, trial: Any, result: dict) -> None:
        it = _iteration(result)
        if it is not None and it <= self._logged.get(trial, 0):
            skipped = self._skipped.setdefault(trial, [])
            skipped.append(it)
            text = ",".join(map(str, sorted(set(skipped))))
            self._client().set_tag(self._trial_runs[trial], RERUN_TAG, text)
            return
        super().log_trial_result(iteration, trial, result)
        if it is not None:
            self._logged[trial] = it

    def log_trial_end(self, trial: Any, failed: bool = False) -> None:
        if trial in self._trial_runs:  # a trial that failed while starting never had a run
            super().log_trial_end(trial, failed)


def _run_id_path(trial: Any) -> Path | None:
    """``<trial dir>/mlflow_run_id`` in the experiment's storage (not Tune's per-session staging copy, which
    a killed driver never syncs); None when the storage is not a local filesystem."""
    try:
        trial.init_local_path()
        path = Path(trial.path)
    except (RuntimeError, TypeError, ValueError):
        return None
    if "://" in str(trial.path):
        logger.warning("trial %s stores to %s: its MLflow run is not continued on resume", trial, trial.path)
        return None
    return path / RUN_ID_FILE


def close_stale_runs(tracking_uri: str, experiment_name: str) -> list[str]:
    """Mark every RUNNING run of the experiment KILLED (called before a resume: their driver is gone).

    A run the resumed experiment continues is set back to RUNNING by its trial. Returns the ids marked.
    """
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=tracking_uri)
    found = client.get_experiment_by_name(experiment_name)
    if found is None:
        return []
    runs = client.search_runs([found.experiment_id], filter_string="attributes.status = 'RUNNING'")
    for run in runs:
        client.set_terminated(run.info.run_id, status="KILLED")
        logger.info("MLflow run %s was left RUNNING by a stopped driver; marked KILLED", run.info.run_id)
    return [r.info.run_id for r in runs]


def end_open_runs(callback: ResumableMLflowLoggerCallback, status: str = "KILLED") -> None:
    """End the runs of trials that never reached ``log_trial_end`` (the driver was interrupted)."""
    runs = getattr(callback, "_trial_runs", {})
    if not runs:
        return
    client = callback._client()
    for run_id in runs.values():
        if client.get_run(run_id).info.status == "RUNNING":
            client.set_terminated(run_id, status=status)


def drop_csv_rows_from(path: Path, iteration: int) -> list[str] | None:
    """Remove the rows of ``progress.csv`` with ``training_iteration >= iteration``; returns its header."""
    if not path.exists() or path.stat().st_size == 0:
        return None
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        header = list(reader.fieldnames or [])
        rows = [r for r in reader if _row_iteration(r.get("training_iteration")) < iteration]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, header)
        writer.writeheader()
        writer.writerows(rows)
    return header


def drop_json_lines_from(path: Path, iteration: int) -> None:
    """Remove the lines of ``result.json`` with ``training_iteration >= iteration``."""
    if not path.exists():
        return
    kept = []
    for line in path.read_text().splitlines():
        try:
            it = _row_iteration(json.loads(line).get("training_iteration"))
        except (ValueError, AttributeError):
            continue  # a line cut short by the kill
        if it < iteration:
            kept.append(line + "\n")
    path.write_text("".join(kept))


def _row_iteration(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("inf")


class LineageCSVLoggerCallback(CSVLoggerCallback):
    """``progress.csv`` with each iteration once: a restarted trial's file drops the lost branch's rows."""

    def log_trial_result(self, iteration: int, trial: Any, result: dict) -> None:
        if trial not in self._trial_files:
            self._setup_trial(trial)  # copies the stored file back first when the trial has a checkpoint
            it = _iteration(result)
            if it is not None and self._trial_continue[trial]:
                self._trial_files[trial].close()
                path = Path(trial.local_path, "progress.csv")
                header = drop_csv_rows_from(path, it)
                self._trial_files[trial] = path.open("at")
                if header:
                    self._trial_csv[trial] = csv.DictWriter(
                        self._trial_files[trial], header, extrasaction="ignore"
                    )
        super().log_trial_result(iteration, trial, result)


class LineageJsonLoggerCallback(JsonLoggerCallback):
    """``result.json`` with each iteration once (see :class:`LineageCSVLoggerCallback`)."""

    def log_trial_start(self, trial: Any) -> None:
        self._fresh = getattr(self, "_fresh", set())
        self._fresh.add(trial)
        super().log_trial_start(trial)

    def log_trial_result(self, iteration: int, trial: Any, result: dict) -> None:
        fresh = getattr(self, "_fresh", set())
        if trial in fresh:
            fresh.discard(trial)
            it = _iteration(result)
            if it is not None and trial in self._trial_files:
                self._trial_files[trial].close()
                path = Path(trial.local_path, "result.json")
                drop_json_lines_from(path, it)
                self._trial_files[trial] = path.open("at")
        super().log_trial_result(iteration, trial, result)
