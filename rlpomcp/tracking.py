"""The MLflow experiment every run logs into: created once, with its artifacts where the caller says, and
tagged to open on the runs table. Shared by training (:mod:`rlpomcp.experiments`) and the evaluation
report (:mod:`rlpomcp.evaluation`), which is why it sits below both.

Layer 1 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``); never a layer above.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: MLflow 3's UI opens an experiment on the GenAI traces page unless its kind says otherwise.
EXPERIMENT_KIND_TAG = ("mlflow.experimentKind", "custom_model_development")


def ensure_experiment(client: Any, name: str, artifact_root: Path | None = None) -> str:
    """The id of MLflow experiment ``name``, created (artifacts under ``artifact_root`` when given) and tagged
    to open on the runs table."""
    found = client.get_experiment_by_name(name)
    if found is None:
        location = artifact_root.resolve().as_uri() if artifact_root is not None else None
        experiment_id = client.create_experiment(name, artifact_location=location)
    else:
        experiment_id = found.experiment_id
    client.set_experiment_tag(experiment_id, *EXPERIMENT_KIND_TAG)
    return experiment_id
