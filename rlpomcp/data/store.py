"""The corpus store: one parquet file per dataset plus a manifest, built so that nothing is lost.

Layout of a store directory::

    manifest.json          every whole dataset: id, server, rows, variables, time range, bbox, sha256, ...
    datasets/<id>.parquet  one cleaned trajectory table per dataset
    reject.txt             the person's reject list (see :mod:`rlpomcp.data.quality`)
    .tmp/                  downloads and parquet files being written

A parquet file is written under ``.tmp/`` and renamed into ``datasets/`` only when whole; the manifest is
rewritten to a temporary file and moved over the old one with :func:`os.replace`. A dataset counts as
whole only when the manifest names it and its file's size and hash match, so a run killed at any point
leaves nothing half-written counted as whole, and a re-run re-fetches exactly what is not whole.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import threading
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import pandas as pd

from rlpomcp.data.quality import QualityConfig, assess, filter_rows, read_reject_list, rules_fingerprint
from rlpomcp.registry import load_dataclass
from rlpomcp.roots import STORE_ENV, store_path

if TYPE_CHECKING:
    from rlpomcp.data.readers import Trajectory

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

MANIFEST_VERSION = 1
ENV_STORE = STORE_ENV
#: What a dataset id may be: letters, digits, ``_ - .``, not starting with ``.``, 1 to 64 characters.
DATASET_ID_PATTERN = r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}"
_DATASET_ID = re.compile(DATASET_ID_PATTERN)


def check_dataset_id(dataset_id: str, what: str = "dataset id") -> str:
    """``dataset_id`` if it matches :data:`DATASET_ID_PATTERN`, else a one-line UsageError saying why.

    Ids name files and appear in window ids (``<dataset>/<variable>/<index>``): a ``/``, a leading
    ``.`` or a name longer than a file system allows would corrupt the store or those ids.
    """
    from rlpomcp.errors import UsageError

    if _DATASET_ID.fullmatch(dataset_id or ""):
        return dataset_id
    shown = dataset_id if len(dataset_id) <= 40 else dataset_id[:37] + "..."
    if not dataset_id:
        why = "it is empty"
    elif len(dataset_id) > 64:
        why = f"it has {len(dataset_id)} characters (at most 64)"
    elif dataset_id.startswith("."):
        why = "it starts with '.'"
    else:
        bad = sorted({c for c in dataset_id if not (c.isascii() and (c.isalnum() or c in "_-."))})
        why = "it holds " + " ".join(repr(c) for c in bad)
    raise UsageError(
        f"{what} {shown!r} is not allowed: {why}; use letters, digits, '_', '-' and '.', "
        "not starting with '.', at most 64 characters"
    )


def content_sha256(table: pd.DataFrame) -> str:
    """A hash of a table's rows: time (ms), position, depth and variables as float32, in canonical order.

    float32 is what the shipped corpus stores, so the same samples hash alike whether they came from
    the shipped parquet or from the original files read again. Shapes: ``table`` ``(rows, k)``.
    """
    import numpy as np

    from rlpomcp.data.clean import COORDS, VARIABLES

    h = hashlib.sha256()
    for c in (*COORDS, *VARIABLES):
        if c not in table.columns or (c in VARIABLES and not table[c].notna().any()):
            continue
        h.update(c.encode() + b"\0")
        if c == "time":
            t = pd.to_datetime(table[c], utc=True)
            ms = ((t - pd.Timestamp(0, tz="UTC")) // pd.Timedelta(1, "ms")).to_numpy(np.int64)
            h.update(ms.tobytes())
        else:
            h.update(table[c].to_numpy(np.float64).astype(np.float32).tobytes())
    return h.hexdigest()


def default_store_path() -> Path:
    """Where the store lives: ``$RLPOMCP_STORE``, else ``<project root>/corpus`` (:mod:`rlpomcp.roots`: the
    ``--root`` of the command, else the current directory)."""
    return store_path()


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def safe_name(dataset_id: str) -> str:
    """A file name for ``dataset_id`` (unsafe characters replaced, a short hash added if any were)."""
    clean = re.sub(r"[^A-Za-z0-9._-]", "_", dataset_id).strip(".") or "dataset"
    if clean != dataset_id:
        clean += "-" + hashlib.sha256(dataset_id.encode()).hexdigest()[:8]
    return clean


@dataclass
class ManifestEntry:
    """What the manifest says about one whole dataset."""

    dataset_id: str
    """Dataset id (the ERDDAP datasetID, or the file stem of an ingested file)."""
    server: str
    """ERDDAP server URL it came from, or ``local`` / ``embedded``."""
    source: str
    """The request URL or file it was read from."""
    file: str
    """Parquet file, relative to the store root."""
    rows: int
    """Rows in the parquet file (after cleaning)."""
    variables: list[str]
    """Variable columns beyond time, latitude, longitude, depth."""
    units: dict[str, str]
    """Units of each column."""
    time_start: str
    """First sample time, ISO 8601 UTC."""
    time_end: str
    """Last sample time, ISO 8601 UTC."""
    bbox: list[float]
    """``[west, south, east, north]`` in degrees."""
    sha256: str
    """Hex SHA-256 of the parquet file."""
    size: int
    """Size of the parquet file, bytes."""
    fetched_at: str
    """When it was written, ISO 8601 UTC."""
    quality: dict[str, Any] = field(default_factory=dict)
    """The quality verdict (:class:`~rlpomcp.data.quality.QualityVerdict` as a dict)."""
    cleaning: dict[str, Any] = field(default_factory=dict)
    """What the reader's cleaning dropped, as the reader reported it."""
    attrs: dict[str, str] = field(default_factory=dict)
    """Descriptive attributes the reader kept (title, platform...)."""
    held_out: bool | None = None
    """Its side of the split, decided when it first landed (:mod:`rlpomcp.data.split`), never rewritten."""
    held_out_why: str = ""
    """Why it is on that side (the pin or the hash fraction)."""
    rows_dropped: dict[str, int] = field(default_factory=dict)
    """Rows the quality row rules dropped when it landed, per rule."""
    content_sha256: str = ""
    """Hash of its rows (:func:`content_sha256`): a dataset with the same rows under another id is
    refused (empty: landed before it was recorded; computed when first needed)."""
    landed_with: str = ""
    """Fingerprint of the landing rules it went through (:func:`rlpomcp.data.quality.rules_fingerprint`;
    empty: landed before fingerprints were recorded). A shipped dataset landed by other rules is landed again
    (:func:`rlpomcp.data.corpus.ensure_default_corpus`), so an updated package never plans on a store
    built by older code."""

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ManifestEntry:
        """Build from a manifest dict; a key this version does not know is a UsageError, not dropped."""
        return load_dataclass(cls, d, f"manifest entry {d.get('dataset_id', '?')}")


class DuplicateError(Exception):
    """Raised by :meth:`CorpusStore.put` for rows that another dataset of the store already holds."""


class VerifyProblem(NamedTuple):
    """A dataset whose file does not match the manifest."""

    dataset_id: str
    problem: str


@dataclass
class Manifest:
    """The whole manifest: datasets by id and the recorded train/held-out split."""

    datasets: dict[str, ManifestEntry] = field(default_factory=dict)
    split: dict[str, Any] = field(default_factory=dict)
    """The train/held-out split by dataset: seed, held-out fraction and the ids of each side."""
    quality_config: dict[str, Any] = field(default_factory=dict)
    """The :class:`~rlpomcp.data.quality.QualityConfig` of the last ``data review`` (empty: defaults)."""
    version: int = MANIFEST_VERSION

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "version": self.version,
            "split": self.split,
            "quality_config": self.quality_config,
            "datasets": {k: asdict(v) for k, v in sorted(self.datasets.items())},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Manifest:
        """Inverse of :meth:`to_dict`."""
        return cls(
            datasets={k: ManifestEntry.from_dict(v) for k, v in d.get("datasets", {}).items()},
            split=dict(d.get("split", {})),
            quality_config=dict(d.get("quality_config", {})),
            version=int(d.get("version", MANIFEST_VERSION)),
        )


def _writer_alive(name: str) -> bool:
    """True when the process in a ``.tmp`` file name (``<id>.<pid>.<thread>[.suffix].part``,
    ``manifest.<pid>.<thread>.json``) still runs; this process counts as running."""
    found = re.findall(r"\.(\d+)\.(\d+)(?=\.|$)", name)
    if not found:
        return False
    pid = int(found[-1][0])
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _fsync_write(path: Path, data: bytes) -> None:
    with path.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


class CorpusStore:
    """A directory of per-dataset parquet files and their manifest (see the module docstring)."""

    _locks: dict[Path, threading.RLock] = {}

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root).expanduser()
        self.manifest_path = self.root / "manifest.json"
        self.data_dir = self.root / "datasets"
        self.tmp_dir = self.root / ".tmp"
        self.reject_path = self.root / "reject.txt"
        self._lock = self._locks.setdefault(self.root.resolve(), threading.RLock())

    def exists(self) -> bool:
        """True when the store has a manifest."""
        return self.manifest_path.is_file()

    def _ensure_dirs(self) -> None:
        for d in (self.root, self.data_dir, self.tmp_dir):
            d.mkdir(parents=True, exist_ok=True)

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the store's lock (threads of this process and, on POSIX, other processes)."""
        self._ensure_dirs()
        with self._lock, (self.root / ".lock").open("a") as fh:
            if fcntl is not None:
                fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                if fcntl is not None:
                    fcntl.flock(fh, fcntl.LOCK_UN)

    def load_manifest(self) -> Manifest:
        """The manifest on disk (empty when there is none yet)."""
        if not self.manifest_path.is_file():
            return Manifest()
        return Manifest.from_dict(json.loads(self.manifest_path.read_text(encoding="utf-8")))

    def _save_manifest(self, manifest: Manifest) -> None:
        tmp = self.tmp_dir / f"manifest.{os.getpid()}.{threading.get_ident()}.json"
        _fsync_write(tmp, (json.dumps(manifest.to_dict(), indent=1) + "\n").encode())
        os.replace(tmp, self.manifest_path)

    def update_manifest(self, change: Callable[[Manifest], None]) -> Manifest:
        """Load, apply ``change`` in place and save atomically, under the lock."""
        with self.locked():
            manifest = self.load_manifest()
            change(manifest)
            self._save_manifest(manifest)
            return manifest

    def tmp_path(self, dataset_id: str, suffix: str) -> Path:
        """A private temporary path for ``dataset_id`` inside the store (same filesystem as the data)."""
        self._ensure_dirs()
        return self.tmp_dir / f"{safe_name(dataset_id)}.{os.getpid()}.{threading.get_ident()}{suffix}.part"

    def clean_tmp(self) -> int:
        """Delete leftovers of interrupted runs; returns how many files went."""
        if not self.tmp_dir.is_dir():
            return 0
        n = 0
        with self.locked():
            for p in self.tmp_dir.iterdir():
                if p.is_file():
                    p.unlink(missing_ok=True)
                    n += 1
        return n

    def entry_problem(self, entry: ManifestEntry, *, rehash: bool = True) -> str | None:
        """Why ``entry``'s file is not whole (``None`` when it is)."""
        path = self.root / entry.file
        if not path.is_file():
            return "file missing"
        if path.stat().st_size != entry.size:
            return f"size {path.stat().st_size} != manifest {entry.size}"
        if rehash and file_sha256(path) != entry.sha256:
            return "sha256 differs from the manifest"
        return None

    def is_whole(self, dataset_id: str) -> bool:
        """True when the manifest names ``dataset_id`` and its file matches size and hash."""
        entry = self.load_manifest().datasets.get(dataset_id)
        return entry is not None and self.entry_problem(entry) is None

    def put(
        self,
        dataset_id: str,
        table: pd.DataFrame,
        *,
        server: str,
        source: str,
        units: dict[str, str],
        quality: dict[str, Any],
        cleaning: dict[str, Any] | None = None,
        attrs: dict[str, str] | None = None,
        rows_dropped: dict[str, int] | None = None,
        landed_with: str = "",
    ) -> ManifestEntry:
        """Write one dataset (temp file, fsync, rename) and record it in the manifest.

        Shapes:
            table: ``(rows, k)`` with ``time`` (UTC), ``latitude``, ``longitude`` and variable columns.
        """
        check_dataset_id(dataset_id)
        self._ensure_dirs()
        rel = f"datasets/{safe_name(dataset_id)}.parquet"
        content = content_sha256(table)
        tmp = self.tmp_path(dataset_id, ".parquet")
        table.reset_index(drop=True).to_parquet(tmp, index=False)
        with tmp.open("rb") as f:
            os.fsync(f.fileno())
        times = pd.to_datetime(table["time"], utc=True)
        base = {"time", "latitude", "longitude", "depth"}
        entry = ManifestEntry(
            dataset_id=dataset_id,
            server=server,
            source=source,
            file=rel,
            rows=len(table),
            variables=[c for c in table.columns if c not in base and table[c].notna().any()],
            units={k: str(v) for k, v in units.items()},
            time_start=times.min().isoformat(timespec="seconds") if len(table) else "",
            time_end=times.max().isoformat(timespec="seconds") if len(table) else "",
            bbox=[
                float(table["longitude"].min()),
                float(table["latitude"].min()),
                float(table["longitude"].max()),
                float(table["latitude"].max()),
            ],
            sha256=file_sha256(tmp),
            size=tmp.stat().st_size,
            fetched_at=datetime.now(UTC).isoformat(timespec="seconds"),
            quality=dict(quality),
            cleaning=dict(cleaning or {}),
            attrs=dict(attrs or {}),
            rows_dropped=dict(rows_dropped or {}),
            content_sha256=content,
            landed_with=landed_with,
        )

        def add(manifest: Manifest) -> None:
            from rlpomcp.data.split import decide, overlapping

            same = self._same_rows(manifest, content, dataset_id)
            if same is not None:
                tmp.unlink(missing_ok=True)
                raise DuplicateError(same)
            old = manifest.datasets.get(dataset_id)
            pinned = manifest.split.get("pinned") or {}
            twin = overlapping(entry, manifest.datasets)
            if old is not None and old.held_out is not None:
                entry.held_out, entry.held_out_why = old.held_out, old.held_out_why
            elif dataset_id not in pinned and twin is not None:
                entry.held_out = twin[1].held_out
                entry.held_out_why = f"overlaps {twin[0]} in time and place: same side as it"
            else:
                entry.held_out, entry.held_out_why = decide(dataset_id, pinned)
            os.replace(tmp, self.root / rel)
            manifest.datasets[dataset_id] = entry

        self.update_manifest(add)
        return entry

    def _same_rows(self, manifest: Manifest, content: str, dataset_id: str) -> str | None:
        """The id of another dataset of ``manifest`` whose rows hash to ``content`` (None if none).

        Entries landed before the hash was recorded get it computed from their file, and kept.
        """
        for e in manifest.datasets.values():
            if not e.content_sha256 and self.entry_problem(e, rehash=False) is None:
                e.content_sha256 = content_sha256(pd.read_parquet(self.root / e.file))
        return next(
            (
                ds
                for ds, e in sorted(manifest.datasets.items())
                if ds != dataset_id and e.content_sha256 == content
            ),
            None,
        )

    def entries(self) -> list[ManifestEntry]:
        """Every dataset of the manifest, sorted by id."""
        return [e for _, e in sorted(self.load_manifest().datasets.items())]

    def read_table(self, dataset_id: str) -> pd.DataFrame:
        """The stored table of ``dataset_id`` (KeyError if the manifest does not name it)."""
        entry = self.load_manifest().datasets[dataset_id]
        return pd.read_parquet(self.root / entry.file)

    def verify(self) -> list[VerifyProblem]:
        """Re-hash every file against the manifest; also name the orphans of unfinished writes
        (:meth:`orphans`)."""
        manifest = self.load_manifest()
        problems = [
            VerifyProblem(ds, why)
            for ds, e in sorted(manifest.datasets.items())
            if (why := self.entry_problem(e)) is not None
        ]
        for path, why in self.orphans(manifest):
            problems.append(VerifyProblem(path.stem if path.parent == self.data_dir else path.name, why))
        return problems

    def orphans(self, manifest: Manifest | None = None) -> list[tuple[Path, str]]:
        """Leftovers of writes that never finished: parquet files no manifest entry names, and files
        under ``.tmp/`` (a manifest or parquet being written) whose writing process is gone."""
        manifest = manifest or self.load_manifest()
        listed = {e.file for e in manifest.datasets.values()}
        out = []
        if self.data_dir.is_dir():
            for p in sorted(self.data_dir.glob("*.parquet")):
                if f"datasets/{p.name}" not in listed:
                    out.append((p, "file not in the manifest (an unfinished write?)"))
        if self.tmp_dir.is_dir():
            for p in sorted(self.tmp_dir.iterdir()):
                if p.is_file() and not _writer_alive(p.name):
                    out.append((p, "left in .tmp/ by a write that never finished"))
        return out

    def repair(self) -> list[tuple[Path, str]]:
        """Delete the orphans of :meth:`orphans` (under the lock); returns what went."""
        with self.locked():
            gone = self.orphans()
            for p, _ in gone:
                p.unlink(missing_ok=True)
        return gone

    def read(self, dataset_id: str) -> Trajectory:
        """The stored dataset as a :class:`~rlpomcp.data.readers.Trajectory` (KeyError if unknown)."""
        from rlpomcp.data.clean import CleaningReport
        from rlpomcp.data.readers import Trajectory

        entry = self.load_manifest().datasets[dataset_id]
        table = pd.read_parquet(self.root / entry.file)
        c = dict(entry.cleaning)
        c["blanked"] = tuple((str(v), int(n)) for v, n in c.get("blanked", ()))
        report = (
            CleaningReport(**c)
            if c.get("rows_in") is not None
            else CleaningReport(len(table), 0, 0, 0, len(table))
        )
        return Trajectory(dataset_id, table, dict(entry.units), entry.source, report, dict(entry.attrs))


def land_trajectory(
    store: CorpusStore,
    traj: Trajectory,
    *,
    server: str,
    source: str | None = None,
    dataset_id: str | None = None,
    config: QualityConfig | None = None,
) -> ManifestEntry:
    """Drop in-air / surface rows, judge ``traj`` with the quality filter (and the reject list), store it.

    Without ``config`` the thresholds are those recorded in the manifest by ``data review`` (else defaults).
    Its side of the split is decided on first landing and kept on a replace (:mod:`rlpomcp.data.split`).
    Rows that another dataset already holds are refused (DataError naming it): the same samples under
    two ids could land on both sides of the split.
    """
    from rlpomcp.errors import DataError

    ds = dataset_id or traj.id
    if config is None:
        config = QualityConfig(**store.load_manifest().quality_config)
    table, dropped = filter_rows(traj.table, config)
    if table.empty:
        raise DataError(
            f"{ds}: every row is shallower than {config.min_depth_m:g} m or has salinity below "
            f"{config.min_salinity:g} ({dropped}); is the glider in the water?"
        )
    verdict = assess(table, config, dataset_id=ds, reject_list=read_reject_list(store.reject_path))
    try:
        return store.put(
            ds,
            table,
            server=server,
            source=source or traj.source,
            units=traj.units,
            quality=verdict.to_dict(),
            cleaning=asdict(traj.cleaning),
            attrs=dict(traj.attrs),
            rows_dropped=dropped,
            landed_with=rules_fingerprint(),
        )
    except DuplicateError as dup:
        raise DataError(
            f"{ds}: its rows are those of dataset {dup.args[0]!r}, already in the store (same content "
            f"hash); nothing was written: the same samples under two ids could sit on both sides of the split"
        ) from None
