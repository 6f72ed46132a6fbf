"""The simulation core: the fast road layer, lane lookup, vehicles, traffic, obstacles, hazards, weather dynamics."""
