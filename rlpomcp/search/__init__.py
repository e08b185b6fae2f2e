"""The searched fixed-parameter baseline: a Ray Tune search over the four planner parameters.

* :mod:`rlpomcp.search.episodes` -- the fixed, paired set of training episodes a trial is scored on, and
  the greedy/random references behind the pooled score;
* :mod:`rlpomcp.search.tune_search` -- the Tune search itself (Optuna TPE, HyperOpt or a grid), logged
  to MLflow;
* :mod:`rlpomcp.search.paramfile` -- the versioned parameters file it writes and ``searched-pomcp`` reads;
* :mod:`rlpomcp.search.method` -- the ``searched-pomcp`` method;
* :mod:`rlpomcp.search.cli` -- ``rlpomcp search-params``.
"""
