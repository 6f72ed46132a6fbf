"""Towns: layouts built into highway-env road networks and their road graph, junctions, routes."""
