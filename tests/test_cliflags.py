"""The command-line flags several commands share are defined once, in :mod:`rlpomcp.cliflags`.

The package's source is scanned (``ast``) for ``add_argument("--flag", ...)`` calls: a flag that
``cliflags`` defines is defined nowhere else, and no other flag is defined twice, except the few listed
below whose meaning differs from command to command.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

import rlpomcp
from rlpomcp import cliflags
from rlpomcp.base import EPISODE_DEFAULTS, EpisodeConfig
from rlpomcp.cli import build_parser

ROOT = Path(rlpomcp.__file__).parent
#: The checkout's benchmarks: their flags come from ``cliflags`` too.
BENCHMARKS = ROOT.parent / "benchmarks"

#: (module, flag) pairs whose flag shares a name with another command's but not its meaning.
DIFFERENT_MEANINGS: dict[tuple[str, str], str] = {
    ("simulate.py", "--split"): "`scenarios --split` is a switch (also print the split), not a split's name",
    ("deploy/simrobot.py", "--world"): "`sim-robot --world` is a world seed, not a raster file",
    ("data/cli.py", "--dataset"): "`data fetch --dataset` is a repeatable id to download, not one to run on",
    ("data/cli.py", "--start"): "`data fetch --start` is a first day, `deploy --start` a position",
    ("benchmarks/approx.py", "--noise"): "a reseeded yardstick, not sensor noise",
    ("benchmarks/learner_step.py", "--size"): "a minibatch, not a protocol size",
    ("benchmarks/learner_step.py", "--repeats"): "timed SGD steps, not graph passes",
    ("benchmarks/planner.py", "--depth"): "the planning depth, not a depth lattice",
    ("benchmarks/reward_signal.py", "--cache"): "control episodes, not Slocum .cac files",
    ("benchmarks/approx.py", "--scenario"): "`approx --scenario` is repeatable, a list of scenarios",
    ("benchmarks/approx.py", "--objective"): "`approx --objective` is repeatable, a list of objectives",
    ("benchmarks/compare.py", "--json"): "`benchmarks.compare --json` is a file the rewards are written to",
    ("benchmarks/learner_step.py", "--steps"): "`learner_step --steps` counts SGD steps, not moves",
}


def flag_definitions(source: str) -> list[tuple[str, int]]:
    """Each ``--flag`` named by an ``add_argument`` call in ``source``, with its line."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
            for arg in node.args:
                if (
                    isinstance(arg, ast.Constant)
                    and isinstance(arg.value, str)
                    and arg.value.startswith("--")
                ):
                    found.append((arg.value, node.lineno))
    return found


def duplicate_flags(root: Path, *others: Path) -> list[str]:
    """``module:line --flag`` for every definition of a shared flag outside ``cliflags``, and of any
    other flag defined more than once, in the package under ``root`` and the folders ``others`` (their
    modules named ``FOLDER/module.py``)."""
    shared = {flag for flag, _ in flag_definitions((root / "cliflags.py").read_text())}
    where: dict[str, list[str]] = defaultdict(list)
    folders = [(root, "")] + [(other, f"{other.name}/") for other in others]
    for base, prefix in folders:
        for path in sorted(base.rglob("*.py")):
            module = prefix + path.relative_to(base).as_posix()
            if module == "cliflags.py":
                continue
            for flag, line in flag_definitions(path.read_text()):
                if (module, flag) not in DIFFERENT_MEANINGS:
                    where[flag].append(f"{module}:{line} {flag}")
    return sorted(
        place for flag, places in where.items() if flag in shared or len(places) > 1 for place in places
    )


def test_no_shared_flag_is_defined_outside_cliflags():
    assert duplicate_flags(ROOT, BENCHMARKS) == []


def test_the_scan_finds_a_planted_second_scenario_flag(tmp_path: Path):
    (tmp_path / "cliflags.py").write_text((ROOT / "cliflags.py").read_text())
    (tmp_path / "tool.py").write_text(
        "def register(sub):\n"
        "    p = sub.add_parser('tool')\n"
        "    p.add_argument('--scenario', default='ocean-ctd')\n"
        "    p.add_argument(\n        '--speed', type=float)\n"
    )
    (tmp_path / "other.py").write_text("def register(p):\n    p.add_argument('-s', '--speed')\n")
    assert duplicate_flags(tmp_path) == ["other.py:2 --speed", "tool.py:3 --scenario", "tool.py:4 --speed"]


def test_each_different_meaning_exception_is_still_in_the_source():
    for module, flag in DIFFERENT_MEANINGS:
        path = ROOT.parent / module if module.startswith("benchmarks/") else ROOT / module
        assert flag in {f for f, _ in flag_definitions(path.read_text())}, (module, flag)


def test_episode_flag_help_is_the_episode_fields_description():
    assert cliflags.field_help(EpisodeConfig, "steps") == "move budget B (the paper's 50 IPP iterations)"
    assert (
        cliflags.field_help(EpisodeConfig, "zscore")
        == "``textbook`` (``I / sigma``) or ``paper`` (``I / sigma^2``)"
    )
    assert cliflags.field_help(EpisodeConfig, "nope") == ""
    search = _leaf("search-params")
    assert (
        search._option_string_actions["--steps"].help
        == "move budget B (the paper's 50 IPP iterations), 1 to 10,000 (default 50)"
    )


def _leaf(*path: str):
    parser = build_parser()
    for name in path:
        sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        parser = sub.choices[name]
    return parser


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        # commands that fill an episode setting in later (from a checkpoint, a protocol size) leave it None
        (
            ["simulate"],
            {"steps": None, "rollout_budget": None, "seed": 0, "objective": "entropy", "split": "test"},
        ),
        (["evaluate"], {"steps": None, "seeds": None, "worlds": None, "workers": None, "checkpoint": []}),
        (
            ["search-params", "--scenario", "ocean-ctd", "--objective", "ei"],
            {
                "steps": EPISODE_DEFAULTS.steps,
                "rollout_budget": EPISODE_DEFAULTS.rollout_budget,
                "seeds": 2,
                "windows": 4,
                "split": "train",
                "out": Path("searched_params"),
            },
        ),
        (["oracle", "run", "--out", "o"], {"steps": 50, "rollout_budget": 5000, "worlds": 0, "workers": 0}),
        (["rl", "reward-stats"], {"scenario": "ocean-ctd", "windows": 20, "steps": 50}),
        (
            ["deploy", "--area", "0,0,5,5", "--spacing", "1"],
            {"objective": "entropy", "seed": 0, "method": None},
        ),
        (["data", "fetch", "--server", "x"], {"workers": 4, "dataset": None}),
        (["sim-robot"], {"seed": 0, "world": 0}),
        (["policies"], {"json": False}),
        (["windows", "--scenario", "ocean-ctd"], {"split": "test", "json": False, "root": None}),
    ],
)
def test_each_command_keeps_its_defaults(argv: list[str], expected: dict):
    args = vars(build_parser().parse_args(argv))
    assert {k: args[k] for k in expected} == expected


def test_a_seed_out_of_range_is_a_usage_error_in_every_command_with_one(capsys):
    for argv in (["simulate"], ["deploy", "--area", "0,0,5,5", "--spacing", "1"], ["sim-robot"]):
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args([*argv, "--seed", "-1"])
        assert exit_.value.code == 2
        assert "argument --seed: -1 is out of range; use 0 to 4,294,967,295" in capsys.readouterr().err
