"""The corpus the scenarios read: the store's kept datasets, the embedded default and the split.

:func:`corpus_trajectories` is the one seam between the data layer and the scenarios. It reads the corpus
store (:func:`~rlpomcp.data.store.default_store_path`), building the embedded default corpus
(``rlpomcp/assets/glider/corpus/``) into it on first use, and yields, one at a time, the datasets the
quality filter keeps. :func:`corpus_order` orders the window pools by each deployment's ``generation`` in
``index.json``. The split is :mod:`rlpomcp.data.split`'s; :data:`PINNED` pins the shipped held-out
deployments. :func:`ingest_paths` lands new files without losing data silently: an existing id is refused
unless ``replace``, ``as_id`` or ``append`` is given, and one unreadable file is reported while the rest
land. More: docs/design/data.md ("The corpus")."""

from __future__ import annotations

import json
import logging
import os
import re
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
#: The CLI's ``split_seed`` column; the split itself does not depend on a seed.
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

    def pin(m: Manifest) -> None:  # a shipped pin applies to a shipped dataset not yet in the store
        pinned = m.split.setdefault("pinned", {})
        for ds, p in PINNED.items():
            if ds not in pinned and ds not in m.datasets:
                pinned[ds] = dict(p)

    if any(ds not in manifest.split.get("pinned", {}) and ds not in manifest.datasets for ds in PINNED) or (
        "pinned" not in manifest.split
    ):
        manifest = store.update_manifest(pin)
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
    landed = 0
    for ds in list(missing):
        traj = read_embedded(ds)
        try:
            land_trajectory(store, traj, server=EMBEDDED_SERVER, source=traj.source, dataset_id=ds)
            landed += 1
        except DataError as err:  # its rows are already in the store under a person's own id
            log.warning("shipped dataset %s not landed: %s", ds, err)
            missing.remove(ds)
    if landed:
        note(f"landed {landed} deployment(s) in {time.monotonic() - start:.0f} s")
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
    """True for a file of a folder that is not a data file (a README, a PROVENANCE), or a defective
    file of a deployment whose other files landed: reported, not an error."""
    partial: bool = False
    """True when the file was read but some of its records were dropped (e.g. corrupt timestamps)."""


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


#: A copy's name as browsers and file managers make it: ``x (1).sbd``.
_COPY = re.compile(r" \(\d+\)(\.[^.]*)*$")


def _walk(folder: Path) -> list[Path]:
    """Files under ``folder`` (sub-folders too), sorted, hidden ones left out."""
    out = []
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            continue
        if p.is_dir():
            out.extend(_walk(p))
        elif p.is_file():
            out.append(p)
    return out


def _expand(paths: Sequence[Path]) -> tuple[list[tuple[Path, str]], list[IngestFailure]]:
    """``(file, format)`` of ``paths`` (a folder: every file under it, sorted); files of folders that are
    not data, sensor-list caches and byte-for-byte copies of an earlier file (``x (1).sbd``) are left
    out, the first two silently or as skipped, the copies as skipped."""
    from rlpomcp.data.readers import detect_format
    from rlpomcp.data.store import file_sha256

    files, skipped, seen = [], [], {}
    for p in paths:
        if not p.exists():
            raise UsageError(f"{p}: no such file or folder")
        given = not p.is_dir()
        for f in [p] if given else sorted(_walk(p), key=lambda q: (bool(_COPY.search(q.name)), q)):
            try:
                fmt = detect_format(f)
            except DataError as err:
                if given:
                    fmt = "unknown"
                else:
                    why = str(err).removeprefix(f"{f}: ")
                    ok = why.startswith("unknown format")
                    skipped.append(
                        IngestFailure(str(f), "not a glider data file" if ok else why, skipped=True)
                    )
                    continue
            if fmt == "slocum-cache":
                continue
            digest = file_sha256(f)
            if digest in seen:
                skipped.append(
                    IngestFailure(str(f), f"the same bytes as {seen[digest]} (a duplicate copy)", True)
                )
                continue
            seen[digest] = f.name
            files.append((f, fmt))
    return files, skipped


def _read_groups(
    paths: Sequence[Path], columns: dict[str, str] | None, cache_dir: Path | None = None
) -> tuple[dict[str, list[Trajectory]], list[IngestFailure]]:
    """Trajectories by reader id. Raw logs (Slocum, SeaExplorer) of one given path are read together,
    as one deployment; each other file is read alone."""
    from rlpomcp.data.readers import RAW_FORMATS, read_raw

    groups: dict[str, list[Trajectory]] = OrderedDict()
    failures: list[IngestFailure] = []
    for given in paths:
        files, skipped = _expand([given])
        failures.extend(skipped)
        raw: dict[str, list[Path]] = OrderedDict()
        for f, fmt in files:
            if fmt in RAW_FORMATS and not columns:
                raw.setdefault(fmt, []).append(f)
                continue
            try:
                traj = read_trajectory(f, columns=columns)
            except (DataError, UsageError) as err:
                failures.append(IngestFailure(str(f), str(err)))
                continue
            groups.setdefault(traj.id, []).append(traj)
        for fmt, group in raw.items():
            try:
                read = read_raw(fmt, group, cache_dir=cache_dir)
            except (DataError, UsageError) as err:
                failures.append(IngestFailure(str(given), str(err)))
                continue
            for p in read.problems:
                failures.append(IngestFailure(p.path, p.problem, skipped=True, partial=not p.skipped))
            groups.setdefault(read.trajectory.id, []).append(read.trajectory)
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
    cache_dir: Path | None = None,
) -> tuple[list[IngestResult], list[IngestFailure]]:
    """Read local files (folders: every data file under them), merge those of one platform (same reader
    id: Seaglider dives, NGDAC profiles; a folder's Slocum or SeaExplorer logs are one deployment),
    judge and land them (module docstring's rules).

    ``held_out`` pins the landed dataset's side of the split (None: the hash rule decides);
    ``cache_dir`` is the Slocum sensor-list cache folder (default: found beside the files).
    """
    from rlpomcp.data.store import check_dataset_id

    if replace and append:
        raise UsageError("give --replace (overwrite) or --append (merge), not both")
    if as_id is not None:
        check_dataset_id(as_id, "--as")
    groups, failures = _read_groups([Path(p) for p in paths], columns, cache_dir)
    if as_id is not None and len(groups) > 1:
        raise UsageError(f"--as names one dataset, but the files hold {len(groups)}: {', '.join(groups)}")
    results = []
    existing = store.load_manifest().datasets
    for ident, parts in groups.items():
        ds = as_id if as_id is not None else ident
        try:
            check_dataset_id(ds, "the files' own dataset id")
        except UsageError as err:
            failures.append(
                IngestFailure(";".join(p.source for p in parts), f"{err}; name it with --as NEW_ID")
            )
            continue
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
            pinned_before = store.load_manifest().split.get("pinned", {}).get(ds)
            store.update_manifest(lambda m, ds=ds: _pin(m, ds, bool(held_out)))
        try:
            entry = land_trajectory(store, traj, server=server, source=traj.source, dataset_id=ds)
        except DataError as err:
            if held_out is not None:  # nothing landed: the pin made for it goes too
                store.update_manifest(lambda m, ds=ds, p=pinned_before: _unpin(m, ds, p))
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


def _unpin(manifest: Manifest, dataset_id: str, before: dict[str, Any] | None) -> None:
    pinned = manifest.split.setdefault("pinned", {})
    if before is None:
        pinned.pop(dataset_id, None)
    else:
        pinned[dataset_id] = before


def corpus_order(dataset_id: str) -> tuple[int, str]:
    """Sort key of a deployment in the window pools: ``(generation, id)``.

    The first shipped corpus (generation 1) and every dataset a person adds sort by id, as before;
    deployments shipped later (generation 2, ...) come after them, so that adding shipped deployments
    appends windows to each split and never renumbers an existing one.
    """
    meta = embedded_index().get(dataset_id)
    return (int(meta.get("generation", 1)) if meta else 1, dataset_id)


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
