"""Commands ``rlpomcp evaluate`` (any methods and checkpoints) and ``rlpomcp report NAME`` (an experiment).

Nothing heavy is imported here: the evaluation modules load when a command runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from rlpomcp import cliflags
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import CLASSICAL_METHODS, SIZES, EvalConfig, method_entries

if TYPE_CHECKING:
    from rlpomcp.experiments.config import ExperimentConfig


def _add_protocol_flags(p: argparse.ArgumentParser, size_default: str | None) -> None:
    p.add_argument(
        "--size", default=size_default, help=f"protocol size: {' or '.join(SIZES)} (default {size_default})"
    )
    p.add_argument("--environments", default=None, help="comma-separated environment specs of the size")
    cliflags.objectives(p)
    cliflags.steps(p, default=None, default_help="the size's")
    cliflags.worlds(p)
    cliflags.seeds(p)
    cliflags.workers(p)
    cliflags.out(p, help="output folder (rows, figures, report.md)")
    p.add_argument("--fresh", action="store_true", help="start over instead of resuming the output folder")
    cliflags.root(p)
    p.add_argument("--no-mlflow", action="store_true", help="do not log the evaluation run to MLflow")
    cliflags.quiet(p)
    cliflags.json_output(p, help="print the summary as JSON")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``evaluate`` and ``report``."""
    p = sub.add_parser("evaluate", help="the paired evaluation protocol: methods x environments x objectives")
    cliflags.methods(
        p,
        help=f"comma-separated methods (default {','.join(CLASSICAL_METHODS)}; 'none' for only "
        "checkpoints); a learned one without a --checkpoint of its own runs its shipped policy; "
        "searched-pomcp@SCENARIO or searched-pomcp@FILE.json: searched-pomcp with another search's "
        "parameters, in its own row",
    )
    cliflags.checkpoint(p, repeatable=True, help="a trained checkpoint")
    p.add_argument(
        "--experiment", default=None, help="also evaluate every trial of experiment NAME (from its storage)"
    )
    cliflags.dataset(
        p,
        help="run the protocol on the windows of this ingested deployment (see `rlpomcp data list`) "
        "instead of the size's environments",
    )
    cliflags.world(
        p, help="run the protocol on your own raster (.npy, GeoTIFF, netCDF grid) as a bay-camera world"
    )
    cliflags.mask(p)
    _add_protocol_flags(p, "quick")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("report", help="evaluate every trained policy of an experiment and write report.md")
    p.add_argument("name", help="experiment name (tune_configs/NAME.yaml)")
    _add_protocol_flags(p, "paper")
    p.set_defaults(func=cmd_report)


def _csv(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    items = tuple(x.strip() for x in text.split(",") if x.strip())
    if not items:
        raise UsageError(f"{text!r}: give a comma-separated list")
    return items


def protocol_config(base: EvalConfig, args: argparse.Namespace) -> EvalConfig:
    """``base`` with the command line's protocol flags applied (validated by :class:`EvalConfig`)."""
    for key in ("steps", "worlds", "seeds", "workers"):
        value = getattr(args, key)
        if value is not None and value < 1:
            raise UsageError(f"--{key}={value} must be >= 1")
    changes = {
        "size": args.size,
        "environments": _csv(args.environments),
        "objectives": _csv(args.objectives),
        "steps": args.steps,
        "worlds": args.worlds,
        "seeds": args.seeds,
        "workers": args.workers,
    }
    if args.size is not None and args.size != base.size and args.environments is None:
        changes["environments"] = ()  # the environments of the other size
    return replace(base, **{k: v for k, v in changes.items() if v is not None})


def _finish(result, args: argparse.Namespace) -> int:
    if args.json:
        out = {
            "out_dir": str(result.out_dir),
            "episodes": len(result.rows),
            "wall_s": round(result.wall_s, 1),
            "mlflow_run": result.mlflow_run,
            "summary": [s._asdict() for s in result.summary],
            "headlines": [h._asdict() for h in result.headlines],
        }
        json.dump(out, sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
        return 0
    from rlpomcp.evaluation.report import headline_line

    print(result.table)
    print()
    for h in result.headlines:
        print(headline_line(h))
    print(f"report:      {result.out_dir / 'report.md'}")
    print(f"episodes:    {len(result.rows)} in {result.wall_s:.0f} s")
    if result.mlflow_run:
        print(f"MLflow run:  {result.mlflow_run}")
    return 0


def trained_checkpoints(name: str, root: Path) -> tuple[ExperimentConfig, list[Path]]:
    """Experiment ``name``'s config and the newest checkpoint of each of its trials, read from its storage
    root (``$RLPOMCP_STORAGE`` / ``run.storage`` / ``runs/``; a remote root is copied under
    ``runs/.cache``)."""
    from rlpomcp.evaluation.pipeline import experiment_checkpoints
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.storage import experiment_uri, local_copy

    exp = load_experiment(name)
    folder = local_copy(experiment_uri(exp, root), root / "runs" / ".cache")
    return exp, experiment_checkpoints(folder)


class ReportPolicies(NamedTuple):
    """What ``rlpomcp report NAME`` evaluates.

    Attributes:
        experiment: the experiment's config.
        checkpoints: the chosen checkpoint of each trained trial, or the shipped policies.
        untrained: the experiment's methods with no policy (Table I says ``not trained``).
        source: one sentence on where the policies came from (the report's header).
    """

    experiment: ExperimentConfig
    checkpoints: list[Path]
    untrained: list[str]
    source: str


def report_policies(name: str, root: Path) -> ReportPolicies:
    """The policies of experiment ``name``'s report: the chosen checkpoint of each of its trained trials;
    when it has none, the shipped policy of each of its methods that has one, evaluated without training
    and said so in one printed line. UsageError when there is neither."""
    from rlpomcp.evaluation.pipeline import trial_checkpoints
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.storage import experiment_uri, local_copy
    from rlpomcp.progress import note
    from rlpomcp.rl.policies import shipped_policy
    from rlpomcp.rl.settings import read_settings

    exp = load_experiment(name)
    where = experiment_uri(exp, root)
    trained = trial_checkpoints(local_copy(where, root / "runs" / ".cache"))
    if trained:
        methods = {read_settings(c).method for c in trained}
        untrained = [m for m in exp.methods if m not in methods]
        source = f"trained trials of experiment {exp.name} ({len(trained)} trial(s) in {where})"
        return ReportPolicies(exp, trained, untrained, source)
    shipped = {m: path for m in exp.methods if (path := shipped_policy(m)) is not None}
    if not shipped:
        raise UsageError(
            f"{where} holds no trained trial and none of {', '.join(exp.methods)} has a shipped policy; "
            f"run `rlpomcp experiment {exp.name}` first"
        )
    untrained = [m for m in exp.methods if m not in shipped]
    source = (
        f"experiment {exp.name} has no trained trial ({where}), so the shipped policies of "
        f"{', '.join(shipped)} (rlpomcp/assets/policies/) are evaluated, without training; not trained: "
        f"{', '.join(untrained) or 'none'}"
    )
    note(source, always=True)
    return ReportPolicies(exp, list(shipped.values()), untrained, source)


def _tracking(args: argparse.Namespace, root: Path) -> str | None:
    from rlpomcp.tracking import default_tracking_uri

    return None if args.no_mlflow else default_tracking_uri(root)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run the protocol on the given methods and checkpoints."""
    from rlpomcp.evaluation.pipeline import evaluate
    from rlpomcp.tracking import artifact_root

    root = Path(args.root or Path.cwd()).resolve()
    methods = _csv(args.methods)
    classical = () if methods == ("none",) else (methods or CLASSICAL_METHODS)
    sources = {
        "dataset": args.dataset or "",
        "world": str(Path(args.world).resolve()) if args.world is not None else "",
        "mask": args.mask or "",
    }
    cfg = protocol_config(EvalConfig(methods=classical, **sources), args)
    checkpoints = list(args.checkpoint)
    if args.experiment:
        checkpoints += trained_checkpoints(args.experiment, root)[1]
    entries = method_entries(cfg.methods, checkpoints)
    folder = args.experiment or cfg.size
    if cfg.dataset:
        folder = f"dataset-{cfg.dataset}-{cfg.size}"
    elif cfg.world:
        folder = f"raster-{Path(cfg.world).stem}-{cfg.size}"
    out = args.out or root / "runs" / "eval" / folder
    uri = _tracking(args, root)
    experiment = f"rlpomcp/{args.experiment}" if args.experiment else "rlpomcp/evaluate"
    result = evaluate(
        cfg,
        entries,
        out,
        title=f"rlpomcp evaluate ({cfg.size}{f', {folder}' if cfg.dataset or cfg.world else ''})",
        tracking_uri=uri,
        mlflow_experiment=experiment,
        artifact_root=artifact_root(uri, root) if uri else None,
        fresh=args.fresh,
        progress=not args.quiet,
    )
    return _finish(result, args)


def cmd_report(args: argparse.Namespace) -> int:
    """Evaluate every trained policy of experiment ``name`` with its ``evaluation:`` section."""
    from rlpomcp.evaluation.pipeline import evaluate
    from rlpomcp.experiments.runner import replace_stale_evaluation
    from rlpomcp.tracking import artifact_root

    root = Path(args.root or Path.cwd()).resolve()
    exp, checkpoints, untrained, source = report_policies(args.name, root)
    cfg = protocol_config(exp.evaluation, args)
    entries = method_entries(cfg.methods, checkpoints)
    uri = _tracking(args, root)
    out = args.out or root / "runs" / exp.name / f"report-{cfg.size}"
    result = evaluate(
        cfg,
        entries,
        out,
        title=f"rlpomcp report {exp.name} ({cfg.size})",
        tracking_uri=uri,
        mlflow_experiment=f"rlpomcp/{exp.name}",
        artifact_root=artifact_root(uri, root) if uri else None,
        fresh=args.fresh or replace_stale_evaluation(out, entries),
        progress=not args.quiet,
        untrained=untrained,
        policies=source,
    )
    return _finish(result, args)
