"""urbanexp: deep-RL urban driving experiments on highway-env, Ray and MLflow."""

__version__ = "0.1.0"
