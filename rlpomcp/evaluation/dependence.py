"""Does a learned RL-POMCP policy use what it measured? Its parameters' dependence on the move index and on
the observation.

Two measures per parameter, in its action coordinate (:mod:`rlpomcp.rl.actions`): **R² by move index**
(the share of the parameter's variance the per-move-index means explain; 1 is a schedule, 0 says the move
index tells nothing) and **swap change** (the mean ``|change|`` when the policy is asked again with the
observation of another episode at the same move index, over the parameter's standard deviation; 0: the
observation does not matter). :func:`state_dependence` plays episodes recording each decision
(:class:`DecisionRecorder`) and :func:`measure` acts on the swapped observations; :func:`move_index_r2`
gives the first measure from an evaluation's rows alone. Definitions in full:
docs/design/evaluation.md ("State dependence")."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Hashable, Sequence
from typing import Any, NamedTuple

import numpy as np

from rlpomcp.records import EvalEpisode

#: The planner parameters, in the action's order.
PARAMETERS = ("rollouts", "gamma", "ttest_p", "max_depth")


class ParameterDependence(NamedTuple):
    """One parameter's dependence (NaN where the parameter never changes)."""

    parameter: str
    r2_move: float
    swap_change: float
    std: float


class StateDependence(NamedTuple):
    """The state dependence of one policy over a set of episodes."""

    method: str
    episodes: int
    decisions: int
    swaps: int
    parameters: tuple[ParameterDependence, ...]


class RecordedDecision(NamedTuple):
    """One planning decision of a learned parameter policy.

    Attributes:
        group: what swap partners share (environment, objective).
        episode: the episode's id within the group.
        move: the move index the decision was made at.
        obs: the encoded observation the policy acted on.
        state: the policy's recurrent state before it acted (None for a stateless one).
        coords: the parameters it chose, in action coordinates. Shape ``(4,)``.
    """

    group: tuple
    episode: Hashable
    move: int
    obs: dict[str, np.ndarray]
    state: Any
    coords: np.ndarray


def coordinates(action: np.ndarray) -> np.ndarray:
    """The parameters an action sets, in their action coordinates (clipped to the box, integers
    rounded). Shapes: ``(4,) -> (4,)``."""
    from rlpomcp.rl.actions import action_to_params

    return value_coordinates(action_to_params(action).as_dict())


def value_coordinates(values: dict[str, float]) -> np.ndarray:
    """Planner parameter values in their action coordinates, clipped to ``[-1, 1]``.

    Shapes: returns ``(4,)`` in :data:`PARAMETERS` order.
    """
    from rlpomcp.planner.params import PARAM_RANGES
    from rlpomcp.rl.actions import LOG_SCALED

    out = np.zeros(len(PARAMETERS))
    for i, name in enumerate(PARAMETERS):
        lo, hi = PARAM_RANGES[name]
        v = min(max(float(values[name]), lo), hi)
        if name in LOG_SCALED:
            u = (np.log(v) - np.log(lo)) / (np.log(hi) - np.log(lo))
        else:
            u = (v - lo) / (hi - lo)
        out[i] = 2.0 * u - 1.0
    return out


def r2_by_move(moves: Sequence[int], values: Sequence[float]) -> float:
    """The share of the variance of ``values`` that their per-move-index means explain (NaN when the
    values do not vary). Shapes: ``moves`` and ``values`` ``(n,)``."""
    x = np.asarray(values, dtype=np.float64)
    total = float(np.sum((x - x.mean()) ** 2))
    if len(x) < 2 or total <= 1e-12 * max(1.0, float(np.sum(x * x))):
        return float("nan")
    groups: dict[int, list[float]] = defaultdict(list)
    for m, v in zip(moves, x, strict=True):
        groups[int(m)].append(float(v))
    within = sum(float(np.sum((np.array(v) - np.mean(v)) ** 2)) for v in groups.values())
    return 1.0 - within / total


class DecisionRecorder:
    """A parameter policy that asks ``actor`` exactly as
    :class:`~rlpomcp.rl.inference.LearnedParameterPolicy` does and records every decision.

    Set :attr:`group` and :attr:`episode` before an episode; each reset without a new :attr:`episode`
    counts the episodes.
    """

    def __init__(self, actor: Any):
        self.actor = actor
        self.decisions: list[RecordedDecision] = []
        self.group: tuple = ()
        self.episode: Hashable = -1

    def reset(self, episode: Any) -> None:
        self.actor.reset()
        if isinstance(self.episode, int):
            self.episode += 1

    def params(self, episode: Any):  # noqa: ANN201 - PlannerParams
        from rlpomcp.rl.actions import action_to_params

        obs = self.actor.encoder.encode(episode)
        state = getattr(self.actor, "state", None)
        action = np.asarray(self.actor.act(obs))
        record = RecordedDecision(
            self.group, self.episode, int(episode.step_index), obs, state, coordinates(action)
        )
        self.decisions.append(record)
        return action_to_params(action)


def recording(policy: Any) -> tuple[Any, DecisionRecorder]:
    """A copy of RL-POMCP move policy ``policy`` (a :class:`~rlpomcp.planner.policies.PlannerPolicy` whose
    parameter policy has an ``actor``) that records its decisions, and the recorder."""
    from rlpomcp.planner.policies import PlannerPolicy

    recorder = DecisionRecorder(policy.parameter_policy.actor)
    return PlannerPolicy(policy.planner, recorder, policy.name), recorder


def state_dependence(
    policy: Any, episodes: Sequence[tuple[Any, Any, int]], progress: str = ""
) -> StateDependence:
    """Play ``episodes`` (world, :class:`~rlpomcp.ipp.EpisodeConfig`, seed) with ``policy`` and measure
    its state dependence (module docstring).

    ``policy`` is a :class:`~rlpomcp.planner.policies.PlannerPolicy` whose parameter policy has an
    ``actor`` (:class:`~rlpomcp.rl.inference.ModuleActor` or anything with ``encoder.encode(episode)``,
    ``act(obs)``, ``reset()`` and optionally a recurrent ``state``). Swaps pair episodes of one
    environment (world scenario) and objective. ``progress``: a progress bar with this title.
    """
    from tqdm import tqdm

    from rlpomcp.ipp import run_episode

    player, recorder = recording(policy)
    for world, config, seed in tqdm(episodes, desc=progress, unit="episode", disable=not progress):
        recorder.group = (str(world.info.get("scenario", world.name.split("/")[0])), config.objective)
        run_episode(world, player, config, seed)
    return measure(recorder.decisions, recorder.actor, policy.name)


def measure(decisions: Sequence[RecordedDecision], actor: Any, method: str) -> StateDependence:
    """The state dependence of ``actor`` from its recorded ``decisions``: R² by move index over them, and
    the swap change from asking ``actor`` again on each decision's partner observation."""
    coords = np.array([d.coords for d in decisions]).reshape(-1, len(PARAMETERS))
    moves = [d.move for d in decisions]
    at: dict[tuple, dict[Hashable, RecordedDecision]] = defaultdict(dict)
    for d in decisions:
        at[(d.group, d.move)].setdefault(d.episode, d)
    order = {e: i for i, e in enumerate(dict.fromkeys(d.episode for d in decisions))}
    deltas = []
    for d in decisions:
        others = sorted((e for e in at[(d.group, d.move)] if e != d.episode), key=order.__getitem__)
        if not others:
            continue
        later = [e for e in others if order[e] > order[d.episode]]
        partner = at[(d.group, d.move)][(later or others)[0]]
        if hasattr(actor, "state"):
            actor.state = d.state
        deltas.append(np.abs(coordinates(np.asarray(actor.act(partner.obs))) - d.coords))
    delta = np.array(deltas).reshape(-1, len(PARAMETERS))
    out = []
    for j, name in enumerate(PARAMETERS):
        std = float(np.std(coords[:, j])) if len(coords) else float("nan")
        varies = np.isfinite(std) and std > 1e-9
        swap = float(np.mean(delta[:, j]) / std) if varies and len(delta) else float("nan")
        r2 = r2_by_move(moves, coords[:, j]) if len(coords) else float("nan")
        out.append(ParameterDependence(name, r2, swap, std))
    episodes = len({(d.group, d.episode) for d in decisions})
    return StateDependence(method, episodes, len(decisions), len(delta), tuple(out))


def move_index_r2(rows: Sequence[EvalEpisode], method: str) -> dict[str, float]:
    """Per parameter, the R² by move index of ``method``'s chosen parameters over every row that recorded
    them (the evaluation's held-out episodes)."""
    moves: list[int] = []
    coords: list[np.ndarray] = []
    for r in rows:
        if r.method != method or not r.plan_steps:
            continue
        for i, step in enumerate(r.plan_steps):
            moves.append(int(step))
            coords.append(value_coordinates({name: getattr(r, name)[i] for name in PARAMETERS}))
    if not coords:
        return {}
    table = np.array(coords)
    return {name: r2_by_move(moves, table[:, j]) for j, name in enumerate(PARAMETERS)}


def dependence_markdown(results: Sequence[StateDependence], all_rows: dict[str, dict[str, float]]) -> str:
    """Markdown: per learned method and parameter, R² by move index (replayed episodes, and every
    evaluation episode) and the swap change."""
    if not results:
        return ""
    lines = [
        "Per parameter (action coordinate in [-1, 1]): **R² by move index** is the share of its variance "
        "that the per-move-index means explain (1: a schedule over the move number); **swap change** is "
        "the mean |change| when the observation is swapped for another episode's at the same move index "
        "(same environment and objective), divided by the parameter's standard deviation (0: what the "
        "robot measured does not matter). Both are measured on the decisions recorded in the first few "
        "(world, seed) pairs of one environment under every objective (counted in the last column); "
        "R² over all episodes uses every evaluation row of the method.",
        "",
        "| method | parameter | std | R² by move (these episodes) | R² by move (all episodes) | swap change "
        "| episodes / decisions / swaps |",
        "|---|---|---|---|---|---|---|",
    ]
    for res in results:
        everyone = all_rows.get(res.method, {})
        for p in res.parameters:
            lines.append(
                f"| {res.method} | {p.parameter} | {_f(p.std)} | {_f(p.r2_move)} | "
                f"{_f(everyone.get(p.parameter, float('nan')))} | {_f(p.swap_change)} | "
                f"{res.episodes} / {res.decisions} / {res.swaps} |"
            )
    return "\n".join(lines)


def _f(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.3f}"
