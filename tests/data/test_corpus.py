"""The corpus seam reads the three shipped deployments once per process."""

from __future__ import annotations

from rlpomcp.data.corpus import corpus_trajectories


def test_corpus_holds_the_three_shipped_deployments_and_caches_them():
    first = corpus_trajectories()
    assert sorted(t.id for t in first) == ["SG542", "Smilla77-20221208T1145", "whoi_406-20160902T1700"]
    again = corpus_trajectories()
    assert all(a is b for a, b in zip(first, again, strict=True))
    again.clear()
    assert len(corpus_trajectories()) == 3
