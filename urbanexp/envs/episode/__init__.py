"""The episode: the env (reset, step, termination), reward terms, metrics, the per-step scene, randomization."""
