"""The learning layer: the episode loop as RLlib environments, observation encoders, RLModules, methods.

Importing this package imports nothing heavy; :mod:`rlpomcp.rl.envs` and :mod:`rlpomcp.rl.modules`
pull in gymnasium, Ray and torch when they are used.
"""
