"""Experiments: the grids behind the tables (walk tables, trainings, sweeps) and the reproduction."""
