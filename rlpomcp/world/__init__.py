"""Simulated worlds: ground-truth fields, pose lattices, sensors."""

from rlpomcp.world.base import Field, World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath, CameraFootprint, Point, Sensor

__all__ = ["AlongPath", "CameraFootprint", "Field", "Lattice", "Point", "Sensor", "World"]
