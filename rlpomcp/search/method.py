"""``searched-pomcp``: ``naive-pomcp``'s planner with the parameters a Tune search found.

Where the parameters come from (``MethodOptions.params_source``, or ``searched-pomcp@SOURCE``):

* nothing: the shipped files (:data:`~rlpomcp.search.paramfile.SHIPPED_DIR`) searched on Ocean-CTD
  training windows -- those searched for the episode's objective when there is such a file, else those of
  the search pooled over objectives;
* a scenario (``searched-pomcp@lake-chlorophyll``): the same lookup in the shipped files of that scenario's
  own search, so per-environment parameters can be evaluated beside the Ocean-CTD ones, paired;
* a file (``searched-pomcp@path/to/params.json``; any source ending in ``.json`` or naming a path): that
  searched-parameters file, for every objective.

A missing or invalid source is a one-line DataError / UsageError when the policy is built, before any
episode runs. ``MethodOptions.params``, if given, overrides every source.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from rlpomcp.errors import DataError
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.policies import PlannerPolicy
from rlpomcp.planner.pomcp import POMCPPlanner
from rlpomcp.search.episodes import POOLED
from rlpomcp.search.paramfile import DEFAULT_SCENARIO, SHIPPED_DIR, file_name, load_for_objective, read_params

if TYPE_CHECKING:
    from rlpomcp.base import MethodOptions
    from rlpomcp.ipp import Episode


def is_file_source(source: str) -> bool:
    """A source names a file (rather than a scenario) when it ends in ``.json`` or contains a path
    separator."""
    return source.endswith(".json") or "/" in source or os.sep in source


class SearchedParameters:
    """Fixed parameters read, per episode objective, from a directory of searched-parameters files, or
    from one file for every objective.

    Attributes:
        directory: where the files are.
        scenario: whose search to use.
        override: parameters used instead of the files.
        file: one file used for every objective (instead of the directory lookup).
        source: the file the current episode's parameters came from (None with an override).
    """

    def __init__(
        self,
        directory: Path = SHIPPED_DIR,
        scenario: str = DEFAULT_SCENARIO,
        override: PlannerParams | None = None,
        file: Path | None = None,
    ) -> None:
        self.directory = Path(directory)
        self.scenario = scenario
        self.override = override
        self.file = Path(file) if file is not None else None
        self.source: Path | None = None
        self._value: PlannerParams | None = override
        if override is None and self.file is not None:
            self._value, self.source = read_params(self.file)[0], self.file

    @classmethod
    def from_source(
        cls, source: str | None, override: PlannerParams | None = None, directory: Path | None = None
    ) -> SearchedParameters:
        """The parameters of a source (see the module docstring), checked now: a file must be a readable
        searched-parameters file, a scenario a known one with at least one file in ``directory`` (default
        the shipped files)."""
        directory = Path(directory) if directory is not None else SHIPPED_DIR
        if source is None:
            return cls(directory, override=override)
        if is_file_source(source):
            return cls(directory, override=override, file=Path(source))
        from rlpomcp.objectives import OBJECTIVES
        from rlpomcp.scenarios import parse_spec

        parse_spec(source)
        names = [file_name(source, o) for o in (*OBJECTIVES.names(), POOLED)]
        if not any((directory / n).exists() for n in names):
            raise DataError(
                f"no searched parameters for {source} ({file_name(source, POOLED)}) in {directory}; "
                f"run `rlpomcp search-params --scenario {source} --objective all --out {directory}` "
                "or give a parameters file (searched-pomcp@FILE.json)"
            )
        return cls(directory, source, override)

    def reset(self, episode: Episode) -> None:
        """Read the parameters for the episode's objective (DataError if no file applies)."""
        if self.override is None and self.file is None:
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
    """Factory registered as ``searched-pomcp`` (plain POMCP + t-test, as ``naive-pomcp``); the policy is
    named ``searched-pomcp@SOURCE`` when it has a source."""
    chooser = SearchedParameters.from_source(options.params_source, options.params)
    name = "searched-pomcp" if options.params_source is None else f"searched-pomcp@{options.params_source}"
    return PlannerPolicy(POMCPPlanner(), chooser, name)


def check_params_source(source: str) -> None:
    """Check a ``searched-pomcp@SOURCE`` source now (what :func:`rlpomcp.methods.check_method` calls)."""
    SearchedParameters.from_source(source)
