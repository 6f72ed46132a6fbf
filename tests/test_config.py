from dataclasses import dataclass, field

import pytest

from urbanexp.platform.config import flatten, from_dict, stable_id
from urbanexp.platform.errors import ConfigError, UnknownNameError
from urbanexp.platform.registry import Registry


@dataclass(frozen=True)
class Inner:
    size: int = 3
    rate: float = 0.5


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    sizes: tuple[int, ...] = (1, 2)


def test_from_dict_builds_nested_values_and_coerces_ints_to_floats():
    cfg = from_dict(Outer, {"inner": {"rate": 1}, "sizes": [4, 5, 6]})
    assert cfg.inner == Inner(3, 1.0) and isinstance(cfg.inner.rate, float)
    assert cfg.sizes == (4, 5, 6)


def test_unknown_key_names_the_dotted_path_and_allowed_keys():
    with pytest.raises(ConfigError) as err:
        from_dict(Outer, {"inner": {"sise": 2}}, "suite")
    assert "suite.inner.sise" in str(err.value) and "rate, size" in str(err.value)


@pytest.mark.parametrize("value", ["3", 2.5, True])
def test_wrong_types_are_rejected(value):
    with pytest.raises(ConfigError, match="inner.size"):
        from_dict(Outer, {"inner": {"size": value}})


def test_stable_id_ignores_key_order_and_changes_with_values():
    assert stable_id({"a": 1, "b": [1, 2]}) == stable_id({"b": [1, 2], "a": 1})
    assert stable_id({"a": 1}) != stable_id({"a": 2})


def test_flatten_gives_dotted_keys():
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e": 3}) == {"a.b": 1, "a.c.d": 2, "e": 3}


def test_registry_suggests_close_names():
    reg = Registry("agent", "urbanexp.tests.none")
    reg.register("ppo-gnn", object)
    with pytest.raises(UnknownNameError, match="Did you mean 'ppo-gnn'"):
        reg.get("ppo-gn")


def test_registry_finds_a_plugin_installed_after_its_first_look(tmp_path, monkeypatch):
    reg = Registry("agent", "urbanexp.tests.late")
    reg.register("builtin", object)
    assert reg.names() == ["builtin"]
    (tmp_path / "late_plugin.py").write_text("AGENT = 'from the plugin'\n")
    dist = tmp_path / "late_plugin-1.0.dist-info"  # what pip writes for a package with an entry point
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: late-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[urbanexp.tests.late]\nlate = late_plugin:AGENT\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "late" in reg and reg.get("late") == "from the plugin"
    assert reg.names() == ["builtin", "late"] and reg.names_of(reg.get("late")) == ["late"]
