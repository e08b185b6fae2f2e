"""``python -m benchmarks``: the benchmarks' own command line, outside the product's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.__main__ import COMMAND_MODULES, build_parser, main
from rlpomcp.cli import build_parser as product_parser

REPO = Path(__file__).resolve().parents[2]

#: Bad command lines of the benchmarks: each exits 2 with one ``rlpomcp: error:`` line.
BAD_INPUTS = [
    "train --iterations 0",
    "train --config nope",
    "train --method nope",
    "planner --seed -1",
    "planner --rollouts -1",
    "approx --seeds 1",
    "gnn --batch 0",
    "nosuchbench",
]


@pytest.mark.parametrize("line", BAD_INPUTS)
def test_a_bad_benchmark_line_is_one_error_line_and_exit_2(line, capsys):
    assert main(line.split()) == 2
    out, err = capsys.readouterr()
    # besides the error, stderr may hold progress notes of work done first (rlpomcp.progress.note)
    lines = [
        x
        for x in err.strip().splitlines()
        if x.startswith("rlpomcp: error: ") or not x.startswith("rlpomcp: ")
    ]
    assert len(lines) == 1 and lines[0].startswith("rlpomcp: error: "), err
    assert "Traceback" not in out + err


def test_every_benchmark_module_adds_its_command_and_the_product_has_none():
    commands = {a.dest: a for a in build_parser()._actions if a.dest == "command"}["command"].choices
    assert sorted(commands) == sorted(name.rpartition(".")[2] for name in COMMAND_MODULES)
    product = {a.dest: a for a in product_parser()._actions if a.dest == "command"}["command"].choices
    assert "bench" not in product


def test_a_usage_error_names_the_benchmark_command_and_its_help(capsys):
    assert main(["planner", "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith("rlpomcp: error: planner: argument --seed")
        and "`python -m benchmarks planner --help`" in err
    )


def test_gnn_at_its_smallest_size_gives_every_case():
    from benchmarks.gnn import CASES, bench_gnn

    out = bench_gnn(batch=2, repeats=1)
    assert [row["case"] for row in out["cases"]] == [label for label, _, _ in CASES]
    assert all(row["cpu_ms_per_sample_epoch"] > 0 for row in out["cases"])


def test_python_m_benchmarks_runs_from_the_checkout():
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--help"], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and "planner" in proc.stdout and "train" in proc.stdout, proc.stderr
