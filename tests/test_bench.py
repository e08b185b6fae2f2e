"""``rlpomcp bench planner`` with a tiny budget: the figures exist and the fast path matched the reference."""

from __future__ import annotations

import json

import pytest

from rlpomcp.bench import run_planner_bench
from rlpomcp.cli import main


def test_bench_figures_with_a_tiny_budget() -> None:
    out = run_planner_bench(samples=30, plans=2, reference_sims=3, rollouts=20, depth=4, episode_steps=3)
    d = out.to_dict()
    for key in ("gen_calls_per_s", "plan_s_p50", "episode_s", "peak_rss_mb", "speedup"):
        assert d[key] > 0, key
    assert d["world"].startswith("ocean-ctd/")
    assert d["max_abs_reward_diff"] <= 1e-8
    assert d["reference_calls"] == 2 * 3 * 4


def test_bench_cli_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "planner", "--json", "--samples", "20", "--plans", "1", "--reference-sims", "2"]
    assert main([*argv, "--rollouts", "10", "--depth", "3", "--episode-steps", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["rollouts"] == 10 and d["depth"] == 3 and d["max_abs_reward_diff"] <= 1e-8
