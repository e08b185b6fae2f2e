"""Benchmarks and diagnostics of rlpomcp: measurements about the product, kept out of the library.

``python -m benchmarks COMMAND`` runs the measurements of :data:`benchmarks.__main__.COMMAND_MODULES`
(``planner``, ``approx``, ``train``, ``gnn``; ``make bench`` runs the first and third), and
``python -m benchmarks.NAME`` the standalone diagnostics (``compare``, ``learner_step``,
``reward_signal``). Run from a checkout: the package is not installed with ``rlpomcp``. It may import any
module of ``rlpomcp``; nothing in ``rlpomcp`` imports it (:mod:`rlpomcp.layers`).
"""
