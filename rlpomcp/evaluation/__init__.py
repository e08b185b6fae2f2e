"""Evaluation: the run settings a checkpoint carries, the paired protocol, its statistics, figures and report.

Layer: above ``rl`` and ``experiments``' training (it reads checkpoints and runs the one episode loop); below
``deploy``. Modules: :mod:`.settings` (what travels with a checkpoint), :mod:`.protocol` (which episodes),
:mod:`.run` (running them, resumably, on every core), :mod:`.stats` (CIs, paired tests, the normalised %),
:mod:`.figures` and :mod:`.report`.
"""
