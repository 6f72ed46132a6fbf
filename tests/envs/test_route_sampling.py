"""Route sampling finds a route whenever the town has one, however few (bridge has few of 4 road segments)."""

import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec
from urbanexp.envs.towns.layouts import build_town
from urbanexp.envs.towns.route import sample_route


def _kinds(town, nodes):
    return [town.graph.edges[e]["kind"] for e in zip(nodes[:-1], nodes[1:], strict=False)]


def test_a_town_with_few_routes_of_the_minimum_always_gets_one():
    config = ScenarioSpec("bridge").resolve()
    town = build_town(config.town)
    for seed in range(40):  # one random draw each: the rest is the scan over every pair in random order
        route = sample_route(town, np.random.default_rng(seed), 4, 0, config.town.lanes_per_direction, tries=1)
        kinds = _kinds(town, route.nodes)
        assert sum(k == "road" for k in kinds) >= 4 and len(set(route.nodes)) == len(route.nodes)


def test_a_minimum_no_route_meets_is_still_an_error():
    config = ScenarioSpec("bridge").resolve()
    with pytest.raises(ValueError, match="no route with 1000 segments"):
        sample_route(build_town(config.town), np.random.default_rng(0), 1000, 0, 1, tries=5)
