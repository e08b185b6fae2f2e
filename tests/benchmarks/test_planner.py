"""``python -m benchmarks planner`` with a tiny budget: the figures exist and the fast path matched the
reference."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.__main__ import main
from benchmarks.planner import run_planner_bench


def test_bench_figures_with_a_tiny_budget() -> None:
    out = run_planner_bench(samples=30, plans=2, reference_sims=3, rollouts=20, depth=4, episode_steps=3)
    d = out.to_dict()
    for key in ("gen_calls_per_s", "plan_s_p50", "episode_s", "peak_rss_mb", "speedup"):
        assert d[key] > 0, key
    assert d["world"].startswith("ocean-ctd/")
    assert d["max_abs_reward_diff"] <= 1e-8
    assert d["reference_calls"] == 2 * 3 * 4


def test_bench_cli_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["planner", "--json", "--samples", "20", "--plans", "1", "--reference-sims", "2"]
    assert main([*argv, "--rollouts", "10", "--depth", "3", "--episode-steps", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["rollouts"] == 10 and d["depth"] == 3 and d["max_abs_reward_diff"] <= 1e-8


def test_bench_all_rows_give_each_scenarios_belief_size_and_the_exact_check() -> None:
    import argparse

    from benchmarks.planner import run_all

    args = argparse.Namespace(
        seed=0, samples=None, plans=1, reference_sims=2, rollouts=10, depth=3, episode_steps=2, belief="auto"
    )
    out = run_all(args, ("ocean-ctd", "bay-camera:topobathy"))
    ocean, camera = out["scenarios"]["ocean-ctd"], out["scenarios"]["bay-camera:topobathy"]
    assert ocean["belief"] == "exact" and ocean["samples"] == 5 + 50 * ocean["points_per_move"]
    assert ocean["max_abs_reward_diff"] <= 1e-8 and "exact_max_abs_reward_diff" not in ocean
    assert camera["belief"] == "binned" and camera["points_per_move"] == 9 and camera["samples"] == 455
    assert camera["max_abs_reward_diff"] is None and camera["exact_max_abs_reward_diff"] <= 1e-8
    assert camera["episode_belief_n"] == 5 + 2 * 9
    # The camera row also gives the local belief's speed on the same samples with a fitted kernel, and
    # every row counts the planning beliefs its episode's plans used.
    assert camera["local_gen_calls_per_s"] > 0 and len(camera["local_lengthscale"]) == 2
    assert "local_gen_calls_per_s" not in ocean and set(ocean["episode_modes"]) == {"exact"}
    assert sum(camera["episode_modes"].values()) >= 1
    assert isinstance(camera["meets_target"], bool)


def test_bench_approx_reuses_cached_exact_episodes(tmp_path: Path) -> None:
    """The exact episodes go to the cache once; a second comparison reads them back instead of
    re-running them, and gets the same pair."""
    from benchmarks.approx import ExactCache, run_pair, summarise

    path = tmp_path / "exact.jsonl"
    first = run_pair("bay-camera:topobathy", "ei", 0, steps=2, noise=True, exact=ExactCache(path))
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and {json.loads(x)["episode_seed"] for x in lines} == {0, 10_000}
    again = run_pair("bay-camera:topobathy", "ei", 0, steps=2, noise=True, exact=ExactCache(path))
    assert path.read_text().splitlines() == lines
    # Same pair (the approximate episode re-ran: only its CPU time may differ).
    assert replace(again, binned_s=first.binned_s) == first
    assert first.approx == "auto" and first.exact_reseeded_reward is not None
    second = run_pair("bay-camera:topobathy", "ei", 1, steps=2, exact=ExactCache(path))
    table = summarise([first, second])
    assert table["ei"]["n"] == 2 and "bay-camera:topobathy/ei" in table


def _user_tile(tmp_path: Path) -> Path:
    """The shipped 360 x 360 SRTM tile saved as a user's own raster."""
    from importlib.resources import files

    with (files("rlpomcp") / "assets" / "raster" / "N17E073.npy").open("rb") as fh:
        tile = np.load(fh)
    path = tmp_path / "N17E073.npy"
    np.save(path, tile)
    return path


def test_bench_planner_gives_a_user_raster_its_row(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``--world FILE --mask RULE``: one row for the raster (its camera's 25 points per move, the
    default belief, the exact check and the local run beside it), after the named scenario's row."""
    from benchmarks.approx import raster_label

    path = _user_tile(tmp_path)
    argv = ["planner", "--world", str(path), "--mask", "land:<0", "--json", "--samples", "60"]
    argv += ["--plans", "1", "--reference-sims", "2", "--rollouts", "10", "--depth", "3"]
    argv += ["--episode-steps", "2"]
    assert main([*argv, "--scenario", "bay-camera:topobathy"]) == 0
    out = json.loads(capsys.readouterr().out)["scenarios"]
    assert list(out) == ["bay-camera:topobathy", raster_label(path, "land:<0")]
    row = out[raster_label(path, "land:<0")]
    assert row["world"] == "bay-camera/user/N17E073/s0" and row["points_per_move"] == 25
    assert row["belief"] == "binned" and row["exact_max_abs_reward_diff"] <= 1e-8
    assert row["episode_belief_n"] == 5 + 2 * 25 and row["local_gen_calls_per_s"] > 0
    assert row["samples"] == 60 and isinstance(row["meets_target"], bool)


def test_bench_planner_refuses_a_world_without_a_mask(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = _user_tile(tmp_path)
    assert main(["planner", "--world", str(path)]) == 2
    assert "--world needs --mask" in capsys.readouterr().err
    assert main(["planner", "--mask", "land:<0"]) == 2
    assert "--mask applies to --world only" in capsys.readouterr().err
    assert main(["approx", "--world", str(tmp_path / "none.npy"), "--mask", "land:<0"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_bench_approx_pairs_episodes_on_a_user_raster(tmp_path: Path) -> None:
    from benchmarks.approx import ExactCache, raster_label, run_pair

    label = raster_label(_user_tile(tmp_path), "land:<0")
    pair = run_pair(label, "entropy", 1, steps=2, exact=ExactCache(None))
    assert pair.scenario == label and pair.world == "bay-camera/user/N17E073/s1" and pair.approx == "auto"
    assert np.isfinite(pair.exact_reward) and np.isfinite(pair.binned_reward)
