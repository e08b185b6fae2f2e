"""The README's Results table: ``python scripts/results_table.py runs/local/eval --method gnn-rl-pomcp``.

From an evaluation's ``episodes.jsonl`` (what ``make report`` / ``make experiment`` wrote): per environment
and objective, the method's ``change %`` against each baseline with its 95 % CI from the bootstrap by
deployment and the CI's half-width (the smallest effect that evaluation could tell from zero), the paired
difference in cumulative reward, and the deployments and worlds the cell rests on; then the headline
aggregate against each baseline (mean change % over the cells, joint CI), in markdown. A cell whose CI
excludes 0 is marked ``*``; ``n/a``: fewer than 5 worlds.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rlpomcp.evaluation import stats
from rlpomcp.evaluation.run import ROWS_FILE, read_rows


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def _change(i: stats.Interval) -> str:
    """``+1.2 [-3.4, +5.6] ±4.5`` (``*`` when the CI excludes 0)."""
    if not math.isfinite(i.value):
        return "n/a"
    if not math.isfinite(i.low):
        return f"{i.value:+.1f} [n/a]"
    star = "*" if i.low > 0 or i.high < 0 else ""
    return f"{i.value:+.1f} [{i.low:+.1f}, {i.high:+.1f}]{star} ±{i.half_width:.1f}"


def main(argv: list[str] | None = None) -> int:
    """Command line: the evaluation folder, the method, the baselines."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dir", type=Path)
    p.add_argument("--method", default="gnn-rl-pomcp")
    p.add_argument("--baselines", default="naive-pomcp,tuned-pomcp,searched-pomcp,gnn-rl")
    args = p.parse_args(argv)
    path = args.eval_dir / ROWS_FILE
    if not path.exists():
        print(f"results_table: error: {path} does not exist", file=sys.stderr)
        return 2
    baselines = args.baselines.split(",")
    rows = read_rows(path)
    cells: dict[tuple[str, str], dict[str, str]] = {}
    rests: dict[tuple[str, str], str] = {}
    for env, objective in sorted({(r.env, r.objective) for r in rows}):
        for base in baselines:
            s = stats.paired(rows, args.method, base, env, objective)
            if s is None:
                continue
            d = s.difference
            cells.setdefault((env, objective), {})[base] = (
                f"{_change(s.change_pct)} (difference {_fmt(d.value)} [{_fmt(d.low)}, {_fmt(d.high)}])"
            )
            rests[(env, objective)] = f"{s.deployments} / {s.units} / {s.episodes}"
    print(
        f"| environment | objective | deployments / worlds / episodes | {args.method} vs "
        + " | vs ".join(f"{b} (change %)" for b in baselines)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(baselines))
    for (env, objective), by_base in cells.items():
        row = " | ".join(by_base.get(b, "") for b in baselines)
        print(f"| {env} | {objective} | {rests[(env, objective)]} | {row} |")
    extra = [(f"{args.method} vs {b}", args.method, b, None) for b in baselines]
    heads = {(h.method, h.baseline): h for h in stats.headlines(rows, extra)}
    means = []
    for b in baselines:
        h = heads.get((args.method, b))
        means.append(f"{_change(h.ci)} over {h.cells} cells" if h else "")
    print(f"| **mean over cells** | | | {' | '.join(means)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
