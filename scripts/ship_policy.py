"""Ship a trained policy as the package's default: ``python scripts/ship_policy.py local gnn-rl-pomcp``.

Copies the newest checkpoint of experiment NAME's trial of METHOD (its policy as data, no pickle: the run
settings, module description and safetensors weights of :mod:`rlpomcp.rl.checkpoint`) into
``rlpomcp/assets/policies/METHOD/``, with ``record.json`` (the experiment config, commit, updates, env
steps, training wall time, the learning curve's summary and the paired evaluation rows of the method) and
the evaluation's ``report.md`` with every figure it links (``evaluation/``), then writes the ``SHA256SUMS``
manifest that the tests check. The folder is
built beside the destination and renamed into place, so a failed run leaves the old policy whole.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rlpomcp.errors import UsageError
from rlpomcp.evaluation import stats
from rlpomcp.evaluation.pipeline import experiment_checkpoints
from rlpomcp.evaluation.protocol import BASELINES
from rlpomcp.evaluation.report import REPORT_FILE, copy_report
from rlpomcp.evaluation.run import ROWS_FILE, read_rows
from rlpomcp.evaluation.run import SETTINGS_FILE as SETTINGS_FILE_EVAL
from rlpomcp.experiments.config import load_experiment
from rlpomcp.rl.checkpoint import copy_safe_checkpoint
from rlpomcp.rl.policies import MODULE_DIRNAME, RECORD, SHIPPED_DIR, write_manifest
from rlpomcp.rl.settings import read_settings

#: Points of the learning curve kept in the record (fractions of the run).
CURVE_POINTS = (0.0, 0.1, 0.25, 0.5, 0.75, 1.0)


def curve_summary(result_json: Path) -> dict[str, Any]:
    """The trial's learning curve at :data:`CURVE_POINTS`, with the best and last values."""
    rows = [json.loads(line) for line in result_json.read_text().splitlines() if line.strip()]
    if not rows:
        raise UsageError(f"{result_json} is empty: the trial logged no update")

    def series(row: dict[str, Any]) -> dict[str, float]:
        runners = row.get("env_runners", {})
        learner = row.get("learners", {}).get("default_policy", {})
        return {
            "iteration": row["training_iteration"],
            "env_steps": runners.get("num_env_steps_sampled_lifetime"),
            "episode_return_mean": runners.get("episode_return_mean"),
            "objective_mean": runners.get("planner/env_return"),
            "vf_explained_var": learner.get("vf_explained_var"),
            "entropy": learner.get("entropy"),
            "time_total_s": row.get("time_total_s"),
        }

    points = [series(rows[min(int(round(f * (len(rows) - 1))), len(rows) - 1)]) for f in CURVE_POINTS]
    returns = [r.get("env_runners", {}).get("episode_return_mean") for r in rows]
    finite = [float(x) for x in returns if x is not None and np.isfinite(x)]
    last = rows[-1]
    return {
        "updates": int(last["training_iteration"]),
        "env_steps": int(last.get("env_runners", {}).get("num_env_steps_sampled_lifetime", 0)),
        "training_wall_s": round(float(last.get("time_total_s", 0.0)), 1),
        "return_first10_mean": round(float(np.mean(finite[:10])), 3) if finite else None,
        "return_last10_mean": round(float(np.mean(finite[-10:])), 3) if finite else None,
        "return_best": round(max(finite), 3) if finite else None,
        "points": points,
    }


def paired_rows(eval_dir: Path, label: str) -> list[dict[str, Any]]:
    """The method's paired differences against every baseline, per environment and objective."""
    rows = read_rows(eval_dir / ROWS_FILE)
    out = []
    for s in stats.paired_table(rows, BASELINES):
        if s.method != label:
            continue
        out.append(
            {
                "env": s.env,
                "objective": s.objective,
                "baseline": s.baseline,
                "episodes": s.episodes,
                "difference": [round(x, 4) for x in s.difference],
                "change_pct": [round(x, 2) for x in s.change_pct],
                "win_rate": round(s.win_rate, 3),
            }
        )
    return out


def _size(eval_dir: Path) -> str:
    """The protocol size the evaluation in ``eval_dir`` ran at (its settings file)."""
    settings = eval_dir / SETTINGS_FILE_EVAL
    return json.loads(settings.read_text())["config"]["size"] if settings.is_file() else "paper"


def ship(name: str, method: str, root: Path, eval_dir: Path | None = None) -> Path:
    """Ship experiment ``name``'s ``method`` policy with the evaluation in ``eval_dir`` (default
    ``runs/NAME/eval``, what ``make experiment`` writes; ``runs/NAME/report-SIZE`` is ``make report``'s)."""
    exp = load_experiment(name)
    exp_dir = root / "runs" / name
    checkpoints = [c for c in experiment_checkpoints(exp_dir) if read_settings(c).method == method]
    if not checkpoints:
        raise UsageError(f"no checkpoint of {method} under {exp_dir}: run `make experiment NAME={name}`")
    checkpoint = checkpoints[-1]
    eval_dir = Path(eval_dir) if eval_dir is not None else exp_dir / "eval"
    if not (eval_dir / REPORT_FILE).exists():
        raise UsageError(f"{eval_dir} has no report.md: run `make report NAME={name} SIZE=full`")
    dest = SHIPPED_DIR / method
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    copy_safe_checkpoint(checkpoint, tmp / MODULE_DIRNAME)
    copy_report(eval_dir, tmp / "evaluation")
    settings = read_settings(checkpoint)
    record = {
        "method": method,
        "experiment": exp.to_dict(),
        "checkpoint": checkpoint.name,
        "trial": checkpoint.parent.name,
        "commit": settings.commit,
        "trained": settings.created,
        "training": curve_summary(checkpoint.parent / "result.json"),
        "evaluation": {
            "command": f"make report NAME={name} SIZE={_size(eval_dir)}",
            "folder": str(eval_dir.relative_to(root)) if eval_dir.is_relative_to(root) else str(eval_dir),
            "episodes": int(len(pd.read_parquet(eval_dir / "episodes.parquet"))),
            "paired": paired_rows(eval_dir, method),
        },
    }
    (tmp / RECORD).write_text(json.dumps(record, indent=2, default=str) + "\n")
    write_manifest(tmp)
    old = dest.with_name(dest.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if dest.exists():
        dest.rename(old)
    tmp.rename(dest)
    shutil.rmtree(old, ignore_errors=True)
    return dest


def main(argv: list[str] | None = None) -> int:
    """Command line: experiment name, method, ``--root``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("name", help="experiment name (runs/NAME)")
    p.add_argument("method", help="the trained method to ship, e.g. gnn-rl-pomcp")
    p.add_argument("--root", type=Path, default=Path.cwd(), help="where runs/ is (default: current dir)")
    p.add_argument("--eval-dir", type=Path, default=None, help="evaluation to ship (default runs/NAME/eval)")
    args = p.parse_args(argv)
    try:
        dest = ship(args.name, args.method, args.root.resolve(), args.eval_dir)
    except UsageError as err:
        print(f"ship_policy: error: {err}", file=sys.stderr)
        return 2
    size = sum(f.stat().st_size for f in dest.rglob("*") if f.is_file())
    print(f"shipped {args.method} from runs/{args.name} to {dest} ({size / 1024:.0f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
