"""Simulated worlds: ground-truth fields, pose lattices, sensors.

Layer 6 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``); never a layer above.
"""

from rlpomcp.world.base import Field, World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath, CameraFootprint, Point, Sensor

__all__ = ["AlongPath", "CameraFootprint", "Field", "Lattice", "Point", "Sensor", "World"]
