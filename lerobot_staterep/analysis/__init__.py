"""Evaluation layer: time-varying factors, task maps, alpha score, task-space maps, ground-truth metrics."""
