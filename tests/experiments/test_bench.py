"""``bench train`` measures with 2 real env runners and projects the paper's run from the figures."""

from __future__ import annotations


def test_bench_train_on_the_smoke_settings(ray_session):
    from rlpomcp.experiments.bench import PAPER_STEPS, bench_train

    figures = bench_train("smoke", "metadata-rl-pomcp", iterations=1)
    assert figures["env_runners"] == 2 and figures["env_steps_measured"] > 0
    assert figures["env_steps_per_s"] > 0 and figures["sample_steps_per_s_per_runner"] > 0
    assert figures["paper_planning_steps"] == PAPER_STEPS
    assert figures["projected_paper_h_32_workers"] <= figures["projected_paper_h_here"]
