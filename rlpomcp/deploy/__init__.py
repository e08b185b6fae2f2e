"""Deployment: a trained checkpoint (or a classical planner) + an area + a number of measurements +
an objective -> moves for a real robot, over the same episode loop as simulation.

Layer 15 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``,
``rl``, ``evaluation``, ``experiments``, ``search``); never a layer above.
"""

#: Bounds of a deployment (stated in ``rlpomcp deploy --help``): the move budget and the lattice size.
MAX_MEASUREMENTS = 10_000
MAX_POSES = 1_000_000
#: Largest magnitude of a robot's reading accepted without ``--value-range`` (above any sensor's in SI units:
#: the pressure at the ocean's deepest point is ~1.1e8 Pa, full sunlight ~1.2e5 lux); a larger one aborts.
PHYSICAL_BOUND = 1e9
