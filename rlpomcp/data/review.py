"""The person's review of the corpus: re-judge every dataset, honour the reject list, draw a contact sheet.

``rlpomcp data review --out sheet.png`` draws each stored track (longitude/latitude, coloured by
time) in a grid, kept tracks framed green and rejected ones red with the reason, so a person can
check the automated filter at a glance; ids they add to the store's ``reject.txt`` are then rejected
by the filter too, and removing them lets the thresholds decide again.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict
from pathlib import Path

from rlpomcp.data.quality import (
    QualityConfig,
    QualityVerdict,
    assess,
    honour_reject_list,
    read_reject_list,
    write_reject_list,
)
from rlpomcp.data.store import CorpusStore, Manifest, ManifestEntry

log = logging.getLogger(__name__)


def current_verdict(
    store: CorpusStore, entry: ManifestEntry, reject: dict[str, str] | None = None
) -> QualityVerdict:
    """``entry``'s stored verdict re-decided against the reject list as it is now on disk."""
    reject = read_reject_list(store.reject_path) if reject is None else reject
    stored = QualityVerdict.from_dict(entry.quality) if entry.quality else QualityVerdict(kept=True)
    return honour_reject_list(stored, entry.dataset_id, reject)


def kept_ids(store: CorpusStore) -> list[str]:
    """Datasets the filter keeps now (thresholds as stored, reject list as on disk), sorted."""
    reject = read_reject_list(store.reject_path)
    return [e.dataset_id for e in store.entries() if current_verdict(store, e, reject).kept]


def edit_reject_list(
    store: CorpusStore, reject: dict[str, str] | None = None, accept: list[str] | None = None
) -> dict[str, str]:
    """Add ``reject`` (id -> reason) to and drop ``accept`` ids from the store's reject list; returns it."""
    entries = read_reject_list(store.reject_path)
    entries.update(reject or {})
    for ds in accept or []:
        entries.pop(ds, None)
    store.root.mkdir(parents=True, exist_ok=True)
    write_reject_list(store.reject_path, entries)
    return entries


def rejudge(store: CorpusStore, config: QualityConfig | None = None) -> Manifest:
    """Re-measure every stored table with ``config`` and the reject list; record verdicts and config."""
    cfg = config or QualityConfig()
    reject = read_reject_list(store.reject_path)
    verdicts = {
        e.dataset_id: assess(
            store.read_table(e.dataset_id), cfg, dataset_id=e.dataset_id, reject_list=reject
        ).to_dict()
        for e in store.entries()
    }

    def change(manifest: Manifest) -> None:
        for ds, verdict in verdicts.items():
            if ds in manifest.datasets:
                manifest.datasets[ds].quality = verdict
        manifest.quality_config = asdict(cfg)

    return store.update_manifest(change)


def contact_sheet(store: CorpusStore, out: Path, *, columns: int = 6, max_tracks: int = 240) -> Path:
    """Draw every stored track (kept first, then rejected) into one PNG; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reject = read_reject_list(store.reject_path)
    judged = [(e, current_verdict(store, e, reject)) for e in store.entries()]
    judged.sort(key=lambda ev: (not ev[1].kept, ev[0].dataset_id))
    if len(judged) > max_tracks:
        log.warning("contact sheet shows the first %d of %d datasets", max_tracks, len(judged))
        judged = judged[:max_tracks]
    n = max(1, len(judged))
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, (entry, verdict) in zip(axes.flat, judged, strict=False):
        table = store.read_table(entry.dataset_id)
        step = max(1, len(table) // 4000)
        t = table.iloc[::step]
        ax.set_axis_on()
        ax.scatter(t["longitude"], t["latitude"], c=range(len(t)), s=1, cmap="viridis")
        colour = "tab:green" if verdict.kept else "tab:red"
        for spine in ax.spines.values():
            spine.set_edgecolor(colour)
            spine.set_linewidth(2.5)
        label = "kept" if verdict.kept else "rejected: " + "; ".join(verdict.reasons)
        ax.set_title(f"{entry.dataset_id}\n{entry.rows} rows, {entry.time_start[:10]}", fontsize=7)
        ax.set_xlabel(label[:60], fontsize=6, color=colour)
        ax.tick_params(labelsize=5)
    if not judged:
        axes.flat[0].text(0.5, 0.5, "the store is empty", ha="center", va="center")
    fig.suptitle(
        f"{store.root}: {sum(v.kept for _, v in judged)} kept, "
        f"{sum(not v.kept for _, v in judged)} rejected (green kept, red rejected)",
        fontsize=9,
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
