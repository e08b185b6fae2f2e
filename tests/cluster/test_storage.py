"""The storage root (``--storage`` > ``$RLPOMCP_STORAGE`` > ``run.storage`` > ``runs/``) and the helpers
evaluation uses to write and read under it, on real pyarrow filesystems."""

from __future__ import annotations

from pathlib import Path

import pyarrow.fs as pafs
import pytest

from rlpomcp.errors import UsageError
from rlpomcp.experiments import storage
from rlpomcp.experiments.config import load_experiment, parse_experiment


@pytest.fixture
def exp():
    return parse_experiment(
        {"name": "demo", "run": {"storage": "shared/results"}, "scale": {"minibatch_size": 50}}
    )


def test_yaml_storage_is_taken_under_the_root(exp, tmp_path: Path, monkeypatch):
    monkeypatch.delenv(storage.STORAGE_ENV, raising=False)
    assert storage.experiment_uri(exp, tmp_path) == str(tmp_path / "shared" / "results" / "demo")
    assert storage.eval_uri(exp, tmp_path) == str(tmp_path / "shared" / "results" / "demo" / "eval")


def test_default_storage_is_runs_under_the_root(tmp_path: Path, monkeypatch):
    monkeypatch.delenv(storage.STORAGE_ENV, raising=False)
    assert storage.experiment_uri(load_experiment("smoke"), tmp_path) == str(tmp_path / "runs" / "smoke")


def test_environment_beats_yaml_and_flag_beats_environment(exp, tmp_path: Path, monkeypatch):
    monkeypatch.setenv(storage.STORAGE_ENV, "s3://bucket/prefix/")
    assert storage.experiment_uri(exp, tmp_path) == "s3://bucket/prefix/demo"
    flag = (tmp_path / "flag").as_uri()
    assert storage.experiment_uri(exp, tmp_path, flag) == f"{flag}/demo"


def test_a_bad_uri_is_a_usage_error_naming_the_forms(tmp_path: Path):
    with pytest.raises(UsageError, match=r"unknown URI scheme 'nosuchfs'.*e.g. s3://bucket/prefix"):
        storage.storage_root("", tmp_path, "nosuchfs://x")


def test_run_storage_must_be_a_string():
    with pytest.raises(UsageError, match="run.storage=3 must be a string"):
        parse_experiment({"name": "x", "run": {"storage": 3}})


def test_write_read_and_list_through_a_file_uri(tmp_path: Path):
    root = (tmp_path / "store").as_uri()
    dest = storage.join(root, "demo", "eval", "episodes.jsonl")
    storage.write_bytes(dest, b"method,seed\nnaive-pomcp,-1\n")
    assert storage.read_bytes(dest).startswith(b"method,seed")
    assert (tmp_path / "store" / "demo" / "eval" / "episodes.jsonl").is_file()
    assert storage.list_files(storage.join(root, "demo")) == ["eval/episodes.jsonl"]
    assert storage.exists(dest) and not storage.exists(storage.join(root, "nothing"))
    assert storage.is_local(root) and storage.local_path(root) == tmp_path / "store"


def test_upload_leaves_files_already_in_a_local_root_alone(tmp_path: Path):
    f = tmp_path / "runs" / "demo" / "eval" / "eval_summary.json"
    f.parent.mkdir(parents=True)
    f.write_text("[]")
    (dest,) = storage.upload_files([f], str(f.parent))
    assert dest == str(f) and f.read_text() == "[]"


def test_a_remote_root_is_written_through_pyarrow_and_checkpoints_copied_back(tmp_path: Path, monkeypatch):
    """A non-local filesystem (pyarrow's SubTreeFileSystem, as an object store would be): uploads land
    in it, a durable URI names them, and a checkpoint folder is copied to a local cache once."""
    bucket = tmp_path / "bucket"
    bucket.mkdir()
    remote = pafs.SubTreeFileSystem(str(bucket), pafs.LocalFileSystem())

    def fake_scheme(location: str):  # tree://<path>: the SubTreeFileSystem above
        if location.startswith("tree://"):
            return remote, location.removeprefix("tree://")
        return pafs.LocalFileSystem(), location

    monkeypatch.setattr(storage, "filesystem", fake_scheme)
    local = tmp_path / "episodes.jsonl"
    local.write_text("method\n")
    (dest,) = storage.upload_files([local], "tree://demo/eval")
    assert (bucket / "demo" / "eval" / "episodes.jsonl").read_text() == "method\n"
    assert storage.read_bytes(dest) == b"method\n"
    assert storage.to_uri(remote, "demo/x") == f"{bucket}/demo/x"  # SubTree over local: a plain path
    storage.write_bytes("tree://demo/trial/checkpoint_000001/learner_group/state.pkl", b"weights")
    copy = storage.local_copy("tree://demo/trial/checkpoint_000001", tmp_path / "cache")
    assert (copy / "learner_group" / "state.pkl").read_bytes() == b"weights"
    assert storage.local_copy("tree://demo/trial/checkpoint_000001", tmp_path / "cache") == copy


def test_upload_dir_keeps_relative_paths_and_skips_a_local_root(tmp_path: Path, monkeypatch):
    evaluation = tmp_path / "runs" / "demo" / "eval"
    (evaluation / "figures").mkdir(parents=True)
    (evaluation / "report.md").write_text("# report\n")
    (evaluation / "figures" / "rewards.png").write_bytes(b"png")
    assert storage.upload_dir(evaluation, str(evaluation)) == sorted(str(p) for p in evaluation.rglob("*.*"))
    out = tmp_path / "elsewhere"
    written = storage.upload_dir(evaluation, out.as_uri())
    assert (out / "figures" / "rewards.png").read_bytes() == b"png" and len(written) == 2
