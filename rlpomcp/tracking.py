"""MLflow set-up, in one place: where the store is, where its artifacts go, and how an experiment opens.

Every command that logs calls these; nothing else in the package sets a tracking URI or creates an
experiment (``tests/test_tracking.py`` checks). :func:`default_tracking_uri` (``$MLFLOW_TRACKING_URI``,
else ``<root>/mlruns/mlflow.db``), :func:`artifact_root` (``artifacts/`` beside a SQLite store),
:func:`ensure_experiment` (created once, with a description, a primary metric and a saved runs-table
view), :func:`open_experiment` (all three), :func:`attach_tune_logger` (Tune's MLflow logger on that
experiment), :func:`relocate_artifacts` (rewrites a moved store's absolute artifact locations, tag
:data:`ARTIFACT_DIR_TAG`) and :func:`experiment_url` (the UI page on that view). How the MLflow UI reads
these tags: docs/design/experiments.md ("MLflow").

Layer 1 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below; never a layer
above."""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple
from urllib.parse import unquote, urlsplit

#: Earlier MLflow 3 UIs open an experiment on its GenAI traces page unless its kind says otherwise.
EXPERIMENT_KIND_TAG = ("mlflow.experimentKind", "custom_model_development")
#: The experiment's description, shown above its runs.
DESCRIPTION_TAG = "mlflow.note.content"
#: The metric MLflow's chart view puts first.
PRIMARY_METRIC_TAG = "mlflow.experiment.primaryMetric.name"
#: The artifact folder of an experiment, relative to the folder of its SQLite store.
ARTIFACT_DIR_TAG = "rlpomcp.artifact_dir"
#: The key of the saved runs-table view (``?viewStateShareKey=``) and its tag's prefix.
VIEW_KEY = "rlpomcp-runs"
VIEW_TAG_PREFIX = "mlflow.sharedViewState."
#: The runs-table columns that answer "who won": the method and seed, the training curve's last values and
#: the trial's mean ``change %`` against naive POMCP on held-out worlds (``eval/…``).
RUNS_TABLE_COLUMNS: tuple[str, ...] = (
    "params.`method`",
    "params.`seed`",
    "metrics.`eval/change_pct_vs_naive`",
    "metrics.`train/episode_return_mean`",
    "metrics.`train/env_steps`",
    "metrics.`planner/env_return`",
    "attributes.`Duration`",
)
#: The metric the runs table and the chart view lead with.
PRIMARY_METRIC = "eval/change_pct_vs_naive"
#: The folder of a SQLite store's artifacts, beside its file.
ARTIFACT_DIR = "artifacts"


def default_tracking_uri(root: Path, create: bool = True) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else a SQLite store at ``<root>/mlruns/mlflow.db`` (its folder created
    unless ``create`` is false: a command that only reads a store makes none)."""
    if os.environ.get("MLFLOW_TRACKING_URI"):
        return os.environ["MLFLOW_TRACKING_URI"]
    if create:
        (root / "mlruns").mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{(root / 'mlruns' / 'mlflow.db').resolve()}"


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` tracking URI (None for any other store)."""
    if not uri.startswith("sqlite:///"):
        return None
    return Path(uri.removeprefix("sqlite:///"))


def artifact_root(uri: str, root: Path) -> Path | None:
    """Where a SQLite store's artifacts go: ``artifacts/`` beside its file (``<root>/mlruns/artifacts`` for
    the default store; MLflow would otherwise put them under the current directory, which under ``ray job
    submit`` is a temporary copy of the working dir); a tracking server keeps its own."""
    db = sqlite_path(uri)
    if db is not None:
        return (db.parent / ARTIFACT_DIR).resolve()
    return (root / "mlruns" / ARTIFACT_DIR) if uri.startswith("sqlite:") else None


def runs_table_view(columns: Sequence[str] = RUNS_TABLE_COLUMNS) -> str:
    """The saved view's JSON: the runs table with ``columns`` (MLflow's ``type.`name``` keys)."""
    return json.dumps({"selectedColumns": list(columns), "runsHiddenMode": "SHOW_ALL"})


def ensure_experiment(
    client: Any,
    name: str,
    artifact_root: Path | None = None,
    *,
    description: str | None = None,
    columns: Sequence[str] = RUNS_TABLE_COLUMNS,
) -> str:
    """The id of MLflow experiment ``name``: created when missing (artifacts under ``artifact_root``),
    moved with its store (:func:`relocate_artifacts`), with its description when given, the runs-table view
    of ``columns`` and the tags that open the classic view (module docstring)."""
    uri = str(getattr(getattr(client, "_tracking_client", None), "tracking_uri", "") or "")
    db = sqlite_path(uri)
    if db is not None:
        relocate_artifacts(uri)
    found = client.get_experiment_by_name(name)
    if found is None:
        location = artifact_root.resolve().as_uri() if artifact_root is not None else None
        experiment_id = client.create_experiment(name, artifact_location=location)
        if db is not None and artifact_root is not None:
            try:
                relative = artifact_root.resolve().relative_to(db.resolve().parent)
            except ValueError:
                relative = None
            if relative is not None:
                client.set_experiment_tag(experiment_id, ARTIFACT_DIR_TAG, relative.as_posix())
    else:
        experiment_id = found.experiment_id
    client.set_experiment_tag(experiment_id, *EXPERIMENT_KIND_TAG)
    client.set_experiment_tag(experiment_id, PRIMARY_METRIC_TAG, PRIMARY_METRIC)
    client.set_experiment_tag(experiment_id, VIEW_TAG_PREFIX + VIEW_KEY, runs_table_view(columns))
    if description:
        client.set_experiment_tag(experiment_id, DESCRIPTION_TAG, description)
    return experiment_id


class OpenExperiment(NamedTuple):
    """An MLflow experiment opened for logging by :func:`open_experiment`.

    Attributes:
        uri: the store's tracking URI.
        client: an ``MlflowClient`` on that store.
        experiment_id: the experiment's id.
    """

    uri: str
    client: Any
    experiment_id: str


def open_experiment(
    root: Path,
    name: str,
    tracking_uri: str | None = None,
    *,
    description: str | None = None,
    columns: Sequence[str] = RUNS_TABLE_COLUMNS,
) -> OpenExperiment:
    """The store ``tracking_uri`` (default :func:`default_tracking_uri` of ``root``) with its experiment
    ``name`` set up by :func:`ensure_experiment`, artifacts under :func:`artifact_root`."""
    from mlflow.tracking import MlflowClient

    uri = tracking_uri or default_tracking_uri(root)
    client = MlflowClient(tracking_uri=uri)
    experiment_id = ensure_experiment(
        client, name, artifact_root(uri, root), description=description, columns=columns
    )
    return OpenExperiment(uri, client, experiment_id)


def attach_tune_logger(util: Any, uri: str, experiment_id: str) -> None:
    """Point Ray Tune's MLflow logging utility (an ``MLflowLoggerCallback``'s ``mlflow_util``) at the store
    ``uri`` and the experiment :func:`open_experiment` set up there. It never creates an experiment: an id
    the store lacks is a ``ValueError``."""
    util.setup_mlflow(tracking_uri=uri, experiment_id=experiment_id, create_experiment_if_not_exists=False)


def experiment_url(experiment_id: str, base: str = "http://127.0.0.1:5000") -> str:
    """The UI page of an experiment's runs table in the classic (machine learning) view, with the columns
    of :func:`ensure_experiment`'s saved view."""
    query = f"viewStateShareKey={VIEW_KEY}&workflowType=machine_learning"
    return f"{base.rstrip('/')}/#/experiments/{experiment_id}/runs?{query}"


class Relocation(NamedTuple):
    """One experiment whose artifact location was rewritten to its store's new place.

    Attributes:
        experiment_id: the experiment.
        old: the location recorded before.
        new: the location now recorded.
        runs: runs whose artifact URI moved with it.
    """

    experiment_id: str
    old: str
    new: str
    runs: int


def _as_path(location: str) -> str | None:
    """The local filesystem path of an artifact location (``file:///x`` or ``/x``), None for a remote one."""
    if location.startswith("file://"):
        return unquote(urlsplit(location).path)
    if location.startswith("/"):
        return location
    return None


def _like(prefix: str) -> str:
    return prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"


def relocate_artifacts(uri: str) -> list[Relocation]:
    """Point the artifact locations of a SQLite store's experiments (and their runs) at the store's own
    artifact folder when they name another place (the store was copied or moved); returns what moved.

    An experiment's folder is its :data:`ARTIFACT_DIR_TAG` relative to the store's folder, or for a store
    written before the tag, ``artifacts`` when its recorded location ends in ``artifacts`` and the store has
    that folder. Locations outside the local filesystem, and folders the store does not have, are left as
    they are.
    """
    db = sqlite_path(uri)
    if db is None or not db.is_file():
        return []
    base = db.resolve().parent
    moved: list[Relocation] = []
    with sqlite3.connect(db) as con:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"experiments", "runs", "experiment_tags"} <= tables:
            return []
        tags = dict(
            con.execute("SELECT experiment_id, value FROM experiment_tags WHERE key = ?", (ARTIFACT_DIR_TAG,))
        )
        for experiment_id, location in con.execute(
            "SELECT experiment_id, artifact_location FROM experiments"
        ).fetchall():
            old_path = _as_path(location or "")
            if old_path is None:
                continue
            relative = tags.get(experiment_id)
            if relative is None and Path(old_path).name == ARTIFACT_DIR:
                relative = ARTIFACT_DIR
            if relative is None or not (base / relative).is_dir():
                continue
            new_path = (base / relative).as_posix()
            if Path(old_path) == Path(new_path):
                continue
            new = Path(new_path).as_uri() if location.startswith("file://") else new_path
            con.execute(
                "UPDATE experiments SET artifact_location = ? WHERE experiment_id = ?", (new, experiment_id)
            )
            runs = 0
            old_prefix, new_prefix = location.rstrip("/"), new.rstrip("/")
            for table, column in (("runs", "artifact_uri"), ("logged_models", "artifact_location")):
                if table not in tables:
                    continue
                cur = con.execute(
                    f"UPDATE {table} SET {column} = ? || substr({column}, ?) "
                    f"WHERE experiment_id = ? AND {column} LIKE ? ESCAPE '\\'",
                    (new_prefix, len(old_prefix) + 1, experiment_id, _like(old_prefix + "/")),
                )
                runs += cur.rowcount if table == "runs" else 0
            moved.append(Relocation(str(experiment_id), location, new, runs))
    return moved
