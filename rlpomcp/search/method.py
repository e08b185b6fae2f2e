"""``searched-pomcp``: ``naive-pomcp``'s planner with the parameters a Tune search found.

The parameters come from the shipped files (:data:`~rlpomcp.search.paramfile.SHIPPED_DIR`), searched on
Ocean-CTD training windows: those searched for the episode's objective when there is such a file, else
those of the search pooled over objectives. ``MethodOptions.params``, if given, overrides them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.policies import PlannerPolicy
from rlpomcp.planner.pomcp import POMCPPlanner
from rlpomcp.search.paramfile import DEFAULT_SCENARIO, SHIPPED_DIR, load_for_objective

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode
    from rlpomcp.methods import MethodOptions


class SearchedParameters:
    """Fixed parameters read, per episode objective, from a directory of searched-parameters files.

    Attributes:
        directory: where the files are.
        scenario: whose search to use.
        override: parameters used instead of the files.
        source: the file the current episode's parameters came from (None with an override).
    """

    def __init__(
        self,
        directory: Path = SHIPPED_DIR,
        scenario: str = DEFAULT_SCENARIO,
        override: PlannerParams | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.scenario = scenario
        self.override = override
        self.source: Path | None = None
        self._value: PlannerParams | None = override

    def reset(self, episode: Episode) -> None:
        """Read the parameters for the episode's objective (DataError if no file applies)."""
        if self.override is None:
            self._value, self.source = load_for_objective(
                episode.objective.name, self.directory, self.scenario
            )

    def params(self, episode: Episode) -> PlannerParams:
        """The same parameters at every step of the episode."""
        if self._value is None:
            self.reset(episode)
        assert self._value is not None
        return self._value


def make_searched_pomcp(options: MethodOptions) -> PlannerPolicy:
    """Factory registered as ``searched-pomcp`` (plain POMCP + t-test, as ``naive-pomcp``)."""
    return PlannerPolicy(POMCPPlanner(), SearchedParameters(override=options.params), "searched-pomcp")
