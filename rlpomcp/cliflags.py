"""The command-line flags that several commands share, each defined once: one function per flag.

A command adds ``--steps`` with ``cliflags.steps(parser)``, never with its own ``add_argument("--steps")``
(``tests/test_cliflags.py`` scans the package for a second definition). The help of an episode setting is
its field's description in :class:`~rlpomcp.base.EpisodeConfig` and its default is
:data:`~rlpomcp.base.EPISODE_DEFAULTS`'s; where commands differ in a default or in what the value means
(``search-params --seed`` seeds the search, ``simulate --seed`` the episode), the difference is a
parameter of the function, so each command keeps what its users type and see.

Layer 9 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``); never a layer above.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

from rlpomcp import argtypes
from rlpomcp.base import EPISODE_DEFAULTS, EpisodeConfig
from rlpomcp.methods import METHODS
from rlpomcp.objectives import OBJECTIVES, ZSCORES
from rlpomcp.scenarios import SPLITS

#: Bounds of the episode flags (stated in their ``--help``).
MAX_STEPS = 10_000
MAX_ROLLOUT_BUDGET = 100_000_000

#: ``--root``, added by :func:`rlpomcp.cli.build_parser` to every command that does not add its own.
ROOT_HELP = (
    "project root: where runs/, mlruns/ and the corpus store corpus/ are (default $RLPOMCP_ROOT, else the "
    "current directory; $RLPOMCP_STORE moves the store)"
)

Parser = argparse.ArgumentParser


def field_help(cls: type, name: str) -> str:
    """The description of field ``name`` in the ``Attributes:`` section of dataclass ``cls``'s docstring,
    without its final full stop ("" when the docstring does not describe it)."""
    doc = cls.__doc__ or ""
    match = re.search(rf"^\s+{re.escape(name)}: (.+?)(?=^\s+\w+: |\Z)", doc, re.MULTILINE | re.DOTALL)
    return " ".join(match.group(1).split()).rstrip(".") if match else ""


def _episode_help(name: str, bounds: str, default: str) -> str:
    return f"{field_help(EpisodeConfig, name)}, {bounds} (default {default})"


def steps(
    p: Parser, *, default: int | None = EPISODE_DEFAULTS.steps, default_help: str | None = None
) -> None:
    """``--steps``: the episode's move budget, 1 to :data:`MAX_STEPS`. ``default=None`` with
    ``default_help`` when the command fills it in later (a checkpoint's, a protocol size's)."""
    p.add_argument(
        "--steps",
        type=argtypes.bounded_int(1, MAX_STEPS),
        default=default,
        help=_episode_help("steps", f"1 to {MAX_STEPS:,}", default_help or str(default)),
    )


def rollout_budget(
    p: Parser, *, default: int | None = EPISODE_DEFAULTS.rollout_budget, default_help: str | None = None
) -> None:
    """``--rollout-budget``: the episode's planner rollouts, 0 to :data:`MAX_ROLLOUT_BUDGET`."""
    p.add_argument(
        "--rollout-budget",
        type=argtypes.bounded_int(0, MAX_ROLLOUT_BUDGET),
        default=default,
        help=_episode_help("rollout_budget", f"0 to {MAX_ROLLOUT_BUDGET:,}", default_help or f"{default:,}"),
    )


def objective(p: Parser, *, required: bool = False, pooled: bool = False) -> None:
    """``--objective``: one of :data:`~rlpomcp.objectives.OBJECTIVES` (default entropy); ``pooled``:
    ``all`` is accepted too (the mean gain over every objective)."""
    names = ", ".join(OBJECTIVES.names())
    extra = (
        ", or all (pooled: mean gain over greedy)" if pooled else f" (default {EPISODE_DEFAULTS.objective})"
    )
    p.add_argument(
        "--objective",
        required=required,
        default=None if required else EPISODE_DEFAULTS.objective,
        help=f"one of: {names}{extra}",
    )


def objectives(p: Parser, *, default: str | None = None, default_help: str = "entropy,ei,pi") -> None:
    """``--objectives``: a comma-separated list of objectives."""
    p.add_argument(
        "--objectives",
        default=default,
        help=f"comma-separated objectives (default {default or default_help})",
    )


def zscore(p: Parser) -> None:
    """``--zscore``: the z-score convention of EI/PI (None: the method's or checkpoint's)."""
    p.add_argument(
        "--zscore",
        default=None,
        help=f"z-score of EI/PI: {' or '.join(ZSCORES)} (default {EPISODE_DEFAULTS.zscore})",
    )


def scenario(
    p: Parser,
    *,
    required: bool = False,
    default: str | None = None,
    help: str = "family[:variant], see `rlpomcp scenarios`",
) -> None:
    """``--scenario``: a scenario family and optional variant."""
    p.add_argument("--scenario", required=required, default=default, help=help)


def split(p: Parser, *, default: str = "test", help: str | None = None) -> None:
    """``--split``: which windows of a scenario (train or the held-out test windows)."""
    text = help or f"{' or '.join(SPLITS)} (held-out) windows (default {default})"
    p.add_argument("--split", default=default, help=text)


def seed(p: Parser, *, help: str = "seed", default: int = 0) -> None:
    """``--seed``: a NumPy seed, 0 to :data:`~rlpomcp.argtypes.MAX_SEED`; ``help`` says what it seeds."""
    p.add_argument(
        "--seed",
        type=argtypes.seed,
        default=default,
        help=f"{help}, 0 to {argtypes.MAX_SEED:,} (default {default})",
    )


def seeds(p: Parser, *, default: int | None = None, help: str = "seeds per world") -> None:
    """``--seeds``: episode seeds per world (0..N-1)."""
    text = f"{help} (default: the size's)" if default is None else f"{help} (default {default})"
    p.add_argument("--seeds", type=int, default=default, help=text)


def worlds(
    p: Parser,
    *,
    default: int | None = None,
    help: str = "held-out worlds per environment (a glider family's spread over its windows)",
) -> None:
    """``--worlds``: how many held-out worlds."""
    text = f"{help} (default: the size's)" if default is None else help
    p.add_argument("--worlds", type=int, default=default, help=text)


def windows(p: Parser, *, default: int, help: str, high: int | None = None) -> None:
    """``--windows``: how many training windows (world seeds 0..K-1); ``high`` bounds it at parse time."""
    kind: Any = int if high is None else argtypes.bounded_int(1, high)
    p.add_argument("--windows", type=kind, default=default, help=help)


def workers(p: Parser, *, default: int | None = None, help: str = "processes running episodes") -> None:
    """``--workers``: worker processes; ``default`` None or 0 means every core."""
    text = f"{help} (default: every core)" if not default else f"{help} (default {default})"
    p.add_argument("--workers", type=int, default=default, help=text)


def method(p: Parser, *, default: str | None = None, help: str | None = None) -> None:
    """``--method``: a method of :data:`~rlpomcp.methods.METHODS`."""
    text = help or f"one of: {', '.join(METHODS.names())}"
    p.add_argument("--method", default=default, help=text)


def methods(p: Parser, *, help: str, default: str | None = None) -> None:
    """``--methods``: a comma-separated list of methods (``default`` None: the command's own)."""
    p.add_argument(
        "--methods", default=default, help=help if default is None else f"{help} (default {default})"
    )


def checkpoint(p: Parser, *, repeatable: bool = False, help: str = "trained checkpoint") -> None:
    """``--checkpoint``: a trained checkpoint folder; ``repeatable``: a list, one per use."""
    if repeatable:
        p.add_argument("--checkpoint", type=Path, action="append", default=[], help=f"{help} (repeatable)")
    else:
        p.add_argument("--checkpoint", type=Path, default=None, help=help)


def dataset(p: Parser, *, help: str = "glider deployment id to run on (see `rlpomcp windows`)") -> None:
    """``--dataset``: an ingested glider deployment to run on."""
    p.add_argument("--dataset", default=None, help=help)


def window(p: Parser) -> None:
    """``--window``: a window index within ``--dataset``."""
    p.add_argument(
        "--window",
        type=int,
        default=None,
        help="window index within --dataset (the last part of its window_id)",
    )


def world(
    p: Parser, *, help: str = "your own raster (.npy, GeoTIFF, netCDF grid) as a bay-camera world"
) -> None:
    """``--world``: the user's raster as a bay-camera world (with ``--mask``)."""
    p.add_argument("--world", type=Path, default=None, help=help)


def mask(p: Parser) -> None:
    """``--mask``: which pixels of ``--world`` are masked."""
    p.add_argument("--mask", default=None, help="with --world: which pixels are masked, e.g. 'land:>0'")


def world_args(p: Parser) -> None:
    """``--dataset / --window / --world / --mask``: the world one episode runs on."""
    dataset(p)
    window(p)
    world(p)
    mask(p)


def out(p: Parser, *, help: str, default: Path | None = None, required: bool = False) -> None:
    """``--out``: where a command writes (a folder or a file, as ``help`` says)."""
    p.add_argument("--out", type=Path, default=default, required=required, help=help)


def json_output(p: Parser, *, help: str = "print JSON") -> None:
    """``--json``: print the result as JSON instead of text."""
    p.add_argument("--json", action="store_true", help=help)


def verbose(p: Parser) -> None:
    """``-v / --verbose``: log at INFO level."""
    p.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")


def quiet(p: Parser, *, help: str = "no progress bar") -> None:
    """``--quiet``: no progress lines."""
    p.add_argument("--quiet", action="store_true", help=help)


def root(p: Parser) -> None:
    """``--root``: the project root (see :data:`ROOT_HELP`)."""
    p.add_argument("--root", type=Path, default=None, help=ROOT_HELP)


def tracking_uri(p: Parser) -> None:
    """``--tracking-uri``: the MLflow tracking URI."""
    p.add_argument(
        "--tracking-uri",
        default=None,
        help="MLflow tracking URI (default: $MLFLOW_TRACKING_URI, else sqlite:///ROOT/mlruns/mlflow.db)",
    )
