"""The README's Results table: ``python scripts/results_table.py runs/local/eval --method gnn-rl-pomcp``.

From an evaluation's ``episodes.jsonl`` (what ``make report`` / ``make experiment`` wrote): per environment
and objective, the method's paired difference in cumulative reward against each baseline (95 % bootstrap
CI, the report's resampling unit) and its ``change %``, with the number of paired episodes, in markdown.
A cell whose CI excludes 0 is marked ``*``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rlpomcp.evaluation import stats
from rlpomcp.evaluation.run import ROWS_FILE, read_rows


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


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
    n: dict[tuple[str, str], int] = {}
    for env, objective in sorted({(r.env, r.objective) for r in rows}):
        for base in baselines:
            s = stats.paired(rows, args.method, base, env, objective)
            if s is None:
                continue
            d, c = s.difference, s.change_pct
            star = "*" if d.low > 0 or d.high < 0 else ""
            cells.setdefault((env, objective), {})[base] = (
                f"{_fmt(d.value)} [{_fmt(d.low)}, {_fmt(d.high)}]{star} ({c.value:+.1f} %)"
            )
            n[(env, objective)] = s.episodes
    print(f"| environment | objective | episodes | {args.method} vs " + " | vs ".join(baselines) + " |")
    print("|---|---|---|" + "---|" * len(baselines))
    for (env, objective), by_base in cells.items():
        row = " | ".join(by_base.get(b, "") for b in baselines)
        print(f"| {env} | {objective} | {n[(env, objective)]} | {row} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
