"""Evaluation: the paired protocol, running its episodes, their statistics, figures and report.

Modules: :mod:`.protocol` (which episodes), :mod:`.run` (running them, resumably, on every core),
:mod:`.stats` (CIs, paired tests, the normalised %), :mod:`.figures` and :mod:`.report`. The run settings
a checkpoint carries are :mod:`rlpomcp.rl.settings` (``.settings`` re-exports them).

Layer 12 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``,
``rl``); never a layer above.
"""
