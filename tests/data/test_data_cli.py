"""``rlpomcp data ...`` through the real CLI entry point, on temporary stores."""

from __future__ import annotations

import json
import shutil
import socket
from pathlib import Path

import pytest
from erddap_server import serve_fake_erddap

from rlpomcp.cli import main
from rlpomcp.data.corpus import EMBEDDED, corpus_trajectories
from rlpomcp.data.store import CorpusStore

SG542 = Path(__file__).resolve().parents[2] / "rlpomcp" / "assets" / "glider" / "sg542"
EMBEDDED_IDS = sorted(ds for ds, _ in EMBEDDED)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("built") / "corpus"
    assert main(["data", "list", "--store", str(root)]) == 0
    return root


@pytest.fixture()
def store(built: Path, tmp_path: Path) -> Path:
    root = tmp_path / "corpus"
    shutil.copytree(built, root)
    return root


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> object:
    capsys.readouterr()
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_list_on_a_fresh_store_shows_the_embedded_corpus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = _json(capsys, ["data", "list", "--json", "--store", str(tmp_path / "fresh")])
    assert sorted(r["dataset_id"] for r in rows) == EMBEDDED_IDS
    assert all(r["kept"] and r["server"] == "embedded" for r in rows)
    assert {r["split"] for r in rows} <= {"train", "test"}
    assert any(r["split"] == "test" for r in rows)


def test_stats_counts_rows_sensors_servers_and_split(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stats = _json(capsys, ["data", "stats", "--json", "--store", str(store)])
    manifest = CorpusStore(store).load_manifest()
    assert stats["datasets"] == 3 and stats["rows"] == sum(e.rows for e in manifest.datasets.values())
    assert stats["sensors"]["temperature"] == 3 and stats["servers"] == {"embedded": 3}
    assert stats["split_seed"] == 0 and sum(stats["split"].values()) == 3


def test_ingest_adds_the_seaglider_dives_as_one_deployment(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    dives = sorted(str(p) for p in SG542.glob("*.nc"))
    assert main(["data", "ingest", *dives, "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("SG542: ") and "kept" in out
    entry = CorpusStore(store).load_manifest().datasets["SG542"]
    assert entry.server == "local" and entry.source.count(";") == len(dives) - 1
    assert "chlorophyll" in entry.variables


def test_verify_fails_and_names_a_file_changed_behind_its_back(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["data", "verify", "--store", str(store)]) == 0
    victim = CorpusStore(store).load_manifest().datasets["Smilla77-20221208T1145"]
    with (store / victim.file).open("ab") as f:
        f.write(b"\0")
    capsys.readouterr()
    assert main(["data", "verify", "--store", str(store)]) == 1
    out = capsys.readouterr().out
    assert out.splitlines() == [f"Smilla77-20221208T1145: size {victim.size + 1} != manifest {victim.size}"]


def test_fetch_from_an_unreachable_server_fails_in_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    root = tmp_path / "corpus"
    argv = ["data", "fetch", "--server", f"http://127.0.0.1:{port}/erddap", "--start", "2016-09-01",
            "--end", "2016-09-30", "--store", str(root), "--retries", "1", "--no-progress"]
    capsys.readouterr()
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "could not reach" in err and "nothing was written" in err
    assert not root.exists()


def test_review_draws_a_sheet_and_the_filter_honours_the_reject_list(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    sheet = tmp_path / "sheet.png"
    argv = ["data", "review", "--store", str(store)]
    assert main([*argv, "--out", str(sheet), "--reject", "whoi_406-20160902T1700:checked by eye"]) == 0
    assert sheet.read_bytes()[:4] == b"\x89PNG"
    assert "whoi_406-20160902T1700  # checked by eye" in (store / "reject.txt").read_text()
    monkeypatch.setenv("RLPOMCP_STORE", str(store))
    assert "whoi_406-20160902T1700" not in {t.id for t in corpus_trajectories()}
    split = CorpusStore(store).load_manifest().split["variables"]["temperature"]
    assert "whoi_406-20160902T1700" not in split["train"] + split["test"]
    assert main([*argv, "--accept", "whoi_406-20160902T1700"]) == 0
    assert sorted(t.id for t in corpus_trajectories()) == EMBEDDED_IDS
    assert main([*argv, "--set", "max_time_gap_h=0.5"]) == 0
    assert corpus_trajectories() == []
    assert CorpusStore(store).load_manifest().quality_config["max_time_gap_h"] == 0.5
    assert main([*argv, "--set", "nonsense=1"]) == 2


def test_the_recorded_split_is_the_one_the_scenarios_use(
    store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    common = pytest.importorskip("rlpomcp.scenarios.common")
    from rlpomcp.data.windows import WindowConfig

    monkeypatch.setenv("RLPOMCP_STORE", str(store))
    scenario = common.GliderScenario("probe", ("temperature",), 25.0, WindowConfig())
    recorded = CorpusStore(store).load_manifest().split
    for variable in ("temperature", "salinity"):
        plan = common.plan_split(scenario, variable, recorded["seed"])
        assert plan.mode == recorded["variables"][variable]["mode"] == "deployment"
        assert sorted(p.trajectory_id for p in plan.test) == recorded["variables"][variable]["test"]
        assert sorted(p.trajectory_id for p in plan.train) == recorded["variables"][variable]["train"]
    plan = common.plan_split(scenario, "chlorophyll", recorded["seed"])
    (held_out,) = plan.test
    assert [held_out.start, held_out.stop] == recorded["variables"]["chlorophyll"]["held_out_rows"]


def test_fetch_reports_each_failed_dataset_and_a_rerun_completes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "corpus"
    with serve_fake_erddap(datasets=2, rows=1500) as (url, fake):
        argv = ["data", "fetch", "--server", url, "--store", str(root), "--retries", "1", "--timeout", "0.4",
                "--no-progress", "--start", "2016-09-01", "--end", "2016-09-30"]
        fake.faults = {"glider_1": ["500", "500"]}
        capsys.readouterr()
        assert main(argv) == 1
        out = capsys.readouterr().out
        assert "2 datasets found, 1 fetched" in out and "1 failed" in out
        assert "failed glider_1: TransientError: HTTP 500 (after 2 tries)" in out
        assert main(argv) == 0
        again = capsys.readouterr().out
        assert "1 fetched" in again and "1 already whole" in again
    assert main(["data", "verify", "--store", str(root)]) == 0
    manifest = CorpusStore(root).load_manifest()
    assert set(manifest.datasets) == {"glider_0", "glider_1"}
    assert manifest.datasets["glider_1"].server == url
    assert manifest.split["variables"]["temperature"]["mode"] == "deployment"
