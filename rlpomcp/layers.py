"""The package's layers, lowest first, and the check that every import in it respects them.

A module may import modules of its own layer entry (its own package) and of lower layers, never of a
higher one; modules that share a layer but not a package do not import each other either. Lazy imports
(inside functions) and ``TYPE_CHECKING`` imports count the same as top-level ones, since they are what
hid the old cycles. The command modules (``rlpomcp.cli``, ``__main__`` and each package's ``cli``) form
the top layer and may import anything. ``tests/test_layers.py`` runs :func:`violations` over the package.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

from __future__ import annotations

import ast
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
    ("rlpomcp.ipp", "rlpomcp.plot"),  # 9 the episode loop; maps of a world and a trace
    ("rlpomcp.planner", "rlpomcp.baselines"),  # 10 move policies
    ("rlpomcp.rl",),  # 11 environments, encoders, modules, inference, run settings
    ("rlpomcp.evaluation",),  # 12 protocol, episodes, statistics, report
    ("rlpomcp.experiments",),  # 13 training, storage, tracking
    ("rlpomcp.search",),  # 14 the searched-parameter baseline (uses Tune through experiments)
    ("rlpomcp.deploy", "rlpomcp.simulate", "rlpomcp.bench"),  # 15 applications
    ("rlpomcp.cli", "rlpomcp.__main__", "*.cli"),  # 16 the command line
)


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
        return module.endswith(".cli")
    if prefix == "rlpomcp.__init__":
        return module == "rlpomcp"
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> tuple[int, str]:
    """``(layer index, prefix)`` of ``module``; the command modules match before their packages."""
    top = len(LAYERS) - 1
    for prefix in LAYERS[top]:
        if _matches(module, prefix):
            return top, prefix
    best: tuple[int, str] | None = None
    for index, prefixes in enumerate(LAYERS[:top]):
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
    """``(line, imported module)`` of every ``rlpomcp`` import in ``source``, at any depth (lazy ones in
    functions and ``TYPE_CHECKING`` blocks included). ``from a import b`` yields ``a.b`` when ``b`` may be
    a module, so an import of a subpackage is judged by the subpackage."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "rlpomcp":
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] != "rlpomcp":
                continue
            for alias in node.names:
                yield node.lineno, (f"{name}.{alias.name}" if name == "rlpomcp" else name)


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
    if dst == src and src_prefix != dst_prefix and src != len(LAYERS) - 1:
        return f"{src_prefix} and {dst_prefix} share layer {src} and may not import each other"
    return None


def violations(root: Path) -> list[Violation]:
    """Every import in the package at ``root`` (the ``rlpomcp`` directory) against :data:`LAYERS`."""
    found: list[Violation] = []
    for path in sorted(root.rglob("*.py")):
        module = module_name(path, root)
        for line, target in imports(path.read_text(), module, path.name == "__init__.py"):
            why = check_import(module, target)
            if why is not None:
                found.append(Violation(module, line, target, why))
    return found
