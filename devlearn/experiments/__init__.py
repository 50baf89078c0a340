"""Experiments: grids of ordinary runs on Ray, and reports over them (docs/experiments.md).

spec (the TOML and its grid) -> engine (Ray: one task per run, see task) -> folder (the
experiment folder on the driver) -> aggregate, plots, report (figures, results.md, results.json).
Ray is imported only by engine, and only when an experiment runs.
"""
