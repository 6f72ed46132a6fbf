"""Pipelines: suites, job planning, the rollout loop, training, evaluation and episode records."""
