"""``rlpomcp data ...`` through the real CLI entry point, on temporary stores."""

from __future__ import annotations

import json
import re
import shutil
import socket
from pathlib import Path

import pytest
from erddap_server import serve_fake_erddap

from rlpomcp.cli import main
from rlpomcp.data.corpus import corpus_trajectories, embedded_ids, record_split
from rlpomcp.data.store import CorpusStore

SG542 = Path(__file__).resolve().parent / "real" / "sg542"
EMBEDDED_IDS = sorted(embedded_ids())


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
    assert sorted(r["dataset_id"] for r in rows) == EMBEDDED_IDS and len(rows) == 21
    assert all(r["kept"] and r["server"] == "embedded" for r in rows)
    assert {r["split"] for r in rows} <= {"train", "test"}
    assert any(r["split"] == "test" for r in rows)


def test_stats_counts_rows_sensors_servers_and_split(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stats = _json(capsys, ["data", "stats", "--json", "--store", str(store)])
    manifest = CorpusStore(store).load_manifest()
    assert stats["datasets"] == 21 and stats["rows"] == sum(e.rows for e in manifest.datasets.values())
    assert stats["sensors"]["temperature"] == 21 and stats["servers"] == {"embedded": 21}
    assert stats["split"] == {"train": 17, "test": 4} and len(stats["split_fingerprint"]) == 12


def test_ingest_refuses_an_existing_id_and_lands_it_under_a_new_one(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dives = sorted(str(p) for p in SG542.glob("*.nc"))
    before = CorpusStore(store).load_manifest().datasets["SG542"]
    capsys.readouterr()
    assert main(["data", "ingest", dives[0], "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--replace" in err and len(err.strip().splitlines()) == 1
    assert CorpusStore(store).load_manifest().datasets["SG542"].sha256 == before.sha256
    assert main(["data", "ingest", *dives[:3], "--as", "SG542-copy", "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("SG542-copy: added") and "held out: " in out
    entry = CorpusStore(store).load_manifest().datasets["SG542-copy"]
    assert entry.server == "local" and entry.source.count(";") == 2
    assert "chlorophyll" in entry.variables


def test_ingest_append_merges_dives_given_in_separate_calls(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dives = sorted(str(p) for p in SG542.glob("*.nc"))
    assert main(["data", "ingest", dives[0], "--as", "sg", "--store", str(store)]) == 0
    first = CorpusStore(store).load_manifest().datasets["sg"]
    assert main(["data", "ingest", dives[1], "--as", "sg", "--store", str(store)]) == 2
    assert CorpusStore(store).load_manifest().datasets["sg"].sha256 == first.sha256
    capsys.readouterr()
    assert main(["data", "ingest", dives[1], "--as", "sg", "--append", "--store", str(store)]) == 0
    assert capsys.readouterr().out.startswith("sg: appended")
    merged = CorpusStore(store).load_manifest().datasets["sg"]
    assert merged.rows > first.rows and merged.held_out == first.held_out
    assert merged.time_start == first.time_start and merged.time_end > first.time_end


def test_one_bad_file_is_reported_and_the_rest_land(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.nc"
    bad.write_bytes(b"CDF\x01" + b"\x00" * 40)
    good = Path(__file__).parent / "real" / "sg637_oban_2018" / "637_timeseries.nc"
    capsys.readouterr()
    assert main(["data", "ingest", str(bad), str(good), "--store", str(store)]) == 1
    out, err = capsys.readouterr()
    assert "637_timeseries: added" in out and "broken.nc" in err and "Traceback" not in err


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
    argv = [
        "data",
        "fetch",
        "--server",
        f"http://127.0.0.1:{port}/erddap",
        "--start",
        "2016-09-01",
        "--end",
        "2016-09-30",
        "--store",
        str(root),
        "--retries",
        "1",
        "--no-progress",
    ]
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
    split = record_split(CorpusStore(store))["scenarios"]["ocean-ctd"]["temperature"]
    assert "whoi_406-20160902T1700" not in split["train"] + split["test"]
    assert main([*argv, "--accept", "whoi_406-20160902T1700"]) == 0
    assert sorted(t.id for t in corpus_trajectories()) == EMBEDDED_IDS
    assert main([*argv, "--set", "min_rows=1000000"]) == 0
    assert len(corpus_trajectories()) == 0
    assert CorpusStore(store).load_manifest().quality_config["min_rows"] == 1000000
    assert main([*argv, "--set", "nonsense=1"]) == 2


def test_the_recorded_split_is_the_one_the_scenarios_use(
    store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    common = pytest.importorskip("rlpomcp.scenarios.common")
    from rlpomcp.data.windows import WindowConfig

    monkeypatch.setenv("RLPOMCP_STORE", str(store))
    scenario = common.GliderScenario("probe", ("temperature",), 25.0, WindowConfig())
    recorded = record_split(CorpusStore(store))["scenarios"]
    for variable in ("temperature", "salinity", "conductivity"):
        plan = common.plan_split(scenario, variable)
        assert sorted(p.trajectory_id for p in plan.test) == recorded["ocean-ctd"][variable]["test"]
        assert sorted(p.trajectory_id for p in plan.train) == recorded["ocean-ctd"][variable]["train"]
    plan = common.plan_split(scenario, "chlorophyll")
    assert sorted(p.trajectory_id for p in plan.test) == recorded["lake-chlorophyll"]["chlorophyll"]["test"]
    assert {"SG542", "sg005_isr_2008", "osu684_20250208", "skio_modena_20150624"} == set(
        recorded["ocean-ctd"]["temperature"]["test"]
    )


def test_data_servers_lists_the_fetch_presets(capsys: pytest.CaptureFixture[str]) -> None:
    rows = _json(capsys, ["data", "servers", "--json"])
    assert {r["name"] for r in rows} == {"ioos-gliders", "secoora", "cencoos"}
    assert all(r["url"].startswith("https://") for r in rows)


def test_fetch_reports_each_failed_dataset_and_a_rerun_completes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "corpus"
    with serve_fake_erddap(datasets=2, rows=1500) as (url, fake):
        argv = [
            "data",
            "fetch",
            "--server",
            url,
            "--store",
            str(root),
            "--retries",
            "1",
            "--timeout",
            "0.4",
            "--no-progress",
            "--start",
            "2016-09-01",
            "--end",
            "2016-09-30",
        ]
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
    temp = record_split(CorpusStore(root))["scenarios"]["ocean-ctd"]["temperature"]
    assert {"glider_0", "glider_1"} <= set(temp["train"] + temp["test"])


def test_a_folder_of_mixed_files_lands_one_dataset_per_platform(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    real = Path(__file__).resolve().parent / "real"
    folder = tmp_path / "mixed"
    folder.mkdir()
    sg005 = sorted((real / "sg005_isr_2008").glob("*.nc"))
    for src in [
        *sg005,
        real / "sg637_oban_2018" / "637_timeseries.nc",
        real / "sg005_isr_2008" / "PROVENANCE.txt",
    ]:
        shutil.copyfile(src, folder / src.name)
    (folder / "zz_broken.nc").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 64)
    capsys.readouterr()
    assert main(["data", "ingest", str(folder), "--held-out", "yes", "--store", str(store)]) == 1
    out, err = capsys.readouterr()
    assert "SG005: added" in out and "637_timeseries: added" in out and "held out: yes (pinned" in out
    assert "skipped" in err and "PROVENANCE.txt" in err and "not ingested" in err and "zz_broken.nc" in err
    entries = CorpusStore(store).load_manifest().datasets
    assert entries["SG005"].rows > 0 and entries["SG005"].source.count(";") == 1


REAL = Path(__file__).resolve().parent / "real"


def test_a_folder_of_slocum_binaries_and_their_cache_is_one_deployment(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "rosie"
    shutil.copytree(REAL / "cproof_rosie713_20190620", folder)
    dup = folder / "realtime_raw" / "rosie_713-2019-166-0-157 (1).sbd"
    shutil.copyfile(folder / "realtime_raw" / "rosie_713-2019-166-0-157.sbd", dup)
    capsys.readouterr()
    assert main(["data", "ingest", str(folder), "--store", str(store)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("rosie_713-20190620T0623: added") and out.count(": added") == 1
    assert f"skipped {dup}: the same bytes as rosie_713-2019-166-0-157.sbd" in err
    assert "PROVENANCE.txt" in err and "Traceback" not in err
    entry = CorpusStore(store).load_manifest().datasets["rosie_713-20190620T0623"]
    assert {"temperature", "salinity", "conductivity", "chlorophyll"} <= set(entry.variables)
    assert "overlaps cproof_rosie713_20190620" in entry.held_out_why, "the shipped deployment's side"


def test_the_cache_folder_can_be_given_and_a_missing_one_is_one_error(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder, cache = tmp_path / "files", tmp_path / "elsewhere"
    shutil.copytree(REAL / "cproof_rosie713_20190620" / "realtime_raw", folder)
    capsys.readouterr()
    assert main(["data", "ingest", str(folder), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert (
        err.strip().splitlines()[-1].startswith("rlpomcp: error: nothing was ingested") and "--cache" in err
    )
    shutil.copytree(REAL / "cproof_rosie713_20190620" / "cac", cache)
    assert main(["data", "ingest", str(folder), "--cache", str(cache), "--store", str(store)]) == 0
    assert "rosie_713-20190620T0623: added" in capsys.readouterr().out


def test_a_folder_of_seaexplorer_logs_lands_as_one_deployment(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    assert main(["data", "ingest", str(REAL / "sea019_20180726"), "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("sea019-M54: added") and "temperature, salinity, conductivity, chlorophyll" in out


def test_a_folder_where_nothing_is_readable_is_one_error_and_writes_nothing(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "PROVENANCE.txt").write_text("notes\n")
    (folder / "empty.sbd").write_bytes(b"")
    (folder / "01330013.ecd").write_bytes((REAL / "osu684_20250208" / "01330000.ecd").read_bytes()[:40])
    before = (store / "manifest.json").read_bytes()
    capsys.readouterr()
    assert main(["data", "ingest", str(folder), "--store", str(store)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("rlpomcp: error: nothing was ingested: no readable glider data among 3 files")
    assert any("01330013.ecd: named like a Slocum file but not a valid DBD file" in ln for ln in err)
    assert any("empty.sbd" in ln and "empty file" in ln for ln in err)
    assert (store / "manifest.json").read_bytes() == before


@pytest.mark.parametrize("bad", ["../../x", "a/b", ".", ".hidden", "x" * 300, "a b", ""])
def test_an_id_outside_the_documented_pattern_is_refused_in_one_line(
    store: Path, bad: str, capsys: pytest.CaptureFixture[str]
) -> None:
    good = REAL / "sg637_oban_2018" / "637_timeseries.nc"
    before = (store / "manifest.json").read_bytes()
    files = sorted(p.name for p in (store / "datasets").iterdir())
    capsys.readouterr()
    assert main(["data", "ingest", str(good), "--as", bad, "--store", str(store)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlpomcp: error: --as ") and "is not allowed" in err[0]
    assert (store / "manifest.json").read_bytes() == before
    assert sorted(p.name for p in (store / "datasets").iterdir()) == files


def test_the_same_rows_under_new_ids_are_refused_naming_the_dataset_that_holds_them(
    store: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from rlpomcp.scenarios import list_windows

    monkeypatch.setenv("RLPOMCP_STORE", str(store))
    good = REAL / "sg637_oban_2018" / "637_timeseries.nc"
    assert main(["data", "ingest", str(good), "--as", "copy1", "--store", str(store)]) == 0
    train = len(list_windows("ocean-ctd", "train"))
    for n in (2, 3, 4):
        capsys.readouterr()
        assert main(["data", "ingest", str(good), "--as", f"copy{n}", "--store", str(store)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "rows are those of dataset 'copy1'" in err[0]
    assert not {"copy2", "copy3", "copy4"} & set(CorpusStore(store).load_manifest().datasets)
    assert len(list_windows("ocean-ctd", "train")) == train


def test_a_shipped_deployment_read_again_from_its_original_file_is_refused(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    original = REAL / "sg561_lofoten_2016" / "sg561_dives2-9_merged.csv.gz"
    capsys.readouterr()
    assert main(["data", "ingest", str(original), "--as", "sg561-again", "--store", str(store)]) == 2
    assert "rows are those of dataset 'sg561_lofoten_2016'" in capsys.readouterr().err


KILL_BEFORE_MANIFEST = """
import os, signal, sys
from rlpomcp.data.readers import read_trajectory
from rlpomcp.data.store import CorpusStore, land_trajectory
real_replace = os.replace
def die_before_the_manifest(src, dst):
    if str(dst).endswith("manifest.json"):
        os.kill(os.getpid(), signal.SIGKILL)
    real_replace(src, dst)
os.replace = die_before_the_manifest
land_trajectory(CorpusStore(sys.argv[1]), read_trajectory(sys.argv[2]), server="local", dataset_id="orphan")
"""


def test_verify_names_the_orphans_of_a_killed_write_and_repair_removes_them(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import subprocess
    import sys

    good = REAL / "sg637_oban_2018" / "637_timeseries.nc"
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-c", KILL_BEFORE_MANIFEST, str(store), str(good)], cwd=root)
    assert done.returncode == -9
    assert (store / "datasets" / "orphan.parquet").is_file() and list(
        (store / ".tmp").glob("manifest.*.json")
    )
    capsys.readouterr()
    assert main(["data", "verify", "--store", str(store)]) == 1
    out = capsys.readouterr().out
    assert "orphan: file not in the manifest" in out and "left in .tmp/ by a write that never finished" in out
    assert main(["data", "verify", "--repair", "--store", str(store)]) == 0
    out = capsys.readouterr().out
    assert "removed datasets/orphan.parquet" in out and "removed .tmp/manifest." in out
    assert not (store / "datasets" / "orphan.parquet").exists() and not list((store / ".tmp").iterdir())
    assert main(["data", "verify", "--store", str(store)]) == 0


def test_the_readme_ingest_examples_run_as_written(
    store: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)
    text = (root / "README.md").read_text(encoding="utf-8")
    commands = [
        line.split("#")[0].split()[1:]
        for line in text.splitlines()
        if line.startswith(".venv/bin/rlpomcp data ingest tests/data/real/")
    ]
    assert len(commands) == 3
    codes = [main([*argv, "--store", str(store)]) for argv in commands]
    assert codes == [0, 0, 0]
    # the README's prose: the same files again under another id are refused
    again = re.search(r"\(`data ingest (tests/data/real/\S+)\s+--cache (\S+) --as rosie-again`\)", text)
    assert again is not None
    assert (
        main(["data", "ingest", again[1], "--cache", again[2], "--as", "rosie-again", "--store", str(store)])
        == 2
    )
    landed = set(CorpusStore(store).load_manifest().datasets)
    assert {"rosie_713-20190620T0623", "sea019-M54", "osu684-20250208T0615"} <= landed
    assert "rosie-again" not in landed
