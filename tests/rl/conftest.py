"""RL fixtures: one Ray session per test run, a tiny toy scenario, and reward statistics for it."""

from __future__ import annotations

from pathlib import Path

import pytest

from . import toy


@pytest.fixture(scope="package", autouse=True)
def toy_scenario():
    """``make_world("toy[:2d]", ...)`` builds the toy worlds during tests/rl; the registry is untouched."""
    import rlpomcp.scenarios as scenarios

    real = scenarios.make_world

    def make_world(spec: str, seed: int, split: str = "test"):
        name, _, variant = spec.partition(":")
        if name == "toy":
            return toy.build_toy(variant or None, seed, split)
        return real(spec, seed, split)

    patch = pytest.MonkeyPatch()
    patch.setattr(scenarios, "make_world", make_world)
    yield
    patch.undo()


@pytest.fixture(scope="session")
def ray_session():
    """A local Ray session shared by every test that needs one (2 CPUs, no dashboard)."""
    import ray

    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    from rlpomcp.rl.envs import register_envs

    register_envs()
    yield ray


@pytest.fixture(scope="package")
def toy_stats(toy_scenario, tmp_path_factory) -> Path:
    """Reward statistics measured on the toy scenario (the command's function, not hand-typed numbers)."""
    from rlpomcp.rl.reward import measure_reward_stats

    path = tmp_path_factory.mktemp("stats") / "reward_stats.json"
    path.write_text(measure_reward_stats("toy", windows=2, steps=10).to_json())
    return path
