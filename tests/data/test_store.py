"""The corpus store: atomic writes, the manifest, verify, resume after an interrupted write."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest

from rlpomcp.data.readers import Trajectory, read_erddap_csv
from rlpomcp.data.store import CorpusStore, default_store_path, land_trajectory, safe_name

ASSETS = Path(__file__).resolve().parent / "real"
WHOI_GZ = ASSETS / "whoi_406-20160902T1700.csvp.gz"
WHOI_ID = "whoi_406-20160902T1700"


@pytest.fixture(scope="module")
def whoi() -> Trajectory:
    return read_erddap_csv(WHOI_GZ)


def _other_rows(traj: Trajectory) -> Trajectory:
    """The same deployment less its last row: other content, so the store takes it under another id."""
    return Trajectory(traj.id, traj.table.iloc[:-1].copy(), traj.units, traj.source, traj.cleaning)


def test_a_landed_trajectory_reads_back_whole(whoi: Trajectory, tmp_path: Path) -> None:
    store = CorpusStore(tmp_path)
    entry = land_trajectory(store, whoi, server="local")
    assert store.is_whole(WHOI_ID)
    back = store.read(WHOI_ID)
    pd.testing.assert_frame_equal(back.table, whoi.table.reset_index(drop=True))
    assert back.units == whoi.units and back.cleaning == whoi.cleaning
    on_disk = json.loads(store.manifest_path.read_text())["datasets"][WHOI_ID]
    assert on_disk["rows"] == entry.rows == len(whoi.table)
    assert on_disk["sha256"] == entry.sha256 and len(entry.sha256) == 64
    assert on_disk["bbox"][0] < on_disk["bbox"][2] and on_disk["bbox"][1] < on_disk["bbox"][3]
    assert on_disk["quality"]["kept"] is True
    assert on_disk["time_start"].startswith("2016-09-02")


def test_verify_names_a_file_changed_behind_its_back(whoi: Trajectory, tmp_path: Path) -> None:
    store = CorpusStore(tmp_path)
    entry = land_trajectory(store, whoi, server="local")
    assert store.verify() == []
    path = store.root / entry.file
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    problems = [(p.dataset_id, p.problem) for p in store.verify()]
    assert problems == [(WHOI_ID, "sha256 differs from the manifest")]
    assert not store.is_whole(WHOI_ID)
    path.unlink()
    assert store.verify()[0].problem == "file missing"


def test_a_write_killed_midway_leaves_nothing_counted_as_whole(
    whoi: Trajectory, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = CorpusStore(tmp_path)
    land_trajectory(store, whoi, server="local", dataset_id="first")
    before = store.manifest_path.read_bytes()

    def half_then_die(self: pd.DataFrame, path: Path, **kw: object) -> None:
        Path(path).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_parquet", half_then_die)
    with pytest.raises(KeyboardInterrupt):
        land_trajectory(store, _other_rows(whoi), server="local", dataset_id="second")
    monkeypatch.undo()
    assert store.manifest_path.read_bytes() == before
    assert not store.is_whole("second")
    assert sorted(p.name for p in store.data_dir.iterdir()) == ["first.parquet"]
    assert store.clean_tmp() == 1 and not list(store.tmp_dir.iterdir())
    land_trajectory(store, _other_rows(whoi), server="local", dataset_id="second")
    assert store.is_whole("second") and store.verify() == []


def test_a_manifest_save_that_dies_keeps_the_old_manifest(
    whoi: Trajectory, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = CorpusStore(tmp_path)
    land_trajectory(store, whoi, server="local", dataset_id="first")
    before = store.manifest_path.read_bytes()
    real_replace = os.replace

    def die_on_manifest(src: str | Path, dst: str | Path) -> None:
        if Path(dst).name == "manifest.json":
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", die_on_manifest)
    with pytest.raises(KeyboardInterrupt):
        land_trajectory(store, _other_rows(whoi), server="local", dataset_id="second")
    monkeypatch.undo()
    assert store.manifest_path.read_bytes() == before
    assert not store.is_whole("second")
    assert [p.dataset_id for p in store.verify()] == ["second"]


def test_the_store_location_follows_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("RLPOMCP_STORE", str(tmp_path / "elsewhere"))
    assert default_store_path() == tmp_path / "elsewhere"
    monkeypatch.delenv("RLPOMCP_STORE")
    monkeypatch.delenv("RLPOMCP_ROOT", raising=False)
    monkeypatch.chdir(tmp_path)
    assert default_store_path() == tmp_path.resolve() / "corpus"  # the project root: the current directory
    monkeypatch.setenv("RLPOMCP_ROOT", str(tmp_path / "project"))
    assert default_store_path() == tmp_path.resolve() / "project" / "corpus"


def test_unsafe_dataset_ids_get_distinct_file_names() -> None:
    assert safe_name("whoi_406-20160902T1700") == "whoi_406-20160902T1700"
    assert safe_name("a/b") != safe_name("a_b") and "/" not in safe_name("a/b")


def test_an_unwritable_store_falls_back_to_the_shipped_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    from rlpomcp.data.corpus import corpus_trajectories, embedded_ids

    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("RLPOMCP_STORE", str(blocker / "corpus"))
    assert sorted(t.id for t in corpus_trajectories()) == sorted(embedded_ids())
    assert "using the shipped data only" in caplog.text
