"""What ``ray job submit --runtime-env cluster/runtime_env.yaml`` ships, computed with Ray's own packaging
walk (its excludes and the checkout's .gitignore): the whole package with its assets and the configs, and
none of the heavy local folders."""

from __future__ import annotations

from pathlib import Path

import yaml
from ray._private.runtime_env.packaging import _dir_travel, _get_excludes

REPO = Path(__file__).resolve().parents[2]


def _runtime_env() -> dict:
    return yaml.safe_load((REPO / "cluster" / "runtime_env.yaml").read_text())


def _shipped() -> set[str]:
    files: set[str] = set()

    def handler(path: Path) -> None:
        if path.is_file():
            files.add(path.relative_to(REPO).as_posix())

    _dir_travel(REPO, [_get_excludes(REPO, _runtime_env()["excludes"])], handler, include_gitignore=True)
    return files


def test_the_package_assets_and_configs_ship_whole():
    shipped = _shipped()
    wanted = {
        p.relative_to(REPO).as_posix()
        for top in ("rlpomcp", "tune_configs")
        for p in (REPO / top).rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }
    assert wanted - shipped == set()
    assert any(f.startswith("rlpomcp/assets/") for f in shipped)
    size = sum((REPO / f).stat().st_size for f in shipped)
    print(f"working_dir package: {len(shipped)} files, {size / 1e6:.1f} MB")
    assert size < 100e6  # Ray refuses a working_dir over 500 MiB and warns well before


def test_heavy_local_folders_stay_home():
    match = _get_excludes(REPO, _runtime_env()["excludes"])
    for heavy in (
        ".venv/bin/python",
        "mlruns/mlflow.db",
        "runs/smoke/x",
        "corpus/manifest.json",
        ".git/HEAD",
    ):
        assert match(REPO / heavy), heavy
    assert not match(REPO / "rlpomcp/assets/glider/corpus/index.json")


def test_no_server_or_bucket_is_hard_coded():
    env = _runtime_env()
    assert env["working_dir"] == "."
    assert not {"MLFLOW_TRACKING_URI", "RLPOMCP_STORAGE"} & set(env.get("env_vars", {}))
