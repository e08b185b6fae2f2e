"""The paper's Table I layout: every method (a row) against every environment x objective (a column).

Each cell holds the mean cumulative reward with its 95 % CI and the paired ``change %`` against
:data:`BASELINE` with its CI (:mod:`rlpomcp.evaluation.stats`). Rows follow the paper's groups
(:data:`TABLE_ORDER`); a trainable method with no trained or shipped policy keeps its row, marked ``not
trained``. Below the table stand the paper's three headline aggregates (:data:`PAPER_AGGREGATES`) beside
the paper's values; a side of several methods is their per-episode mean reward, over the members that were
evaluated, named in the aggregate. :func:`write_table` writes it as markdown (``report.md``), CSV (the long
form), JSON and a LaTeX ``tabular``. How the aggregates map the paper's wording to methods:
docs/design/evaluation.md ("Table I")."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from rlpomcp.evaluation import stats
from rlpomcp.evaluation.stats import RANDOM, Headline, Interval, MethodSummary, PairedSummary
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.records import EvalEpisode

#: The paired comparisons of the table are against this method.
BASELINE = REFERENCE_METHOD
#: Rows in the paper's order, with their group.
TABLE_ORDER: tuple[tuple[str, str], ...] = (
    (REFERENCE_METHOD, "classical"),
    ("tuned-pomcp", "classical"),
    ("searched-pomcp", "classical"),
    ("greedy", "no planner"),
    ("lawnmower", "no planner"),
    ("random", "no planner"),
    ("gnn-rl", "end-to-end RL"),
    ("lstm-rl", "end-to-end RL"),
    ("metadata-rl-pomcp", "ablation"),
    ("fixed-length-rl-pomcp", "ablation"),
    ("gnn-rl-pomcp", "proposed"),
    ("lstm-rl-pomcp", "proposed"),
)
#: The paper's proposed methods and the end-to-end RL methods it compares them with.
PROPOSED = ("gnn-rl-pomcp", "lstm-rl-pomcp")
END_TO_END = ("gnn-rl", "lstm-rl")
#: The paper's three headline aggregates: name, the methods of each side, the paper's figure (%).
PAPER_AGGREGATES: tuple[tuple[str, tuple[str, ...], tuple[str, ...], float], ...] = (
    ("learned parameter selection vs end-to-end RL", PROPOSED, END_TO_END, 9.53),
    ("learned parameter selection vs naive POMCP", PROPOSED, (BASELINE,), 3.82),
    ("empirically tuned vs naive POMCP", ("tuned-pomcp",), (BASELINE,), 0.3),
)
#: The paper's "learned model sample input" of each encoder.
INPUTS = {
    "graph": "k-NN graph",
    "last-sample": "previous sample",
    "metadata": "none (metadata)",
    "fixed-length": "last 10 samples",
}
#: A row's status.
EVALUATED, NOT_TRAINED = "evaluated", "not trained"
#: The files :func:`write_table` writes.
CSV_FILE, JSON_FILE, LATEX_FILE = "table1.csv", "table1.json", "table1.tex"


class TableCell(NamedTuple):
    """One method in one (environment, objective) column.

    Attributes:
        reward: mean cumulative reward with its 95 % CI.
        change: ``change %`` against :data:`BASELINE` with its CI; None for the baseline itself, for
            ``random`` (the zero of that scale) and where the baseline did not run.
        episodes: episodes of the method in the cell.
        worlds: resampling units (worlds) the reward's CI rests on.
        deployments: clusters (deployments) the CI resamples.
    """

    reward: Interval
    change: Interval | None
    episodes: int
    worlds: int
    deployments: int


class TableRow(NamedTuple):
    """One method: its group, whether it was evaluated, where its policy came from, and its cells."""

    method: str
    group: str
    status: str
    policy: str
    cells: dict[tuple[str, str], TableCell]


class Aggregate(NamedTuple):
    """One of the paper's aggregates as measured here.

    Attributes:
        name: what it compares (the paper's wording).
        members: the methods of the first side that were evaluated.
        baselines: the methods of the other side that were evaluated.
        missing: the methods of either side that were not.
        paper_pct: the paper's figure.
        headline: the measured aggregate (mean change % over cells, its CI); None when a side is empty.
    """

    name: str
    members: tuple[str, ...]
    baselines: tuple[str, ...]
    missing: tuple[str, ...]
    paper_pct: float
    headline: Headline | None


class TableOne(NamedTuple):
    """The table: its columns, rows and aggregates, and where the policies came from."""

    columns: list[tuple[str, str]]
    rows: list[TableRow]
    aggregates: list[Aggregate]
    baseline: str
    policies: str


def base_method(label: str) -> str:
    """The registered method of a table label (``searched-pomcp@FILE.json``, ``method@trial``)."""
    return label.partition("@")[0]


def _rank(label: str) -> int:
    names = [m for m, _ in TABLE_ORDER]
    base = base_method(label)
    return names.index(base) if base in names else len(names)


def group_of(label: str) -> str:
    """The paper's group of a method (``other`` for one the paper does not have)."""
    return dict(TABLE_ORDER).get(base_method(label), "other")


def learned_input(label: str) -> str:
    """What the learned model of a method reads (the paper's Table I row): "" for a method without one."""
    from rlpomcp.methods import METHODS

    base = base_method(label)
    encoder = METHODS.get(base).encoder if base in METHODS else None
    return INPUTS.get(encoder or "", encoder or "")


def side_rows(rows: Sequence[EvalEpisode], label: str, members: Sequence[str]) -> list[EvalEpisode]:
    """Rows of a method ``label`` whose reward on each episode is the mean of ``members``' rewards there
    (episodes where every member ran); the other fields are the first member's."""
    by_episode: dict[tuple, list[EvalEpisode]] = {}
    for r in rows:
        if r.method in members:
            by_episode.setdefault((r.env, r.objective, r.world_index, r.seed), []).append(r)
    out = []
    for group in by_episode.values():
        if {r.method for r in group} == set(members):
            reward = float(np.mean([r.cumulative_reward for r in group]))
            out.append(group[0]._replace(method=label, cumulative_reward=reward))
    return out


def _side(labels: Sequence[str], methods: Sequence[str]) -> tuple[str, ...]:
    return tuple(label for label in labels if base_method(label) in methods)


def paper_aggregates(rows: Sequence[EvalEpisode]) -> list[Aggregate]:
    """The paper's three aggregates (:data:`PAPER_AGGREGATES`) over the methods of ``rows``."""
    labels = list(dict.fromkeys(r.method for r in rows))
    out = []
    for name, first, second, paper in PAPER_AGGREGATES:
        a, b = _side(labels, first), _side(labels, second)
        present = {base_method(x) for x in (*a, *b)}
        missing = tuple(m for m in (*first, *second) if m not in present)
        headline = None
        if a and b:
            label_a = a[0] if len(a) == 1 else "mean(" + ", ".join(a) + ")"
            label_b = b[0] if len(b) == 1 else "mean(" + ", ".join(b) + ")"
            extra = [
                r
                for lab, side in ((label_a, a), (label_b, b))
                if len(side) > 1
                for r in side_rows(rows, lab, side)
            ]
            found = stats.headlines([*rows, *extra], [(name, label_a, label_b, paper)])
            headline = next(
                (h for h in found if (h.name, h.method, h.baseline) == (name, label_a, label_b)), None
            )
        out.append(Aggregate(name, a, b, missing, paper, headline))
    return out


def build_table(
    rows: Sequence[EvalEpisode],
    *,
    summary: Sequence[MethodSummary] | None = None,
    pairs: Sequence[PairedSummary] | None = None,
    policies: Mapping[str, str] | None = None,
    untrained: Sequence[str] = (),
    note: str = "",
) -> TableOne:
    """Table I of the evaluation ``rows``.

    ``summary`` and ``pairs`` are :func:`~rlpomcp.evaluation.stats.summarise_methods` and
    :func:`~rlpomcp.evaluation.stats.paired_table` of ``rows`` (computed when not given); ``policies``
    says per method label where its policy came from; ``untrained`` are trainable methods with no policy
    (their rows say ``not trained``); ``note`` is one sentence on where the policies came from.
    """
    summary = stats.summarise_methods(rows) if summary is None else summary
    pairs = stats.paired_table(rows, (BASELINE,)) if pairs is None else pairs
    columns = list(dict.fromkeys((s.env, s.objective) for s in summary))
    change = {(p.env, p.objective, p.method): p.change_pct for p in pairs if p.baseline == BASELINE}
    cells: dict[str, dict[tuple[str, str], TableCell]] = {}
    for s in summary:
        shown = s.method not in (BASELINE, RANDOM)
        c = change.get((s.env, s.objective, s.method)) if shown else None
        cells.setdefault(s.method, {})[(s.env, s.objective)] = TableCell(
            s.reward, c, s.episodes, s.units, s.deployments
        )
    policies = policies or {}
    table_rows = [TableRow(m, group_of(m), EVALUATED, policies.get(m, ""), cells[m]) for m in cells]
    table_rows += [TableRow(m, group_of(m), NOT_TRAINED, "", {}) for m in untrained if m not in cells]
    table_rows.sort(key=lambda r: _rank(r.method))  # stable: evaluation order within a method
    return TableOne(columns, table_rows, paper_aggregates(rows), BASELINE, note)


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.4g}"


def reward_text(i: Interval) -> str:
    """``mean [low, high]`` (``[n/a]`` without a CI)."""
    if not math.isfinite(i.low):
        return f"{_fmt(i.value)} [n/a]"
    return f"{_fmt(i.value)} [{_fmt(i.low)}, {_fmt(i.high)}]"


def change_text(i: Interval | None, method: str) -> str:
    """``+x.x [low, high] %``; what stands instead for the baseline, ``random`` or a missing change."""
    if method == BASELINE:
        return "(baseline)"
    if i is None or not math.isfinite(i.value):
        return "(zero of the scale)" if method == RANDOM else "n/a"
    if not math.isfinite(i.low):
        return f"{i.value:+.1f} [n/a] %"
    return f"{i.value:+.1f} [{i.low:+.1f}, {i.high:+.1f}] %"


def _aggregate_text(a: Aggregate) -> str:
    h = a.headline
    if h is None:
        return "not measured"
    if not math.isfinite(h.ci.low):
        return f"{h.change_pct:+.2f} [n/a]"
    return f"{h.change_pct:+.2f} [{h.ci.low:+.2f}, {h.ci.high:+.2f}]"


def table_markdown(table: TableOne) -> str:
    """The table and the paper's aggregates as markdown (cells: reward, then change %, on two lines)."""
    head = (
        "| group | method | learned input | policy | "
        + " | ".join(f"{e}<br>{o}" for e, o in table.columns)
        + " |"
    )
    lines = [head, "|" + "---|" * (4 + len(table.columns))]
    for r in table.rows:
        if r.status == NOT_TRAINED:
            parts = [NOT_TRAINED] * len(table.columns)
        else:
            parts = [
                f"{reward_text(c.reward)}<br>{change_text(c.change, r.method)}"
                if (c := r.cells.get(k))
                else ""
                for k in table.columns
            ]
        policy = r.policy or (NOT_TRAINED if r.status == NOT_TRAINED else "")
        lines.append(
            f"| {r.group} | {r.method} | {learned_input(r.method)} | {policy} | " + " | ".join(parts) + " |"
        )
    lines += [
        "",
        "| aggregate | methods | against | cells | deployments | worlds | mean change % [95 % CI] "
        "| half-width | paper |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a in table.aggregates:
        h = a.headline
        half = f"±{h.ci.half_width:.2f}" if h is not None and math.isfinite(h.ci.half_width) else "n/a"
        counts = f"{h.cells} | {h.deployments} | {h.units}" if h is not None else " | | "
        missing = f" (not trained or not evaluated: {', '.join(a.missing)})" if a.missing else ""
        lines.append(
            f"| {a.name}{missing} | {', '.join(a.members) or '-'} | {', '.join(a.baselines) or '-'} "
            f"| {counts} | {_aggregate_text(a)} | {half} | {a.paper_pct:+.2f} |"
        )
    return "\n".join(lines)


def reading_note(table: TableOne) -> str:
    """What a cell and an aggregate are, in two sentences (printed under the table's heading)."""
    return (
        "Each cell: the mean cumulative reward [95 % CI] over the cell's episodes, then the paired "
        f"`change %` against `{table.baseline}` [95 % CI] on the same episodes (both as in the sections "
        "below). An aggregate is the mean change % over the cells where both sides ran; a side of "
        "several methods is their per-episode mean reward, and only the methods named there were "
        "evaluated."
    )


def _cell_record(c: TableCell | None) -> dict[str, Any]:
    def num(x: float | None) -> float | None:
        return None if x is None or not math.isfinite(x) else float(x)

    if c is None:
        return dict.fromkeys(
            ("episodes", "worlds", "deployments", "reward", "reward_low", "reward_high", "change_pct",
             "change_pct_low", "change_pct_high", "change_half_width"),
        )  # fmt: skip
    ch = c.change
    return {
        "episodes": c.episodes,
        "worlds": c.worlds,
        "deployments": c.deployments,
        "reward": num(c.reward.value),
        "reward_low": num(c.reward.low),
        "reward_high": num(c.reward.high),
        "change_pct": num(ch.value) if ch else None,
        "change_pct_low": num(ch.low) if ch else None,
        "change_pct_high": num(ch.high) if ch else None,
        "change_half_width": num(ch.half_width) if ch else None,
    }


def table_records(table: TableOne) -> list[dict[str, Any]]:
    """One record per method x column (the CSV's lines): a not-trained row has empty numbers."""
    return [
        {"group": r.group, "method": r.method, "learned_input": learned_input(r.method), "status": r.status,
         "policy": r.policy, "env": env, "objective": objective, "baseline": table.baseline}
        | _cell_record(r.cells.get((env, objective)))
        for r in table.rows
        for env, objective in table.columns
    ]  # fmt: skip


def aggregate_records(table: TableOne) -> list[dict[str, Any]]:
    """One record per paper aggregate: its sides, the measured mean change % and CI, the paper's."""
    out = []
    for a in table.aggregates:
        h = a.headline
        ci = h.ci if h is not None else Interval(math.nan, math.nan, math.nan)
        out.append(
            {
                "name": a.name,
                "methods": list(a.members),
                "against": list(a.baselines),
                "missing": list(a.missing),
                "cells": h.cells if h is not None else 0,
                "deployments": h.deployments if h is not None else 0,
                "worlds": h.units if h is not None else 0,
                "change_pct": None if h is None else h.change_pct,
                "change_pct_low": ci.low if math.isfinite(ci.low) else None,
                "change_pct_high": ci.high if math.isfinite(ci.high) else None,
                "half_width": ci.half_width if math.isfinite(ci.half_width) else None,
                "paper_pct": a.paper_pct,
            }
        )
    return out


def _tex(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("_", r"\_"), ("%", r"\%"), ("&", r"\&"), ("#", r"\#")):
        text = text.replace(a, b)
    return text


def table_latex(table: TableOne) -> str:
    """A LaTeX ``tabular`` of the table (base LaTeX only: ``\\shortstack`` cells, no packages)."""
    envs = list(dict.fromkeys(e for e, _ in table.columns))
    spec = "ll" + "".join("|" + "c" * sum(e == env for e, _ in table.columns) for env in envs)
    lines = [f"\\begin{{tabular}}{{{spec}}}"]
    lines.append(
        " & & "
        + " & ".join(
            f"\\multicolumn{{{sum(e == env for e, _ in table.columns)}}}{{c}}{{{_tex(env)}}}" for env in envs
        )
        + r" \\"
    )
    lines.append(r"group & method & " + " & ".join(_tex(o) for _, o in table.columns) + r" \\ \hline")
    for r in table.rows:
        parts = []
        for k in table.columns:
            c = r.cells.get(k)
            if r.status == NOT_TRAINED:
                parts.append(NOT_TRAINED)
            elif c is None:
                parts.append("")
            else:
                top, bottom = _tex(reward_text(c.reward)), _tex(change_text(c.change, r.method))
                parts.append(f"\\shortstack{{{top} \\\\ {bottom}}}")
        lines.append(f"{_tex(r.group)} & {_tex(r.method)} & " + " & ".join(parts) + r" \\")
    lines.append(r"\end{tabular}")
    return "\n".join(lines) + "\n"


def write_table(table: TableOne, out_dir: Path) -> list[Path]:
    """Write :data:`CSV_FILE`, :data:`JSON_FILE` and :data:`LATEX_FILE` into ``out_dir``; their paths."""
    out_dir = Path(out_dir)
    records = table_records(table)
    csv_path = out_dir / CSV_FILE
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]) if records else ["method"])
        writer.writeheader()
        writer.writerows(records)
    doc = {
        "baseline": table.baseline,
        "policies": table.policies,
        "columns": [{"env": e, "objective": o} for e, o in table.columns],
        "cells": records,
        "aggregates": aggregate_records(table),
    }
    json_path = out_dir / JSON_FILE
    json_path.write_text(json.dumps(doc, indent=2) + "\n")
    tex_path = out_dir / LATEX_FILE
    tex_path.write_text(table_latex(table))
    return [csv_path, json_path, tex_path]
