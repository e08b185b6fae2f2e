"""Training fails loudly: an update that sampled no env step stops the trial with the cause in one line.

RLlib does not fail an iteration whose env runners returned nothing: when every runner misses
``sample_timeout_s`` (a busy machine) or no healthy runner is left (killed, and not brought back by RLlib's
restarts), PPO's ``training_step`` returns early and the iteration is reported like any other: the
policy is unchanged, ``num_env_steps_sampled_lifetime`` stands still, and the trial goes on to write
checkpoints and a FINISHED run of a policy that learned nothing. :func:`check_update`, called after every
update (:meth:`rlpomcp.experiments.train.SettingsPPO.step`), turns that into a :class:`TrainingStalledError`
naming the cause; Tune then fails the trial (retried up to ``run.max_failures`` times), its MLflow run ends
FAILED, and ``rlpomcp experiment`` prints the line and exits non-zero.
"""

from __future__ import annotations

from typing import Any

from rlpomcp.errors import RlpomcpError


class TrainingStalledError(RlpomcpError):
    """An update sampled no env step (sample timeout or no healthy env runner): the trial cannot learn."""

    exit_code = 1


def sampled_env_steps(algorithm: Any) -> int:
    """Env steps the algorithm has sampled so far (RLlib's ``num_env_steps_sampled_lifetime``)."""
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    return int(algorithm.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0) or 0)


def check_update(algorithm: Any, steps_before: int) -> None:
    """Raise :class:`TrainingStalledError` if the update just run sampled no env step (``steps_before``:
    :func:`sampled_env_steps` before it), naming the cause: no healthy remote env runner left, or the
    runners' sample timeout."""
    if sampled_env_steps(algorithm) > steps_before:
        return
    update = int(getattr(algorithm, "iteration", 0) or 0) + 1
    config = algorithm.config
    group = getattr(algorithm, "env_runner_group", None)
    remote = group.num_remote_env_runners() if group is not None else 0
    healthy = group.num_healthy_remote_env_runners() if group is not None else 0
    restored = int((getattr(algorithm, "_counters", None) or {}).get("total_num_restored_workers", 0) or 0)
    if remote > 0 and healthy == 0:
        raise TrainingStalledError(
            f"update {update} sampled no env step: dead env runners, none of the {remote} is healthy after "
            f"RLlib's restarts ({restored} restored so far, run.max_num_env_runner_restarts="
            f"{config.max_num_env_runner_restarts}); the trial stops instead of reporting updates that "
            "learn nothing (see the env runners' logs)"
        )
    if remote > 0:
        raise TrainingStalledError(
            f"update {update} sampled no env step: sample timeout, none of the {remote} env runner(s) "
            f"returned a sample within run.sample_timeout_s={config.sample_timeout_s:g} s (a busy machine "
            "or a slow environment); raise run.sample_timeout_s or lower the machine's load"
        )
    raise TrainingStalledError(
        f"update {update} sampled no env step in the trial's own env runner; the trial stops instead of "
        "reporting updates that learn nothing"
    )
