"""Experiments: ``tune_configs/*.yaml`` -> Ray Tune trials -> MLflow runs, checkpoints, evaluation tables.

Layer 13 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``,
``rl``, ``evaluation``); never a layer above.
"""
