"""Old names of the method registry, kept importable for the files still using them.

The registry is :data:`rlpomcp.methods.METHODS` (one :class:`~rlpomcp.methods.MethodSpec` per method);
``LEARNING_METHODS`` and ``LearningMethod`` are the same objects under their former names.
"""

from rlpomcp.methods import METHODS as LEARNING_METHODS
from rlpomcp.methods import MethodSpec as LearningMethod
from rlpomcp.methods import module_class, trainable_methods

__all__ = ["LEARNING_METHODS", "LearningMethod", "module_class", "trainable_methods"]
