"""The corpus seam: the 21 shipped deployments, read lazily and cached by content."""

from __future__ import annotations

from rlpomcp.data.corpus import CACHE_SIZE, corpus_trajectories, embedded_ids


def test_corpus_holds_the_twenty_one_shipped_deployments_and_caches_them():
    first = corpus_trajectories()
    assert len(first) == 21 and sorted(first.ids) == sorted(embedded_ids())
    a, b = first.get("SG542"), corpus_trajectories().get("SG542")
    assert a is b and a.id == "SG542"


def test_corpus_is_read_lazily_holding_at_most_the_cache_size():
    from rlpomcp.data import corpus

    view = corpus_trajectories()
    corpus._loaded.clear()
    assert len(view) == 21 and len(corpus._loaded) == 0
    for _ in view:
        assert len(corpus._loaded) <= CACHE_SIZE


def test_shipped_datasets_landed_by_older_rules_are_landed_again(tmp_path):
    from rlpomcp.data.corpus import ensure_default_corpus
    from rlpomcp.data.quality import rules_fingerprint
    from rlpomcp.data.store import CorpusStore

    store = CorpusStore(tmp_path / "store")
    assert sorted(ensure_default_corpus(store)) == list(embedded_ids())
    entries = store.load_manifest().datasets
    assert {e.landed_with for e in entries.values()} == {rules_fingerprint()}
    assert ensure_default_corpus(store) == []
    stale = embedded_ids()[0]

    def age(manifest) -> None:
        entry = manifest.datasets[stale]
        manifest.datasets[stale] = type(entry)(**{**entry.__dict__, "landed_with": ""})

    store.update_manifest(age)
    assert ensure_default_corpus(store) == [stale]
    assert store.load_manifest().datasets[stale].landed_with == rules_fingerprint()
