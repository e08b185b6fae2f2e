"""The one registry of the methods a user can run: name -> :class:`MethodSpec`.

Every reader (the CLI, experiments, evaluation, inference, deploy, search) looks methods up here: what
the method is (``kind``), which environment, encoder and RLModule train it (the paper's Table I), and
the ``module:attr`` path of the factory that builds its move policy. The registry names no module above
it: the packages that own methods register them from above, each through an ``rlpomcp.methods`` entry
point (``pyproject.toml``) naming a tuple of :class:`MethodSpec` (``rlpomcp.baselines``,
``rlpomcp.planner.methods``, ``rlpomcp.search.methods``, ``rlpomcp.rl.methods``), read on the first lookup.
A package of your own registers its methods the same way. Factories are imported only when a policy is
built, so listing methods imports no torch. A method with a ``source_check`` takes a parameter source,
``METHOD@SOURCE`` (``searched-pomcp@FILE.json``, ``searched-pomcp@SCENARIO``), so two parameter sets of one
method can be evaluated side by side.

Layer 4 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``); never a layer
above.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from typing import Any

from rlpomcp.base import MethodOptions, MovePolicy, PlannerParams
from rlpomcp.errors import RlpomcpError, UsageError
from rlpomcp.registry import Registry

__all__ = [
    "KINDS",
    "METHODS",
    "MethodOptions",
    "MethodSpec",
    "REFERENCE_METHOD",
    "ENTRY_POINT_GROUP",
    "check_method",
    "classical_methods",
    "fixed_params",
    "make_policy",
    "module_class",
    "sourced_methods",
    "split_method",
    "trainable_methods",
]

#: What a method is: no planner, a POMCP with set parameters, or a trained model.
KINDS = ("baseline", "planner", "learned")
#: The reference method: the fixed-parameter POMCP that paired differences and the paired-control reward
#: are measured against, whose planner a parameter search's trials run, and that ``deploy`` runs by default.
REFERENCE_METHOD = "naive-pomcp"


@dataclass(frozen=True)
class MethodSpec:
    """One method.

    Attributes:
        name: the name users type.
        title: the paper's name for it.
        kind: one of :data:`KINDS`.
        factory: ``module:attr`` of its policy factory; a ``baseline`` or ``planner`` factory takes a
            :class:`~rlpomcp.base.MethodOptions`, a ``learned`` one the method's name and the options
            (one loader serves all six learned methods).
        help: one line for ``--help`` listings.
        env: ``ParameterSelection`` (the model sets the planner's parameters), ``EndToEnd`` (the model
            picks the moves) or None (nothing to train).
        encoder: observation encoder name (learned methods).
        module: ``module:Class`` path of the RLModule (learned methods).
        model_config: defaults of the module's ``model_config``.
        params: the fixed planner parameters a planner method starts from, which ``MethodOptions.params``
            (``simulate --params``) replaces; None for a method that takes no fixed parameters.
        source_check: ``module:attr`` of the function that checks a ``METHOD@SOURCE`` parameter source
            (raises on a bad one); None for a method that takes no source.
    """

    name: str
    title: str
    kind: str
    factory: str
    help: str = ""
    env: str | None = None
    encoder: str | None = None
    module: str | None = None
    model_config: dict[str, Any] = field(default_factory=dict)
    params: PlannerParams | None = None
    source_check: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"method {self.name!r}: kind {self.kind!r} is not one of {KINDS}")
        if (self.kind == "learned") != (self.env is not None):
            raise ValueError(f"method {self.name!r}: exactly the learned methods have an environment")

    @property
    def trainable(self) -> bool:
        """Whether the method has a model to train."""
        return self.env is not None

    @property
    def uses_planner(self) -> bool:
        """Whether POMCP plans the moves."""
        return self.kind == "planner" or self.env == "ParameterSelection"

    def build(self, options: MethodOptions | None = None) -> MovePolicy:
        """The method's move policy (imports the factory's module now)."""
        module, _, attr = self.factory.partition(":")
        factory = getattr(importlib.import_module(module), attr)
        options = options or MethodOptions()
        return factory(self.name, options) if self.kind == "learned" else factory(options)


#: The entry-point group the packages register their methods under.
ENTRY_POINT_GROUP = "rlpomcp.methods"


def _register_entry_points() -> None:
    """Register every :class:`MethodSpec` the installed packages declare (entry point group
    :data:`ENTRY_POINT_GROUP`): baselines, then planner methods, then learned ones, each package's in its
    own order."""
    from importlib.metadata import entry_points

    found = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: ep.name)
    if not found:
        raise RlpomcpError(
            f"no methods are registered: the {ENTRY_POINT_GROUP!r} entry points of rlpomcp are missing; "
            "install it (`make setup`, or `pip install -e .` in the checkout)"
        )
    specs = [spec for ep in found for spec in ep.load()]
    for spec in sorted(specs, key=lambda spec: KINDS.index(spec.kind)):
        METHODS.register(spec.name, spec, spec.help)


METHODS: Registry[MethodSpec] = Registry("method", loader=_register_entry_points)


def sourced_methods() -> list[str]:
    """The methods whose name may end in ``@SOURCE`` (those with a ``source_check``)."""
    return [n for n in METHODS.names() if METHODS.get(n).source_check is not None]


def split_method(name: str) -> tuple[str, str | None]:
    """``METHOD@SOURCE`` -> ``(METHOD, SOURCE)``, a plain name -> ``(name, None)``.

    UsageError (one line) for an unknown method, a method that takes no source, or an empty source.
    """
    base, sep, source = name.partition("@")
    METHODS.get(base)
    if not sep:
        return base, None
    if METHODS.get(base).source_check is None:
        raise UsageError(
            f"method {name!r}: @SOURCE is taken only by {', '.join(sourced_methods())} "
            "(a searched-parameters file or a scenario)"
        )
    if not source:
        raise UsageError(f"method {name!r}: give a parameters file or a scenario after '@'")
    return base, source


def check_method(name: str) -> str:
    """Validate a method name as users write it, its ``@SOURCE`` included (the file must be readable);
    return the registered method."""
    base, source = split_method(name)
    if source is not None:
        module, _, attr = str(METHODS.get(base).source_check).partition(":")
        getattr(importlib.import_module(module), attr)(source)
    return base


def make_policy(name: str, options: MethodOptions | None = None) -> MovePolicy:
    """Build the move policy registered as ``name`` (``METHOD@SOURCE`` sets ``options.params_source``)."""
    options = options or MethodOptions()
    base, source = split_method(name)
    if source is not None:
        if options.params_source not in (None, source):
            raise UsageError(f"method {name!r} names its parameters already; drop --params-file")
        options = replace(options, params_source=source)
    return METHODS.get(base).build(options)


def fixed_params(name: str) -> PlannerParams:
    """The fixed parameters method ``name`` starts from (:attr:`MethodSpec.params`); a one-line UsageError
    naming the methods that take them when ``name`` takes none."""
    spec = METHODS.get(name) if name in METHODS else None
    if spec is None or spec.params is None:
        takers = [n for n in METHODS.names() if METHODS.get(n).params is not None]
        raise UsageError(f"--params applies to {' and '.join(takers)}, not {name!r}")
    return spec.params


def trainable_methods() -> list[str]:
    """Names of the six methods with a model to train."""
    return [n for n in METHODS.names() if METHODS.get(n).trainable]


def classical_methods() -> tuple[str, ...]:
    """Names of the methods without a model (the baselines and the planner methods), in registry order."""
    return tuple(n for n in METHODS.names() if not METHODS.get(n).trainable)


def module_class(method: MethodSpec) -> type:
    """Import the method's RLModule class."""
    if method.module is None:
        raise ValueError(f"method {method.name!r} has no learned model")
    mod, _, attr = method.module.partition(":")
    return getattr(importlib.import_module(mod), attr)
