"""rlpomcp: learned parameter selection for POMCP informative path planning.

Data flow (each layer depends only on the ones above it):
``data`` -> ``world`` -> ``belief`` -> ``objectives`` -> ``planner`` -> ``ipp`` (the one episode loop)
-> ``rl`` -> ``experiments`` -> ``deploy``.
"""

__version__ = "0.1.0"
