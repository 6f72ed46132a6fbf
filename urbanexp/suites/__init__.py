"""Resolving a suite: suite files into typed job specs, the job graph and the plan; no Ray, no MLflow."""
