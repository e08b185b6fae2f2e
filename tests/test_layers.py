"""The declared layer order (rlpomcp.layers) holds for every import of the package, lazy ones included."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import rlpomcp
from rlpomcp.layers import LAYERS, layer_of, module_name, violations

ROOT = Path(rlpomcp.__file__).parent


def test_every_import_of_the_package_follows_the_layer_order():
    assert violations(ROOT) == []


def test_reversed_imports_are_caught_at_top_level_lazily_and_under_type_checking(tmp_path):
    copy = tmp_path / "rlpomcp"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "assets"))
    # the old cycles, put back: the ground floor importing the planner (top level), the belief importing
    # the episode loop (inside a function) and the world importing the policies (for typing only)
    with open(copy / "records.py", "a") as fh:
        fh.write("\nfrom rlpomcp.planner.params import FixedParameters  # noqa\n")
    with open(copy / "belief" / "hyper.py", "a") as fh:
        fh.write("\n\ndef _lazy():\n    from rlpomcp.ipp import Episode  # noqa\n")
    with open(copy / "world" / "base.py", "a") as fh:
        fh.write("\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import rlpomcp.planner.pomcp\n")
    with open(copy / "methods.py", "a") as fh:  # a sibling of the same layer
        fh.write("\nfrom rlpomcp.records import EpisodeTrace  # noqa\n")
    found = {(v.module, v.target) for v in violations(copy)}
    assert found == {
        ("rlpomcp.records", "rlpomcp.planner.params"),
        ("rlpomcp.belief.hyper", "rlpomcp.ipp"),
        ("rlpomcp.world.base", "rlpomcp.planner.pomcp"),
        ("rlpomcp.methods", "rlpomcp.records"),
    }
    assert all("imports layer" in v.why or "share layer" in v.why for v in violations(copy))


def test_relative_imports_are_resolved_against_the_importing_package(tmp_path):
    copy = tmp_path / "rlpomcp"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "assets"))
    with open(copy / "world" / "lattice.py", "a") as fh:
        fh.write("\nfrom ..ipp import Episode  # noqa\n")
    assert [(v.module, v.target) for v in violations(copy)] == [("rlpomcp.world.lattice", "rlpomcp.ipp")]


def test_every_module_is_in_a_layer_and_command_modules_are_on_top():
    top = len(LAYERS) - 1
    for path in ROOT.rglob("*.py"):
        index, _ = layer_of(module_name(path, ROOT))
        assert 0 <= index <= top
    assert layer_of("rlpomcp.evaluation.cli")[0] == top
    assert layer_of("rlpomcp.evaluation.report")[0] < layer_of("rlpomcp.experiments.train")[0]


def test_each_top_level_module_docstring_names_its_layer():
    paths = sorted(ROOT.glob("*.py")) + sorted(ROOT.glob("*/__init__.py"))
    for path in paths:
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        index, _ = layer_of(module_name(path, ROOT))
        assert f"Layer {index} of :data:`rlpomcp.layers.LAYERS`" in doc, path
        assert "may import" in doc or "imports nothing" in doc, path
