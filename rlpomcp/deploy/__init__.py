"""Deployment: a trained checkpoint (or a classical planner) + an area + a number of measurements +
an objective -> moves for a real robot, over the same episode loop as simulation."""

#: Bounds of a deployment (stated in ``rlpomcp deploy --help``): the move budget and the lattice size.
MAX_MEASUREMENTS = 10_000
MAX_POSES = 1_000_000
