"""The split never moves: a deployment's side depends on its own id only, whatever else lands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rlpomcp.data.clean import CleaningReport
from rlpomcp.data.corpus import record_split
from rlpomcp.data.readers import Trajectory
from rlpomcp.data.split import HELD_OUT_FRACTION, decide, hash_fraction
from rlpomcp.data.store import CorpusStore, land_trajectory

REAL_TABLE = pd.read_parquet(
    Path(__file__).resolve().parents[2]
    / "rlpomcp"
    / "assets"
    / "glider"
    / "corpus"
    / "sg561_lofoten_2016.parquet"
)


def _traj(ds: str) -> Trajectory:
    """The real SG561 table, moved by a year per dataset number (distinct deployments, no overlap)."""
    t = REAL_TABLE.astype({c: "float64" for c in REAL_TABLE.columns if c != "time"})
    t["time"] = t["time"] + pd.Timedelta(days=366 * int(ds.split("_")[-1]))
    return Trajectory(
        ds,
        t,
        {"temperature": "degC", "salinity": "PSU", "conductivity": "S/m"},
        "test",
        CleaningReport(len(t), 0, 0, 0, len(t)),
    )


def test_the_hash_rule_is_a_fraction_of_the_id_alone():
    assert hash_fraction("SG542") == hash_fraction("SG542") and 0 <= hash_fraction("x") < 1
    held, why = decide("sg005_isr_2008")
    assert held and "hash rule" in why and hash_fraction("sg005_isr_2008") < HELD_OUT_FRACTION
    assert decide("any", {"any": {"held_out": True, "why": "chosen"}}) == (True, "pinned: chosen")


IDS = [f"glider_{i}" for i in range(8)]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(order=st.permutations(IDS), cut=st.integers(1, len(IDS) - 1))
def test_adding_datasets_in_any_order_leaves_every_membership_unchanged(tmp_path_factory, order, cut):
    store = CorpusStore(tmp_path_factory.mktemp("split") / "store")
    sides: dict[str, bool] = {}
    for i, ds in enumerate(order):
        land_trajectory(store, _traj(ds), server="test")
        record_split(store)
        entries = store.load_manifest().datasets
        for seen, side in sides.items():
            assert entries[seen].held_out == side, f"{seen} moved after adding {ds}"
        sides[ds] = bool(entries[ds].held_out)
        if i == cut:  # replacing a dataset keeps its side too
            land_trajectory(store, _traj(order[0]), server="test")
            assert store.load_manifest().datasets[order[0]].held_out == sides[order[0]]
    split = record_split(store)["scenarios"]["ocean-ctd"]["temperature"]
    assert set(store.load_manifest().split) == {"pinned"}, "the manifest keeps no second copy of the split"
    assert set(split["test"]) == {ds for ds in IDS if decide(ds)[0]}
    assert not set(split["train"]) & set(split["test"])
    assert np.isfinite(hash_fraction(order[0]))


def test_overlapping_data_under_another_id_takes_the_side_of_its_twin(tmp_path: Path):
    store = CorpusStore(tmp_path / "store")
    held = next(ds for ds in (f"a_{i}" for i in range(100)) if decide(ds)[0])
    trained = next(ds for ds in (f"b_{i}" for i in range(100)) if not decide(ds)[0])
    land_trajectory(store, _traj("glider_0"), server="test", dataset_id=held)
    twin = _traj("glider_0")
    twin = Trajectory(twin.id, twin.table.iloc[10:].reset_index(drop=True), twin.units, "test", twin.cleaning)
    land_trajectory(store, twin, server="test", dataset_id=trained)
    entry = store.load_manifest().datasets[trained]
    assert entry.held_out is True and f"overlaps {held}" in entry.held_out_why
