"""Trained policies a user can plan with: the ones shipped in the package and the user's own from ``runs/``.

A shipped policy is a folder ``rlpomcp/assets/policies/<method>/``:

* ``default_policy/``: the policy as data (:mod:`rlpomcp.rl.checkpoint`: the module description and its
  ``safetensors`` weights, no pickle) with the run settings it was trained with (``rlpomcp_settings.json``,
  :mod:`rlpomcp.rl.settings`);
* ``record.json``: how it was trained (experiment config, commit, updates, env steps, wall time, the
  learning curve's summary) and how it evaluated (the report's headline rows);
* ``SHA256SUMS``: the sha256 of every other file in the folder (``sha256sum -c`` reads it too), checked by
  the test suite so that a shipped policy is the one that was evaluated.

A learned method named without ``--checkpoint`` (``simulate``, ``deploy``, ``evaluate``) runs its shipped
policy; :func:`checkpoint_for` is that rule, in one place.
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rlpomcp import cliflags
from rlpomcp.errors import UsageError
from rlpomcp.rl.checkpoint import MODULE_FILE
from rlpomcp.rl.settings import SETTINGS_FILE, file_sha256, read_settings
from rlpomcp.roots import project_root

logger = logging.getLogger(__name__)

#: Where shipped policies live.
SHIPPED_DIR = Path(__file__).resolve().parent.parent / "assets" / "policies"
#: The RLModule folder inside a shipped policy.
MODULE_DIRNAME = "default_policy"
#: The checksum manifest of a shipped policy.
MANIFEST = "SHA256SUMS"
#: The training record of a shipped policy.
RECORD = "record.json"


@dataclass(frozen=True)
class PolicyInfo:
    """One trained policy, as ``rlpomcp policies`` lists it.

    Attributes:
        method: the Table I method it was trained as.
        source: ``shipped`` or ``runs``.
        path: the checkpoint to pass as ``--checkpoint`` (a shipped one needs none).
        scenario: the scenario it was trained on, with the split's fingerprint.
        experiment: experiment name and seed.
        commit: the commit that trained it.
        created: when its settings were written (UTC).
        updates: PPO updates of the policy (shipped) or of its trial so far (runs), when known.
        env_steps: env steps sampled to train it, likewise.
    """

    method: str
    source: str
    path: Path
    scenario: str
    experiment: str
    commit: str
    created: str
    updates: int | None = None
    env_steps: int | None = None

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (the ``--json`` output)."""
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in self.__dict__.items()}


def shipped_policy(method: str) -> Path | None:
    """The shipped checkpoint of ``method`` (its ``default_policy`` folder), or None if none ships."""
    path = SHIPPED_DIR / method / MODULE_DIRNAME
    return path if (path / MODULE_FILE).exists() else None


def shipped_methods() -> list[str]:
    """Methods with a shipped policy."""
    if not SHIPPED_DIR.is_dir():
        return []
    return sorted(p.name for p in SHIPPED_DIR.iterdir() if shipped_policy(p.name) is not None)


def checkpoint_for(method: str | None, checkpoint: Path | str | None) -> Path | None:
    """The checkpoint to run: ``checkpoint`` if given, else the shipped policy of a learned ``method``
    (None for a classical method); a learned method with neither is a one-line UsageError."""
    if checkpoint is not None:
        return Path(checkpoint)
    if method is None:
        return None
    from rlpomcp.methods import METHODS

    if method not in METHODS or not METHODS.get(method).trainable:
        return None
    shipped = shipped_policy(method)
    if shipped is None:
        ships = ", ".join(shipped_methods()) or "none"
        raise UsageError(
            f"method {method!r} is learned and no policy of it ships (shipped: {ships}): pass --checkpoint "
            "PATH from `rlpomcp experiment` (`rlpomcp policies` lists the trained ones)"
        )
    return shipped


def write_manifest(folder: Path) -> Path:
    """Write ``folder/SHA256SUMS`` over every other file in ``folder`` (relative paths, sorted)."""
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    lines = [f"{file_sha256(p)}  {p.relative_to(folder).as_posix()}" for p in files]
    out = folder / MANIFEST
    out.write_text("\n".join(lines) + "\n")
    return out


def verify_manifest(folder: Path) -> list[str]:
    """The files of ``folder`` that are missing, changed or not listed in its manifest (empty: all match)."""
    manifest = folder / MANIFEST
    if not manifest.exists():
        return [f"{MANIFEST} missing"]
    listed: dict[str, str] = {}
    for line in manifest.read_text().splitlines():
        if line.strip():
            digest, name = line.split(maxsplit=1)
            listed[name.strip()] = digest
    problems = []
    for name, digest in listed.items():
        path = folder / name
        if not path.exists():
            problems.append(f"{name}: missing")
        elif file_sha256(path) != digest:
            problems.append(f"{name}: sha256 differs")
    present = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    problems += [f"{name}: not in {MANIFEST}" for name in sorted(present - set(listed) - {MANIFEST})]
    return problems


def _info(checkpoint: Path, source: str, record: dict[str, Any] | None = None) -> PolicyInfo:
    """``record``'s ``training`` holds ``updates`` and ``env_steps`` (a shipped record, or
    :func:`_last_result` of a trial)."""
    settings = read_settings(checkpoint)
    fingerprint = str(settings.split.get("record", {}).get("fingerprint", ""))[:12]
    scenario = f"{settings.split.get('scenario', settings.env.get('scenario', '?'))}"
    scenario += f" {settings.split.get('split', 'train')}" + (
        f" (split {fingerprint})" if fingerprint else ""
    )
    exp = settings.experiment
    training = (record or {}).get("training", {})
    return PolicyInfo(
        method=settings.method,
        source=source,
        path=checkpoint,
        scenario=scenario,
        experiment=f"{exp.get('name', '')} seed {exp.get('seed', 0)}",
        commit=settings.commit[:10],
        created=settings.created,
        updates=training.get("updates"),
        env_steps=training.get("env_steps"),
    )


def _last_result(trial_dir: Path) -> dict[str, Any]:
    """``{"training": {"updates", "env_steps"}}`` from the last line of a trial's ``result.json``
    (the shape of a shipped record's), {} when there is none."""
    result = trial_dir / "result.json"
    if not result.exists():
        return {}
    last: dict[str, Any] = {}
    for line in result.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        steps = row.get("env_runners", {}).get("num_env_steps_sampled_lifetime")
        last = {
            "training": {
                "updates": row.get("training_iteration"),
                "env_steps": None if steps is None else int(steps),
            }
        }
    return last


def list_policies(runs: Path | None = None) -> list[PolicyInfo]:
    """The shipped policies, then the newest checkpoint of every trial under ``runs`` (``<root>/runs``)."""
    found = []
    for method in shipped_methods():
        folder = SHIPPED_DIR / method
        record = json.loads((folder / RECORD).read_text()) if (folder / RECORD).exists() else {}
        found.append(_info(folder / MODULE_DIRNAME, "shipped", record))
    runs = Path(runs) if runs is not None else project_root() / "runs"
    trials: dict[Path, Path] = {}
    if runs.is_dir():
        for settings in sorted(runs.glob(f"**/checkpoint_*/{SETTINGS_FILE}")):
            trials[settings.parent.parent] = settings.parent  # sorted: the newest checkpoint comes last
    for trial, checkpoint in sorted(trials.items()):
        try:
            found.append(_info(checkpoint, "runs", _last_result(trial)))
        except UsageError as err:
            logger.warning("skipping %s: %s", checkpoint, err)
    return found


def _format_table(rows: list[PolicyInfo]) -> str:
    """The listing as an aligned text table."""
    head = ("method", "source", "trained on", "experiment", "updates", "env steps", "commit", "checkpoint")
    body = [
        (
            r.method,
            r.source,
            r.scenario,
            r.experiment,
            "" if r.updates is None else str(r.updates),
            "" if r.env_steps is None else f"{r.env_steps:,}",
            r.commit,
            "(none needed)" if r.source == "shipped" else str(r.path),
        )
        for r in rows
    ]
    widths = [max(len(str(c)) for c in col) for col in zip(head, *body, strict=False)]
    return "\n".join(
        "  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in (head, *body)
    )


def _cmd_policies(args: argparse.Namespace) -> int:
    rows = list_policies(args.runs)
    if args.json:
        print(json.dumps([r.as_dict() for r in rows], indent=2))
    elif not rows:
        print("no trained policies: none ships and none is under", args.runs or "runs/")
    else:
        print(_format_table(rows))
    return 0


def _cmd_convert(args: argparse.Namespace) -> int:
    from rlpomcp.rl.checkpoint import MODULE_FILE, WEIGHTS_FILE, convert_pickle_checkpoint, locate

    _, safe = locate(args.checkpoint)
    folder = convert_pickle_checkpoint(args.checkpoint, trust_pickle=args.trust_pickle)
    if safe:
        print(f"{folder} is already in the safe form ({MODULE_FILE}, {WEIGHTS_FILE}); nothing to do")
    else:
        print(f"wrote {folder / MODULE_FILE} and {folder / WEIGHTS_FILE}; pass --checkpoint {folder}")
    return 0


#: What ``--trust-pickle`` risks, as its help says.
TRUST_PICKLE_HELP = (
    "read the checkpoint's RLlib pickle files (class_and_ctor_args.pkl, module_state.pkl). Reading a pickle "
    "runs any code it contains, with your account's rights: give this only for a checkpoint you made "
    "yourself or whose maker you trust"
)


def register(sub: Any) -> None:
    """The ``rlpomcp policies`` command and ``rlpomcp policies convert``."""
    p = sub.add_parser(
        "policies",
        help="list the trained policies: the shipped ones and yours under runs/",
        description="The shipped policies (used by --method NAME without --checkpoint) and the newest "
        "checkpoint of every trial under runs/, with what each was trained on. `rlpomcp policies convert "
        "DIR --trust-pickle` turns an RLlib pickle checkpoint into the safe form that every command loads.",
    )
    p.add_argument("--runs", type=Path, default=None, help="where your experiments are (default ./runs)")
    cliflags.json_output(p)
    p.set_defaults(func=_cmd_policies)
    actions = p.add_subparsers(dest="policies_command", metavar="{convert}")
    c = actions.add_parser(
        "convert",
        help="write the safe form (JSON + safetensors) of an RLlib pickle checkpoint you trust",
        description="Commands load only checkpoints that are data: rlpomcp_module.json and "
        "rlpomcp_weights.safetensors beside rlpomcp_settings.json (this rlpomcp's training writes them). "
        "A checkpoint with only RLlib's pickles is refused; this reads it once, with --trust-pickle, and "
        "writes the safe files beside its rlpomcp_settings.json.",
    )
    c.add_argument("checkpoint", type=Path, help="the checkpoint_* folder (or its RLlib module folder)")
    c.add_argument("--trust-pickle", action="store_true", help=TRUST_PICKLE_HELP)
    c.set_defaults(func=_cmd_convert)
