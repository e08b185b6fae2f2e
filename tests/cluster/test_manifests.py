"""cluster/ manifests against the schemas their tools check them with: the KubeRay CRDs' OpenAPI schemas
(vendored in tests/cluster/kuberay/, read with kubectl's strict field validation: an unknown field is an
error) and Ray's own cluster launcher schema (inside the ray package); and against what paper.yaml needs
(33 CPUs + the learner, shared storage, a registry to set)."""

from __future__ import annotations

import copy
import functools
import gzip
import json
from pathlib import Path

import jsonschema
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
CRDS = Path(__file__).resolve().parent / "kuberay"
PLACEHOLDER = "registry.example.com/"


@functools.cache
def _crd_schema(kind: str) -> dict:
    """The v1 OpenAPI schema of a KubeRay CRD, made strict as ``kubectl apply`` (``--validate=strict``) is:
    every object with listed properties and no ``x-kubernetes-preserve-unknown-fields`` rejects others."""
    with gzip.open(CRDS / f"ray.io_{kind}s.yaml.gz") as fh:
        crd = yaml.load(fh, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    (v1,) = [v for v in crd["spec"]["versions"] if v["name"] == "v1"]
    schema = copy.deepcopy(v1["schema"]["openAPIV3Schema"])

    def strict(node):
        if isinstance(node, dict):
            if (
                "properties" in node
                and "additionalProperties" not in node
                and not node.get("x-kubernetes-preserve-unknown-fields")
            ):
                node["additionalProperties"] = False
            for value in node.values():
                strict(value)
        elif isinstance(node, list):
            for value in node:
                strict(value)

    strict(schema)
    return schema


def _errors(manifest: dict, kind: str) -> list[str]:
    validator = jsonschema.Draft7Validator(_crd_schema(kind))  # cached: read once per kind
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in validator.iter_errors(manifest)]


def _load(name: str) -> dict:
    return yaml.safe_load((REPO / "cluster" / name).read_text())


def _launcher_errors(config: dict) -> list[str]:
    import ray.autoscaler

    schema = json.loads((Path(ray.autoscaler.__file__).parent / "ray-schema.json").read_text())
    return [e.message for e in jsonschema.Draft7Validator(schema).iter_errors(config)]


def _cluster_spec(name: str) -> dict:
    doc = _load(name)
    return doc["spec"]["rayClusterSpec"] if doc["kind"] == "RayJob" else doc["spec"]


def _paper_needs(name: str = "paper") -> tuple[float, float]:
    from rlpomcp.experiments.config import load_experiment

    s = load_experiment(name).scale
    return s.num_cpus_for_main_process + s.num_env_runners * s.num_cpus_per_env_runner, s.num_gpus_per_learner


def test_rayjob_passes_the_kuberay_schema():
    assert _errors(_load("rayjob.yaml"), "rayjob") == []


def test_rayjob_cluster_spec_passes_the_raycluster_schema():
    spec = _load("rayjob.yaml")["spec"]["rayClusterSpec"]
    doc = {"apiVersion": "ray.io/v1", "kind": "RayCluster", "metadata": {"name": "x"}, "spec": spec}
    assert _errors(doc, "raycluster") == []


def test_gpu_raycluster_passes_the_kuberay_schema():
    assert _errors(_load("raycluster-gpu.yaml"), "raycluster") == []


@pytest.mark.parametrize(
    ("path", "bad"),
    [
        (("spec", "entrypoint"), "entrypont"),  # misspelled key: kubectl strict validation rejects it
        (("spec", "rayClusterSpec", "headGroupSpec", "rayStartParams"), "rayStartParam"),
    ],
)
def test_a_misspelled_rayjob_field_fails_the_schema(path, bad):
    doc = _load("rayjob.yaml")
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    parent[bad] = parent.pop(path[-1])
    assert any(bad in e for e in _errors(doc, "rayjob")), _errors(doc, "rayjob")


def test_a_wrongly_typed_rayjob_field_fails_the_schema():
    doc = _load("rayjob.yaml")
    doc["spec"]["rayClusterSpec"]["workerGroupSpecs"][0]["replicas"] = "four"
    assert _errors(doc, "rayjob")


def test_launcher_config_passes_rays_schema():
    assert _launcher_errors(_load("ray-cluster.yaml")) == []


def test_a_misspelled_launcher_field_fails_rays_schema():
    config = _load("ray-cluster.yaml")
    config["docker"]["imag"] = config["docker"].pop("image")
    assert _launcher_errors(config)


@pytest.mark.parametrize("name", ["rayjob.yaml", "raycluster-gpu.yaml"])
def test_kuberay_workers_fit_the_trial_and_keep_it_off_the_head(name):
    spec = _cluster_spec(name)
    assert spec["headGroupSpec"]["rayStartParams"]["num-cpus"] == "0"
    cpus = sum(float(g["rayStartParams"]["num-cpus"]) * g["replicas"] for g in spec["workerGroupSpecs"])
    gpus = [float(g["rayStartParams"].get("num-gpus", 0)) for g in spec["workerGroupSpecs"]]
    need_cpus, need_gpus = _paper_needs("paper-gpu" if "gpu" in name else "paper")
    assert need_cpus == 33
    assert cpus >= need_cpus + 1  # the env runners, the trial's process and its learner
    assert max(gpus) >= need_gpus
    for group in spec["workerGroupSpecs"]:
        (container,) = group["template"]["spec"]["containers"]
        limits = container["resources"]["limits"]
        assert float(limits["cpu"]) >= float(group["rayStartParams"]["num-cpus"])
        if "num-gpus" in group["rayStartParams"]:
            assert float(limits["nvidia.com/gpu"]) >= float(group["rayStartParams"]["num-gpus"])
            assert container["image"].endswith("-gpu")


def test_launcher_nodes_fit_the_trial():
    config = _load("ray-cluster.yaml")
    types = config["available_node_types"]
    assert types[config["head_node_type"]]["resources"]["CPU"] == 0
    cpus = sum(t["resources"].get("CPU", 0) * t.get("min_workers", 0) for t in types.values())
    assert cpus >= _paper_needs()[0] + 1
    assert any(t["resources"].get("GPU", 0) >= 1 for t in types.values())


@pytest.mark.parametrize("name", ["rayjob.yaml", "raycluster-gpu.yaml", "ray-cluster.yaml"])
def test_images_carry_the_registry_placeholder_the_readme_names(name):
    text = (REPO / "cluster" / name).read_text()
    images = [
        line.split(":", 1)[1].strip()
        for line in text.splitlines()
        if line.strip().startswith(("image:", "worker_image:"))
    ]
    assert images and all(i.startswith(PLACEHOLDER) for i in images), images
    assert PLACEHOLDER.rstrip("/") in (REPO / "README.md").read_text()


def test_rayjob_writes_to_the_shared_volume_on_every_pod():
    doc = _load("rayjob.yaml")
    entry = doc["spec"]["entrypoint"].split()
    storage = entry[entry.index("--storage") + 1]
    spec = doc["spec"]["rayClusterSpec"]
    pvc = yaml.safe_load((REPO / "cluster" / "shared-pvc.yaml").read_text())
    assert "ReadWriteMany" in pvc["spec"]["accessModes"]
    for group in [spec["headGroupSpec"], *spec["workerGroupSpecs"]]:
        pod = group["template"]["spec"]
        claims = {v["name"]: v["persistentVolumeClaim"]["claimName"] for v in pod["volumes"]}
        (container,) = pod["containers"]
        mounts = [m for m in container["volumeMounts"] if claims.get(m["name"]) == pvc["metadata"]["name"]]
        assert any(storage.startswith(m["mountPath"] + "/") for m in mounts), group.get("groupName", "head")
    assert entry[:3] == ["python", "-m", "rlpomcp"]
