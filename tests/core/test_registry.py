"""Plugin manager and registry: entry points, autoload switch, duplicates, near misses."""

import sys
import types

import pytest

from hristudy.core.hookspecs import hookimpl
from hristudy.core.params import ParamSchema, param
from hristudy.core.registry import RegistryError, load_plugins


def test_third_party_plugin_found_through_its_entry_point():
    plugins = load_plugins()
    assert "toy" in plugins.plugin_names()
    assert plugins.registry.origin("simulator", "toy-walker") == "toy"
    assert "hristudy-toy" in plugins.distributions()


def test_autoload_switched_off_by_environment(monkeypatch):
    monkeypatch.setenv("HRISTUDY_DISABLE_PLUGIN_AUTOLOAD", "1")
    plugins = load_plugins()
    assert "toy" not in plugins.plugin_names()
    assert "toy-walker" not in plugins.registry.names("simulator")
    monkeypatch.setenv("HRISTUDY_PLUGINS", "hristudy_toy.plugin")
    assert "toy-walker" in load_plugins().registry.names("simulator")


def _plugin_module(name, cls):
    module = types.ModuleType(name)

    @hookimpl
    def hristudy_register_components(registry):
        registry.add(cls)

    module.hristudy_register_components = hristudy_register_components
    return module


def test_duplicate_names_are_an_error(monkeypatch):
    from hristudy_toy.plugin import Follow

    class Impostor(Follow):
        name = "toy-follow"

    monkeypatch.setitem(sys.modules, "impostor_plugin", _plugin_module("impostor_plugin", Impostor))
    with pytest.raises(
        RegistryError,
        match="duplicate planner name 'toy-follow': registered "
        "by plugin 'toy' and again by plugin 'impostor_plugin'",
    ):
        load_plugins(extra=["impostor_plugin"])


def test_unknown_name_suggests_the_near_miss():
    registry = load_plugins().registry
    with pytest.raises(
        RegistryError, match="unknown simulator 'toy-waker'; did you mean 'toy-walker'"
    ):
        registry.get("simulator", "toy-waker", where="world")


def test_not_a_component_is_rejected(monkeypatch):
    monkeypatch.setitem(sys.modules, "bad_plugin", _plugin_module("bad_plugin", dict))
    with pytest.raises(RegistryError, match="neither a Simulator"):
        load_plugins(extra=["bad_plugin"])


def test_missing_module_is_a_clear_error():
    with pytest.raises(RegistryError, match="plugin module 'no_such_mod' cannot be imported"):
        load_plugins(extra=["no_such_mod"])


def test_schema_rules_enforced_at_class_creation():
    with pytest.raises(TypeError, match="parameter 'x' has no doc"):

        class NoDoc(ParamSchema):
            x: int = 3

    with pytest.raises(TypeError, match="numeric parameter 'y' has no bounds"):

        class NoBounds(ParamSchema):
            y: float = param(1.0, doc="a number")
