"""How much could per-episode parameter choice gain at all? ``python scripts/oracle_headroom.py EVAL_DIR``.

From an evaluation's ``episodes.parquet``: per (environment, objective), the ``change %`` against
``naive-pomcp`` (the report's definition: ``100 x mean(method - naive) / mean(best - random)`` over the same
episodes) of

* an **oracle** that, on every episode, picks the best of the fixed-parameter planners (naive, tuned and
  searched POMCP) after the fact -- an upper bound on what choosing among those three settings per episode
  could give, and a rough scale for what per-step choice can give on these episodes;
* every learned method of the evaluation, for comparison.

It prints a markdown table (the issue-9 note's "headroom" table).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

FIXED = ("naive-pomcp", "tuned-pomcp", "searched-pomcp")
KEY = ["env", "world_index", "objective", "seed"]


def headroom(episodes: pd.DataFrame) -> pd.DataFrame:
    """One row per (env, objective): the oracle's and each learned method's ``change %`` vs naive."""
    wide = episodes.pivot_table(index=KEY, columns="method", values="cumulative_reward", aggfunc="first")
    learned = [m for m in wide.columns if m.endswith("-rl-pomcp") or m.endswith("-rl") or "@" in m]
    learned = [m for m in learned if m not in FIXED]
    wide["oracle-of-3"] = wide[list(FIXED)].max(axis=1)
    best = wide.drop(columns=["oracle-of-3"]).max(axis=1)
    rows = []
    for (env, objective), cell in wide.groupby(level=["env", "objective"]):
        scale = (best.loc[cell.index] - cell["random"]).mean()
        row = {"env": env, "objective": objective, "episodes": len(cell)}
        for m in ["oracle-of-3", *learned]:
            row[m] = 100.0 * (cell[m] - cell["naive-pomcp"]).mean() / scale
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    """Command line: the evaluation folder."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dir", type=Path, help="an evaluation folder with episodes.parquet")
    args = p.parse_args(argv)
    path = args.eval_dir / "episodes.parquet"
    if not path.exists():
        print(
            f"oracle_headroom: error: {path} does not exist; run `make report NAME=...` first",
            file=sys.stderr,
        )
        return 2
    table = headroom(pd.read_parquet(path))
    cols = [c for c in table.columns if c not in ("env", "objective", "episodes")]
    print("| environment | objective | episodes | " + " | ".join(f"{c} change %" for c in cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    for _, r in table.iterrows():
        cells = " | ".join(f"{r[c]:+.1f}" for c in cols)
        print(f"| {r['env']} | {r['objective']} | {r['episodes']} | {cells} |")
    means = " | ".join(f"{table[c].mean():+.1f}" for c in cols)
    print(f"| **mean** | | | {means} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
