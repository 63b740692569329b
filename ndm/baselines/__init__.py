"""Baselines run on the same inputs with the same outputs: per-subject model fitting and template adaptation."""
