"""A one-line-per-update progress display for Tune trials (iterations, env steps, returns, elapsed)."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from ray.tune import Callback


class ProgressCallback(Callback):
    """Prints ``[trial] iter i/n  env steps  return  elapsed`` after every training iteration."""

    def __init__(self, iterations: int, stream: TextIO | None = None):
        self.iterations = iterations
        self.stream = stream or sys.stderr
        self.start = time.monotonic()

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def on_trial_start(self, iteration: int, trials: list, trial: Any, **info) -> None:
        method = trial.config.get("env_config", {}).get("method", "?")
        self._line(f"[{trial}] started: {method} seed={trial.config.get('seed')}")

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict, **info) -> None:
        train = result.get("train", {}) or {}
        planner = result.get("planner", {}) or {}
        ret = train.get("episode_return_mean")
        env_ret = planner.get("env_return")
        self._line(
            f"[{trial}] iter {result.get('training_iteration')}/{self.iterations}  "
            f"env steps {int(train.get('env_steps') or 0)}  "
            f"return {ret if ret is None else round(float(ret), 3)}  "
            f"objective {env_ret if env_ret is None else round(float(env_ret), 3)}  "
            f"elapsed {time.monotonic() - self.start:.0f}s"
        )

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info) -> None:
        self._line(f"[{trial}] done")

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info) -> None:
        self._line(f"[{trial}] failed (Tune retries it up to the configured max_failures)")
