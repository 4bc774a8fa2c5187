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


def test_a_misspelt_hook_is_an_error(monkeypatch):
    module = types.ModuleType("typo_plugin")

    @hookimpl
    def hristudy_register_component(registry):  # missing "s"
        pass

    module.hristudy_register_component = hristudy_register_component
    monkeypatch.setitem(sys.modules, "typo_plugin", module)
    with pytest.raises(RegistryError, match=r"typo_plugin.*unknown hook.*hristudy_register_comp"):
        load_plugins(extra=["typo_plugin"])


def test_hooks_are_called_through_pluggy_so_wrappers_work(toy_text):
    """A wrapper=True hook of the metrics hook changes what the others computed."""
    from hristudy.core.session import run_session
    from hristudy.core.study.resolve import resolve_study

    module = types.ModuleType("wrapping_plugin")

    @hookimpl(wrapper=True)
    def hristudy_episode_metrics(record):
        results = yield
        return [{k: v * 10 for k, v in r.items()} for r in results if r]

    module.hristudy_episode_metrics = hristudy_episode_metrics
    plain = load_plugins()
    wrapped = load_plugins(extra=[module])
    values = []
    for plugins in (plain, wrapped):
        plan = resolve_study(toy_text, plugins=plugins, overrides={"participants.count": 1})
        result = run_session(plan.sessions[0], plugins)
        assert result.error is None, result.error
        values.append(result.rows[0]["toy_steps"])
    assert values[1] == 10 * values[0]


def test_register_hook_with_tryfirst_runs_through_pluggy(monkeypatch):
    from hristudy_toy.plugin import Follow

    class Early(Follow):
        name = "early-follow"

    module = types.ModuleType("early_plugin")
    module.hristudy_register_components = hookimpl(tryfirst=True)(
        lambda registry: registry.add(Early)
    )
    monkeypatch.setitem(sys.modules, "early_plugin", module)
    plugins = load_plugins(extra=["early_plugin"])
    assert plugins.registry.origin("planner", "early-follow") == "early_plugin"


def test_a_plugin_can_be_blocked_by_name(monkeypatch):
    plugins = load_plugins(block=["toy"])
    assert "toy" not in plugins.plugin_names() and plugins.blocked == ("toy",)
    assert "toy-walker" not in plugins.registry.names("simulator")
    monkeypatch.setenv("HRISTUDY_BLOCK", "hristudy.plugins.field, toy")
    plugins = load_plugins()
    assert "field" not in plugins.registry.names("simulator")
    assert "toy" not in plugins.plugin_names()
    # the configuration is read once, so another process builds the same plugins
    assert plugins.config.block == ("hristudy.plugins.field", "toy")
    monkeypatch.delenv("HRISTUDY_BLOCK")
    assert plugins.config.load().plugin_names() == plugins.plugin_names()


def test_block_option_of_the_command(capsys):
    from hristudy.core.cli import main

    assert main(["--block", "toy", "plugins", "--json"]) == 0
    import json

    data = json.loads(capsys.readouterr().out)
    assert "toy" not in data["plugins"] and data["blocked"] == ["toy"]


def test_missing_library_names_the_extra(monkeypatch):
    from hristudy_toy.plugin import Follow

    from hristudy.core.registry import MissingLibrary, lazy_import

    assert isinstance(lazy_import("no_such_lib_xyz", install="hristudy[x]"), MissingLibrary)
    module = types.ModuleType("needs_lib")
    module.lib = lazy_import("no_such_lib_xyz", install="hristudy[x]")

    class NeedsLib(Follow):
        name = "needs-lib"

    NeedsLib.__module__ = "needs_lib"
    module.NeedsLib = NeedsLib
    module.hristudy_register_components = hookimpl(lambda registry: registry.add(NeedsLib))
    monkeypatch.setitem(sys.modules, "needs_lib", module)
    registry = load_plugins(extra=["needs_lib"]).registry
    assert "needs-lib" in registry.names("planner")  # registered, so listed with the hint
    with pytest.raises(
        RegistryError,
        match=r"conditions.a.planner: planner 'needs-lib' needs no_such_lib_xyz, which is "
        r"not installed: pip install 'hristudy\[x\]'",
    ):
        registry.get("planner", "needs-lib", where="conditions.a.planner")
    with pytest.raises(ModuleNotFoundError, match="pip install"):
        module.lib.anything  # noqa: B018


def test_lazy_import_defers_the_library():
    from hristudy.core.registry import lazy_import

    lib = lazy_import("hristudy_toy.plugin", install="x")
    assert lib.Follow.name == "toy-follow"


def test_dependencies_are_the_plugin_packages_requirements():
    deps = load_plugins().dependencies()
    # hristudy's own requirements, and the toy plugin's (numpy), with installed versions
    for name in ("hristudy", "hristudy-toy", "numpy", "scipy", "pandas", "pluggy"):
        assert name in deps, name


def test_versions_are_read_without_scanning_every_distribution(monkeypatch):
    """The plugin packages and the libraries are looked up by name: the map of every
    installed distribution's modules (a quarter of a second) is not built."""
    from importlib import metadata

    from hristudy.core import registry as reg

    def scan_all():
        raise AssertionError("read the metadata of every installed distribution")

    monkeypatch.setattr(reg, "_INSTALLED", {})
    monkeypatch.setattr(metadata, "packages_distributions", scan_all)
    plugins = load_plugins()
    assert set(plugins.distributions()) == {"hristudy", "hristudy-toy"}
    deps = plugins.dependencies()
    # the plugin packages and what they require unconditionally, with installed versions
    for name in ("hristudy", "hristudy-toy", "numpy", "scipy", "pandas", "pluggy"):
        assert deps[name] == metadata.version(name), name
    # not the tools of the dev extra, nor what the requirements require in turn
    assert not {"pytest", "ruff", "matplotlib", "pydantic-core"} & set(deps)


def test_libraries_of_components_lazy_ones_included_and_left_lazy(monkeypatch):
    from hristudy_toy.plugin import Follow

    from hristudy.core.registry import lazy_import

    module = types.ModuleType("uses_libs")
    module.lib = lazy_import("tomllib", install="x")  # standard library: not a library
    module.np = __import__("numpy")
    monkeypatch.delitem(sys.modules, "pymunk", raising=False)
    module.pymunk = lazy_import("pymunk", install="hristudy[field]")
    module.gone = lazy_import("no_such_lib_xyz", install="hristudy[x]")

    class UsesLibs(Follow):
        name = "uses-libs"

    UsesLibs.__module__ = "uses_libs"
    module.UsesLibs = UsesLibs
    module.hristudy_register_components = hookimpl(lambda registry: registry.add(UsesLibs))
    monkeypatch.setitem(sys.modules, "uses_libs", module)
    plugins = load_plugins(extra=["uses_libs"])
    assert plugins.libraries([UsesLibs]) == ["numpy", "pymunk"]
    assert type(sys.modules["pymunk"]).__name__ == "_LazyModule"  # found, not imported
    deps = plugins.dependencies([UsesLibs])
    assert {"pymunk", "numpy", "hristudy-toy"} <= set(deps)
    assert type(sys.modules["pymunk"]).__name__ == "_LazyModule"
