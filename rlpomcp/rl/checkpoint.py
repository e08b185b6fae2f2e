"""Checkpoints that are data, not code: a trained RLModule as JSON settings plus ``safetensors`` weights.

Unpickling runs whatever code the file names, so an RLlib pickle checkpoint someone shared would run as the
account that loads it. rlpomcp reads a policy from three files that execute nothing when read:
``rlpomcp_settings.json`` (:mod:`rlpomcp.rl.settings`), :data:`MODULE_FILE` (the ``model_config`` and the
weights' sha256, :class:`ModuleFile`) and :data:`WEIGHTS_FILE` (``safetensors``). :func:`load_safe_module`
builds the RLModule from those alone (the class from :data:`rlpomcp.methods.METHODS`, the spaces from
:func:`module_spaces`) and loads the weights strictly. Training writes the three files into every
checkpoint (:meth:`rlpomcp.experiments.train.SettingsPPO.save_checkpoint`); a pickle checkpoint is read
only by :func:`convert_pickle_checkpoint` (``rlpomcp policies convert DIR --trust-pickle``)."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rlpomcp.errors import UsageError
from rlpomcp.registry import load_dataclass

#: The module description beside the weights.
MODULE_FILE = "rlpomcp_module.json"
#: Which update a checkpoint holds and its validation point (:func:`write_checkpoint_record`).
CHECKPOINT_RECORD = "rlpomcp_checkpoint.json"
#: The weights, in the ``safetensors`` format.
WEIGHTS_FILE = "rlpomcp_weights.safetensors"
#: Format of :data:`MODULE_FILE`; a newer one than the package understands is refused.
MODULE_FORMAT = 1
#: Where an algorithm checkpoint keeps the trained policy's RLlib (pickle) module checkpoint.
MODULE_SUBDIR = Path("learner_group") / "learner" / "rl_module" / "default_policy"
#: The files of an RLlib module checkpoint that are pickles.
PICKLE_FILES = ("class_and_ctor_args.pkl", "module_state.pkl")


@dataclass(frozen=True)
class ModuleFile:
    """What :data:`MODULE_FILE` holds.

    Attributes:
        method: the method the module was trained as (must agree with the run settings).
        model_config: the RLModule's ``model_config`` (JSON values only).
        weights_sha256: hex sha256 of :data:`WEIGHTS_FILE`, so that a swapped or truncated weights file
            is refused before it is read.
        format: file format version.
    """

    method: str
    model_config: dict[str, Any] = field(default_factory=dict)
    weights_sha256: str = ""
    format: int = MODULE_FORMAT


def _refuse_pickle_line(path: Path) -> str:
    return (
        f"checkpoint {path} holds only RLlib pickles ({', '.join(PICKLE_FILES)}), and reading a pickle runs "
        "any code it contains, so it is not loaded; if you trust whoever made it, convert it once with "
        f"`rlpomcp policies convert {path} --trust-pickle` (or retrain with this rlpomcp)"
    )


def _has_safe_form(path: Path) -> bool:
    return (path / MODULE_FILE).is_file()


def _pickle_module_dir(path: Path) -> Path | None:
    """The RLlib module folder of ``path`` (an algorithm checkpoint or the module folder), if any."""
    if (path / MODULE_SUBDIR).is_dir():
        return path / MODULE_SUBDIR
    if any((path / name).exists() for name in PICKLE_FILES):
        return path
    return None


def locate(checkpoint: Path | str) -> tuple[Path, bool]:
    """The folder of ``checkpoint``'s policy and whether it is in the safe form (else an RLlib pickle
    checkpoint's module folder). No file is opened.

    ``checkpoint`` may be the folder of the safe files, an algorithm checkpoint, its RLlib module folder
    (the safe files are then found in a parent, up to the algorithm checkpoint), or a folder of
    ``checkpoint_*`` directories (the newest is taken). UsageError when it holds no checkpoint.
    """
    path = Path(checkpoint)
    if not path.exists():
        raise UsageError(f"checkpoint {path} does not exist")
    path = path.resolve()  # RLlib reads checkpoints through pyarrow, which needs an absolute path
    for candidate in [path, *list(path.parents)[:4]]:
        if _has_safe_form(candidate):
            return candidate, True
    found = _pickle_module_dir(path)
    if found is not None:
        return found, False
    checkpoints = sorted(path.glob("**/checkpoint_*"), key=lambda p: p.stat().st_mtime)
    for candidate in reversed(checkpoints):
        if _has_safe_form(candidate):
            return candidate, True
        found = _pickle_module_dir(candidate)
        if found is not None:
            return found, False
    raise UsageError(f"{path} holds no checkpoint (no {MODULE_FILE} and no RLlib {MODULE_SUBDIR})")


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def module_spaces(settings: Any) -> tuple[Any, Any]:
    """The observation and action spaces of the module trained with run settings ``settings``, as its
    environment (:mod:`rlpomcp.rl.envs`) builds them from the method's encoder and the settings' env.

    Shapes: a ``Dict`` observation space; ``Box(-1, 1, (4,))`` (parameter selection) or
    ``Discrete(MAX_MOVES)`` (end to end) actions.
    """
    import gymnasium as gym

    from rlpomcp.methods import METHODS
    from rlpomcp.rl.encoders import make_encoder
    from rlpomcp.rl.envs import MAX_MOVES, EnvConfig

    method = METHODS.get(settings.method)
    env = EnvConfig.from_dict(settings.env)
    observations = make_encoder(env.encoder, env.max_points).space()
    if method.env == "EndToEnd":
        spaces = dict(observations.spaces)
        spaces["action_mask"] = gym.spaces.Box(0.0, 1.0, (MAX_MOVES,), np.float32)
        return gym.spaces.Dict(spaces), gym.spaces.Discrete(MAX_MOVES)
    return observations, gym.spaces.Box(-1.0, 1.0, (4,), np.float32)


def _json_model_config(model_config: dict[str, Any]) -> dict[str, Any]:
    """``model_config`` as plain JSON values (a tuple becomes a list); UsageError for anything else."""
    try:
        return json.loads(json.dumps(dict(model_config), allow_nan=False))
    except (TypeError, ValueError) as err:
        raise UsageError(f"the module's model_config is not plain JSON ({err}); it cannot be saved") from None


def write_safe_module(
    directory: Path | str, method: str, model_config: dict[str, Any], state: dict[str, Any]
) -> Path:
    """Write :data:`WEIGHTS_FILE` and :data:`MODULE_FILE` into ``directory`` (each atomically, the
    description last, so that a reader never sees a description without its weights).

    ``state`` is the module's state dict (numpy arrays or tensors, RLlib's ``get_state()``).
    """
    import torch
    from safetensors.torch import save_file

    config = _json_model_config(model_config)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {str(k): torch.as_tensor(np.asarray(v)).contiguous() for k, v in state.items()}
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".weights-", suffix=".safetensors")
    os.close(fd)
    try:
        save_file(tensors, tmp)
        os.chmod(tmp, 0o644)
        digest = file_sha256(Path(tmp))
        os.replace(tmp, directory / WEIGHTS_FILE)
    finally:
        Path(tmp).unlink(missing_ok=True)
    description = ModuleFile(method=method, model_config=config, weights_sha256=digest)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".module-", suffix=".json")
    with os.fdopen(fd, "w") as fh:
        json.dump(asdict(description), fh, indent=2, sort_keys=True)
        fh.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, directory / MODULE_FILE)
    return directory / MODULE_FILE


def read_module_file(folder: Path) -> ModuleFile:
    """The validated :data:`MODULE_FILE` of ``folder`` (one-line UsageError when it is not one)."""
    path = folder / MODULE_FILE
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UsageError(f"{path}: unreadable module description ({err})") from None
    if not isinstance(raw, dict):
        raise UsageError(f"{path}: not an rlpomcp module description (a JSON object)")
    fmt = raw.get("format", MODULE_FORMAT)
    if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt < 1:
        raise UsageError(f"{path}: format={fmt!r} must be a positive integer")
    if fmt > MODULE_FORMAT:
        raise UsageError(f"{path}: format {fmt} is newer than this rlpomcp understands ({MODULE_FORMAT})")
    module = load_dataclass(ModuleFile, raw, str(path))
    if not isinstance(module.method, str) or not isinstance(module.model_config, dict):
        raise UsageError(f"{path}: method must be a string and model_config a mapping")
    if not isinstance(module.weights_sha256, str) or len(module.weights_sha256) != 64:
        raise UsageError(f"{path}: weights_sha256 must be the 64 hex digits of {WEIGHTS_FILE}'s sha256")
    return module


def load_safe_module(folder: Path | str):
    """The RLModule of the safe checkpoint in ``folder`` (module docstring), with no Ray session and
    without unpickling anything. Every inconsistency is a one-line UsageError."""
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from rlpomcp.methods import METHODS, module_class
    from rlpomcp.rl.settings import read_settings

    folder = Path(folder)
    settings = read_settings(folder)
    description = read_module_file(folder)
    if description.method != settings.method:
        raise UsageError(
            f"{folder / MODULE_FILE}: method {description.method!r} but the run settings say "
            f"{settings.method!r}; the files come from different checkpoints"
        )
    method = METHODS.get(settings.method)
    if not method.trainable:
        raise UsageError(f"{folder}: method {method.name!r} has no trained model")
    weights = folder / WEIGHTS_FILE
    if not weights.is_file():
        raise UsageError(f"checkpoint {folder} has {MODULE_FILE} but no {WEIGHTS_FILE}; copy it again")
    if file_sha256(weights) != description.weights_sha256:
        raise UsageError(
            f"{weights}: sha256 differs from the one in {MODULE_FILE}; the weights were changed or "
            "truncated: copy the checkpoint again"
        )
    observation_space, action_space = module_spaces(settings)
    try:
        tensors = load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as err:
        raise UsageError(f"{weights}: unreadable weights ({err})") from None
    spec = RLModuleSpec(
        module_class=module_class(method),
        observation_space=observation_space,
        action_space=action_space,
        inference_only=False,
        model_config=dict(description.model_config),
    )
    module = spec.build()
    try:
        module.load_state_dict(tensors, strict=True)
    except RuntimeError as err:
        first = " ".join(str(err).split())[:300]
        raise UsageError(
            f"{weights}: the weights do not fit a {method.name} module built from the settings ({first})"
        ) from None
    return module


def rllib_module_state(module: Any) -> dict[str, Any]:
    """The full state dict of an RLlib module (what :func:`write_safe_module` stores)."""
    return module.get_state(inference_only=False)


def convert_pickle_checkpoint(checkpoint: Path | str, trust_pickle: bool = False) -> Path:
    """Read an RLlib pickle checkpoint (running its pickles: only with ``trust_pickle``) and write the safe
    files beside its run settings; returns the folder they are in (already safe: nothing is done)."""
    from rlpomcp.rl.settings import find_settings_file, read_settings

    folder, safe = locate(checkpoint)
    if safe:
        return folder
    settings_file = find_settings_file(folder)
    if settings_file is None:
        raise UsageError(
            f"checkpoint {folder} has no rlpomcp_settings.json, so the episodes it was trained on are "
            "unknown; it cannot be converted"
        )
    settings = read_settings(folder)
    if not trust_pickle:
        raise UsageError(_refuse_pickle_line(folder))
    module = load_rllib_module(folder)
    write_safe_module(
        settings_file.parent, settings.method, dict(module.model_config or {}), rllib_module_state(module)
    )
    return settings_file.parent


class _DropRLModuleConfigNotice(logging.Filter):
    """RLlib 2.60 builds a deprecated ``RLModuleConfig`` inside every ``RLModule.__init__`` and warns about
    it; the notice is about RLlib's own code, not the user's checkpoint, so loading keeps it quiet."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "RLModuleConfig" not in record.getMessage()


@contextmanager
def _quiet_rlmodule_notice() -> Iterator[None]:
    """Drop RLlib's ``RLModuleConfig`` deprecation notice while building a module."""
    notices = logging.getLogger("ray._common.deprecation")
    drop = _DropRLModuleConfigNotice()
    notices.addFilter(drop)
    try:
        yield
    finally:
        notices.removeFilter(drop)


def load_rllib_module(module_dir: Path):
    """RLlib's own loader of a pickle module checkpoint: **runs the pickles' code**; only for a checkpoint
    the user said they trust (:func:`convert_pickle_checkpoint`)."""
    import pickle

    from ray.rllib.core.rl_module.rl_module import RLModule

    try:
        with _quiet_rlmodule_notice():
            return RLModule.from_checkpoint(str(Path(module_dir).resolve()))
    except (pickle.UnpicklingError, EOFError, OSError, ValueError, KeyError, AttributeError) as err:
        raise UsageError(
            f"checkpoint {module_dir} cannot be loaded ({type(err).__name__}: {err}); it is truncated or "
            "not an RLModule checkpoint: copy it again or pass another checkpoint_* directory"
        ) from None


def copy_safe_checkpoint(checkpoint: Path | str, destination: Path | str) -> Path:
    """Copy the safe form of ``checkpoint`` (run settings, module description, weights: no pickle) into
    the folder ``destination``; an RLlib pickle checkpoint is a one-line UsageError (convert it first)."""
    import shutil

    from rlpomcp.rl.settings import SETTINGS_FILE

    folder, safe = locate(checkpoint)
    if not safe:
        raise UsageError(_refuse_pickle_line(folder))
    destination = Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    for name in (SETTINGS_FILE, MODULE_FILE, WEIGHTS_FILE):
        if not (folder / name).is_file():
            raise UsageError(f"checkpoint {folder} has no {name}; copy it again")
        shutil.copy2(folder / name, destination / name)
    return destination


def load_module(checkpoint: Path | str):
    """The inference RLModule of ``checkpoint``: its safe form only; an RLlib pickle checkpoint is refused
    in one line (UsageError) without opening a pickle."""
    folder, safe = locate(checkpoint)
    if not safe:
        raise UsageError(_refuse_pickle_line(folder))
    with _quiet_rlmodule_notice():
        module = load_safe_module(folder)
    module.eval()
    return module


def write_checkpoint_record(
    checkpoint_dir: str | Path, iteration: int, env_steps: int, validation: dict[str, float] | None
) -> Path:
    """Write :data:`CHECKPOINT_RECORD`: the update and env steps the checkpoint holds and, when that update
    was validated, its validation point (``paired_change``, ``ci_low``, ``ci_high``, ``episodes``,
    ``windows``), so a trial's checkpoint can be chosen after the run from its folder alone."""
    record = {"training_iteration": int(iteration), "env_steps": int(env_steps), "validation": validation}
    path = Path(checkpoint_dir) / CHECKPOINT_RECORD
    path.write_text(json.dumps(record, indent=1) + "\n")
    return path


def read_checkpoint_record(checkpoint_dir: str | Path) -> dict[str, Any] | None:
    """The checkpoint's :data:`CHECKPOINT_RECORD`, or None when it has none (written before records)."""
    path = Path(checkpoint_dir) / CHECKPOINT_RECORD
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise UsageError(f"{path}: not valid JSON ({err.msg}); delete it or train again") from None


def validation_score(record: dict[str, Any] | None) -> float | None:
    """A record's ``validation.paired_change`` when finite, else None."""
    value = ((record or {}).get("validation") or {}).get("paired_change")
    if isinstance(value, (int, float)) and np.isfinite(value):
        return float(value)
    return None


def best_validated(scores: Sequence[float | None]) -> int | None:
    """Index of the highest validation score (the later one on a tie); None when no score is given.

    The one rule for choosing a checkpoint: Tune's pairs in training and a trial's checkpoint records."""
    valid = [(v, i) for i, v in enumerate(scores) if v is not None]
    return max(valid)[1] if valid else None


def chosen_checkpoint(checkpoints: list[Path]) -> Path:
    """Of one trial's checkpoints (oldest first), the one of the best validation point (the later one on a
    tie); the newest when none carries a validation point."""
    best = best_validated([validation_score(read_checkpoint_record(c)) for c in checkpoints])
    return checkpoints[-1] if best is None else checkpoints[best]
