"""The learning layer: the episode loop as RLlib environments, observation encoders, RLModules, methods.

Importing this package imports nothing heavy; :mod:`rlpomcp.rl.envs` and :mod:`rlpomcp.rl.modules`
pull in gymnasium, Ray and torch when they are used.

Layer 11 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``);
never a layer above.
"""
