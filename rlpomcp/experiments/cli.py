"""Commands ``rlpomcp experiment``, ``mlflow-ui`` and ``rl reward-stats``.

Nothing heavy is imported here: Ray and torch load when a command runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from rlpomcp import argtypes, cliflags
from rlpomcp.errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``experiment`` and ``rl reward-stats``."""
    p = sub.add_parser("experiment", help="train tune_configs/NAME.yaml with Ray Tune, then evaluate it")
    p.add_argument("name", help="experiment name (tune_configs/NAME.yaml) or a path to a YAML file")
    p.add_argument("--resume", action="store_true", help="continue an interrupted experiment")
    p.add_argument(
        "--summary",
        action="store_true",
        help="print the trained trials' episode return against env steps (from Tune's results; no training)",
    )
    p.add_argument(
        "--storage",
        default=None,
        help="where checkpoints and evaluation go: a folder or a pyarrow.fs URI (s3://, gs://, file://); "
        "beats $RLPOMCP_STORAGE and run.storage (default: ROOT/runs)",
    )
    cliflags.tracking_uri(p)
    p.add_argument(
        "--check",
        action="store_true",
        help="validate the YAML by building the PPO config, environments, modules and evaluation settings "
        "(no Ray session), then print it",
    )
    cliflags.quiet(p, help="no per-iteration progress lines")
    cliflags.json_output(p, help="print the report as JSON")
    p.set_defaults(func=cmd_experiment)

    p = sub.add_parser(
        "mlflow-ui",
        help="the MLflow dashboard of ROOT/mlruns, with the address of each experiment's runs table",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=argtypes.bounded_int(1, 65535), default=5000, help="port (default 5000)")
    cliflags.tracking_uri(p)
    p.add_argument("--dry-run", action="store_true", help="print the addresses, do not start the server")
    p.set_defaults(func=cmd_mlflow_ui)

    rl = sub.add_parser("rl", help="RL utilities")
    rl_sub = rl.add_subparsers(dest="rl_command", required=True)
    p = rl_sub.add_parser("reward-stats", help="measure mu_obj, sigma_obj on the training windows")
    cliflags.scenario(p, default="ocean-ctd", help="scenario of the training windows")
    cliflags.windows(
        p, default=20, high=10_000, help="training windows to measure on, 1 to 10,000 (default 20)"
    )
    cliflags.steps(p)
    cliflags.out(
        p,
        default=Path("reward_stats.json"),
        help="file to write (default ./reward_stats.json; in a checkout, pass "
        "rlpomcp/assets/reward_stats.json to replace the shipped one)",
    )
    p.set_defaults(func=cmd_reward_stats)


def cmd_experiment(args: argparse.Namespace) -> int:
    """Validate, train, evaluate, print the table (or with ``--summary``, the trained trials' table)."""
    from rlpomcp.experiments.check import check_experiment
    from rlpomcp.experiments.config import load_experiment

    exp = load_experiment(args.name)
    if args.summary:
        from rlpomcp.experiments.results import summary_table

        print(summary_table(exp, args.root, args.storage or None))
        return 0
    check_experiment(exp)  # what Ray would find inside a trial, found here in seconds and in one line
    if args.check:
        json.dump(exp.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    # Tune warns whenever a callback takes over 0.5 s; the MLflow logger's per-iteration SQLite writes take
    # a second or two, a small share of an iteration, so warn only past 5 s (read when ray.tune is first
    # imported).
    os.environ.setdefault("TUNE_WARN_THRESHOLD_S", "5")
    # Tune's own start banner names a TensorBoard folder in Ray's temporary session; this command prints
    # the experiment's own folder instead (Tune's legacy reporter at verbose=0 prints nothing).
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    from rlpomcp.experiments.storage import storage_root

    storage_root(exp.run.storage, args.root, args.storage or None)  # a bad URI fails before Ray starts
    from rlpomcp.experiments.runner import run_experiment

    report = run_experiment(
        exp,
        args.root,
        resume=args.resume,
        tracking_uri=args.tracking_uri or None,
        progress=not args.quiet,
        storage=args.storage or None,
    )
    if args.json:
        out = {
            "name": report.name,
            "trials": [
                t._asdict() | {"checkpoint": str(t.checkpoint) if t.checkpoint else None}
                for t in report.trials
            ],
            "summary": [s._asdict() for s in report.evaluation.summary] if report.evaluation else [],
            "report": str(report.evaluation.out_dir / "report.md") if report.evaluation else None,
            "experiment_dir": str(report.experiment_dir),
            "tracking_uri": report.tracking_uri,
            "mlflow_experiment": report.mlflow_experiment,
            "mlflow_experiment_id": report.mlflow_experiment_id,
            "wall_s": round(report.wall_s, 1),
        }
        json.dump(out, sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
    else:
        from rlpomcp.tracking import experiment_url

        print(report.table)
        if report.evaluation is not None:
            print(f"report:      {report.evaluation.out_dir / 'report.md'}")
        print()
        for t in report.trials:
            state = f"FAILED: {t.error}" if t.error is not None else f"checkpoint {t.checkpoint}"
            print(f"{t.method} seed={t.seed}: {state}")
            if t.validation:
                it, steps, p = max(t.validation, key=lambda v: (v[2].paired_change, v[0]))
                finite = math.isfinite(p.ci_low) and math.isfinite(p.ci_high)
                ci = f"[{p.ci_low:+.1f}, {p.ci_high:+.1f}]" if finite else "[n/a: too few windows]"
                print(
                    f"  chosen by validation: iteration {it} ({steps} env steps), {p.paired_change:+.1f} % "
                    f"vs the control {ci} on {int(p.windows)} training-side windows"
                )
        if any(t.validation for t in report.trials):
            print(f"validation:  {report.experiment_dir / 'validation.png'}")
        print(f"Tune runs:   {report.experiment_dir} (`rlpomcp experiment {exp.name} --summary`)")
        print(f"TensorBoard: tensorboard --logdir {report.experiment_dir}")
        print(f"MLflow runs: {report.tracking_uri} (experiment {report.mlflow_experiment})")
        if report.mlflow_experiment_id:
            print(f"             `make mlflow-ui`, then {experiment_url(report.mlflow_experiment_id)}")
        print(f"wall time:   {report.wall_s:.0f} s")
    return 0 if all(t.error is None for t in report.trials) else 1


def cmd_mlflow_ui(args: argparse.Namespace) -> int:
    """Move the store's artifact locations to where it is now, print each experiment's runs-table address,
    then run ``mlflow ui`` on the store until interrupted."""
    from rlpomcp.progress import note
    from rlpomcp.tracking import default_tracking_uri, experiment_url, relocate_artifacts, sqlite_path

    uri = args.tracking_uri or default_tracking_uri(args.root, create=False)
    db = sqlite_path(uri)
    if db is not None and not db.is_file():
        raise UsageError(
            f"no MLflow store at {db}; run an experiment first, or give --root or --tracking-uri"
        )
    for moved in relocate_artifacts(uri):
        note(
            f"experiment {moved.experiment_id}: artifacts now read from {moved.new} (was {moved.old})",
            always=True,
        )
    base = f"http://{args.host}:{args.port}"
    from mlflow.tracking import MlflowClient

    for experiment in MlflowClient(tracking_uri=uri).search_experiments():
        if experiment.name != "Default":
            print(f"{experiment.name}: {experiment_url(experiment.experiment_id, base)}")
    if args.dry_run:
        return 0
    command = [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri]
    command += ["--host", args.host, "--port", str(args.port)]
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, command)  # this process becomes the dashboard: a stop signal reaches it
    return 0  # not reached


def cmd_reward_stats(args: argparse.Namespace) -> int:
    """Measure and write the reward statistics file."""
    from rlpomcp.rl.reward import measure_reward_stats

    stats = measure_reward_stats(args.scenario, windows=args.windows, steps=args.steps)
    out = Path(args.out)
    out.write_text(stats.to_json())
    print(f"wrote {out}")
    return 0
