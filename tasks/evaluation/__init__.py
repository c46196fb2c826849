"""Metrics and evaluation tasks over the stages' outputs; no stage imports this package."""
