"""Experiments: ``tune_configs/*.yaml`` -> Ray Tune trials -> MLflow runs, checkpoints, evaluation tables."""
