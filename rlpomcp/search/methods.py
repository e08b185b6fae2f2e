"""The method this package provides: ``searched-pomcp``, POMCP with parameters a Ray Tune search found.

Registered in :data:`rlpomcp.methods.METHODS` through the ``rlpomcp.methods`` entry point; light to
import (:mod:`rlpomcp.search.method` is imported when a policy is built or a source is checked).
"""

from __future__ import annotations

from rlpomcp.methods import MethodSpec

METHOD_SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "searched-pomcp",
        "Searched POMCP",
        "planner",
        "rlpomcp.search.method:make_searched_pomcp",
        "POMCP with fixed parameters found by a Ray Tune search on Ocean-CTD training windows",
        source_check="rlpomcp.search.method:check_params_source",
    ),
)
