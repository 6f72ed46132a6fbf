"""The observation schema: layouts pack and find values by name, and the docs list every name."""

from pathlib import Path

import numpy as np
import pytest

from urbanexp.platform import observations as schema

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_pack_writes_every_field_in_schema_order():
    layout = schema.telemetry_layout(2)
    values = {name: float(i) for i, name in enumerate(reversed(layout.names))}
    packed = layout.pack(values)
    assert packed.dtype == np.float32 and packed.shape == (layout.size,)
    assert all(packed[layout.index(name)] == value for name, value in values.items())
    assert layout.names[-4:] == ("waypoint_0_x", "waypoint_0_y", "waypoint_1_x", "waypoint_1_y")


def test_pack_refuses_missing_and_unknown_fields():
    layout = schema.lidar_layout()
    with pytest.raises(KeyError, match=r"missing \['kind'\]"):
        layout.pack({"x": 1.0, "y": 2.0})
    with pytest.raises(KeyError, match=r"unknown \['z'\]"):
        layout.pack({"x": 1.0, "y": 2.0, "kind": 0.0, "z": 3.0})
    with pytest.raises(KeyError, match="fields: x, y, kind"):
        layout.index("range")


def test_node_rows_carry_their_type_one_hot():
    layout = schema.node_layout()
    three = {f.name: np.arange(3.0) for f in schema.NODE_FEATURES}
    rows = schema.pack_nodes(layout, "obstacle", three)
    assert rows.shape == (3, layout.size)
    assert rows[:, layout.indices([f"is_{t}" for t in schema.NODE_TYPES])].tolist() == [[0, 0, 1, 0]] * 3
    assert rows[:, layout.index("x")].tolist() == [0.0, 1.0, 2.0]


@pytest.mark.parametrize("waypoints", [0, 1, 5, 12])
def test_the_telemetry_layout_is_read_back_from_its_size(waypoints):
    layout = schema.telemetry_layout(waypoints)
    assert schema.telemetry_layout_for(layout.size) == layout


def test_a_telemetry_size_that_does_not_fit_is_an_error():
    with pytest.raises(schema.ObservationLayoutError, match=f"telemetry has {len(schema.TELEMETRY_FIELDS) + 9} values"):
        schema.telemetry_layout_for(len(schema.TELEMETRY_FIELDS) + 9)
    with pytest.raises(schema.ObservationLayoutError, match="graph node has 10 values"):
        schema.node_layout().check_size(10)


def test_networks_do_not_see_absolute_position():
    scales = dict(zip(schema.telemetry_layout(0).names, schema.telemetry_layout(0).scales, strict=True))
    assert scales["x"] == scales["y"] == 0.0 and scales["speed"] > 0


def test_the_docs_name_every_field_flag_and_reset_info_key():
    sensors, architecture = (DOCS / "sensors.md").read_text(), (DOCS / "architecture.md").read_text()
    names = [f.name for f in schema.TELEMETRY_FIELDS + schema.NODE_FEATURES + schema.LIDAR_COLUMNS]
    names += [f"is_{t}" for t in schema.NODE_TYPES] + list(schema.LIDAR_HIT_KINDS) + list(schema.VALIDITY_FLAGS)
    assert [n for n in names if f"`{n}`" not in sensors] == []
    assert [k for k in schema.RESET_INFO if f'info["{k}"]' not in architecture] == []
