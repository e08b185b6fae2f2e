"""The corpus the scenarios read: the store's kept datasets, the embedded default and the split.

:func:`corpus_trajectories` is the one seam between the data layer and the scenarios. It reads the
corpus store (:func:`~rlpomcp.data.store.default_store_path`); on first use it builds the shipped real
data into the store (the **embedded default corpus**: the IOOS Glider DAC reply of ``whoi_406``, the
VOTO glider Smilla and the Seaglider SG542 dives), so a fresh clone has a corpus without a network.
Only datasets the quality filter keeps (thresholds and the person's reject list) are returned.

**The split** is recorded in the manifest for :data:`DEFAULT_SPLIT_SEED`, per variable, by the rule
the scenarios apply (:func:`rlpomcp.scenarios.common.plan_split`): with two or more carriers, the
sorted dataset ids are permuted by ``numpy.random.default_rng(seed)`` and the first
``max(1, round(test_fraction * n))`` are held out; with one, its rows are cut into ``time_blocks``
blocks and block ``rng.integers(time_blocks)`` is held out.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from rlpomcp.data.clean import VARIABLES
from rlpomcp.data.readers import Trajectory, read_seaglider_nc, read_trajectory
from rlpomcp.data.review import kept_ids
from rlpomcp.data.store import CorpusStore, ManifestEntry, default_store_path, land_trajectory
from rlpomcp.errors import UsageError

log = logging.getLogger(__name__)

#: Folder of the shipped glider files.
ASSETS = Path(__file__).resolve().parent.parent / "assets" / "glider"
#: The shipped files (a folder is a Seaglider deployment of per-dive files).
SHIPPED = ("whoi_406-20160902T1700.csvp.gz", "voto_nrt.nc", "sg542")
#: The embedded default corpus: (dataset id as the readers name it, shipped file).
EMBEDDED: tuple[tuple[str, str], ...] = tuple(
    zip(("whoi_406-20160902T1700", "Smilla77-20221208T1145", "SG542"), SHIPPED, strict=True)
)
EMBEDDED_SERVER = "embedded"
DEFAULT_SPLIT_SEED = 0
DEFAULT_TEST_FRACTION = 0.2
DEFAULT_TIME_BLOCKS = 5

_cache: dict[Path, tuple[tuple, list[Trajectory]]] = {}


def ensure_default_corpus(store: CorpusStore) -> list[str]:
    """Build the shipped datasets the store lacks (or holds damaged) into it; returns the ids added."""
    manifest = store.load_manifest()
    missing = [(ds, rel) for ds, rel in EMBEDDED
               if ds not in manifest.datasets or store.entry_problem(manifest.datasets[ds], rehash=False)]
    for ds, rel in missing:
        traj = read_trajectory(ASSETS / rel)
        land_trajectory(store, traj, server=EMBEDDED_SERVER, source=f"rlpomcp/assets/glider/{rel}",
                        dataset_id=ds)
    if missing or not manifest.split:
        record_split(store)
    return [ds for ds, _ in missing]


def _group(paths: Sequence[Path]) -> list[list[Path]]:
    """Seaglider dive files of one glider (same folder, same ``p<NNN>`` prefix) go together."""
    groups: dict[tuple[Path, str], list[Path]] = defaultdict(list)
    singles: list[list[Path]] = []
    for p in paths:
        if not p.exists():
            raise UsageError(f"{p}: no such file or folder")
        if p.is_file():
            with p.open("rb") as f:
                if f.read(3) == b"CDF":
                    groups[(p.parent.resolve(), p.stem[:4])].append(p)
                    continue
        singles.append([p])
    return singles + [sorted(g) for g in groups.values()]


def ingest_paths(
    store: CorpusStore, paths: Sequence[Path | str], server: str = "local"
) -> list[ManifestEntry]:
    """Read local files with the readers, judge them and land them in ``store`` (Seaglider dives merged)."""
    entries = []
    for group in _group([Path(p) for p in paths]):
        traj = read_seaglider_nc(group) if len(group) > 1 else read_trajectory(group[0])
        source = ";".join(str(p.resolve()) for p in group)
        entries.append(land_trajectory(store, traj, server=server, source=source))
    record_split(store)
    return entries


def split_variable(
    carriers: Sequence[tuple[str, int]], seed: int = DEFAULT_SPLIT_SEED,
    test_fraction: float = DEFAULT_TEST_FRACTION, time_blocks: int = DEFAULT_TIME_BLOCKS,
) -> dict[str, Any]:
    """The split of one variable's carriers, given as ``(dataset id, rows)`` (see the module docstring)."""
    carriers = sorted(carriers)
    rng = np.random.default_rng(seed)
    if len(carriers) >= 2:
        order = rng.permutation(len(carriers))
        n_test = max(1, round(test_fraction * len(carriers)))
        return {"mode": "deployment", "test": sorted(carriers[i][0] for i in order[:n_test]),
                "train": sorted(carriers[i][0] for i in order[n_test:])}
    if not carriers:
        return {"mode": "none", "train": [], "test": []}
    (ds, rows), = carriers
    edges = np.linspace(0, rows, time_blocks + 1).astype(int)
    b = int(rng.integers(time_blocks))
    return {"mode": "time-blocks", "train": [ds], "test": [ds],
            "held_out_rows": [int(edges[b]), int(edges[b + 1])]}


def record_split(
    store: CorpusStore, seed: int = DEFAULT_SPLIT_SEED, test_fraction: float = DEFAULT_TEST_FRACTION,
    time_blocks: int = DEFAULT_TIME_BLOCKS,
) -> dict[str, Any]:
    """Compute the split of the kept datasets and record it in the manifest."""
    kept = set(kept_ids(store))
    entries = [e for e in store.entries() if e.dataset_id in kept]
    split = {"seed": seed, "test_fraction": test_fraction, "time_blocks": time_blocks, "variables": {
        v: split_variable([(e.dataset_id, e.rows) for e in entries if v in e.variables], seed, test_fraction,
                          time_blocks) for v in VARIABLES}}

    def change(manifest) -> None:  # noqa: ANN001
        manifest.split = split

    store.update_manifest(change)
    return split


def dataset_split(store: CorpusStore, variable: str = "temperature") -> dict[str, str]:
    """Dataset id -> ``train``, ``test`` or ``blocks`` (one carrier: time blocks) for ``variable``."""
    plan = store.load_manifest().split.get("variables", {}).get(variable, {})
    if plan.get("mode") == "time-blocks":
        return {ds: "blocks" for ds in plan["train"]}
    return {**{ds: "train" for ds in plan.get("train", [])}, **{ds: "test" for ds in plan.get("test", [])}}


@lru_cache(maxsize=1)
def _read_shipped() -> tuple[Trajectory, ...]:
    out = []
    for ds, rel in EMBEDDED:
        traj = read_trajectory(ASSETS / rel)
        out.append(traj if traj.id == ds else Trajectory(ds, traj.table, traj.units, traj.source,
                                                          traj.cleaning, traj.attrs))
    return tuple(out)


def corpus_trajectories() -> list[Trajectory]:
    """Every kept trajectory of the default store (the embedded corpus built into it on first use)."""
    store = CorpusStore(default_store_path())
    try:
        ensure_default_corpus(store)
    except OSError as err:
        log.warning("cannot write the corpus store %s (%s); using the shipped data only", store.root, err)
        return list(_read_shipped())
    key = tuple((st.st_mtime_ns, st.st_size) if p.exists() and (st := p.stat()) else (0, 0)
                for p in (store.manifest_path, store.reject_path))
    cached = _cache.get(store.root)
    if cached is not None and cached[0] == key:
        return list(cached[1])
    trajs = [store.read(ds) for ds in kept_ids(store)]
    _cache[store.root] = (key, trajs)
    return list(trajs)
