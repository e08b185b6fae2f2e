"""The evaluation protocol: paired episode lists, sizes, settings validation, and resuming a killed run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import (
    ALL_WORLDS,
    PROTOCOL_MOVES,
    SIZES,
    EnvironmentSize,
    EpisodeKey,
    EvalConfig,
    episode_keys,
    method_entries,
)
from rlpomcp.evaluation.run import (
    ROWS_FILE,
    TIMING_FIELDS,
    deployment_of,
    example_keys,
    read_rows,
    run_evaluation,
    run_one,
)
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import make_policy
from rlpomcp.scenarios import list_windows, make_world


def test_paper_size_is_the_papers_design():
    cfg = EvalConfig(size="paper")
    sizes = {e.spec: (e.worlds, e.seeds) for e in cfg.environment_sizes()}
    assert sizes["ocean-ctd"] == (30, 1) and sizes["lake-chlorophyll"] == (5, 3)
    assert sizes["bay-camera:srtm"] == (2, 3) and sizes["bay-camera:topobathy"] == (2, 3)
    assert cfg.move_budget == 50
    keys = episode_keys(cfg)
    assert len(keys) == len(set(keys)) == 3 * (30 + 15 + 6 + 6 + 3)
    # the episode seed is separate from the world: three seeds on each lake world
    lake = {(k.world, k.seed) for k in keys if k.env == "lake-chlorophyll"}
    worlds = {e.spec: e.world_indices() for e in cfg.environment_sizes()}
    assert lake == {(w, 1000 * w + s) for w in worlds["lake-chlorophyll"] for s in range(3)}
    assert worlds["bay-camera:srtm"] == [0, 1] and worlds["light-field"] == [0]


def test_a_sized_evaluation_spreads_its_glider_worlds_over_every_held_out_deployment():
    windows = list_windows("ocean-ctd", "test")
    deployments = {w.dataset for w in windows}
    assert len(deployments) >= 2, "the held-out split has several deployments"
    ocean = next(e for e in EvalConfig(size="paper").environment_sizes() if e.spec == "ocean-ctd")
    picked = ocean.world_indices()
    assert len(picked) == len(set(picked)) == 30 and all(0 <= w < len(windows) for w in picked)
    assert {windows[w].dataset for w in picked} == deployments
    assert picked == sorted(picked), "in the split's order"
    assert EnvironmentSize("ocean-ctd", 3, 1).world_indices() == [0, 1, 2], "no pool: the first worlds"


def test_full_size_runs_every_held_out_glider_window_counted_from_the_split():
    sizes = {e.spec: e for e in EvalConfig(size="full").environment_sizes()}
    assert SIZES["full"][0][0] == EnvironmentSize("ocean-ctd", ALL_WORLDS, 2)
    for spec in ("ocean-ctd", "lake-chlorophyll"):
        assert sizes[spec].worlds == len(list_windows(spec, "test")) > 0
    # lake: every held-out window (166 today) once, more units than the paper size's 5 windows x 3 seeds
    assert sizes["ocean-ctd"].seeds >= 2 and sizes["lake-chlorophyll"].seeds >= 1
    for spec in ("bay-camera:srtm", "bay-camera:topobathy", "light-field"):
        assert sizes[spec].worlds >= 10
    narrowed = {e.spec: e.worlds for e in EvalConfig(size="full", worlds=3).environment_sizes()}
    assert set(narrowed.values()) == {3}


def test_every_size_plays_the_protocols_50_moves():
    for size in SIZES:
        assert EvalConfig(size=size).move_budget == PROTOCOL_MOVES == 50
    quick = EvalConfig(size="quick")
    assert sum(e.worlds * e.seeds for e in quick.environment_sizes()) < 10  # small by fewer worlds


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"size": "huge"}, "unknown size 'huge'"),
        ({"environments": ("moon",)}, "'moon' is not an environment"),
        ({"objectives": ("variance",)}, "unknown objective 'variance'"),
        ({"methods": ("nobody",)}, "unknown method 'nobody'"),
        ({"worlds": -1}, "evaluation.worlds=-1"),
        ({"dataset": "a", "world": "b"}, "--dataset or --world, not both"),
        ({"mask": "land:>0"}, "--mask applies to --world only"),
        ({"world": "nowhere.npy", "mask": "land:>0"}, "no such file"),
        ({"dataset": "x", "environments": ("ocean-ctd",)}, "drop --environments"),
    ],
)
def test_bad_protocol_settings_are_one_line_errors(kwargs, message):
    with pytest.raises(UsageError, match=message):
        EvalConfig(**kwargs)
    assert set(SIZES) == {"quick", "paper", "full"}


def test_a_dataset_that_is_not_in_the_store_is_a_one_line_error():
    with pytest.raises(UsageError, match="'nobody' is not a kept dataset"):
        EvalConfig(dataset="nobody").environment_sizes()


def test_rows_record_the_deployment_and_the_rmse_every_few_moves_of_the_one_episode_loop():
    entry = method_entries(("greedy",), [])[0]
    key = EpisodeKey("light-field", 2, "ei", 2000)
    row = run_one(entry, key, 12, {}, EnvironmentSize("light-field", 3, 1))
    world = make_world("light-field", 2)
    trace = run_episode(world, make_policy("greedy"), EpisodeConfig(steps=12, objective="ei"), 2000)
    assert row.cumulative_reward == trace.cumulative_reward and row.poses == trace.poses
    assert list(row.rmse_moves) == [0, 5, 10, 12] and row.rmse_curve[-1] == pytest.approx(trace.rmse)
    assert row.deployment == world.name == "light-field/two-lights/s2"
    assert row.rmse_curve[0] > row.rmse_curve[-1]  # the map improves as the robot measures


def test_the_deployment_of_a_world_is_its_glider_deployment_or_its_raster():
    assert deployment_of(make_world("ocean-ctd", 0)) == make_world("ocean-ctd", 0).info["source_id"]
    assert deployment_of(make_world("bay-camera:srtm", 0)) == deployment_of(make_world("bay-camera:srtm", 5))
    assert deployment_of(make_world("bay-camera:topobathy", 1)) == "topobathy"
    assert deployment_of(make_world("light-field", 0)) != deployment_of(make_world("light-field", 1))


def test_rows_written_before_the_deployment_was_recorded_are_still_read(tmp_path):
    entry = method_entries(("random",), [])[0]
    row = run_one(entry, EpisodeKey("light-field", 0, "ei", 0), 3, {}, EnvironmentSize("light-field", 1, 1))
    old = {k: v for k, v in row._asdict().items() if k not in ("deployment", "rmse_moves", "rmse_curve")}
    (tmp_path / ROWS_FILE).write_text(json.dumps(old) + "\n")
    (back,) = read_rows(tmp_path / ROWS_FILE)
    assert back.deployment == "" and tuple(back.rmse_curve) == ()
    assert back.cumulative_reward == row.cumulative_reward


def test_each_environment_has_one_example_episode_with_ei():
    cfg = EvalConfig(size="paper", environments=("lake-chlorophyll", "light-field"))
    first_lake = cfg.environment_sizes()[0].world_indices()[0]
    examples = example_keys(episode_keys(cfg))
    assert examples == {
        "lake-chlorophyll": EpisodeKey("lake-chlorophyll", first_lake, "ei", 1000 * first_lake),
        "light-field": EpisodeKey("light-field", 0, "ei", 0),
    }


_SIZE = ["--environments", "light-field", "--objectives", "ei,pi", "--seeds", "3", "--steps", "8"]


def _cli(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "rlpomcp.cli", "evaluate", "--methods", "random,greedy,naive-pomcp",
        *_SIZE, "--workers", "2", "--out", str(out), "--no-mlflow", "--quiet", *extra,
    ]  # fmt: skip


def _rows_without_timing(path: Path) -> list[dict]:
    rows = [r._asdict() for r in read_rows(path / ROWS_FILE)]
    for r in rows:
        for key in TIMING_FIELDS:
            r.pop(key)
    return sorted(
        rows, key=lambda r: json.dumps([r["method"], r["env"], r["world_index"], r["objective"], r["seed"]])
    )


def test_a_killed_evaluation_resumed_gives_the_rows_of_an_uninterrupted_one(tmp_path):
    env = os.environ | {"RLPOMCP_STORE": os.environ["RLPOMCP_STORE"]}
    whole = subprocess.run(_cli(tmp_path / "whole"), capture_output=True, text=True, timeout=600, env=env)
    assert whole.returncode == 0, whole.stderr
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cli(killed), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        rows = killed / ROWS_FILE
        if rows.exists() and len(rows.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    gone, alive = psutil.wait_procs(workers, timeout=15)
    assert workers and not alive, f"episode workers outlived the killed evaluation: {alive}"
    done_before = len(read_rows(killed / ROWS_FILE))
    assert 4 <= done_before < 18, "the kill should land mid-evaluation"
    resumed = subprocess.run(_cli(killed), capture_output=True, text=True, timeout=600, env=env)
    assert resumed.returncode == 0, resumed.stderr
    got, want = _rows_without_timing(killed), _rows_without_timing(tmp_path / "whole")
    assert len(got) == len(want) == 3 * 2 * 3  # methods x objectives x seeds, none counted twice
    assert got == want


def test_resuming_into_a_folder_of_another_evaluation_is_refused(tmp_path):
    cfg = EvalConfig(environments=("light-field",), objectives=("ei",), seeds=1, steps=3, workers=1)
    run_evaluation(cfg, method_entries(("random",), []), tmp_path, progress=False)
    other = EvalConfig(environments=("light-field",), objectives=("pi",), seeds=1, steps=3, workers=1)
    with pytest.raises(UsageError, match="holds an evaluation with other settings"):
        run_evaluation(other, method_entries(("random",), []), tmp_path, progress=False)
    rows = run_evaluation(other, method_entries(("random",), []), tmp_path, fresh=True, progress=False)
    assert [r.objective for r in rows] == ["pi"]


def test_every_method_runs_the_same_episodes(tmp_path):
    cfg = EvalConfig(environments=("light-field",), objectives=("ei", "entropy"), seeds=2, steps=3, workers=1)
    rows = run_evaluation(cfg, method_entries(("random", "lawnmower"), []), tmp_path, progress=False)
    by = {
        m: [(r.env, r.world_index, r.objective, r.seed, r.start_pose) for r in rows if r.method == m]
        for m in ("random", "lawnmower")
    }
    assert by["random"] == by["lawnmower"] and len(by["random"]) == 4
