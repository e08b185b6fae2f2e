"""RL fixtures: reward statistics measured on real training windows (the Ray session is in tests/conftest.py).

The RL tests run on the real scenarios: ``ocean-ctd`` (3-D, real glider data, 6 moves) and ``light-field``
(2-D, 4 moves), with short episodes.
"""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="package")
def reward_stats(tmp_path_factory) -> Path:
    """Reward statistics measured on two ocean-ctd training windows by the command's own function."""
    from rlpomcp.rl.reward import measure_reward_stats

    path = tmp_path_factory.mktemp("stats") / "reward_stats.json"
    path.write_text(measure_reward_stats("ocean-ctd", windows=2, steps=10).to_json())
    return path
