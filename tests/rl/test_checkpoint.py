"""Checkpoints are data, not code: a planted pickle never runs, the safe form loads exactly what RLlib's
loader loads, and every broken safe checkpoint is one line."""

from __future__ import annotations

import hashlib
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from rlpomcp.cli import main
from rlpomcp.errors import UsageError
from rlpomcp.methods import METHODS, trainable_methods
from rlpomcp.rl.checkpoint import (
    MODULE_FILE,
    MODULE_SUBDIR,
    PICKLE_FILES,
    WEIGHTS_FILE,
    convert_pickle_checkpoint,
    copy_safe_checkpoint,
    load_module,
    load_rllib_module,
    locate,
    module_spaces,
    write_safe_module,
)
from rlpomcp.rl.inference import ModuleActor
from rlpomcp.rl.policies import MODULE_DIRNAME, SHIPPED_DIR
from rlpomcp.rl.settings import SETTINGS_FILE, read_settings

SHIPPED = SHIPPED_DIR / "gnn-rl-pomcp" / MODULE_DIRNAME
#: The shipped policy as RLlib saved it (pickles), the reference of the safe loader (PROVENANCE.txt there).
RLLIB_REFERENCE = Path(__file__).parent / "data" / "rllib-gnn-rl-pomcp"


class _Plant:
    """Unpickling this runs ``exec`` on code that writes ``marker``: what a hostile checkpoint holds."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({str(self.marker)!r}, 'w').write('pwned')",)


def _planted_bytes(marker: Path) -> bytes:
    return pickle.dumps(_Plant(marker))


def test_the_planted_pickle_runs_its_code_when_unpickled(tmp_path):
    marker = tmp_path / "ran"
    pickle.loads(_planted_bytes(marker))
    assert marker.read_text() == "pwned"


def _planted_checkpoint(root: Path, planted: str, layout: str, marker: Path) -> Path:
    """A checkpoint with valid run settings whose RLlib ``planted`` file is the hostile pickle."""
    if layout == "algorithm":
        module_dir = root / "checkpoint_000001" / MODULE_SUBDIR
        settings_dir = root / "checkpoint_000001"
    else:
        module_dir = settings_dir = root / "default_policy"
    module_dir.mkdir(parents=True)
    shutil.copy2(RLLIB_REFERENCE / "metadata.json", module_dir / "metadata.json")
    for name in PICKLE_FILES:
        shutil.copy2(RLLIB_REFERENCE / name, module_dir / name)
    (module_dir / planted).write_bytes(_planted_bytes(marker))
    shutil.copy2(SHIPPED / SETTINGS_FILE, settings_dir / SETTINGS_FILE)
    return settings_dir


@pytest.mark.parametrize("planted", PICKLE_FILES)
@pytest.mark.parametrize("layout", ["algorithm", "module"])
def test_simulate_refuses_a_planted_pickle_in_one_line_and_never_runs_it(tmp_path, capsys, planted, layout):
    marker = tmp_path / "pwned.txt"
    checkpoint = _planted_checkpoint(tmp_path / "shared", planted, layout, marker)
    argv = [
        "simulate",
        "--scenario",
        "ocean-ctd",
        "--method",
        "gnn-rl-pomcp",
        "--checkpoint",
        str(checkpoint),
    ]
    rc = main([*argv, "--steps", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("rlpomcp: error: ") and "pickle" in err[0]
    assert "--trust-pickle" in err[0]
    assert not marker.exists()


def test_deploy_and_convert_without_the_flag_refuse_the_planted_pickle_before_any_request(tmp_path, capsys):
    marker = tmp_path / "pwned.txt"
    checkpoint = _planted_checkpoint(tmp_path / "shared", "module_state.pkl", "algorithm", marker)
    rc = main(["deploy", "--area", "0,0,3,3", "--spacing", "1", "--checkpoint", str(checkpoint)])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert main(["policies", "convert", str(checkpoint)]) == 2
    assert "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()


def test_safe_files_beside_a_planted_pickle_load_without_touching_the_pickle(tmp_path):
    marker = tmp_path / "pwned.txt"
    checkpoint = _planted_checkpoint(tmp_path / "shared", "class_and_ctor_args.pkl", "algorithm", marker)
    shutil.copy2(SHIPPED / MODULE_FILE, checkpoint / MODULE_FILE)
    shutil.copy2(SHIPPED / WEIGHTS_FILE, checkpoint / WEIGHTS_FILE)
    assert locate(checkpoint / MODULE_SUBDIR) == (checkpoint, True)
    module = load_module(checkpoint / MODULE_SUBDIR)
    assert type(module).__name__ == "GNNModule"
    assert not marker.exists()


def _reference_is_intact() -> None:
    """The RLlib reference files are the committed ones (their sha256 in PROVENANCE.txt) before RLlib
    unpickles them."""
    listed = {}
    for line in (RLLIB_REFERENCE / "PROVENANCE.txt").read_text().splitlines():
        parts = line.split()
        if len(parts) == 2 and len(parts[0]) == 64:
            listed[parts[1]] = parts[0]
    assert set(listed) == {*PICKLE_FILES, "metadata.json", SETTINGS_FILE}
    for name, digest in listed.items():
        assert hashlib.sha256((RLLIB_REFERENCE / name).read_bytes()).hexdigest() == digest, name


def test_the_safe_loader_gives_the_weights_and_actions_of_rllibs_loader_on_the_shipped_policy():
    from rlpomcp.base import EpisodeConfig
    from rlpomcp.ipp import Episode
    from rlpomcp.scenarios import make_world

    _reference_is_intact()
    rllib = load_rllib_module(RLLIB_REFERENCE)
    rllib.eval()
    safe = load_module(SHIPPED)
    assert safe.observation_space == rllib.observation_space
    assert safe.action_space == rllib.action_space
    assert safe.model_config == rllib.model_config
    theirs, ours = rllib.state_dict(), safe.state_dict()
    assert list(theirs) == list(ours)
    assert all(torch.equal(theirs[k], ours[k]) for k in theirs)
    method = METHODS.get("gnn-rl-pomcp")
    a, b = ModuleActor(rllib, method), ModuleActor(safe, method)
    episode = Episode(make_world("ocean-ctd", 1, "test"), EpisodeConfig(steps=6), seed=1)
    for _ in range(4):
        obs = a.encoder.encode(episode)
        np.testing.assert_array_equal(a.act(obs), b.act(obs))
        episode.execute([int(episode.legal_moves()[0])])


def test_convert_with_the_flag_writes_the_safe_form_beside_the_settings(tmp_path, capsys):
    _reference_is_intact()
    checkpoint = tmp_path / "checkpoint_000002"
    shutil.copytree(RLLIB_REFERENCE, checkpoint / MODULE_SUBDIR)
    shutil.move(checkpoint / MODULE_SUBDIR / SETTINGS_FILE, checkpoint / SETTINGS_FILE)
    with pytest.raises(UsageError, match="holds only RLlib pickles"):
        load_module(checkpoint)
    assert main(["policies", "convert", str(checkpoint), "--trust-pickle"]) == 0
    assert f"--checkpoint {checkpoint}" in capsys.readouterr().out
    assert (checkpoint / MODULE_FILE).is_file() and (checkpoint / WEIGHTS_FILE).is_file()
    converted, shipped = load_module(checkpoint).state_dict(), load_module(SHIPPED).state_dict()
    assert all(torch.equal(converted[k], shipped[k]) for k in shipped)
    assert convert_pickle_checkpoint(checkpoint) == checkpoint  # already safe: nothing read, no flag needed


@pytest.mark.parametrize("method", trainable_methods())
def test_module_spaces_are_the_environments_spaces(method):
    from rlpomcp.rl.envs import ENVS, EnvConfig
    from rlpomcp.rl.settings import RunSettings

    spec = METHODS.get(method)
    env_config = EnvConfig.from_dict({"encoder": spec.encoder, "method": method, "max_points": 64}).to_dict()
    env = ENVS[str(spec.env)](env_config)
    settings = RunSettings(method=method, env=env_config, episode={}, planner={})
    assert module_spaces(settings) == (env.observation_space, env.action_space)


@pytest.fixture
def safe_copy(tmp_path) -> Path:
    """A copy of the shipped policy's safe form to break."""
    return copy_safe_checkpoint(SHIPPED, tmp_path / "policy")


def _rewrite_description(folder: Path, **changes) -> None:
    raw = json.loads((folder / MODULE_FILE).read_text())
    (folder / MODULE_FILE).write_text(json.dumps(raw | changes))


def _reseal(folder: Path) -> None:
    digest = hashlib.sha256((folder / WEIGHTS_FILE).read_bytes()).hexdigest()
    _rewrite_description(folder, weights_sha256=digest)


def test_changed_weights_are_refused_by_their_sha256(safe_copy):
    data = bytearray((safe_copy / WEIGHTS_FILE).read_bytes())
    data[-1] ^= 0xFF
    (safe_copy / WEIGHTS_FILE).write_bytes(bytes(data))
    with pytest.raises(UsageError, match="sha256 differs"):
        load_module(safe_copy)


def test_truncated_weights_with_a_matching_sha256_are_one_line(safe_copy):
    (safe_copy / WEIGHTS_FILE).write_bytes((safe_copy / WEIGHTS_FILE).read_bytes()[:1000])
    _reseal(safe_copy)
    with pytest.raises(UsageError, match="unreadable weights"):
        load_module(safe_copy)


def test_weights_of_another_shape_or_with_a_missing_tensor_are_one_line(safe_copy):
    from safetensors.torch import load_file, save_file

    tensors = load_file(str(safe_copy / WEIGHTS_FILE))
    tensors["_pi.bias"] = torch.zeros(3)
    save_file(tensors, str(safe_copy / WEIGHTS_FILE))
    _reseal(safe_copy)
    with pytest.raises(UsageError, match="do not fit a gnn-rl-pomcp module"):
        load_module(safe_copy)
    del tensors["_pi.bias"]
    save_file(tensors, str(safe_copy / WEIGHTS_FILE))
    _reseal(safe_copy)
    with pytest.raises(UsageError, match="do not fit"):
        load_module(safe_copy)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"method": "gnn-rl"}, "different checkpoints"),
        ({"format": 99}, "newer than this rlpomcp"),
        ({"format": "1"}, "positive integer"),
        ({"weights_sha256": "abc"}, "64 hex digits"),
        ({"model_config": []}, "model_config a mapping"),
        ({"extra": 1}, "unknown key"),
        ({"model_config": {"hiddn": [8]}}, "hiddn"),
    ],
)
def test_a_tampered_module_description_is_one_line(safe_copy, changes, message):
    _rewrite_description(safe_copy, **changes)
    with pytest.raises(UsageError, match=message):
        load_module(safe_copy)


def test_a_description_that_is_not_json_is_one_line(safe_copy):
    (safe_copy / MODULE_FILE).write_bytes(b"\x80\x04not json")
    with pytest.raises(UsageError, match="unreadable module description"):
        load_module(safe_copy)


def test_a_folder_without_any_checkpoint_is_one_line(tmp_path):
    with pytest.raises(UsageError, match="holds no checkpoint"):
        locate(tmp_path)


def test_written_safe_files_round_trip_a_module_state(tmp_path):
    module = load_module(SHIPPED)
    shutil.copy2(SHIPPED / SETTINGS_FILE, tmp_path / SETTINGS_FILE)
    write_safe_module(tmp_path, "gnn-rl-pomcp", {"vf_share_layers": False}, module.get_state())
    again = load_module(tmp_path)
    assert read_settings(tmp_path).method == "gnn-rl-pomcp"
    assert all(torch.equal(again.state_dict()[k], v) for k, v in module.state_dict().items())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([SETTINGS_FILE, MODULE_FILE, WEIGHTS_FILE])


def test_a_model_config_that_is_not_json_cannot_be_saved(tmp_path):
    with pytest.raises(UsageError, match="not plain JSON"):
        write_safe_module(tmp_path, "gnn-rl-pomcp", {"act": object()}, {})
    assert list(tmp_path.iterdir()) == []


def test_the_chosen_checkpoint_is_the_best_validated_one_and_the_newest_without_records(tmp_path):
    from rlpomcp.rl.checkpoint import chosen_checkpoint, read_checkpoint_record, write_checkpoint_record

    dirs = [tmp_path / f"checkpoint_{i:06d}" for i in range(4)]
    for d in dirs:
        d.mkdir()
    assert chosen_checkpoint(dirs) == dirs[-1]
    for i, value in enumerate([1.5, 4.0, None, 4.0]):
        point = None if value is None else {"paired_change": value, "ci_low": -1.0, "ci_high": 9.0}
        write_checkpoint_record(dirs[i], 10 * (i + 1), 800 * (i + 1), point)
    assert chosen_checkpoint(dirs) == dirs[3]  # the later of the two best
    assert chosen_checkpoint(dirs[:3]) == dirs[1]
    record = read_checkpoint_record(dirs[2])
    assert record == {"training_iteration": 30, "env_steps": 2400, "validation": None}
