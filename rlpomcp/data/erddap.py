"""Fetching glider trajectories from ERDDAP servers into the corpus store.

erddapy builds and quotes every URL (catalogue, dataset info, tabledap ``.csvp`` download); the bytes
are streamed to a temporary file in the store with httpx, so that a reply of any size never sits in
memory whole, every request has connect and read timeouts, and a truncated body (fewer bytes than the
server announced) is an error rather than a short table. Transient failures (5xx, 429, connection
errors, timeouts, truncated bodies) are retried with exponential back-off; the rest fail at once. A
dataset that still fails is reported and the others still land.
"""

from __future__ import annotations

import io
import logging
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import httpx
import pandas as pd

from rlpomcp.data.quality import QualityConfig
from rlpomcp.data.store import CorpusStore
from rlpomcp.errors import FetchError, UsageError

log = logging.getLogger(__name__)

#: Named servers (the three of the paper). Source of the URLs: erddapy's own server list (erddaps.json).
SERVERS: dict[str, str] = {
    "ioos-gliders": "https://gliders.ioos.us/erddap",
    "secoora": "https://erddap.secoora.org/erddap",
    "cencoos": "https://erddap.cencoos.org/erddap",
}
#: Full-text catalogue search a preset applies (the IOOS Glider DAC holds only gliders).
SERVER_SEARCH: dict[str, str | None] = {"ioos-gliders": None, "secoora": "glider", "cencoos": "glider"}
#: The paper's corpus dates.
PAPER_START, PAPER_END = "2005-01-01", "2020-07-25"
SENSOR_VARIABLES = ("temperature", "salinity", "conductivity")
CATALOGUE_COLUMNS = (
    "datasetID",
    "title",
    "cdm_data_type",
    "minLongitude",
    "maxLongitude",
    "minLatitude",
    "maxLatitude",
    "minTime",
    "maxTime",
)


class BBox(NamedTuple):
    """A longitude/latitude box in degrees."""

    west: float
    south: float
    east: float
    north: float


@dataclass(frozen=True)
class FetchConfig:
    """How hard to try: timeouts, retries, parallelism."""

    connect_timeout_s: float = 10.0
    """Seconds to wait for a connection."""
    read_timeout_s: float = 120.0
    """Seconds to wait for the next bytes of a reply (ERDDAP can think for a while before it answers)."""
    retries: int = 3
    """Further tries after the first, on transient failures."""
    backoff_s: float = 0.5
    """First back-off; doubles after each failed try."""
    workers: int = 4
    """Datasets fetched at the same time."""
    progress: bool = True
    """Show a progress bar on stderr."""


class CatalogEntry(NamedTuple):
    """One dataset found in a server's catalogue."""

    dataset_id: str
    title: str = ""
    min_time: pd.Timestamp | None = None
    max_time: pd.Timestamp | None = None


class DatasetRequest(NamedTuple):
    """One tabledap download: the dataset, the variables asked for and the URL erddapy built."""

    dataset_id: str
    variables: tuple[str, ...]
    url: str


class FetchFailure(NamedTuple):
    """A dataset that did not land, and why."""

    dataset_id: str
    reason: str


@dataclass
class FetchReport:
    """The outcome of one fetch run."""

    server: str
    found: int = 0
    fetched: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[FetchFailure] = field(default_factory=list)
    rows: int = 0


class TransientError(Exception):
    """A failure worth another try (5xx, 429, connection, timeout, truncated body)."""


class PermanentError(Exception):
    """A failure another try will not fix (4xx other than 429)."""


def resolve_server(name_or_url: str) -> str:
    """A preset name or an ERDDAP URL -> the server URL without a trailing slash."""
    if name_or_url in SERVERS:
        return SERVERS[name_or_url]
    if name_or_url.startswith(("http://", "https://")):
        return name_or_url.rstrip("/")
    raise UsageError(f"unknown server {name_or_url!r}; use one of {', '.join(SERVERS)} or an ERDDAP URL")


def _erddap(server: str, dataset_id: str, variables: Sequence[str], constraints: dict[str, Any]) -> str:
    """The quoted tabledap ``.csvp`` URL, built by erddapy's URL functions (no server-list lookup)."""
    from erddapy.core.url import get_download_url, quote_url

    url = get_download_url(
        server,
        dataset_id=dataset_id,
        protocol="tabledap",
        variables=list(variables),
        response="csvp",
        constraints=constraints or None,
    )
    return quote_url(url)


class ErddapHttp:
    """An httpx client with the retry policy of :class:`FetchConfig`."""

    def __init__(self, config: FetchConfig, transport: httpx.BaseTransport | None = None) -> None:
        self.config = config
        timeout = httpx.Timeout(config.read_timeout_s, connect=config.connect_timeout_s)
        self.client = httpx.Client(timeout=timeout, follow_redirects=True, transport=transport)
        self.cancelled = threading.Event()
        """Set to make every request in flight stop at its next chunk (Ctrl-C)."""

    def close(self) -> None:
        """Close the connections."""
        self.client.close()

    def _once(self, url: str, sink: io.RawIOBase | io.BufferedIOBase) -> int:
        try:
            with self.client.stream("GET", url) as r:
                if r.status_code >= 500 or r.status_code == 429:
                    raise TransientError(f"HTTP {r.status_code}")
                if r.status_code >= 400:
                    r.read()
                    raise PermanentError(f"HTTP {r.status_code}: {_erddap_message(r.text)}")
                n = 0
                for chunk in r.iter_bytes():
                    if self.cancelled.is_set():
                        raise PermanentError("cancelled")
                    sink.write(chunk)
                    n += len(chunk)
                return n
        except httpx.TimeoutException as err:
            raise TransientError(f"timed out ({type(err).__name__})") from err
        except httpx.RemoteProtocolError as err:
            raise TransientError(f"reply cut short ({err})") from err
        except httpx.TransportError as err:
            raise TransientError(f"connection failed ({err or type(err).__name__})") from err

    def get(self, url: str) -> bytes:
        """GET ``url`` with retries; the whole body."""
        buf = io.BytesIO()

        def once() -> int:
            buf.seek(0)
            buf.truncate()
            return self._once(url, buf)

        self._retrying(url, once)
        return buf.getvalue()

    def download(self, url: str, dest: Path) -> int:
        """GET ``url`` with retries, streaming the body into ``dest``; returns the bytes written."""

        def once() -> int:
            with dest.open("wb") as f:
                return self._once(url, f)

        return self._retrying(url, once)

    def _retrying(self, url: str, once: Callable[[], int]) -> int:
        delay, last = self.config.backoff_s, ""
        for attempt in range(self.config.retries + 1):
            if self.cancelled.is_set():
                raise PermanentError("cancelled")
            try:
                return once()
            except TransientError as err:
                last = str(err)
                log.info("try %d of %s failed: %s", attempt + 1, url, last)
                if attempt < self.config.retries:
                    time.sleep(delay)
                    delay *= 2
        raise TransientError(f"{last} (after {self.config.retries + 1} tries)")


def _erddap_message(text: str) -> str:
    """The useful line of an ERDDAP error page (``message="..."``), else the first line."""
    for line in text.splitlines():
        if "message=" in line:
            return line.split("message=", 1)[1].strip().strip('";')
    return (text.strip().splitlines() or [""])[0][:200]


def _time(value: Any) -> pd.Timestamp | None:
    t = pd.to_datetime(value, utc=True, errors="coerce")
    return None if pd.isna(t) else t


def search_catalogue(
    http: ErddapHttp, server: str, start: str, end: str, bbox: BBox | None = None, search: str | None = None
) -> list[CatalogEntry]:
    """Trajectory datasets of ``server``'s ``allDatasets`` overlapping the dates and box (and ``search``)."""
    from erddapy.core.url import parse_dates

    cons: dict[str, Any] = {
        "maxTime>=": parse_dates(start),
        "minTime<=": parse_dates(end),
        "cdm_data_type=~": "Trajectory.*",
    }
    if bbox is not None:
        cons.update(
            {
                "maxLongitude>=": bbox.west,
                "minLongitude<=": bbox.east,
                "maxLatitude>=": bbox.south,
                "minLatitude<=": bbox.north,
            }
        )
    table = pd.read_csv(io.BytesIO(http.get(_erddap(server, "allDatasets", CATALOGUE_COLUMNS, cons))))
    table.columns = [c.split(" (")[0] for c in table.columns]
    entries = [
        CatalogEntry(str(r.datasetID), str(r.title), _time(r.minTime), _time(r.maxTime))
        for r in table.itertuples()
        if str(r.datasetID) != "allDatasets"
    ]
    if search:
        from erddapy.core.url import get_search_url

        search_url = get_search_url(server, response="csv", search_for=search, min_time=start, max_time=end)
        try:
            found = pd.read_csv(io.BytesIO(http.get(search_url)))
        except PermanentError as err:
            if "404" not in str(err):
                raise
            return []  # ERDDAP answers 404 when nothing matches
        wanted = set(found["Dataset ID"].astype(str))
        entries = [e for e in entries if e.dataset_id in wanted]
    return entries


def dataset_variables(http: ErddapHttp, server: str, dataset_id: str) -> list[str]:
    """Variable names of one dataset, from its ERDDAP info page."""
    from erddapy.core.url import get_info_url

    info = pd.read_csv(io.BytesIO(http.get(get_info_url(server, dataset_id, "csv"))))
    return info.loc[info["Row Type"] == "variable", "Variable Name"].astype(str).tolist()


def choose_variables(available: Sequence[str], sensors: Sequence[str] = SENSOR_VARIABLES) -> tuple[str, ...]:
    """Time, position, depth (else pressure), profile_id and the wanted sensors the dataset has, sorted."""
    have = set(available)
    missing = {"time", "latitude", "longitude"} - have
    if missing:
        raise PermanentError(f"dataset lacks {', '.join(sorted(missing))}")
    if not have & set(sensors):
        raise PermanentError(f"dataset has none of {', '.join(sensors)}")
    vertical = "depth" if "depth" in have else "pressure" if "pressure" in have else None
    if vertical is None:
        raise PermanentError("dataset has neither depth nor pressure")
    chosen = {"time", "latitude", "longitude", vertical, *(have & set(sensors))}
    if "profile_id" in have:
        chosen.add("profile_id")
    return tuple(sorted(chosen))


def build_request(
    server: str,
    dataset_id: str,
    variables: Sequence[str],
    *,
    start: str | None = None,
    end: str | None = None,
    bbox: BBox | None = None,
    entry: CatalogEntry | None = None,
) -> DatasetRequest:
    """The tabledap request for one dataset.

    Time bounds are left out when the catalogue shows that the dataset lies inside them.
    """
    cons: dict[str, Any] = {}
    inside = (
        entry is not None
        and entry.min_time is not None
        and entry.max_time is not None
        and start is not None
        and end is not None
        and entry.min_time >= _time(start)
        and entry.max_time <= _time(end)
    )
    if not inside:
        if start is not None:
            cons["time>="] = start
        if end is not None:
            cons["time<="] = end
    if bbox is not None:
        cons.update(
            {
                "longitude>=": bbox.west,
                "longitude<=": bbox.east,
                "latitude>=": bbox.south,
                "latitude<=": bbox.north,
            }
        )
    return DatasetRequest(dataset_id, tuple(variables), _erddap(server, dataset_id, variables, cons))


def fetch_dataset(
    http: ErddapHttp,
    store: CorpusStore,
    server: str,
    request: DatasetRequest,
    quality: QualityConfig | None = None,
) -> int:
    """Download one dataset into the store's temp area, read and clean it, land it; returns rows kept."""
    from rlpomcp.data.readers import read_erddap_csv
    from rlpomcp.data.store import land_trajectory

    tmp = store.tmp_path(request.dataset_id, ".csvp")
    try:
        http.download(request.url, tmp)
        traj = read_erddap_csv(tmp, dataset_id=request.dataset_id)
        entry = land_trajectory(store, traj, server=server, source=request.url, config=quality)
    finally:
        tmp.unlink(missing_ok=True)
    return entry.rows


def _one(
    http: ErddapHttp,
    store: CorpusStore,
    server: str,
    entry: CatalogEntry,
    sensors: Sequence[str],
    start: str | None,
    end: str | None,
    bbox: BBox | None,
    quality: QualityConfig | None,
) -> int:
    variables = choose_variables(dataset_variables(http, server, entry.dataset_id), sensors)
    req = build_request(server, entry.dataset_id, variables, start=start, end=end, bbox=bbox, entry=entry)
    return fetch_dataset(http, store, server, req, quality)


def fetch_corpus(
    server: str,
    store: CorpusStore,
    *,
    start: str = PAPER_START,
    end: str = PAPER_END,
    bbox: BBox | None = None,
    sensors: Sequence[str] = SENSOR_VARIABLES,
    datasets: Sequence[str] | None = None,
    search: str | None = None,
    config: FetchConfig | None = None,
    quality: QualityConfig | None = None,
    transport: httpx.BaseTransport | None = None,
) -> FetchReport:
    """Search ``server``'s catalogue (or take ``datasets``) and land every dataset not already whole.

    Raises :class:`~rlpomcp.errors.FetchError` when the catalogue cannot be read: then nothing was
    written. Per-dataset failures are collected in the report while the other datasets land.
    """
    from tqdm import tqdm

    cfg = config or FetchConfig()
    url = resolve_server(server)
    http = ErddapHttp(cfg, transport)
    report = FetchReport(server=url)
    try:
        if datasets:
            entries = [CatalogEntry(d) for d in datasets]
        else:
            try:
                entries = search_catalogue(http, url, start, end, bbox, search)
            except (TransientError, PermanentError, ValueError, KeyError) as err:
                msg = f"could not reach the ERDDAP server {url} ({err}); nothing was written"
                raise FetchError(msg) from err
        report.found = len(entries)
        manifest = store.load_manifest()
        todo = []
        for e in entries:
            known = manifest.datasets.get(e.dataset_id)
            if known is not None and store.entry_problem(known) is None:
                report.skipped.append(e.dataset_id)
            else:
                todo.append(e)
        if todo:
            store.clean_tmp()
        pool = ThreadPoolExecutor(max_workers=max(1, cfg.workers))
        futures = {
            pool.submit(_one, http, store, url, e, sensors, start, end, bbox, quality): e for e in todo
        }
        bar = tqdm(total=len(todo), desc="datasets", unit="ds", disable=not cfg.progress or not todo)
        try:
            for fut in as_completed(futures):
                ds = futures[fut].dataset_id
                try:
                    report.rows += fut.result()
                    report.fetched.append(ds)
                except Exception as err:  # noqa: BLE001 - every failure is reported, the rest still land
                    report.failed.append(FetchFailure(ds, f"{type(err).__name__}: {err}"))
                    log.info("dataset %s failed: %s", ds, err)
                bar.update(1)
        except BaseException:
            http.cancelled.set()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            bar.close()
        pool.shutdown(wait=True)
    finally:
        http.close()
    report.fetched.sort()
    report.failed.sort()
    return report
