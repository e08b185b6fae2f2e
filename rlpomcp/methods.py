"""Registry of the methods a user can run: name -> factory of a :class:`~rlpomcp.ipp.MovePolicy`.

Factories take a :class:`MethodOptions` and are imported lazily, so listing methods imports no torch.
A method name may carry a parameter source, ``METHOD@SOURCE`` (only the methods of :data:`SOURCED_METHODS`:
``searched-pomcp@FILE.json`` reads that searched-parameters file, ``searched-pomcp@SCENARIO`` the shipped
files searched on that scenario), so two parameter sets of one method can be evaluated side by side.
The paper's Table I methods map onto (env, encoder, module) triples in :mod:`rlpomcp.rl.methods`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from rlpomcp.errors import UsageError
from rlpomcp.ipp import MovePolicy
from rlpomcp.planner.params import PlannerParams
from rlpomcp.registry import Registry


@dataclass(frozen=True)
class MethodOptions:
    """Options a method may use.

    Attributes:
        checkpoint: a trained checkpoint (learned methods need one).
        params: fixed planner parameters overriding a planner method's defaults.
        params_source: where ``searched-pomcp`` reads its parameters: a searched-parameters file
            (``*.json``) or a scenario whose shipped files it uses (None: the shipped ocean-ctd ones).
    """

    checkpoint: Path | None = None
    params: PlannerParams | None = None
    params_source: str | None = None


def _learned(name: str) -> Callable[[MethodOptions], MovePolicy]:
    """Factory of a learned method: loads its checkpoint (importing torch only when it is called)."""

    def factory(options: MethodOptions) -> MovePolicy:
        from rlpomcp.rl.inference import make_learned

        return make_learned(name, options)

    factory.__name__ = f"make_{name.replace('-', '_')}"
    return factory


METHODS: Registry = Registry("method")
METHODS.register("lawnmower", "rlpomcp.baselines:make_lawnmower", "boustrophedon survey, as field teams run")
METHODS.register("random", "rlpomcp.baselines:make_random", "uniform random legal moves")
METHODS.register("greedy", "rlpomcp.baselines:make_greedy", "best one-step move by the objective")
METHODS.register(
    "naive-pomcp",
    "rlpomcp.planner.methods:make_naive_pomcp",
    "POMCP with fixed conservative parameters + t-test",
)
METHODS.register(
    "tuned-pomcp",
    "rlpomcp.planner.methods:make_tuned_pomcp",
    "POMCP with Beta(6,1) rollout allocation, t-test 0.05, best-arm early stop",
)
METHODS.register(
    "searched-pomcp",
    "rlpomcp.search.method:make_searched_pomcp",
    "POMCP with fixed parameters found by a Ray Tune search on Ocean-CTD training windows",
)
for _name, _help in (
    ("gnn-rl-pomcp", "GNN RL-POMCP: a trained GNN sets the planner's parameters (needs --checkpoint)"),
    ("lstm-rl-pomcp", "LSTM RL-POMCP: a trained LSTM sets the planner's parameters (needs --checkpoint)"),
    ("metadata-rl-pomcp", "Metadata RL-POMCP: parameters from the metadata only (needs --checkpoint)"),
    (
        "fixed-length-rl-pomcp",
        "Fixed-Length RL-POMCP: parameters from the last 10 samples (needs --checkpoint)",
    ),
    ("gnn-rl", "GNN RL: a trained GNN picks the moves, no planner (needs --checkpoint)"),
    ("lstm-rl", "LSTM RL: a trained LSTM picks the moves, no planner (needs --checkpoint)"),
):
    METHODS.register(_name, _learned(_name), _help)


#: Methods whose name may end in ``@SOURCE`` (where their fixed parameters come from).
SOURCED_METHODS = ("searched-pomcp",)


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
        from rlpomcp.search.method import SearchedParameters

        SearchedParameters.from_source(source)
    return base


def make_policy(name: str, options: MethodOptions | None = None) -> MovePolicy:
    """Build the move policy registered as ``name`` (``METHOD@SOURCE`` sets ``options.params_source``)."""
    options = options or MethodOptions()
    base, source = split_method(name)
    if source is not None:
        if options.params_source not in (None, source):
            raise UsageError(f"method {name!r} names its parameters already; drop --params-file")
        options = replace(options, params_source=source)
    return METHODS.get(base)(options)
