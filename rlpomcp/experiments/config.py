"""The experiment file (``tune_configs/NAME.yaml``): typed, validated before Ray starts.

Every error names the offending key (``scale.num_env_runners=-1 must be >= 0``). See
``tune_configs/quickstart.yaml`` for a commented example of every section.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import EvalConfig
from rlpomcp.experiments.validation import ValidationConfig
from rlpomcp.methods import METHODS
from rlpomcp.registry import check_keys, load_dataclass, setting
from rlpomcp.rl.envs import EnvConfig

#: The experiment files shipped in the package (``rlpomcp/tune_configs``, the checkout's ``tune_configs/``).
CONFIG_DIR = Path(__file__).resolve().parent.parent / "tune_configs"


def config_dirs() -> tuple[Path, ...]:
    """Where ``rlpomcp experiment NAME`` looks for ``NAME.yaml``, in order: ``./tune_configs`` (the user's
    own files, in the current directory), then the package's."""
    return tuple(dict.fromkeys([Path.cwd() / "tune_configs", CONFIG_DIR]))


def _resources(raw: Any, where: str) -> dict[str, float]:
    """A mapping of Ray custom resource names to non-negative amounts."""
    if not isinstance(raw, dict):
        raise UsageError(
            f"{where}: expected a mapping of resource name to amount, e.g. {{worker_node: 0.01}}"
        )
    for name, amount in raw.items():
        if isinstance(amount, bool) or not isinstance(amount, (int, float)) or amount < 0:
            raise UsageError(f"{where}.{name}={amount!r} must be a number >= 0")
        if name in ("CPU", "GPU"):
            raise UsageError(f"{where}.{name}: CPUs and GPUs have their own scale.num_* keys")
    return {str(k): float(v) for k, v in raw.items()}


@dataclass(frozen=True)
class ScaleConfig:
    """How much compute a trial uses.

    Attributes:
        num_env_runners: remote env runners per trial (0 samples in the trial's own process).
        num_envs_per_env_runner: environments per runner.
        num_cpus_per_env_runner: CPUs reserved per runner (below 1 to fit 2 runners on 2 cores).
        num_cpus_for_main_process: CPUs reserved for the trial's driver and learner.
        rollout_fragment_length: env steps each runner samples per update (the paper's 50).
        train_batch_size: env steps per update (the paper's 32 x 50 = 1,600).
        minibatch_size: SGD minibatch (RLlib's default 128).
        num_epochs: SGD passes over each batch (RLlib's default 30).
        max_concurrent_trials: trials run at once (0: as many as the CPUs allow).
        num_learners: remote learner workers (0: learn in the trial's own process).
        num_gpus_per_learner: GPUs per learner; with ``num_learners: 0`` the GPU is requested for the
            trial's own process (its learner).
        custom_resources_for_main_process: Ray custom resources the trial's process requests (e.g.
            ``{worker_node: 0.01}`` to keep trials off a head that lacks it).
        custom_resources_per_env_runner: Ray custom resources each env runner requests.
        overlap_sampling: the env runners sample the next train batch while the learner updates on the
            current one, at the price of a one-update policy lag
            (:class:`rlpomcp.experiments.train.SettingsPPO`, docs/design/training-speed.md). Needs
            ``num_env_runners >= 1``.
    """

    num_env_runners: int = setting(2, minimum=0)
    num_envs_per_env_runner: int = setting(1, minimum=1)
    num_cpus_per_env_runner: float = setting(0.5, minimum=0)
    num_cpus_for_main_process: float = setting(1.0, minimum=0)
    rollout_fragment_length: int = setting(50, minimum=1)
    train_batch_size: int = setting(100, minimum=1)
    minibatch_size: int = setting(128, minimum=1)
    num_epochs: int = setting(30, minimum=1)
    max_concurrent_trials: int = setting(1, minimum=0)
    num_learners: int = setting(0, minimum=0)
    num_gpus_per_learner: float = setting(0.0, minimum=0)
    custom_resources_for_main_process: dict[str, float] = setting(default_factory=dict, parse=_resources)
    custom_resources_per_env_runner: dict[str, float] = setting(default_factory=dict, parse=_resources)
    overlap_sampling: bool = False


@dataclass(frozen=True)
class RunConfigSpec:
    """Stopping, checkpoints and fault tolerance.

    Attributes:
        iterations: PPO updates per trial (the paper's 250).
        time_budget_s: also stop a trial when its training time (Tune's ``time_total_s``, carried on by a
            resume) reaches this many seconds; 0: no limit. A guard only: ``training_iteration`` says where
            it stopped.
        checkpoint_every: checkpoint every N updates (0: only at the end).
        max_failures: Tune retries of a failed trial (FailureConfig).
        restart_failed_env_runners: RLlib restarts env runners that crash.
        max_num_env_runner_restarts: restarts allowed per runner.
        sample_timeout_s: seconds an update waits for the env runners' samples (RLlib's
            ``sample_timeout_s``, > 0; raise it on a loaded machine). An update that sampled no env step, or
            finds no healthy env runner left, fails the trial with that reason.
        storage: Tune's ``storage_path``: a folder (relative: under the project root) or a ``pyarrow.fs`` URI
            (``s3://``, ``gs://``, ``file://``); empty: ``runs/``. ``RLPOMCP_STORAGE`` and ``--storage``
            override it (see :mod:`rlpomcp.experiments.storage`).
    """

    iterations: int = setting(4, minimum=1)
    time_budget_s: float = setting(0.0, minimum=0)
    checkpoint_every: int = setting(2, minimum=0)
    max_failures: int = setting(1, minimum=0)
    restart_failed_env_runners: bool = True
    max_num_env_runner_restarts: int = setting(10, minimum=0)
    sample_timeout_s: float = setting(60.0, above=0)
    storage: str = ""


#: The ``env`` keys each trial's method sets (an experiment file may not).
METHOD_ENV_KEYS = ("method", "encoder")


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: methods x seeds trained with PPO, then evaluated.

    Attributes:
        name: experiment name (the MLflow experiment is ``rlpomcp/<name>``).
        description: one line for humans.
        methods: Table I methods to train (the trainable ones).
        seeds: training seeds (the Tune grid is methods x seeds).
        env: the environments' settings (:class:`~rlpomcp.rl.envs.EnvConfig`, read once from the file's
            ``env`` section; each trial's ``method`` and ``encoder`` come from its method).
        model: per-method overrides of the RLModule's ``model_config``.
        ppo: extra ``PPOConfig.training`` keyword arguments (RLlib's defaults otherwise).
        scale: compute per trial.
        run: stopping, checkpoints, fault tolerance.
        evaluation: the evaluation protocol after training (:class:`~rlpomcp.evaluation.protocol.EvalConfig`).
        validation: the validation curve during training and the checkpoint it selects
            (:class:`~rlpomcp.experiments.validation.ValidationConfig`).
    """

    name: str
    description: str = ""
    methods: tuple[str, ...] = ("gnn-rl-pomcp",)
    seeds: tuple[int, ...] = (0,)
    env: EnvConfig = field(default_factory=EnvConfig)
    model: dict[str, dict[str, Any]] = field(default_factory=dict)
    ppo: dict[str, Any] = field(default_factory=dict)
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    run: RunConfigSpec = field(default_factory=RunConfigSpec)
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (what MLflow logs as parameters; :func:`parse_experiment` reads it back), the
        environment's as :meth:`EnvConfig.to_dict` less what each trial's method sets."""
        env = {k: v for k, v in self.env.to_dict().items() if k not in METHOD_ENV_KEYS}
        return asdict(self) | {"env": env}


_SECTIONS = {
    "scale": ScaleConfig,
    "run": RunConfigSpec,
    "evaluation": EvalConfig,
    "validation": ValidationConfig,
}


def parse_experiment(raw: Any, name: str = "experiment") -> ExperimentConfig:
    """Validate a loaded YAML document into an :class:`ExperimentConfig` (UsageError naming the key)."""
    if not isinstance(raw, dict):
        raise UsageError(f"{name}: the file must be a mapping of sections")
    check_keys(ExperimentConfig, raw, name)
    raw = dict(raw)
    raw.setdefault("name", name)
    sections = {k: load_dataclass(cls, raw.pop(k, None), k, typed=True) for k, cls in _SECTIONS.items()}
    methods = tuple(raw.pop("methods", ("gnn-rl-pomcp",)) or ())
    if not methods:
        raise UsageError("methods: give at least one method")
    for m in methods:
        if m not in METHODS:
            raise UsageError(f"methods: unknown method {m!r}; known methods: {', '.join(METHODS.names())}")
        if not METHODS.get(m).trainable:
            raise UsageError(f"methods: {m!r} has nothing to train (it is evaluated as the baseline)")
    seeds = raw.pop("seeds", (0,))
    seeds = tuple(seeds) if isinstance(seeds, (list, tuple)) else (seeds,)
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise UsageError(f"seeds={list(seeds)!r} must be a non-empty list of integers")
    for key in ("env", "model", "ppo"):
        if not isinstance(raw.get(key, {}) or {}, dict):
            raise UsageError(f"{key}: expected a mapping")
    env = raw.pop("env", {}) or {}
    for key in METHOD_ENV_KEYS:
        if key in env:
            raise UsageError(f"env.{key}: set by the method; remove it")
    model = raw.pop("model", {}) or {}
    for m in model:
        if m not in methods:
            raise UsageError(f"model.{m}: not one of this experiment's methods ({', '.join(methods)})")
    exp = ExperimentConfig(
        methods=methods, seeds=seeds, env=EnvConfig.from_dict(env), model=model, **sections, **raw
    )
    _check_consistency(exp)
    return exp


def _check_consistency(exp: ExperimentConfig) -> None:
    s = exp.scale
    if s.overlap_sampling and s.num_env_runners == 0:
        raise UsageError(
            "scale.overlap_sampling=true needs scale.num_env_runners >= 1 (the trial's own process cannot "
            "sample while it learns)"
        )
    per_round = s.rollout_fragment_length * max(s.num_env_runners, 1) * s.num_envs_per_env_runner
    if s.train_batch_size % per_round:
        raise UsageError(
            f"scale.train_batch_size={s.train_batch_size} must be a multiple of rollout_fragment_length x "
            f"env runners x envs per runner = {per_round} (RLlib samples whole fragments)"
        )
    v = exp.validation
    if v.every and (exp.run.checkpoint_every == 0 or exp.run.checkpoint_every % v.every):
        raise UsageError(
            f"run.checkpoint_every={exp.run.checkpoint_every} must be a multiple of "
            f"validation.every={v.every} (the validation curve selects a checkpoint, so every checkpoint "
            "needs its validation point)"
        )
    if exp.scale.minibatch_size > exp.scale.train_batch_size:
        raise UsageError(
            f"scale.minibatch_size={exp.scale.minibatch_size} exceeds "
            f"scale.train_batch_size={exp.scale.train_batch_size}"
        )


def load_experiment(name_or_path: str | Path) -> ExperimentConfig:
    """Read ``tune_configs/<name>.yaml`` (:func:`config_dirs`; or a path to a YAML file) and validate it."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        found = [d / f"{name_or_path}.yaml" for d in config_dirs() if (d / f"{name_or_path}.yaml").is_file()]
        path = found[0] if found else CONFIG_DIR / f"{name_or_path}.yaml"
    if not path.exists():
        names = sorted({p.stem for d in config_dirs() for p in d.glob("*.yaml")})
        raise UsageError(
            f"no experiment {str(name_or_path)!r} ({path}); known experiments: {', '.join(names)}"
        )
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise UsageError(f"{path}: not valid YAML{where}: {what}") from None
    return parse_experiment(raw, path.stem)
