"""The compiled loops (envs/kernels/) against the numpy versions they replace: the same bits, step after step."""

import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, kernels, make_env
from urbanexp.envs.sensors.lidar import VEHICLE
from urbanexp.envs.sim.equivalence import _state

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="the compiled loops are off on this machine")


def leaves(observation, prefix=""):
    if isinstance(observation, dict):
        for key, value in observation.items():
            yield from leaves(value, f"{prefix}{key}/")
    else:
        yield prefix, np.asarray(observation)


def assert_same(a, b, where: str) -> None:
    for (key, x), (other, y) in zip(leaves(a), leaves(b), strict=True):
        assert key == other and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f"{where}: {key}"


@pytest.mark.parametrize(
    "scenario, params",
    [
        ("town-grid", {"traffic_density": 8.0, "obstacle_density": 1.0}),
        ("roundabout-town", {"traffic_density": 6.0}),
        ("bridge", {"traffic_density": 6.0, "weather": {"kind": "rain", "severity": 5}}),
    ],
)
def test_the_compiled_loops_give_the_numpy_versions_observations_and_traffic(scenario, params):
    spec = ScenarioSpec(scenario, {"simulation_core": "vector", "collision_ends_episode": False, **params})
    compiled, plain = make_env(spec), make_env(spec)
    rng = np.random.default_rng(0)
    first, _ = compiled.reset(seed=3)
    with kernels.numpy_versions():
        again, _ = plain.reset(seed=3)
    assert_same(first, again, "reset")
    vehicles_seen = vehicle_pixels = 0
    for step in range(60):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        one = compiled.step(action)
        with kernels.numpy_versions():
            other = plain.step(action)
        assert_same(one[0], other[0], f"step {step}")
        assert one[1] == other[1] and one[2:4] == other[2:4], f"step {step}"
        for x, y in zip(_state(compiled.unwrapped.road), _state(plain.unwrapped.road), strict=True):
            assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y, f"step {step}"
        vehicles_seen += int((one[0]["lidar"][:, 2] == VEHICLE).sum())
        vehicle_pixels += int((one[0]["camera"] == (220, 50, 50)).all(axis=-1).sum())
        if one[2] or one[3]:
            compiled.reset(seed=step)
            with kernels.numpy_versions():
                plain.reset(seed=step)
    assert vehicles_seen > 0 and vehicle_pixels > 0  # the rays and the raster did meet traffic


def test_the_probed_dot_product_rounds_as_np_dot():
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-300, 300, (4000, 2)), rng.uniform(-1, 1, (4000, 2))
    expected = np.array([np.dot(p, q) for p, q in zip(a, b, strict=True)])
    assert np.array_equal(kernels.dots(a, b, kernels.DOT_ROUNDING), expected)
    grid = rng.uniform(-60, 60, (64, 64, 2))
    rotation = np.array([[0.6, 0.8], [-0.8, 0.6]])
    rounding = kernels.matmul_rounding(grid.shape)
    if rounding is not None:
        assert np.array_equal(
            kernels.matmul_rows2(grid.reshape(-1, 2), rotation, rounding), (grid @ rotation).reshape(-1, 2)
        )


def test_the_collision_pre_check_keeps_every_pair_the_stock_check_keeps():
    if not kernels.runs("close_pairs"):
        pytest.skip("the compiled collision pre-check is off on this machine")
    rng = np.random.default_rng(2)
    pos = rng.uniform(0, 30, (40, 2))
    diag = rng.uniform(2, 6, 40)
    speed = rng.uniform(0, 15, 40)
    ii, jj = kernels.close_pairs(pos, diag, speed, pos, diag, 1 / 15, 1e-6, True)
    kept = set(zip(ii, jj, strict=True))
    stock = {
        (i, j)
        for i in range(40)
        for j in range(i + 1, 40)
        if not np.linalg.norm(pos[j] - pos[i]) > (diag[i] + diag[j]) / 2 + speed[i] / 15
    }
    assert stock <= kept and len(kept - stock) <= 2 and len(stock) > 20
    assert [p for p in zip(ii, jj, strict=True)] == sorted(kept)  # row-major, the stock order


def test_the_compiled_conflict_test_decides_as_the_stock_rectangle_test():
    """TownRoad.is_conflict_possible's loop (kernels.paths_conflict) against highway-env's own rectangle test on
    paths that come close, cross and touch: the same answer for every pair."""
    from highway_env import utils

    rounding = kernels.rectangle_rounding()
    if rounding is None:
        pytest.skip("no rounding of the kernels matches the BLAS's rectangle products here")
    rng = np.random.default_rng(4)
    answers = []
    for _ in range(3000):
        p1 = rng.uniform(0, 20, (11, 2))
        p2 = p1 + rng.normal(0, rng.choice([2.0, 8.0, 20.0]), (11, 2))
        h1, h2 = rng.uniform(-np.pi, np.pi, (2, 11))
        (l1, w1), (l2, w2) = rng.uniform((3, 1.5), (6, 2.5), (2, 2))
        stock = any(
            utils.rotated_rectangles_intersect((p1[k], 1.5 * l1, 0.9 * w1, h1[k]), (p2[k], 1.5 * l2, 0.9 * w2, h2[k]))
            for k in range(11)
            if not np.linalg.norm(p2[k] - p1[k]) > l1  # the stock regulation's test, per time
        )
        compiled = kernels.paths_conflict(
            p1, h1, 1.5 * l1, 0.9 * w1, p2, h2, 1.5 * l2, 0.9 * w2, l1, kernels.DOT_ROUNDING, *rounding
        )
        assert compiled == stock
        answers.append(stock)
    assert 300 < sum(answers) < 2700  # both answers were met often
    corner_rounding, point_rounding = rounding  # the premise: the numbers the test compares are the stock ones
    for _ in range(200):
        (x, y, px, py), (length, width, angle) = rng.uniform(-300, 300, 4), rng.uniform((2, 1, -4), (8, 3, 4))
        stock = utils.rect_corners(np.array([x, y]), length, width, angle, include_midpoints=True, include_center=True)
        assert np.array_equal(kernels.traffic._corners(x, y, length, width, angle, corner_rounding), stock)
        c, s = np.cos(angle), np.sin(angle)
        offset = np.array([[c, -s], [s, c]]).dot(np.array([px, py]) - np.array([x, y]))
        compiled = kernels.traffic._in_rotated(px, py, x, y, length, width, angle, point_rounding)
        assert np.array_equal(np.array(compiled[1:]), offset)


def test_the_egos_predicted_path_is_the_numpy_loops():
    """fast_road.predict_trajectory of a plain kinematic vehicle, compiled and as the numpy loop: the same bits, for
    steering and straight paths, a crashed vehicle, a pending impact and speeds outside the vehicle's range."""
    from highway_env.road.road import Road, RoadNetwork

    from urbanexp.envs.sim.fast_road import predict_trajectory

    if not kernels.runs("kinematic_path"):
        pytest.skip(f"the compiled path calls {sorted(kernels.LOOP_FUNCTIONS['kinematic_path'] - kernels.MATCHING)}, "
                    "whose bits differ from numpy's here")  # fmt: skip
    from urbanexp.envs.sim.vehicles import EgoVehicle

    rng = np.random.default_rng(6)
    road = Road(RoadNetwork.straight_road_network())
    for case in range(40):
        v = EgoVehicle(road, rng.uniform(-50, 50, 2), rng.uniform(-np.pi, np.pi), rng.choice([-2.0, 0.0, 9.0, 25.0]))
        v.action = {"steering": float(rng.uniform(-0.3, 0.3)), "acceleration": 0.0}
        v.crashed = case % 4 == 1
        v.impact = rng.uniform(-0.5, 0.5, 2) if case % 4 == 2 else None
        v.prediction_type = "zero_steering" if case % 5 == 0 else "constant_steering"
        compiled = predict_trajectory(v)
        with kernels.numpy_versions():
            plain = predict_trajectory(v)
        assert np.array_equal(compiled[0], plain[0]) and np.array_equal(compiled[1], plain[1]), case


def test_each_loop_is_known_to_call_what_its_source_calls():
    """LOOP_FUNCTIONS, read from the sources, through the helpers: the bicycle update's cos and sin (its tan and
    arctan are numpy's own loops, numpy_loops.py); the closest-lane search's hypot (through its distance helper) and
    sqrt; wrap_to_pi's remainder; nothing that rounds for the camera's raster and straight geometry's tests."""
    functions = kernels.LOOP_FUNCTIONS
    assert set(functions) == set(kernels.__all__)
    assert functions["bicycle"] == functions["kinematic_path"] == {"cos", "sin"}
    assert functions["lane_candidates"] == {"hypot", "sqrt", "remainder"}
    assert functions["commands"] >= functions["steering"] | {"cos", "sin"}  # the controller it calls, velocities
    assert functions["camera_image"] == functions["on_lane"] == functions["dots"] == set()
    assert all(used <= set(kernels.PROBED) for used in functions.values())  # every function that rounds is probed


def test_numpys_own_loops_give_numpys_bits_where_the_c_librarys_do_not():
    """On a CPU where numpy runs SVML (AVX-512) the C library's tan differs from numpy's on a few draws in a hundred;
    numpy_loops' never does."""
    from urbanexp.envs.kernels import numpy_loops

    @kernels.arith.jit
    def both(x, y):
        out = np.empty((10, x.shape[0]))
        for i in range(x.shape[0]):
            out[0, i], out[1, i] = numpy_loops.tan(x[i]), np.tan(x[i])
            out[2, i], out[3, i] = numpy_loops.arctan(y[i]), np.arctan(y[i])
            out[4, i], out[5, i] = numpy_loops.arctan2(x[i], y[i]), np.arctan2(x[i], y[i])
            out[6, i], out[7, i] = numpy_loops.arcsin(x[i]), np.arcsin(x[i])
            out[8, i], out[9, i] = numpy_loops.power(abs(y[i]), x[i] + 4), np.power(abs(y[i]), x[i] + 4)
        return out

    rng = np.random.default_rng(7)
    x, y = rng.uniform(-1, 1, 20000), rng.uniform(-60, 60, 20000)
    found = both(x, y)
    expected = [np.tan(x), np.arctan(y), np.arctan2(x, y), np.arcsin(x), np.power(np.abs(y), x + 4)]
    for k, want in enumerate(expected):
        assert np.array_equal(found[2 * k], want), k
    c_library_differs = sum(int((found[2 * k + 1] != want).sum()) for k, want in enumerate(expected))
    print(f"the C library's differ from numpy's on {c_library_differs} of 100,000")  # 0 on an AVX2 CPU


def test_a_loop_runs_only_where_every_function_it_calls_gives_numpys_bits():
    without_sin = kernels.loops_running(kernels.MATCHING - {"sin"})
    assert not without_sin & {"bicycle", "kinematic_path", "commands", "paths_conflict"}
    assert without_sin >= {"steering", "local", "lidar_cast"}
    assert kernels.loops_running(frozenset({"sqrt", "remainder"})) >= {"lidar_cast", "camera_image", "close_pairs"}
    assert kernels.loops_running(frozenset(kernels.PROBED)) == set(kernels.__all__)
    assert kernels.RUNNING == kernels.loops_running(kernels.MATCHING)
    with kernels.numpy_versions():
        assert not any(kernels.runs(loop) for loop in kernels.__all__)
    assert all(kernels.runs(loop) for loop in kernels.RUNNING)


def test_some_loops_compiled_and_the_others_numpy_give_the_numpy_versions_bits(monkeypatch):
    """Each loop stands alone: every other loop of those that run here compiled, the rest on numpy."""
    monkeypatch.setattr(kernels, "RUNNING", frozenset(sorted(kernels.RUNNING)[::2]))
    test_the_compiled_loops_give_the_numpy_versions_observations_and_traffic("town-grid", {"traffic_density": 8.0})


def test_every_caller_asks_for_a_loop_that_exists():
    """``kernels.runs`` of a misspelt name is false, and its caller would run the numpy version unnoticed."""
    import pathlib
    import re

    import urbanexp

    asked = {
        name
        for path in pathlib.Path(urbanexp.__file__).parent.rglob("*.py")
        for name in re.findall(r'runs\("([a-z_0-9]+)"\)', path.read_text())
    }
    assert len(asked) >= 15 and asked <= set(kernels.__all__), asked - set(kernels.__all__)
