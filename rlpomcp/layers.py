"""The package's layers, lowest first, and the check that every import in it respects them.

A module may import modules of its own layer entry (its own package) and of lower layers, never of a
higher one; modules that share a layer but not a package do not import each other either. Lazy imports
(inside functions), ``TYPE_CHECKING`` imports and ``"module:attr"`` strings (the registries' factory
paths, imported when used) count the same as top-level imports. No import cycle either, inside a package
or across packages (:func:`cycles`). The command modules (``rlpomcp.cli``, ``__main__`` and each package's
``cli``) form the layer :data:`CLI_LAYER` and may import anything of the package. Above them all is the
checkout's ``benchmarks/`` package, which may import anything; nothing in the package imports it.
``tests/test_layers.py`` runs :func:`violations` and :func:`cycles` over the package and checks the
README's layer table against :func:`layer_table`.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

#: Lowest first. Each entry is a tuple of module prefixes (a prefix is a module and everything below it).
LAYERS: tuple[tuple[str, ...], ...] = (
    # 0 foundation: errors, the layer check, the project root, progress lines
    ("rlpomcp.__init__", "rlpomcp.errors", "rlpomcp.layers", "rlpomcp.roots", "rlpomcp.progress"),
    # 1 name registries, MLflow experiment, worker pools
    ("rlpomcp.registry", "rlpomcp.argtypes", "rlpomcp.tracking", "rlpomcp.pool"),
    ("rlpomcp.objectives",),  # 2 the objective formulas
    ("rlpomcp.base",),  # 3 what several layers share (parameters, decision, episode settings, protocols)
    ("rlpomcp.records", "rlpomcp.methods"),  # 4 episode records; the method registry
    ("rlpomcp.data",),  # 5 corpus, readers, store, split
    ("rlpomcp.world",),  # 6 fields, lattices, sensors
    ("rlpomcp.belief",),  # 7 the GP belief
    ("rlpomcp.scenarios",),  # 8 worlds from data
    ("rlpomcp.ipp", "rlpomcp.plot", "rlpomcp.cliflags"),  # 9 the episode loop; maps; shared CLI flags
    ("rlpomcp.planner", "rlpomcp.baselines"),  # 10 move policies
    ("rlpomcp.rl",),  # 11 environments, encoders, modules, inference, run settings
    ("rlpomcp.evaluation",),  # 12 protocol, episodes, statistics, report
    ("rlpomcp.experiments",),  # 13 training, storage, tracking
    ("rlpomcp.search",),  # 14 the searched-parameter baseline (uses Tune through experiments)
    ("rlpomcp.deploy", "rlpomcp.simulate"),  # 15 applications
    ("rlpomcp.cli", "rlpomcp.__main__", "*.cli"),  # 16 the command line
    ("benchmarks",),  # 17 the checkout's benchmarks and diagnostics, outside the package
)
#: The layer of the command modules (``*.cli`` matches any ``cli`` module of the package).
CLI_LAYER = 16
#: Top-level packages whose imports the check reads: the package and the benchmarks above it.
PACKAGES = ("rlpomcp", "benchmarks")

#: What each layer of :data:`LAYERS` does, one line each (the README's layer table is made of these).
JOBS: tuple[str, ...] = (
    "errors, this layer check, the project root, progress lines",
    "name registries whose errors list the valid names, argument types, the MLflow experiment, worker pools",
    "the objective formulas: entropy, expected improvement, probability of improvement",
    "what several layers share: planner parameters, decisions, episode settings, protocols",
    "episode records; the method registry",
    "ERDDAP fetch, readers by content (netCDF layouts, ERDDAP `.csvp`/`.csv`, CSV with a column map, "
    "Slocum binaries and DBD_ASC, SeaExplorer logs), cleaning, corpus store, a split by deployment that "
    "never moves, windows",
    "ground-truth fields (interpolated real data, rasters, light physics), pose lattice with mask, sensors",
    "GP belief: squared-exponential kernel, incremental Cholesky, ML-II refits, fantasy conditioning",
    "the scenarios: worlds built from the shipped data",
    "the one episode loop (simulation, evaluation, RL envs and deployment all use it); maps of a world and a "
    "trace; the command-line flags several commands share",
    "move policies: POMCP with t-test commitment, `naive-pomcp`, `tuned-pomcp`; lawnmower, random, greedy",
    "gymnasium envs (`ParameterSelection`, `EndToEnd`), encoders, GNN / LSTM / MLP RLModules, inference "
    "without Ray, run settings",
    "evaluation protocol, episodes, paired statistics, report",
    "`tune_configs/*.yaml` -> Ray Tune trials -> MLflow runs, checkpoints, evaluation tables",
    "the searched-parameter baseline (`search-params`, `searched-pomcp`; Tune through experiments)",
    "applications: deploy a policy to a real robot (`sim-robot` for a dry run), simulate",
    "the command line",
    "benchmarks and diagnostics (`python -m benchmarks`, `make bench`): in the checkout, not installed; no "
    "module of `rlpomcp/` imports them",
)

#: Import cycles allowed here (their modules), each with the reason. Any other cycle is reported.
KNOWN_CYCLES: dict[frozenset[str], str] = {
    frozenset({"rlpomcp.data.readers", "rlpomcp.data.seaexplorer", "rlpomcp.data.slocum"}): (
        "readers.read_raw and detect_format dispatch (lazily) to the raw-log readers, which build on the "
        "Trajectory, RawRead, FileProblem and finish_columns of readers; moving those into a module of "
        "their own breaks it"
    ),
}

#: A ``"module:attr"`` string of :data:`PACKAGES`: the module path, a colon, a dotted attribute.
REFERENCE = re.compile(r"^((?:rlpomcp|benchmarks)(?:\.\w+)*):([A-Za-z_]\w*(?:\.\w+)*)$")


class Violation(NamedTuple):
    """One import against the layer order.

    Attributes:
        module: the importing module.
        line: line of the import.
        target: the imported module.
        why: which layers (or siblings) are involved.
    """

    module: str
    line: int
    target: str
    why: str


def _matches(module: str, prefix: str) -> bool:
    if prefix == "*.cli":
        return module.startswith("rlpomcp.") and module.endswith(".cli")
    if prefix == "rlpomcp.__init__":
        return module == "rlpomcp"
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> tuple[int, str]:
    """``(layer index, prefix)`` of ``module``; the command modules match before their packages."""
    for prefix in LAYERS[CLI_LAYER]:
        if _matches(module, prefix):
            return CLI_LAYER, prefix
    best: tuple[int, str] | None = None
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if _matches(module, prefix) and (best is None or len(prefix) > len(best[1])):
                best = (index, prefix)
    if best is None:
        raise KeyError(f"module {module} is in no layer of rlpomcp.layers.LAYERS; add it")
    return best


def module_name(path: Path, root: Path) -> str:
    """Dotted name of the source file ``path`` of the package whose directory is ``root``."""
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(source: str, module: str, is_package: bool) -> Iterator[tuple[int, str]]:
    """``(line, imported module)`` of every import of :data:`PACKAGES` in ``source``, at any depth (lazy
    ones in functions and ``TYPE_CHECKING`` blocks included). ``from a import b`` yields ``a.b`` when ``b``
    may be a module, so an import of a subpackage is judged by the subpackage."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PACKAGES:
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                yield node.lineno, (f"{name}.{alias.name}" if name in PACKAGES else name)


def check_import(module: str, target: str) -> str | None:
    """Why ``module`` may not import ``target`` (None when it may)."""
    if target == "rlpomcp" or target.startswith("rlpomcp.__"):
        target = "rlpomcp"
    try:
        layer_of(target)
    except KeyError:
        target = target.rpartition(".")[0]  # ``from rlpomcp.pkg import name`` where name is no module
    src, src_prefix = layer_of(module)
    dst, dst_prefix = layer_of(target)
    if dst > src:
        return f"layer {src} ({src_prefix}) imports layer {dst} ({dst_prefix})"
    if dst == src and src_prefix != dst_prefix and src != CLI_LAYER:
        return f"{src_prefix} and {dst_prefix} share layer {src} and may not import each other"
    return None


def references(source: str) -> Iterator[tuple[int, str, str]]:
    """``(line, string, module)`` of every ``"module:attr"`` string of the package in ``source``: the
    factories and classes that registries import by name, which are imports all the same."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = REFERENCE.match(node.value)
            if match:
                yield node.lineno, node.value, match.group(1)


def _sources(root: Path) -> Iterator[tuple[str, str, bool]]:
    for path in sorted(root.rglob("*.py")):
        yield module_name(path, root), path.read_text(), path.name == "__init__.py"


def _references(module: str, source: str) -> Iterator[tuple[int, str, str]]:
    if module != __name__:  # this module's tables name other modules' strings; it imports none of them
        yield from references(source)


def violations(root: Path) -> list[Violation]:
    """Every import and ``"module:attr"`` string in the package at ``root`` (the ``rlpomcp`` directory)
    against :data:`LAYERS`."""
    found: list[Violation] = []
    for module, source, is_package in _sources(root):
        for line, target in imports(source, module, is_package):
            why = check_import(module, target)
            if why is not None:
                found.append(Violation(module, line, target, why))
        for line, ref, target in _references(module, source):
            why = check_import(module, target)
            if why is not None:
                found.append(Violation(module, line, ref, f'a "module:attr" string: {why}'))
    return found


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports or names in a ``"module:attr"`` string.
    ``from pkg import name`` is an edge to ``pkg`` (its
    ``__init__`` runs) unless ``pkg.name`` is a module."""
    sources = list(_sources(root))
    modules = {module for module, _, _ in sources}
    graph: dict[str, set[str]] = {module: set() for module in modules}
    for module, source, is_package in sources:
        targets = [target for _, target in imports(source, module, is_package)]
        targets += [t for _, _, t in _references(module, source)]
        for target in targets:
            while target not in modules and "." in target:
                target = target.rpartition(".")[0]
            if target in modules and target != module:
                graph[module].add(target)
    return graph


def cycles(root: Path) -> list[tuple[str, ...]]:
    """The import cycles of the package at ``root`` (each a sorted tuple of the modules of one strongly
    connected component of :func:`import_graph`), those of :data:`KNOWN_CYCLES` excepted."""
    graph = import_graph(root)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[tuple[str, ...]] = []

    def visit(start: str) -> None:  # Tarjan's algorithm, iterative (no recursion limit)
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 and frozenset(component) not in KNOWN_CYCLES:
                    found.append(tuple(sorted(component)))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return sorted(found)


def _where(prefix: str, root: Path) -> str:
    if prefix == "*.cli":
        return "`*/cli.py`"
    if prefix == "rlpomcp.__init__":
        return "`rlpomcp/__init__.py`"
    path = prefix.replace(".", "/")
    return f"`{path}/`" if (root.parent / path).is_dir() else f"`{path}.py`"


def layer_table(root: Path) -> str:
    """The README's layer table (Markdown), made from :data:`LAYERS` and :data:`JOBS`; ``root`` is the
    ``rlpomcp`` directory (it tells packages from modules)."""
    rows = ["| layer | modules | job |", "|---|---|---|"]
    for number, (prefixes, job) in enumerate(zip(LAYERS, JOBS, strict=True)):
        rows.append(f"| {number} | {', '.join(_where(p, root) for p in prefixes)} | {job} |")
    return "\n".join(rows) + "\n"
