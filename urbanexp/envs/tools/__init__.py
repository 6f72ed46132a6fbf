"""Tools around the envs: top-down rendering and dataset (nuScenes) statistics."""
