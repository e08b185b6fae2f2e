"""The declared layer order (rlpomcp.layers) holds for every import of the package, lazy ones included."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import rlpomcp
from rlpomcp.layers import (
    CLI_LAYER,
    JOBS,
    KNOWN_CYCLES,
    LAYERS,
    check_import,
    cycles,
    import_graph,
    imports,
    layer_of,
    layer_table,
    module_name,
    references,
    violations,
)

ROOT = Path(rlpomcp.__file__).parent
README = ROOT.parent / "README.md"
BENCHMARKS = ROOT.parent / "benchmarks"


def _copy(tmp_path: Path) -> Path:
    """A copy of the package (its assets left out) to plant imports in."""
    copy = tmp_path / "rlpomcp"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "assets"))
    return copy


def test_every_import_of_the_package_follows_the_layer_order():
    assert violations(ROOT) == []


def test_the_package_has_no_import_cycle():
    assert cycles(ROOT) == []


def test_reversed_imports_are_caught_at_top_level_lazily_and_under_type_checking(tmp_path):
    copy = _copy(tmp_path)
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
    copy = _copy(tmp_path)
    with open(copy / "world" / "lattice.py", "a") as fh:
        fh.write("\nfrom ..ipp import Episode  # noqa\n")
    assert [(v.module, v.target) for v in violations(copy)] == [("rlpomcp.world.lattice", "rlpomcp.ipp")]


def test_every_module_is_in_a_layer_and_command_modules_are_on_top():
    for path in ROOT.rglob("*.py"):
        index, _ = layer_of(module_name(path, ROOT))
        assert 0 <= index <= CLI_LAYER
    assert layer_of("rlpomcp.evaluation.cli")[0] == CLI_LAYER
    assert layer_of("rlpomcp.evaluation.report")[0] < layer_of("rlpomcp.experiments.train")[0]
    for path in BENCHMARKS.rglob("*.py"):  # the benchmarks sit above the command line, a cli module or not
        assert layer_of(module_name(path, BENCHMARKS)) == (len(LAYERS) - 1, "benchmarks"), path
    assert layer_of("benchmarks.cli")[0] == len(LAYERS) - 1 > CLI_LAYER


def test_the_package_never_imports_the_benchmarks(tmp_path):
    copy = _copy(tmp_path)
    with open(copy / "cli.py", "a") as fh:  # not even the command line
        fh.write("\nimport benchmarks.planner  # noqa\n")
    with open(copy / "experiments" / "train.py", "a") as fh:
        fh.write("\n\ndef _lazy():\n    from benchmarks.roofline import roofline  # noqa\n")
    with open(copy / "evaluation" / "stats.py", "a") as fh:
        fh.write("\nfrom benchmarks import approx  # noqa\n")
    with open(copy / "methods.py", "a") as fh:
        fh.write('\n_PLANTED = "benchmarks.train:bench_train"\n')
    found = violations(copy)
    assert {(v.module, v.target) for v in found} == {
        ("rlpomcp.cli", "benchmarks.planner"),
        ("rlpomcp.experiments.train", "benchmarks.roofline"),
        ("rlpomcp.evaluation.stats", "benchmarks.approx"),
        ("rlpomcp.methods", "benchmarks.train:bench_train"),
    }
    assert all(f"imports layer {len(LAYERS) - 1} (benchmarks)" in v.why for v in found)


def test_the_benchmarks_may_import_any_module_of_the_package():
    for target in ("rlpomcp.cli", "rlpomcp.evaluation.stats", "rlpomcp.errors", "benchmarks.approx"):
        assert check_import("benchmarks.planner", target) is None, target
    for path in BENCHMARKS.rglob("*.py"):
        module = module_name(path, BENCHMARKS)
        found = imports(path.read_text(), module, path.name == "__init__.py")
        assert [target for _, target in found if check_import(module, target)] == [], path


def test_each_top_level_module_docstring_names_its_layer():
    paths = sorted(ROOT.glob("*.py")) + sorted(ROOT.glob("*/__init__.py"))
    for path in paths:
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        index, _ = layer_of(module_name(path, ROOT))
        assert f"Layer {index} of :data:`rlpomcp.layers.LAYERS`" in doc, path
        assert "may import" in doc or "imports nothing" in doc, path


def test_an_upward_module_attr_string_is_caught_as_the_import_it_is(tmp_path):
    copy = _copy(tmp_path)
    with open(copy / "methods.py", "a") as fh:  # a registry entry naming the planner from layer 4
        fh.write('\n_PLANTED = "rlpomcp.planner.pomcp:POMCP"\n')
    with open(copy / "world" / "base.py", "a") as fh:  # one naming the RL layer from the world
        fh.write('\n_PLANTED = {"module": "rlpomcp.rl.modules.gnn:GNNModule"}\n')
    found = violations(copy)
    assert {(v.module, v.target) for v in found} == {
        ("rlpomcp.methods", "rlpomcp.planner.pomcp:POMCP"),
        ("rlpomcp.world.base", "rlpomcp.rl.modules.gnn:GNNModule"),
    }
    assert all(v.why.startswith('a "module:attr" string: layer ') for v in found)


def test_module_attr_strings_are_only_exact_references_of_the_package():
    source = (
        'a = "rlpomcp.rl.inference:make_learned"\n'
        'b = "see rlpomcp.rl.inference:make_learned"\n'  # prose, not a reference
        'c = "numpy.linalg:norm"\n'  # not the package
        'd = "rlpomcp.records"\n'  # a module name without an attribute
        'e = "rlpomcp.scenarios.ocean:Builder.build"\n'
    )
    assert list(references(source)) == [
        (1, "rlpomcp.rl.inference:make_learned", "rlpomcp.rl.inference"),
        (5, "rlpomcp.scenarios.ocean:Builder.build", "rlpomcp.scenarios.ocean"),
    ]


def test_the_method_registry_names_no_module_above_it():
    refs = [ref for _, ref, _ in references((ROOT / "methods.py").read_text())]
    assert refs == [], "the packages that own methods register them (entry points), methods.py names none"


def test_an_in_package_import_cycle_is_caught_lazy_or_not(tmp_path):
    copy = _copy(tmp_path)
    (copy / "world" / "planted_a.py").write_text("from rlpomcp.world.planted_b import B  # noqa\n")
    (copy / "world" / "planted_b.py").write_text(
        "B = 1\n\n\ndef _lazy():\n    from rlpomcp.world.planted_a import B  # noqa\n"
    )
    with open(copy / "belief" / "hyper.py", "a") as fh:  # the old cycle of the belief, put back
        fh.write("\n\ndef _lazy():\n    from rlpomcp.belief.gp import GPBelief  # noqa\n")
    assert violations(copy) == []  # each import alone is allowed: only the cycle check sees them
    assert cycles(copy) == [
        ("rlpomcp.belief.gp", "rlpomcp.belief.hyper"),
        ("rlpomcp.world.planted_a", "rlpomcp.world.planted_b"),
    ]


def test_a_cycle_through_a_module_attr_string_is_caught(tmp_path):
    copy = _copy(tmp_path)
    (copy / "world" / "planted_a.py").write_text('FACTORY = "rlpomcp.world.planted_b:make"\n')
    (copy / "world" / "planted_b.py").write_text("from rlpomcp.world.planted_a import FACTORY  # noqa\n")
    assert cycles(copy) == [("rlpomcp.world.planted_a", "rlpomcp.world.planted_b")]


def test_the_known_cycles_are_all_still_cycles():
    graph = import_graph(ROOT)
    for members, reason in KNOWN_CYCLES.items():
        assert reason
        for module in members:  # every member imports another member (the cycle is still there)
            assert graph[module] & (members - {module}), module


def test_the_readme_layer_table_is_made_from_the_layers():
    assert len(JOBS) == len(LAYERS)
    text = README.read_text()
    start = text.index("| layer | modules | job |")
    end = text.index("\n\n", start)
    assert text[start : end + 1] == layer_table(ROOT), "paste rlpomcp.layers.layer_table(ROOT) into README.md"
