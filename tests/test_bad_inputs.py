"""No traceback for any bad input: each of these command lines exits 2 with one ``rlpomcp: error:`` line.

They run in-process through :func:`rlpomcp.cli.main` (fast); one runs the real console entry point in a
subprocess to show the same from the outside.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rlpomcp.cli import build_parser, main

#: Bad command lines; ``{tmp}`` is a per-test folder with the files of :func:`bad_files`.
BAD_INPUTS: list[str] = [
    # simulate: seeds, budgets, names, parameters, checkpoints
    "simulate --scenario ocean-ctd --method random --seed -1",
    "simulate --scenario ocean-ctd --method random --seed 4294967296",
    "simulate --scenario ocean-ctd --method random --seed abc",
    "simulate --scenario ocean-ctd --method random --steps 1000000000",
    "simulate --scenario ocean-ctd --method random --steps 0",
    "simulate --scenario ocean-ctd --method random --steps -3",
    "simulate --scenario ocean-ctd --method random --steps 1.5",
    "simulate --scenario ocean-ctd --method random --rollout-budget -1",
    "simulate --scenario no-such --method random",
    "simulate --scenario ocean-ctd:nope --method random",
    "simulate --scenario ocean-ctd --method nope",
    "simulate --scenario ocean-ctd --method random --objective variance",
    "simulate --scenario ocean-ctd --method random --zscore wrong",
    "simulate --scenario ocean-ctd --method random --split validation",
    "simulate --scenario ocean-ctd --method naive-pomcp --params rollouts=-5",
    "simulate --scenario ocean-ctd --method naive-pomcp --params gamma=2",
    "simulate --scenario ocean-ctd --method naive-pomcp --params ttest_p=nan",
    "simulate --scenario ocean-ctd --method naive-pomcp --params max_depth=1e9",
    "simulate --scenario ocean-ctd --method naive-pomcp --params foo=1",
    "simulate --scenario ocean-ctd --method random --params rollouts=50",
    "simulate --scenario ocean-ctd --method gnn-rl-pomcp --checkpoint {tmp}/nonexistent",
    "simulate --scenario ocean-ctd --method gnn-rl-pomcp --checkpoint {tmp}",
    "simulate --scenario ocean-ctd --method metadata-rl-pomcp --checkpoint {tmp}/truncated",
    "simulate --scenario ocean-ctd --method metadata-rl-pomcp --checkpoint {tmp}/empty-ctor",
    "simulate --scenario ocean-ctd --method gnn-rl-pomcp --checkpoint {tmp}/good",
    "simulate --method random",
    "simulate --scenario ocean-ctd --method gnn-rl-pomcp --checkpoint {tmp}/planted",  # RLlib pickles
    "simulate --scenario ocean-ctd --checkpoint {tmp}/tampered-scenario",  # env.scenario: mars
    "simulate --scenario ocean-ctd --checkpoint {tmp}/tampered-steps",  # episode.steps: -7
    "simulate --world {tmp}/strings.npy --mask land:>0 --method random",
    "simulate --world {tmp}/complex.npy --mask land:>0 --method random",
    "policies convert {tmp}/planted",  # without --trust-pickle
    "policies convert {tmp}/nonexistent --trust-pickle",
    # deploy: areas (negative values without '='), spacings, budgets, sensors, starts, depths, ranges
    "deploy --area 0,0,inf,7 --spacing 1",
    "deploy --area 0,0,nan,7 --spacing 1",
    "deploy --area -5,-5,5,5 --spacing 0",
    "deploy --area -5,-5,5,5 --spacing -1",
    "deploy --area -5,-5,5,5 --spacing inf",
    "deploy --area -5,-5,-10,5 --spacing 1",
    "deploy --area 0,0,1 --spacing 1",
    "deploy --area a,b,c,d --spacing 1",
    "deploy --area 0,0,1e9,1e9 --spacing 0.5",
    "deploy --area 0,0,1,1 --spacing 2",
    "deploy --area 0,0,5,5 --spacing 1 --measurements 0",
    "deploy --area 0,0,5,5 --spacing 1 --measurements 1000000000",
    "deploy --area 0,0,5,5 --spacing 1 --seed -1",
    "deploy --area 0,0,5,5 --spacing 1 --sensor sonar",
    "deploy --area 0,0,5,5 --spacing 1 --objective nope",
    "deploy --area 0,0,5,5 --spacing 1 --method nope",
    "deploy --area 0,0,5,5 --spacing 1 --start 9,9",
    "deploy --area 0,0,5,5 --spacing 1 --start -1,-1",
    "deploy --area 0,0,5,5 --spacing 1 --start 1",
    "deploy --area 0,0,5,5 --spacing 1 --depth 5,0,3",
    "deploy --area 0,0,5,5 --spacing 1 --depth 0,5,1e12",
    "deploy --area 0,0,5,5 --spacing 1 --value-range 1,0",
    "deploy --area 0,0,5,5 --spacing 1 --value-range 0,inf",
    "deploy --area 0,0,5,5 --spacing 1 --method metadata-rl-pomcp --checkpoint {tmp}/truncated",
    "deploy --area 0,0,5,5 --spacing 1 --checkpoint {tmp}/planted",
    "deploy --area 0,0,5,5 --spacing 1 --reply-timeout 0",
    "deploy --area 0,0,5,5 --spacing 1 --reply-timeout -1",
    "deploy --area 0,0,5,5 --spacing 1 --reply-timeout nan",
    # experiment configs (--check builds the real objects without Ray)
    "experiment no-such-experiment --check",
    "experiment {tmp}/missing.yaml --check",
    "experiment {tmp}/lrr.yaml --check",
    "experiment {tmp}/gamma.yaml --check",
    "experiment {tmp}/scenario.yaml --check",
    "experiment {tmp}/model.yaml --check",
    "experiment {tmp}/notyaml.yaml --check",
    "experiment {tmp}/inf.yaml --check",
    "experiment {tmp}/timeout.yaml --check",
    # other commands
    "rl reward-stats --windows 0",
    "rl reward-stats --steps -1",
    "rl reward-stats --scenario nope",
    "data ingest {tmp}/all-nan.csvp --store {tmp}/store",
    "data ingest {tmp}/nothere.nc --store {tmp}/store",
    "data fetch --server nope --store {tmp}/store",
    "data fetch --server ioos-gliders --bbox 1,2,3 --store {tmp}/store",
    "nosuchcommand",
]

_TINY = (
    "name: bad\nmethods: [metadata-rl-pomcp]\nenv: {{world_pool: 1, steps: 5{env}}}\n"
    "scale: {{num_env_runners: 0, rollout_fragment_length: 5, train_batch_size: 10, minibatch_size: 10}}\n"
    "evaluation: {{enabled: false}}\n{extra}"
)


def _make_checkpoint(root: Path) -> None:
    """A real (untrained) RLModule checkpoint of metadata-rl-pomcp, saved the way RLlib saves one."""
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rlpomcp.methods import METHODS, module_class
    from rlpomcp.rl.envs import ENVS, EnvConfig
    from rlpomcp.rl.inference import MODULE_SUBDIR

    method = METHODS.get("metadata-rl-pomcp")
    env = ENVS[str(method.env)](EnvConfig.from_dict({"encoder": method.encoder, "world_pool": 1}).to_dict())
    spec = RLModuleSpec(
        module_class=module_class(method),
        model_config=dict(method.model_config),
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    spec.build().save_to_path(str(root / MODULE_SUBDIR))


class _Plant:
    """Unpickling this writes ``pwned`` beside it (a hostile checkpoint)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({str(self.marker)!r}, 'w').write('pwned')",)


def _planted_and_tampered(tmp: Path) -> None:
    """A checkpoint of RLlib pickles (one hostile), two of the shipped policy with tampered run settings,
    and rasters of strings and of complex numbers."""
    import json
    import pickle
    import shutil

    import numpy as np

    from rlpomcp.rl.inference import MODULE_SUBDIR
    from rlpomcp.rl.policies import MODULE_DIRNAME, SHIPPED_DIR
    from rlpomcp.rl.settings import SETTINGS_FILE

    shipped = SHIPPED_DIR / "gnn-rl-pomcp" / MODULE_DIRNAME
    planted = tmp / "planted"
    (planted / MODULE_SUBDIR).mkdir(parents=True)
    shutil.copy2(shipped / SETTINGS_FILE, planted / SETTINGS_FILE)
    for name in ("class_and_ctor_args.pkl", "module_state.pkl"):
        (planted / MODULE_SUBDIR / name).write_bytes(pickle.dumps(_Plant(tmp / "pwned")))
    for name, section, key, value in (
        ("tampered-scenario", "env", "scenario", "mars"),
        ("tampered-steps", "episode", "steps", -7),
    ):
        shutil.copytree(shipped, tmp / name)
        raw = json.loads((shipped / SETTINGS_FILE).read_text())
        raw[section][key] = value
        (tmp / name / SETTINGS_FILE).write_text(json.dumps(raw))
    np.save(tmp / "strings.npy", np.full((8, 8), "a"))
    np.save(tmp / "complex.npy", np.arange(64).reshape(8, 8) + 1j)


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> Path:
    """The files the bad inputs point at: checkpoints (good, truncated, empty), YAML mistakes, a NaN file."""
    import shutil

    from rlpomcp.rl.inference import MODULE_SUBDIR

    tmp = tmp_path_factory.mktemp("bad")
    _make_checkpoint(tmp / "good")
    for name in ("truncated", "empty-ctor"):
        shutil.copytree(tmp / "good", tmp / name)
    state = tmp / "truncated" / MODULE_SUBDIR / "module_state.pkl"
    state.write_bytes(state.read_bytes()[:100])
    (tmp / "empty-ctor" / MODULE_SUBDIR / "class_and_ctor_args.pkl").write_bytes(b"")
    (tmp / "lrr.yaml").write_text(_TINY.format(env="", extra="ppo: {lrr: 0.1}\n"))
    (tmp / "gamma.yaml").write_text(_TINY.format(env="", extra="ppo: {gamma: 2.0}\n"))
    (tmp / "scenario.yaml").write_text(_TINY.format(env=", scenario: nope", extra=""))
    (tmp / "model.yaml").write_text(_TINY.format(env="", extra="model: {metadata-rl-pomcp: {hiddn: [8]}}\n"))
    (tmp / "notyaml.yaml").write_text("name: [unclosed\n")
    (tmp / "inf.yaml").write_text(_TINY.format(env="", extra="run: {iterations: .inf}\n"))
    (tmp / "timeout.yaml").write_text(_TINY.format(env="", extra="run: {sample_timeout_s: -1}\n"))
    _planted_and_tampered(tmp)
    header = (
        "time (UTC),latitude (degrees_north),longitude (degrees_east),depth (m),temperature (degree_Celsius)"
    )
    (tmp / "all-nan.csvp").write_text(header + "\n" + "nan,nan,nan,nan,nan\n" * 3)
    return tmp


#: A learned method named without --checkpoint where no policy of it ships (run with an empty shipped folder:
#: every Table I method ships one).
NO_POLICY_INPUTS: list[str] = [
    "simulate --scenario ocean-ctd --method lstm-rl-pomcp",
    "deploy --area 0,0,5,5 --spacing 1 --method lstm-rl-pomcp",
]


@pytest.mark.parametrize("line", BAD_INPUTS)
def test_bad_input_is_one_error_line_and_exit_2(line, bad_files, capsys):
    _assert_one_error_line(line, bad_files, capsys)


@pytest.mark.parametrize("line", NO_POLICY_INPUTS)
def test_a_learned_method_with_no_shipped_policy_is_one_error_line(
    line, bad_files, capsys, monkeypatch, tmp_path
):
    from rlpomcp.rl import policies

    monkeypatch.setattr(policies, "SHIPPED_DIR", tmp_path)
    said = _assert_one_error_line(line, bad_files, capsys)
    assert "no policy of it ships" in said and "--checkpoint" in said, said


def _assert_one_error_line(line: str, bad_files: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``line``; assert exit 2 with one error line and nothing written outside; return that line."""
    argv = line.format(tmp=bad_files).split()
    rc = main(argv)
    out, err = capsys.readouterr()
    # besides the error, stderr may hold progress notes of work done first (rlpomcp.progress.note)
    lines = [x for x in err.strip().splitlines() if not _is_note(x)]
    assert rc == 2, (line, err)
    assert len(lines) == 1 and lines[0].startswith("rlpomcp: error: "), (line, err)
    assert "Traceback" not in out + err
    assert not (bad_files / "pwned").exists()
    return lines[0]


def _is_note(line: str) -> bool:
    return line.startswith("rlpomcp: ") and not line.startswith("rlpomcp: error: ")


def test_there_are_about_fifty_bad_inputs():
    assert len(BAD_INPUTS) + len(NO_POLICY_INPUTS) >= 50


def test_negative_area_values_need_no_equals_sign():
    args = build_parser().parse_args(["deploy", "--area", "-5,-5.5,5,5", "--spacing", "1"])
    assert args.area == "-5,-5.5,5,5"


def test_bounds_are_stated_in_help(capsys):
    for command, text in (("simulate", "1 to 10,000"), ("deploy", "1 to 10,000")):
        assert main([command, "--help"]) == 0
        assert text in " ".join(capsys.readouterr().out.split())


def test_the_console_entry_point_prints_one_line_too():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "rlpomcp.cli",
            "simulate",
            "--scenario",
            "ocean-ctd",
            "--method",
            "random",
            "--seed",
            "-1",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("rlpomcp: error: simulate: argument --seed")
