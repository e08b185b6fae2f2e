"""rlpomcp: learned parameter selection for POMCP informative path planning.

Layers, lowest first (each imports only its own package and the layers below; :mod:`rlpomcp.layers`
declares them and ``tests/test_layers.py`` checks every import, lazy ones included): the foundation
(``errors``, ``registry``) -> ``objectives`` -> ``base`` (shared records and protocols) -> ``records``,
``methods`` (the method registry) -> ``data`` -> ``world`` -> ``belief`` -> ``scenarios`` -> ``ipp`` (the
one episode loop) -> ``planner``, ``baselines`` (move policies) -> ``rl`` -> ``evaluation`` ->
``experiments`` -> ``search`` -> ``deploy``, ``simulate`` -> the command line. The checkout's
``benchmarks/`` sit above it all; nothing here imports them.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

__version__ = "0.1.0"
