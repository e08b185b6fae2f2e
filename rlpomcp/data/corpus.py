"""The corpus the scenarios read: the store's kept datasets, the embedded default and the split.

:func:`corpus_trajectories` is the one seam between the data layer and the scenarios. It reads the
corpus store (:func:`~rlpomcp.data.store.default_store_path`); on first use it builds the shipped real
data into the store: the **embedded default corpus** of 13 real glider deployments
(``rlpomcp/assets/glider/corpus/``: the readers' tables as zstd parquet, ``index.json``, and each
deployment's PROVENANCE beside it), so a fresh clone has a corpus without a network. Only datasets the
quality filter keeps (thresholds and the person's reject list) are returned, one at a time: a corpus of
a thousand deployments is never all in memory.

**The split** is :mod:`rlpomcp.data.split`'s: per deployment, for every variable, decided when the
dataset lands and never moved. The shipped index pins SG542 as held out (see :data:`PINNED`).

**Ingest** (:func:`ingest_paths`) never loses data silently: an id already in the store is refused
unless ``replace`` (overwrite), ``as_id`` (land under another id) or ``append`` (merge the new rows
into the dataset of that id, e.g. more dives of the same glider) is given; one unreadable file is
reported and the rest land.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import time
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import pandas as pd

from rlpomcp.data.clean import CleaningReport, clean_table
from rlpomcp.data.quality import rules_fingerprint
from rlpomcp.data.readers import Trajectory, read_trajectory
from rlpomcp.data.review import kept_ids
from rlpomcp.data.split import build_record, check_not_trained_on, decide
from rlpomcp.data.store import CorpusStore, Manifest, ManifestEntry, default_store_path, land_trajectory
from rlpomcp.errors import DataError, UsageError
from rlpomcp.progress import note
from rlpomcp.roots import STORE_ENV

__all__ = ["check_not_trained_on", "corpus_trajectories", "ingest_paths", "split_record"]

log = logging.getLogger(__name__)

#: Folder of the shipped glider files (the three original files of the first corpus).
ASSETS = Path(__file__).resolve().parent.parent / "assets" / "glider"
#: Folder of the embedded corpus (parquet + index.json + PROVENANCE per deployment).
CORPUS_ASSETS = ASSETS / "corpus"
EMBEDDED_SERVER = "embedded"
#: Kept for the CLI's ``split_seed`` column: the split no longer depends on a seed.
DEFAULT_SPLIT_SEED = 0
#: Deployments the shipped corpus pins (id -> held out, why).
PINNED: dict[str, dict[str, Any]] = {
    "SG542": {"held_out": True, "why": "lake-chlorophyll's held-out chlorophyll source (15 windows); its "
              "CTD is held out with it so no SG542 row is ever trained on"},
}  # fmt: skip
#: Trajectories kept in memory at once by :func:`corpus_trajectories`.
CACHE_SIZE = 32


@lru_cache(maxsize=1)
def embedded_index() -> dict[str, dict[str, Any]]:
    """The shipped corpus index: dataset id -> file, sha256, rows, units, cleaning, attrs, provenance."""
    return json.loads((CORPUS_ASSETS / "index.json").read_text(encoding="utf-8"))


def embedded_ids() -> tuple[str, ...]:
    """Ids of the embedded default corpus, sorted."""
    return tuple(sorted(embedded_index()))


def read_embedded(dataset_id: str) -> Trajectory:
    """One shipped deployment as a trajectory (from its parquet file)."""
    meta = embedded_index()[dataset_id]
    table = pd.read_parquet(CORPUS_ASSETS / meta["file"])
    for c in table.columns:
        if c != "time":
            table[c] = table[c].astype("float64")
    c = dict(meta["cleaning"])
    c["blanked"] = tuple((str(v), int(n)) for v, n in c.get("blanked", ()))
    attrs = {**meta.get("attrs", {}), "provenance": f"rlpomcp/assets/glider/corpus/{meta['provenance']}"}
    return Trajectory(
        dataset_id,
        table,
        dict(meta["units"]),
        f"rlpomcp/assets/glider/corpus/{meta['file']}",
        CleaningReport(**c),
        attrs,
    )


def ensure_default_corpus(store: CorpusStore) -> list[str]:
    """Build the shipped datasets the store lacks, holds damaged, or holds as landed by other landing rules
    (an older rlpomcp) into it; returns the ids (re)built."""
    manifest = store.load_manifest()
    if "pinned" not in manifest.split:
        store.update_manifest(lambda m: m.split.setdefault("pinned", dict(PINNED)))
    rules = rules_fingerprint()

    def needs_landing(entry: ManifestEntry | None) -> bool:
        if entry is None or store.entry_problem(entry, rehash=False):
            return True
        return entry.server == EMBEDDED_SERVER and entry.landed_with != rules

    missing = [ds for ds in embedded_ids() if needs_landing(manifest.datasets.get(ds))]
    if missing:
        note(
            f"landing the shipped corpus into {store.root} ({len(missing)} deployment(s); once per store, "
            f"${STORE_ENV} or --root picks another) ..."
        )
    start = time.monotonic()
    for ds in missing:
        traj = read_embedded(ds)
        land_trajectory(store, traj, server=EMBEDDED_SERVER, source=traj.source, dataset_id=ds)
    if missing:
        note(f"landed {len(missing)} deployment(s) in {time.monotonic() - start:.0f} s")
    if missing or any(e.held_out is None for e in manifest.datasets.values()):
        record_split(store)
    return missing


@dataclass(frozen=True)
class IngestResult:
    """What one ingested group of files became."""

    entry: ManifestEntry
    action: str
    """``added``, ``replaced`` or ``appended``."""
    held_out_line: str
    """``held out: yes/no (why)``."""


@dataclass(frozen=True)
class IngestFailure:
    """A file (or group) that did not land, and why."""

    source: str
    reason: str
    skipped: bool = False
    """True for a file of a folder that is not a data file (a README, a PROVENANCE): not an error."""


def _merge(parts: Sequence[Trajectory], ident: str) -> Trajectory:
    """Trajectories of one platform as one (rows concatenated, re-cleaned, sorted)."""
    if len(parts) == 1:
        return parts[0]
    table = pd.concat([p.table for p in parts], ignore_index=True)
    source = ";".join(p.source for p in parts)
    table, again = clean_table(table, source)
    units = {**{k: v for p in reversed(parts) for k, v in p.units.items()}}
    blanked: dict[str, int] = {}
    for p in parts:
        for v, n in p.cleaning.blanked:
            blanked[v] = blanked.get(v, 0) + n
    rs = [p.cleaning for p in parts]
    report = CleaningReport(
        rows_in=sum(r.rows_in for r in rs),
        dropped_position=sum(r.dropped_position for r in rs),
        dropped_no_reading=sum(r.dropped_no_reading for r in rs),
        dropped_duplicate=sum(r.dropped_duplicate for r in rs) + again.dropped_duplicate,
        rows_out=len(table),
        blanked=tuple(blanked.items()),
    )
    return Trajectory(
        ident, table, {c: units.get(c, "1") for c in table.columns}, source, report, dict(parts[0].attrs)
    )


def _expand(paths: Sequence[Path]) -> tuple[list[Path], list[IngestFailure]]:
    """Files of ``paths`` (a folder: its files, sorted); files of folders that are not data are skipped."""
    from rlpomcp.data.readers import detect_format

    files, skipped = [], []
    for p in paths:
        if not p.exists():
            raise UsageError(f"{p}: no such file or folder")
        if not p.is_dir():
            files.append(p)
            continue
        for f in sorted(q for q in p.iterdir() if q.is_file() and not q.name.startswith(".")):
            try:
                detect_format(f)
                files.append(f)
            except DataError:
                skipped.append(IngestFailure(str(f), "not a glider data file", skipped=True))
    return files, skipped


def _read_groups(
    paths: Sequence[Path], columns: dict[str, str] | None
) -> tuple[dict[str, list[Trajectory]], list[IngestFailure]]:
    groups: dict[str, list[Trajectory]] = OrderedDict()
    files, failures = _expand(paths)
    for p in files:
        try:
            traj = read_trajectory(p, columns=columns)
        except (DataError, UsageError) as err:
            failures.append(IngestFailure(str(p), str(err)))
            continue
        groups.setdefault(traj.id, []).append(traj)
    return groups, failures


def ingest_paths(
    store: CorpusStore,
    paths: Sequence[Path | str],
    server: str = "local",
    *,
    replace: bool = False,
    as_id: str | None = None,
    append: bool = False,
    columns: dict[str, str] | None = None,
    held_out: bool | None = None,
) -> tuple[list[IngestResult], list[IngestFailure]]:
    """Read local files (folders: every data file in them), merge those of one platform (same reader
    id: Seaglider dives, NGDAC profiles), judge and land them (module docstring's rules).

    ``held_out`` pins the landed dataset's side of the split (None: the hash rule decides).
    """
    if replace and append:
        raise UsageError("give --replace (overwrite) or --append (merge), not both")
    groups, failures = _read_groups([Path(p) for p in paths], columns)
    if as_id is not None and len(groups) > 1:
        raise UsageError(f"--as names one dataset, but the files hold {len(groups)}: {', '.join(groups)}")
    results = []
    existing = store.load_manifest().datasets
    for ident, parts in groups.items():
        ds = as_id or ident
        traj = _merge(parts, ds)
        action = "added"
        if ds in existing:
            if append:
                old = store.read(ds)
                traj, action = _merge([old, traj], ds), "appended"
            elif replace:
                action = "replaced"
            else:
                failures.append(
                    IngestFailure(
                        traj.source,
                        f"dataset {ds!r} already exists in {store.root}; "
                        f"give --replace, --append (merge) or --as NEW_ID",
                    )
                )
                continue
        elif append:
            failures.append(IngestFailure(traj.source, f"--append: no dataset {ds!r} to append to"))
            continue
        if held_out is not None:
            if ds in existing and existing[ds].held_out not in (None, held_out):
                failures.append(
                    IngestFailure(
                        traj.source,
                        f"--held-out: {ds!r} is already on the other side "
                        "of the split, and a decided side never moves",
                    )
                )
                continue
            store.update_manifest(lambda m, ds=ds: _pin(m, ds, bool(held_out)))
        try:
            entry = land_trajectory(store, traj, server=server, source=traj.source, dataset_id=ds)
        except DataError as err:
            failures.append(IngestFailure(traj.source, str(err)))
            continue
        line = f"held out: {'yes' if entry.held_out else 'no'} ({entry.held_out_why})"
        results.append(IngestResult(entry, action, line))
    if results:
        record_split(store)
    return results, failures


def _pin(manifest: Manifest, dataset_id: str, held_out: bool) -> None:
    manifest.split.setdefault("pinned", {})[dataset_id] = {
        "held_out": held_out,
        "why": "by data ingest --held-out",
    }


def record_split(store: CorpusStore) -> dict[str, Any]:
    """Give every dataset without one its side (never changing a decided side); return the split record.

    The entries' ``held_out`` sides are the split's one copy (what the scenarios read); the manifest keeps
    only the pins beside them, and the record (per scenario and variable train / held-out lists and their
    fingerprint) is derived from the entries each time, never stored.
    """

    def change(manifest: Manifest) -> None:
        pinned = manifest.split.setdefault("pinned", {})
        for ds, e in manifest.datasets.items():
            if e.held_out is None:
                e.held_out, e.held_out_why = decide(ds, pinned)
        manifest.split = {"pinned": pinned}

    manifest = store.update_manifest(change)
    kept = set(kept_ids(store))
    carriers = {
        ds: (bool(e.held_out), tuple(e.variables)) for ds, e in manifest.datasets.items() if ds in kept
    }
    return {"pinned": manifest.split["pinned"], **build_record(carriers)}


def split_record(store: CorpusStore | None = None) -> dict[str, Any]:
    """The split of the (default) store as a JSON-ready dict: rule, per scenario/variable train and
    held-out dataset ids, fingerprint. Save it beside a checkpoint; see :func:`check_not_trained_on`."""
    store = store or CorpusStore(default_store_path())
    ensure_default_corpus(store)
    split = record_split(store)
    return {k: split[k] for k in ("version", "rule", "scenarios", "fingerprint")}


def dataset_split(store: CorpusStore, variable: str = "temperature") -> dict[str, str]:
    """Dataset id -> ``train`` or ``test`` (held out), for the datasets that carry ``variable``."""
    kept = set(kept_ids(store))
    return {
        e.dataset_id: ("test" if e.held_out else "train")
        for e in store.entries()
        if e.dataset_id in kept and (variable in e.variables or not variable)
    }


class CorpusView(Sequence):
    """The kept trajectories of a store, read one at a time (at most :data:`CACHE_SIZE` held)."""

    def __init__(self, store: CorpusStore, entries: list[ManifestEntry]) -> None:
        self.store = store
        self.entries = entries
        self.ids = [e.dataset_id for e in entries]

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, i):  # noqa: ANN001, ANN204 - Sequence protocol
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return _load(self.store.root, self.entries[i].dataset_id, self.entries[i].sha256)

    def __iter__(self) -> Iterator[Trajectory]:
        for i in range(len(self)):
            yield self[i]

    def get(self, dataset_id: str) -> Trajectory:
        """The trajectory of ``dataset_id`` (KeyError naming the kept ids if it is not one)."""
        try:
            return self[self.ids.index(dataset_id)]
        except ValueError:
            raise KeyError(dataset_id) from None


_loaded: OrderedDict[tuple[Path, str, str], Trajectory] = OrderedDict()


def _load(root: Path, dataset_id: str, sha: str) -> Trajectory:
    key = (root, dataset_id, sha)
    if key in _loaded:
        _loaded.move_to_end(key)
        return _loaded[key]
    traj = CorpusStore(root).read(dataset_id)
    _loaded[key] = traj
    while len(_loaded) > CACHE_SIZE:
        _loaded.popitem(last=False)
    return traj


def _usable_store() -> CorpusStore:
    """The default store with the embedded corpus in it; if it cannot be written, a private temporary
    store holding only the shipped data (with a warning)."""
    store = CorpusStore(default_store_path())
    try:
        ensure_default_corpus(store)
        return store
    except OSError as err:
        fallback = CorpusStore(Path(tempfile.gettempdir()) / f"rlpomcp-shipped-corpus-{os.getuid()}")
        log.warning(
            "cannot write the corpus store %s (%s); using the shipped data only (in %s)",
            store.root,
            err,
            fallback.root,
        )
        ensure_default_corpus(fallback)
        return fallback


def corpus_entries() -> list[ManifestEntry]:
    """Manifest entries of the kept datasets of the default store (embedded corpus built on first use)."""
    store = _usable_store()
    kept = set(kept_ids(store))
    return [e for e in store.entries() if e.dataset_id in kept]


def corpus_trajectories() -> CorpusView:
    """Every kept trajectory of the default store, as a lazy sequence (loaded when touched)."""
    store = _usable_store()
    kept = set(kept_ids(store))
    return CorpusView(store, [e for e in store.entries() if e.dataset_id in kept])
