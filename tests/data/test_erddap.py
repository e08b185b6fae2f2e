"""ERDDAP fetching: the erddapy path against the recorded real reply, and faults from a loopback server."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pandas as pd
import pytest
from erddap_server import FakeErddap, serve_fake_erddap

from rlpomcp.data.erddap import (
    CatalogEntry,
    DatasetRequest,
    ErddapHttp,
    FetchConfig,
    PermanentError,
    build_request,
    choose_variables,
    fetch_corpus,
    fetch_dataset,
    resolve_server,
    search_catalogue,
)
from rlpomcp.data.store import CorpusStore
from rlpomcp.errors import FetchError, UsageError

ROOT = Path(__file__).resolve().parents[2]
CASSETTE = ROOT / "tests" / "cassettes" / "whoi_406-20160902T1700.cassette.yaml"
WHOI_ID = "whoi_406-20160902T1700"
WHOI_VARIABLES = ("latitude", "longitude", "pressure", "profile_id", "salinity", "temperature", "time")
FAST = FetchConfig(
    connect_timeout_s=1.0, read_timeout_s=0.4, retries=2, backoff_s=0.01, workers=2, progress=False
)


@pytest.fixture(scope="module")
def vcr_config() -> dict:
    return {"record_mode": "none", "decode_compressed_response": False}


@pytest.mark.vcr(str(CASSETTE))
def test_erddapy_request_replays_the_recorded_reply_into_the_store(tmp_path: Path) -> None:
    store = CorpusStore(tmp_path / "corpus")
    req = build_request(resolve_server("ioos-gliders"), WHOI_ID, WHOI_VARIABLES)
    assert req.url == (
        "https://gliders.ioos.us/erddap/tabledap/whoi_406-20160902T1700.csvp?"
        "latitude%2Clongitude%2Cpressure%2Cprofile_id%2Csalinity%2Ctemperature%2Ctime"
    )
    http = ErddapHttp(FAST)
    try:
        rows = fetch_dataset(http, store, "https://gliders.ioos.us/erddap", req)
    finally:
        http.close()
    entry = store.load_manifest().datasets[WHOI_ID]
    cleaning = entry.cleaning
    dropped = cleaning["dropped_position"] + cleaning["dropped_no_reading"] + cleaning["dropped_duplicate"]
    assert cleaning["rows_in"] == 54_245
    assert rows == entry.rows == 54_245 - dropped == len(store.read_table(WHOI_ID))
    assert 0 < dropped < 2_100
    assert entry.server == "https://gliders.ioos.us/erddap"
    assert entry.time_start.startswith("2016-09-02") and entry.time_end.startswith("2016-09-20")
    assert {"temperature", "salinity"} <= set(entry.variables)
    assert entry.quality["kept"] is True
    assert store.verify() == []
    assert not list(store.tmp_dir.iterdir())


def test_variables_prefer_depth_and_need_a_sensor() -> None:
    assert choose_variables(["time", "latitude", "longitude", "depth", "pressure", "temperature", "u"]) == (
        "depth",
        "latitude",
        "longitude",
        "temperature",
        "time",
    )
    with pytest.raises(PermanentError, match="none of"):
        choose_variables(["time", "latitude", "longitude", "depth"])


def test_unknown_server_name_lists_the_presets() -> None:
    with pytest.raises(UsageError, match="ioos-gliders"):
        resolve_server("nowhere")


def test_time_bounds_left_out_only_when_the_catalogue_shows_they_cut_nothing() -> None:
    url = build_request("https://x.org/erddap", "d", ("time",), start="2016-01-01", end="2016-12-31").url
    assert "time%3E%3D" in url and "time%3C%3D" in url
    inside = CatalogEntry(
        "d", min_time=pd.Timestamp("2016-09-02", tz="UTC"), max_time=pd.Timestamp("2016-09-20", tz="UTC")
    )
    req = build_request(
        "https://x.org/erddap", "d", ("time",), start="2016-01-01", end="2016-12-31", entry=inside
    )
    assert req.url == "https://x.org/erddap/tabledap/d.csvp?time"


@pytest.fixture()
def fake_erddap() -> Iterator[tuple[str, FakeErddap]]:
    with serve_fake_erddap() as served:
        yield served


def test_catalogue_search_keeps_trajectory_datasets(fake_erddap: tuple[str, FakeErddap]) -> None:
    url, _ = fake_erddap
    http = ErddapHttp(FAST)
    try:
        found = search_catalogue(http, url, "2016-09-01", "2016-09-30")
        searched = search_catalogue(http, url, "2016-09-01", "2016-09-30", search="glider_1")
        nothing = search_catalogue(http, url, "2016-09-01", "2016-09-30", search="kelp")
    finally:
        http.close()
    assert [e.dataset_id for e in found] == ["glider_0", "glider_1", "glider_2"]
    assert found[0].min_time is not None
    assert [e.dataset_id for e in searched] == ["glider_1"] and nothing == []


def test_faults_are_retried_reported_and_resumed(fake_erddap: tuple[str, FakeErddap], tmp_path: Path) -> None:
    url, fake = fake_erddap
    fake.faults = {"glider_0": ["500", "500"], "glider_1": ["timeout"] * 3, "glider_2": ["truncate"] * 3}
    store = CorpusStore(tmp_path / "corpus")

    first = fetch_corpus(url, store, start="2016-09-01", end="2016-09-30", config=FAST)
    assert first.found == 3
    assert first.fetched == ["glider_0"]
    assert fake.hits["glider_0"] == 3
    failed = dict(first.failed)
    assert set(failed) == {"glider_1", "glider_2"}
    assert "timed out" in failed["glider_1"] and "cut short" in failed["glider_2"]
    assert set(store.load_manifest().datasets) == {"glider_0"}
    assert [p.name for p in store.data_dir.iterdir()] == ["glider_0.parquet"]
    assert not list(store.tmp_dir.iterdir())
    assert store.verify() == []

    fake.faults = {}
    second = fetch_corpus(url, store, start="2016-09-01", end="2016-09-30", config=FAST)
    assert second.skipped == ["glider_0"] and second.fetched == ["glider_1", "glider_2"]
    assert second.failed == []
    assert fake.hits["glider_0"] == 3
    assert set(store.load_manifest().datasets) == {"glider_0", "glider_1", "glider_2"}
    assert store.verify() == []


def test_unreachable_server_raises_fetch_error_and_writes_nothing(tmp_path: Path) -> None:
    server = ThreadingHTTPServer(("127.0.0.1", 0), BaseHTTPRequestHandler)
    port = server.server_address[1]
    server.server_close()
    store = CorpusStore(tmp_path / "corpus")
    t0 = time.monotonic()
    with pytest.raises(FetchError, match="could not reach.*nothing was written"):
        fetch_corpus(f"http://127.0.0.1:{port}/erddap", store, config=FAST)
    assert time.monotonic() - t0 < 10
    assert not store.root.exists()


def test_a_request_for_an_unknown_dataset_is_not_retried(
    fake_erddap: tuple[str, FakeErddap], tmp_path: Path
) -> None:
    url, _ = fake_erddap
    store = CorpusStore(tmp_path / "corpus")
    http = ErddapHttp(FAST)
    try:
        with pytest.raises(PermanentError, match="404"):
            req = DatasetRequest("nope", ("time",), f"{url}/tabledap/nope.csvp?time")
            fetch_dataset(http, store, url, req)
    finally:
        http.close()
    assert store.load_manifest().datasets == {}


def test_a_fetch_killed_mid_download_leaves_nothing_counted_and_resumes(
    fake_erddap: tuple[str, FakeErddap], tmp_path: Path
) -> None:
    url, fake = fake_erddap
    fake.faults = {"glider_0": ["slow"]}
    store = CorpusStore(tmp_path / "corpus")
    code = (
        "import sys\n"
        "from rlpomcp.data.erddap import FetchConfig, fetch_corpus\n"
        "from rlpomcp.data.store import CorpusStore\n"
        "fetch_corpus(sys.argv[1], CorpusStore(sys.argv[2]), datasets=['glider_0'],\n"
        "             config=FetchConfig(read_timeout_s=10, progress=False))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, url, str(store.root)], cwd=ROOT)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not any(
            p.stat().st_size > 0 for p in (store.tmp_dir.glob("*.part") if store.tmp_dir.is_dir() else [])
        ):
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert list(store.tmp_dir.glob("*.part")), "the kill should have caught a download in flight"
    assert "glider_0" not in store.load_manifest().datasets
    assert not store.is_whole("glider_0")
    resumed = fetch_corpus(url, store, datasets=["glider_0"], config=FAST)
    assert resumed.fetched == ["glider_0"] and store.verify() == []
    assert not list(store.tmp_dir.iterdir())
