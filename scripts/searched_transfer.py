"""Paired table of searched parameters against naive-pomcp and each other, from an evaluation folder.

Usage::

    python scripts/searched_transfer.py runs/eval/lake [--own searched-pomcp@lake-chlorophyll]

reads ``episodes.jsonl`` of an ``rlpomcp evaluate`` run (even an unfinished one: only the episodes every
compared method finished are paired) and prints, per (environment, objective), the mean paired difference
with its 95 % CI (:func:`rlpomcp.evaluation.stats.paired`: bootstrap over worlds, over seeds for one
world), the win rate and the Wilcoxon p of: the Ocean-CTD parameters (``searched-pomcp``) and the
environment's own (``--own``) against ``naive-pomcp``, and the own against the Ocean-CTD ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rlpomcp.evaluation.run import ROWS_FILE, read_rows
from rlpomcp.evaluation.stats import paired

COMPARISONS = (("searched-pomcp", "naive-pomcp"), ("{own}", "naive-pomcp"), ("{own}", "searched-pomcp"))


def _cell(s) -> str:
    if s is None:
        return "n/a"
    d = s.difference
    return f"{d.value:+.4g} [{d.low:+.4g}, {d.high:+.4g}] ({s.win_rate:.0%} wins, p={s.wilcoxon_p:.2g})"


def main() -> None:
    """Print the table as Markdown."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="an evaluation output folder (holds episodes.jsonl)")
    ap.add_argument("--own", default=None, help="label of the environment's own searched-pomcp entry")
    args = ap.parse_args()
    rows = read_rows(args.folder / ROWS_FILE)
    own = args.own or next(r.method for r in rows if r.method.startswith("searched-pomcp@"))
    pairs = [(a.format(own=own), b) for a, b in COMPARISONS]
    print("| env | objective | episodes | " + " | ".join(f"{a} - {b}" for a, b in pairs) + " |")
    print("|---" * (3 + len(pairs)) + "|")
    for env, objective in dict.fromkeys((r.env, r.objective) for r in rows):
        cells = [paired(rows, a, b, env, objective) for a, b in pairs]
        n = min((c.episodes for c in cells if c is not None), default=0)
        print(f"| {env} | {objective} | {n} | " + " | ".join(_cell(c) for c in cells) + " |")


if __name__ == "__main__":
    main()
