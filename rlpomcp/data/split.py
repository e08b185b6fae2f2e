"""The train / held-out split: decided once per deployment, never moved by adding data.

:data:`SPLIT_RULE`: a deployment is held out when it is pinned (by the shipped corpus, or by ``data ingest
--held-out yes|no``), else when it overlaps a stored dataset in time and place (it takes that dataset's
side), else when ``sha256("rlpomcp-split-v1:" + dataset_id)`` as a fraction in [0, 1) is below
:data:`HELD_OUT_FRACTION`. The decision is made when the dataset first lands, recorded in its manifest
entry (``held_out``, ``held_out_why``), and holds for every variable and every scenario at once.
:func:`split_record` is the JSON-ready account that training saves beside a checkpoint;
:func:`check_not_trained_on` refuses a world whose deployment was on that record's training side.
More: docs/design/data.md ("The split")."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from rlpomcp.errors import UsageError

SPLIT_VERSION = 2
HASH_SALT = "rlpomcp-split-v1:"
HELD_OUT_FRACTION = 0.2
SPLIT_RULE = (
    f"per deployment, for every variable and scenario: held out if pinned in the manifest, else if "
    f"sha256('{HASH_SALT}' + dataset_id) as a fraction of 2**256 < {HELD_OUT_FRACTION}; decided when the "
    f"dataset first lands and never rewritten"
)
#: Scenario -> the variables it draws (the glider scenarios).
SCENARIO_VARIABLES = {
    "ocean-ctd": ("temperature", "salinity", "conductivity"),
    "lake-chlorophyll": ("chlorophyll",),
}


def hash_fraction(dataset_id: str) -> float:
    """``sha256(HASH_SALT + dataset_id)`` as a fraction in [0, 1) (only the id's own bytes matter)."""
    digest = hashlib.sha256((HASH_SALT + dataset_id).encode("utf-8")).hexdigest()
    return int(digest, 16) / 2.0**256


def decide(dataset_id: str, pinned: dict[str, dict[str, Any]] | None = None) -> tuple[bool, str]:
    """Held out or not, and why, for ``dataset_id`` (see the module docstring)."""
    pin = (pinned or {}).get(dataset_id)
    if pin is not None:
        return bool(pin["held_out"]), f"pinned: {pin.get('why', 'by a person')}"
    f = hash_fraction(dataset_id)
    side = "<" if f < HELD_OUT_FRACTION else ">="
    return f < HELD_OUT_FRACTION, f"hash rule: fraction {f:.3f} {side} {HELD_OUT_FRACTION}"


def overlapping(entry: Any, others: dict[str, Any]) -> tuple[str, Any] | None:
    """The first (by id) of ``others`` whose time range and bounding box both overlap ``entry``'s."""
    if not entry.time_start:
        return None
    w, s, e, n = entry.bbox
    for ds, o in sorted(others.items()):
        if ds == entry.dataset_id or o.held_out is None or not o.time_start:
            continue
        ow, os_, oe, on = o.bbox
        if (
            entry.time_start <= o.time_end
            and o.time_start <= entry.time_end
            and w <= oe
            and ow <= e
            and s <= on
            and os_ <= n
        ):
            return ds, o
    return None


def fingerprint(scenarios: dict[str, Any]) -> str:
    """A short hash of the per-scenario train / held-out lists (equal lists, equal fingerprint)."""
    return hashlib.sha256(json.dumps(scenarios, sort_keys=True).encode()).hexdigest()[:12]


def build_record(carriers: dict[str, tuple[bool, tuple[str, ...]]]) -> dict[str, Any]:
    """The split record from ``dataset id -> (held out, variables it carries)`` of the kept datasets."""
    scenarios: dict[str, dict[str, dict[str, list[str]]]] = {}
    for scenario, variables in SCENARIO_VARIABLES.items():
        scenarios[scenario] = {}
        for v in variables:
            ids = sorted(ds for ds, (_, vs) in carriers.items() if v in vs)
            scenarios[scenario][v] = {
                "train": [ds for ds in ids if not carriers[ds][0]],
                "test": [ds for ds in ids if carriers[ds][0]],
            }
    return {"version": SPLIT_VERSION, "rule": SPLIT_RULE, "scenarios": scenarios,
            "fingerprint": fingerprint(scenarios)}  # fmt: skip


def trained_ids(record: dict[str, Any]) -> set[str]:
    """Every dataset id on the training side of ``record``, any scenario, any variable."""
    try:
        return {ds for per_var in record["scenarios"].values() for side in per_var.values()
                for ds in side["train"]}  # fmt: skip
    except (KeyError, TypeError, AttributeError) as err:
        raise UsageError(f"not a split record (no scenarios/<variable>/train lists): {err}") from err


def check_not_trained_on(world: Any, record: dict[str, Any]) -> None:
    """Raise UsageError (one line) when ``world``'s deployment is in the training side of ``record``.

    ``world`` is a :class:`~rlpomcp.world.base.World` (its ``info`` names ``source_id`` and
    ``window_id``) or an ``info`` dict. Worlds without a corpus source (rasters, the light field) pass.
    """
    info = world if isinstance(world, dict) else getattr(world, "info", {})
    source = info.get("source_id")
    if source is None:
        return
    if source in trained_ids(record):
        raise UsageError(
            f"window {info.get('window_id', source)} comes from {source}, which the policy was trained on "
            f"(split {record.get('fingerprint', '?')}); evaluate on --split test windows"
        )
