"""A third-party urbanexp agent package, registered only through its entry points (see pyproject.toml)."""
