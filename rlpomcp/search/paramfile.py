"""The versioned file of searched planner parameters: one JSON file per (scenario, objective).

``<scenario>.<objective>.json`` (``:`` in a scenario spec becomes ``-``; objective ``all`` is the search
pooled over objectives) holds::

    {"format": "rlpomcp-searched-params", "version": 1,
     "params": {"rollouts": ..., "gamma": ..., "ttest_p": ..., "max_depth": ...},
     "search": {...the search record: algorithm, budget, best score, episodes, commit, wall time...}}

The shipped files live in :data:`SHIPPED_DIR` (``rlpomcp/assets/params/``); ``searched-pomcp`` reads
them (:func:`load_for_objective`).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from rlpomcp.errors import DataError
from rlpomcp.planner.params import PARAM_RANGES, PlannerParams
from rlpomcp.search.episodes import POOLED

FORMAT = "rlpomcp-searched-params"
VERSION = 1
SHIPPED_DIR = Path(__file__).resolve().parent.parent / "assets" / "params"
#: The scenario whose searched parameters ``searched-pomcp`` uses by default.
DEFAULT_SCENARIO = "ocean-ctd"


def file_name(scenario: str, objective: str) -> str:
    """``<scenario>.<objective>.json`` with ``:`` of the spec as ``-``."""
    return f"{scenario.replace(':', '-')}.{objective}.json"


def write_params(path: Path, params: PlannerParams, record: dict[str, Any]) -> Path:
    """Write the file atomically (a temporary file renamed into place: never half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"format": FORMAT, "version": VERSION, "params": params.as_dict(), "search": record}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(doc, fh, indent=2, sort_keys=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_params(path: Path) -> tuple[PlannerParams, dict[str, Any]]:
    """The parameters and the search record of one file (DataError if it is not such a file)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"searched-parameters file {path} does not exist") from None
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(f"searched-parameters file {path} is not readable JSON: {err}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise DataError(f'{path} is not a searched-parameters file (no "format": "{FORMAT}")')
    if doc.get("version") != VERSION:
        raise DataError(f"{path} has version {doc.get('version')!r}; this rlpomcp reads version {VERSION}")
    raw = doc.get("params")
    if not isinstance(raw, dict) or set(raw) != set(PARAM_RANGES):
        raise DataError(f'{path}: "params" must name exactly {", ".join(PARAM_RANGES)}')
    return PlannerParams(**raw), dict(doc.get("search") or {})


def load_for_objective(
    objective: str, directory: Path = SHIPPED_DIR, scenario: str = DEFAULT_SCENARIO
) -> tuple[PlannerParams, Path]:
    """The parameters searched for ``objective`` on ``scenario``, else the pooled ones; and their file."""
    for name in (objective, POOLED):
        path = Path(directory) / file_name(scenario, name)
        if path.exists():
            return read_params(path)[0], path
    raise DataError(
        f"no searched parameters for {scenario} ({file_name(scenario, objective)} or "
        f"{file_name(scenario, POOLED)}) in {directory}; run `rlpomcp search-params --scenario {scenario} "
        f"--objective all --out {directory}`"
    )
