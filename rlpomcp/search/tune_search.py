"""A Ray Tune search over the four planner parameters, logged to MLflow, best written to a params file.

The search space is the paper's ranges (:data:`~rlpomcp.planner.params.PARAM_RANGES`): log-uniform for
rollouts and the t-test p, uniform for gamma, uniform integers for the depth. Algorithms: ``optuna``
(Optuna's TPE through ``OptunaSearch``, the default), ``hyperopt`` (``HyperOptSearch``, optional package)
and ``grid`` (``L`` levels per parameter, the largest with ``L**4 <= budget``, at the quantiles
``(i + 0.5) / L``). The module imports Ray: import it only to search. Each trial is one CPU; the greedy and
random references of the score (:mod:`rlpomcp.search.episodes`) run first, as Ray tasks. MLflow: one
parent run for the search (the best parameters and the file as an artifact), one nested run per trial."""

from __future__ import annotations

import logging
import math
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NamedTuple, TextIO

import ray
from ray import tune
from ray.tune import Callback

from rlpomcp import __version__
from rlpomcp.errors import DataError, RlpomcpError, UsageError
from rlpomcp.experiments.session import init_ray
from rlpomcp.planner.params import PARAM_RANGES, PlannerParams
from rlpomcp.registry import choose
from rlpomcp.search.episodes import (
    REFERENCE_METHODS,
    TRIAL_METHOD,
    EpisodeSet,
    TrialScore,
    score_trial,
)
from rlpomcp.search.paramfile import file_name, write_params

logger = logging.getLogger(__name__)

ALGORITHMS = ("optuna", "hyperopt", "grid")
LOG_PARAMS = ("rollouts", "ttest_p")
INT_PARAMS = ("rollouts", "max_depth")
MLFLOW_EXPERIMENT = "rlpomcp/search-params"


@dataclass(frozen=True)
class SearchSpec:
    """One search.

    Attributes:
        episodes: the paired episodes every trial runs.
        algorithm: ``optuna``, ``hyperopt`` or ``grid``.
        budget: trials (a grid runs the largest full grid that fits).
        seed: seed of the search algorithm.
    """

    episodes: EpisodeSet
    algorithm: str = "optuna"
    budget: int = 40
    seed: int = 0

    def __post_init__(self) -> None:
        choose("search algorithm", self.algorithm, ALGORITHMS)
        if self.budget < 1:
            raise UsageError(f"--budget {self.budget}: a search needs at least 1 trial")


class SearchResult(NamedTuple):
    """What a search produced.

    Attributes:
        params: the best trial's parameters.
        score: its score.
        path: the parameters file written.
        record: the search record stored in the file.
        trials: every finished trial's config and reported result, in completion order.
        parent_run_id: the MLflow parent run.
        tracking_uri: the MLflow tracking URI.
    """

    params: PlannerParams
    score: float
    path: Path
    record: dict[str, Any]
    trials: list[dict[str, Any]]
    parent_run_id: str
    tracking_uri: str


def params_from_config(config: dict[str, Any]) -> PlannerParams:
    """A trial's parameters from its Tune config (integers rounded, values clipped to the ranges)."""
    values: dict[str, Any] = {}
    for name, (lo, hi) in PARAM_RANGES.items():
        v = min(max(float(config[name]), lo), hi)
        values[name] = int(round(v)) if name in INT_PARAMS else v
    return PlannerParams(**values)


def grid_levels(budget: int) -> int:
    """Levels per parameter of a grid of at most ``budget`` points."""
    levels = 1
    while (levels + 1) ** len(PARAM_RANGES) <= budget:
        levels += 1
    return levels


def grid_values(name: str, levels: int) -> list[float]:
    """``levels`` values of parameter ``name`` at the quantiles ``(i + 0.5) / levels`` of its range."""
    lo, hi = PARAM_RANGES[name]
    out = []
    for i in range(levels):
        q = (i + 0.5) / levels
        v = (
            math.exp(math.log(lo) + q * (math.log(hi) - math.log(lo)))
            if name in LOG_PARAMS
            else lo + q * (hi - lo)
        )
        out.append(int(round(v)) if name in INT_PARAMS else round(v, 6))
    return out


def search_space(algorithm: str, budget: int) -> tuple[dict[str, Any], int]:
    """Tune's param space and ``num_samples`` for ``algorithm`` (a grid is one sample of every point)."""
    if algorithm == "grid":
        levels = grid_levels(budget)
        space = {name: tune.grid_search(grid_values(name, levels)) for name in PARAM_RANGES}
        return space, 1
    (r_lo, r_hi), (g_lo, g_hi) = PARAM_RANGES["rollouts"], PARAM_RANGES["gamma"]
    (p_lo, p_hi), (d_lo, d_hi) = PARAM_RANGES["ttest_p"], PARAM_RANGES["max_depth"]
    space = {
        "rollouts": tune.lograndint(int(r_lo), int(r_hi) + 1),
        "gamma": tune.uniform(g_lo, g_hi),
        "ttest_p": tune.loguniform(p_lo, p_hi),
        "max_depth": tune.randint(int(d_lo), int(d_hi) + 1),
    }
    return space, budget


def make_searcher(algorithm: str, seed: int) -> Any:
    """The Tune search algorithm (None for the grid); UsageError if its package is missing."""
    if algorithm == "optuna":
        import optuna
        from ray.tune.search.optuna import OptunaSearch

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        return OptunaSearch(seed=seed)
    if algorithm == "hyperopt":
        try:
            import hyperopt  # noqa: F401
        except ImportError:
            raise UsageError(
                "--algo hyperopt needs the hyperopt package, which is not installed: "
                "pip install 'rlpomcp[hyperopt]' (or use --algo optuna)"
            ) from None
        from ray.tune.search.hyperopt import HyperOptSearch

        return HyperOptSearch(random_state_seed=seed)
    return None


def _trial(
    config: dict[str, Any], episodes: EpisodeSet, references: dict[str, dict[str, list[float]]]
) -> None:
    """One trial: run the episodes with the config's parameters and report the score."""
    params = params_from_config(config)
    rewards = episodes.run(TRIAL_METHOD, params)
    s = score_trial(rewards, references, pooled=len(episodes.objectives) > 1)
    tune.report(_report(s, params, episodes))


def _report(s: TrialScore, params: PlannerParams, episodes: EpisodeSet) -> dict[str, Any]:
    out: dict[str, Any] = {"score": s.score, "gain_vs_greedy": s.gain_vs_greedy}
    out |= {f"reward_{o}": v for o, v in s.reward.items()}
    out |= {f"gain_{o}": v for o, v in s.gain.items()}
    out |= {f"param_{k}": v for k, v in params.as_dict().items()}
    out["episodes"] = episodes.digest()
    return out


def references(episodes: EpisodeSet) -> dict[str, dict[str, list[float]]]:
    """Greedy's and random's rewards on the episodes, one Ray task per (method, objective)."""
    run = ray.remote(num_cpus=1)(_reference)
    jobs = {(m, o): run.remote(episodes, m, o) for m in REFERENCE_METHODS for o in episodes.objectives}
    out: dict[str, dict[str, list[float]]] = {m: {} for m in REFERENCE_METHODS}
    for (m, o), ref in jobs.items():
        out[m][o] = ray.get(ref)
    return out


def _reference(episodes: EpisodeSet, method: str, objective: str) -> list[float]:
    return replace(episodes, objectives=(objective,)).run(method)[objective]


def source_commit() -> str:
    """The git commit of the code (``+dirty`` with uncommitted changes), ``unknown`` outside a checkout."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=here, capture_output=True,
            text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


class TrialLines(Callback):
    """Prints one line per finished trial: its parameters, score, gain over greedy and the best so far."""

    def __init__(self, total: int, stream: TextIO) -> None:
        self.total, self.stream, self.done, self.best = total, stream, 0, -math.inf
        self.start = time.monotonic()

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        result = trial.last_result or {}
        self.done += 1
        score = float(result.get("score", math.nan))
        self.best = max(self.best, score) if math.isfinite(score) else self.best
        p = params_from_config(trial.config)
        self._line(
            f"[{self.done}/{self.total}] rollouts={p.rollouts} gamma={p.gamma:.3f} ttest_p={p.ttest_p:.4f} "
            f"max_depth={p.max_depth}  score={score:.5g}  "
            f"gain_vs_greedy={float(result.get('gain_vs_greedy', math.nan)):+.3f}  "
            f"best={self.best:.5g}  elapsed={time.monotonic() - self.start:.0f}s"
        )

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        self.done += 1
        self._line(f"[{self.done}/{self.total}] trial {trial} failed")


def _trial_count(spec: SearchSpec) -> int:
    return grid_levels(spec.budget) ** len(PARAM_RANGES) if spec.algorithm == "grid" else spec.budget


def run_search(
    spec: SearchSpec,
    out_dir: Path,
    root: Path,
    *,
    tracking_uri: str | None = None,
    progress: bool = True,
    stream: TextIO | None = None,
) -> SearchResult:
    """Run the search and write ``out_dir/<scenario>.<objective>.json``; Ray is started if needed."""
    from rlpomcp.experiments.tracking import TuneMLflowLogger
    from rlpomcp.tracking import open_experiment

    start = time.monotonic()
    commit = source_commit()
    stream = stream or sys.stderr
    root = Path(root).resolve()
    episodes = spec.episodes
    searcher = make_searcher(spec.algorithm, spec.seed)
    space, num_samples = search_space(spec.algorithm, spec.budget)
    worlds = episodes.world_names()
    uri, client, experiment_id = open_experiment(root, MLFLOW_EXPERIMENT, tracking_uri)
    name = f"{episodes.scenario.replace(':', '-')}-{episodes.objective}-{spec.algorithm}"
    parent = client.create_run(experiment_id, run_name=name, tags={"kind": "search-params"})
    parent_id = parent.info.run_id
    started = False
    status = "FAILED"
    try:
        started = init_ray()
        ncpu = max(int(ray.available_resources().get("CPU", 1)), 1)
        per_trial = len(episodes.keys()) * len(episodes.objectives)
        if progress:
            stream.write(
                f"search-params: {episodes.scenario} objective={episodes.objective} algo={spec.algorithm} "
                f"trials={_trial_count(spec)} episodes/trial={per_trial} on {ncpu} CPUs; "
                "references (greedy, random) first\n"
            )
            stream.flush()
        refs = references(episodes)
        callbacks: list[Any] = [
            TuneMLflowLogger(
                tracking_uri=uri,
                experiment_id=experiment_id,
                tags={"mlflow.parentRunId": parent_id, "kind": "search-params-trial"},
                save_artifact=False,
            )
        ]
        if progress:
            callbacks.append(TrialLines(_trial_count(spec), stream))
        trainable = tune.with_resources(
            tune.with_parameters(_trial, episodes=episodes, references=refs), {"cpu": 1}
        )
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                metric="score", mode="max", search_alg=searcher, num_samples=num_samples,
                max_concurrent_trials=ncpu,
            ),
            run_config=tune.RunConfig(
                name=name, storage_path=str(root / "runs" / "search-params"), callbacks=callbacks, verbose=0
            ),
        )  # fmt: skip
        grid = tuner.fit()
        trials = [
            {"config": dict(r.config or {}), **dict(r.metrics or {})}
            for r in grid
            if r.error is None and "score" in (r.metrics or {})
        ]
        unfinished = sum(1 for r in grid if r.error is None and "score" not in (r.metrics or {}))
        if unfinished:
            raise RlpomcpError(
                f"the search stopped with {unfinished} trial(s) unfinished ({len(trials)} finished; "
                "interrupted?): no parameters file written"
            )
        if not trials:
            errors = "; ".join(str(r.error) for r in grid if r.error is not None)[:500]
            raise DataError(f"every trial of the search failed: {errors}")
        best = max(trials, key=lambda t: float(t["score"]))
        params = params_from_config(best["config"])
        record = {
            "scenario": episodes.scenario,
            "objective": episodes.objective,
            "algorithm": spec.algorithm,
            "budget": spec.budget,
            "trials": len(trials),
            "search_seed": spec.seed,
            "best_score": float(best["score"]),
            "best_gain_vs_greedy": float(best["gain_vs_greedy"]),
            "score": "mean cumulative reward" if len(episodes.objectives) == 1 else "mean gain over greedy",
            "episodes": episodes.to_dict() | {"worlds": worlds, "digest": episodes.digest()},
            "references": {m: {o: float(sum(v) / len(v)) for o, v in d.items()} for m, d in refs.items()},
            "commit": commit,
            "rlpomcp_version": __version__,
            "wall_s": round(time.monotonic() - start, 1),
            "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "mlflow_parent_run": parent_id,
        }
        path = write_params(Path(out_dir) / file_name(episodes.scenario, episodes.objective), params, record)
        _log_parent(client, parent_id, spec, params, record, path)
        status = "FINISHED"
    finally:
        client.set_terminated(parent_id, status=status)
        if started:
            ray.shutdown()
    return SearchResult(params, float(best["score"]), path, record, trials, parent_id, uri)


def _log_parent(
    client: Any, run_id: str, spec: SearchSpec, params: PlannerParams, record: dict[str, Any], path: Path
) -> None:
    """The parent run: the search's settings as params, the best as metrics, the file as an artifact."""
    e = spec.episodes
    settings = {
        "scenario": e.scenario, "objective": e.objective, "algorithm": spec.algorithm, "budget": spec.budget,
        "windows": len(e.windows), "seeds": len(e.seeds), "split": e.split, "steps": e.episode.steps,
        "rollout_budget": e.episode.rollout_budget, "search_seed": spec.seed, "commit": record["commit"],
    }  # fmt: skip
    for key, value in settings.items():
        client.log_param(run_id, key, value)
    for key, value in params.as_dict().items():
        client.log_param(run_id, f"best_{key}", value)
    client.log_metric(run_id, "best_score", record["best_score"])
    client.log_metric(run_id, "best_gain_vs_greedy", record["best_gain_vs_greedy"])
    client.log_metric(run_id, "wall_s", record["wall_s"])
    client.log_metric(run_id, "trials", record["trials"])
    client.log_artifact(run_id, str(path), artifact_path="params")
