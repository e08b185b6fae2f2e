"""Deployment: a trained checkpoint (or a classical planner) + an area + a number of measurements +
an objective -> moves for a real robot, over the same episode loop as simulation."""
