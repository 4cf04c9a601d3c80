"""Sweeps (`youbot-drake sweep`): many runs (scenarios x seeds x localisations) as tasks on
Ray, locally or on a cluster: the plan and resuming (plan.py), the tasks (engine.py), the
summary and the report (report.py)."""
