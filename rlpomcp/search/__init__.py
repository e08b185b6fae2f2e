"""The searched fixed-parameter baseline: a Ray Tune search over the four planner parameters.

* :mod:`rlpomcp.search.episodes` -- the fixed, paired set of training episodes a trial is scored on, and
  the greedy/random references behind the pooled score;
* :mod:`rlpomcp.search.tune_search` -- the Tune search itself (Optuna TPE, HyperOpt or a grid), logged
  to MLflow;
* :mod:`rlpomcp.search.paramfile` -- the versioned parameters file it writes and ``searched-pomcp`` reads;
* :mod:`rlpomcp.search.method` -- the ``searched-pomcp`` method;
* :mod:`rlpomcp.search.cli` -- ``rlpomcp search-params``.

Layer 14 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``,
``rl``, ``evaluation``, ``experiments``); never a layer above.
"""
