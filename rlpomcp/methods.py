"""The one registry of the methods a user can run: name -> :class:`MethodSpec`.

Every reader (the CLI, experiments, evaluation, inference, deploy, search) looks methods up here: what
the method is (``kind``), which environment, encoder and RLModule train it (the paper's Table I), and
the ``module:attr`` path of the factory that builds its move policy. Factories are imported only when a
policy is built, so listing methods imports no torch. A method name may carry a parameter source,
``METHOD@SOURCE`` (only the methods of :data:`SOURCED_METHODS`: ``searched-pomcp@FILE.json`` reads that
searched-parameters file, ``searched-pomcp@SCENARIO`` the shipped files searched on that scenario), so two
parameter sets of one method can be evaluated side by side.

Layer 4 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``); never a layer
above.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field, replace
from typing import Any

from rlpomcp.base import MethodOptions, MovePolicy, PlannerParams
from rlpomcp.errors import UsageError
from rlpomcp.registry import Registry

__all__ = [
    "KINDS",
    "METHODS",
    "MethodOptions",
    "MethodSpec",
    "REFERENCE_METHOD",
    "SOURCED_METHODS",
    "check_method",
    "classical_methods",
    "fixed_params",
    "make_policy",
    "module_class",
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


_GNN = "rlpomcp.rl.modules.gnn:GNNModule"
_LSTM = "rlpomcp.rl.modules.lstm:LSTMModule"
_MLP = "rlpomcp.rl.modules.mlp:MLPModule"
_LEARNED = "rlpomcp.rl.inference:make_learned"
_SEQ = {"max_seq_len": 50}

METHODS: Registry[MethodSpec] = Registry("method")
for _spec in (
    MethodSpec(
        "lawnmower",
        "Lawnmower",
        "baseline",
        "rlpomcp.baselines:make_lawnmower",
        "boustrophedon survey, as field teams run",
    ),
    MethodSpec("random", "Random", "baseline", "rlpomcp.baselines:make_random", "uniform random legal moves"),
    MethodSpec(
        "greedy", "Greedy", "baseline", "rlpomcp.baselines:make_greedy", "best one-step move by the objective"
    ),
    MethodSpec(
        REFERENCE_METHOD,
        "Naive POMCP",
        "planner",
        "rlpomcp.planner.policies:make_naive_pomcp",
        "POMCP with fixed conservative parameters + t-test",
        # 100 rollouts (the default 5,000-rollout budget over 50 moves), a middle discount, a medium
        # horizon, and a strict t-test (p < 0.01) so that only clearly separated moves are committed
        params=PlannerParams(rollouts=100, gamma=0.9, ttest_p=0.01, max_depth=10),
    ),
    MethodSpec(
        "tuned-pomcp",
        "Empirically Tuned POMCP",
        "planner",
        "rlpomcp.planner.policies:make_tuned_pomcp",
        "POMCP with Beta(6,1) rollout allocation, t-test 0.05, best-arm early stop",
        # the predecessor's gamma 0.8 and t-test 0.05; its rollouts come from the Beta curve
        params=PlannerParams(rollouts=100, gamma=0.8, ttest_p=0.05, max_depth=10),
    ),
    MethodSpec(
        "searched-pomcp",
        "Searched POMCP",
        "planner",
        "rlpomcp.search.method:make_searched_pomcp",
        "POMCP with fixed parameters found by a Ray Tune search on Ocean-CTD training windows",
    ),
    MethodSpec(
        "gnn-rl",
        "GNN RL",
        "learned",
        _LEARNED,
        "GNN RL: a trained GNN picks the moves, no planner (the shipped policy, or --checkpoint)",
        "EndToEnd",
        "graph",
        _GNN,
    ),
    MethodSpec(
        "lstm-rl",
        "LSTM RL",
        "learned",
        _LEARNED,
        "LSTM RL: a trained LSTM picks the moves, no planner (needs --checkpoint)",
        "EndToEnd",
        "last-sample",
        _LSTM,
        _SEQ,
    ),
    MethodSpec(
        "metadata-rl-pomcp",
        "Metadata RL-POMCP",
        "learned",
        _LEARNED,
        "Metadata RL-POMCP: parameters from the metadata only (needs --checkpoint)",
        "ParameterSelection",
        "metadata",
        _MLP,
    ),
    MethodSpec(
        "fixed-length-rl-pomcp",
        "Fixed-Length RL-POMCP",
        "learned",
        _LEARNED,
        "Fixed-Length RL-POMCP: parameters from the last 10 samples (needs --checkpoint)",
        "ParameterSelection",
        "fixed-length",
        _MLP,
    ),
    MethodSpec(
        "gnn-rl-pomcp",
        "GNN RL-POMCP",
        "learned",
        _LEARNED,
        "GNN RL-POMCP: a trained GNN sets the planner's parameters (the shipped policy, or --checkpoint)",
        "ParameterSelection",
        "graph",
        _GNN,
    ),
    MethodSpec(
        "lstm-rl-pomcp",
        "LSTM RL-POMCP",
        "learned",
        _LEARNED,
        "LSTM RL-POMCP: a trained LSTM sets the planner's parameters (needs --checkpoint)",
        "ParameterSelection",
        "last-sample",
        _LSTM,
        _SEQ,
    ),
):
    METHODS.register(_spec.name, _spec, _spec.help)


#: Methods whose name may end in ``@SOURCE``, and the ``module:attr`` of the function that checks a source.
SOURCED_METHODS: dict[str, str] = {"searched-pomcp": "rlpomcp.search.method:check_params_source"}


def split_method(name: str) -> tuple[str, str | None]:
    """``METHOD@SOURCE`` -> ``(METHOD, SOURCE)``, a plain name -> ``(name, None)``.

    UsageError (one line) for an unknown method, a method that takes no source, or an empty source.
    """
    base, sep, source = name.partition("@")
    METHODS.get(base)
    if not sep:
        return base, None
    if base not in SOURCED_METHODS:
        raise UsageError(
            f"method {name!r}: @SOURCE is taken only by {', '.join(SOURCED_METHODS)} "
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
        module, _, attr = SOURCED_METHODS[base].partition(":")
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
