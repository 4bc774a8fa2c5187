"""Plugin manager and component registry, built per run (no module-level global).

Shipped plugins are registered explicitly; third-party plugins load from the entry point
group ``hristudy`` unless ``HRISTUDY_DISABLE_PLUGIN_AUTOLOAD`` is set. ``HRISTUDY_PLUGINS``
(comma-separated module names) registers further modules explicitly.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import pluggy

from . import hookspecs
from .components import KINDS, Component
from .metrics import Metric
from .suggest import did_you_mean

__all__ = ["Plugins", "Registry", "RegistryError", "load_plugins"]

AUTOLOAD_OFF_ENV = "HRISTUDY_DISABLE_PLUGIN_AUTOLOAD"
EXTRA_PLUGINS_ENV = "HRISTUDY_PLUGINS"


class RegistryError(LookupError):
    """Unknown or duplicate component or metric names, or a plugin that failed to load."""


class Registry:
    """Component and metric classes by kind and name, with the plugin that added each."""

    def __init__(self) -> None:
        self._items: dict[str, dict[str, type]] = {kind: {} for kind in (*KINDS, "metric")}
        self._origin: dict[tuple[str, str], str] = {}
        self._current = "<direct>"

    @contextmanager
    def adding_for(self, plugin: str) -> Iterator[None]:
        """Attribute the classes added inside the block to ``plugin``."""
        previous, self._current = self._current, plugin
        try:
            yield
        finally:
            self._current = previous

    def add(self, cls: type) -> type:
        """Register a component or metric class; a duplicate name is an error."""
        if isinstance(cls, type) and issubclass(cls, Metric):
            kind = "metric"
        elif isinstance(cls, type) and issubclass(cls, Component) and hasattr(cls, "kind"):
            kind = cls.kind
        else:
            raise RegistryError(
                f"plugin {self._current!r} registered {cls!r}, which is neither a "
                "Simulator, Estimator, Predictor, Planner nor Metric subclass"
            )
        name = getattr(cls, "name", None)
        if not isinstance(name, str) or not name:
            raise RegistryError(f"plugin {self._current!r}: {cls.__qualname__} has no name")
        if name in self._items[kind]:
            first = self._origin[(kind, name)]
            raise RegistryError(
                f"duplicate {kind} name {name!r}: registered by plugin {first!r} "
                f"and again by plugin {self._current!r}"
            )
        self._items[kind][name] = cls
        self._origin[(kind, name)] = self._current
        return cls

    def get(self, kind: str, name: str, where: str = "") -> type:
        """Return the class registered as ``name``, or raise with a near-miss suggestion."""
        try:
            return self._items[kind][name]
        except KeyError:
            place = f"{where}: " if where else ""
            hint = did_you_mean(name, self._items[kind])
            raise RegistryError(f"{place}unknown {kind} {name!r}{hint}") from None

    def names(self, kind: str) -> list[str]:
        """Sorted registered names of one kind."""
        return sorted(self._items[kind])

    def origin(self, kind: str, name: str) -> str:
        """The plugin that registered ``name``."""
        return self._origin[(kind, name)]

    def items(self, kind: str) -> Iterable[tuple[str, type]]:
        """``(name, class)`` pairs of one kind, sorted by name."""
        return sorted(self._items[kind].items())


@dataclass(frozen=True)
class Plugins:
    """A run's plugin manager and the registry its plugins filled."""

    pm: pluggy.PluginManager
    registry: Registry

    def plugin_names(self) -> list[str]:
        """Names of the registered plugins, in registration order."""
        return [name for name, _ in self.pm.list_name_plugin()]

    def distributions(self) -> dict[str, str]:
        """Distribution name -> version of every package that contributed a plugin."""
        owners = metadata.packages_distributions()
        found: dict[str, str] = {}
        for plugin in self.pm.get_plugins():
            top = getattr(plugin, "__name__", type(plugin).__module__).split(".")[0]
            for dist in owners.get(top, []):
                try:
                    found[dist] = metadata.version(dist)
                except metadata.PackageNotFoundError:
                    continue
        return dict(sorted(found.items()))


def load_plugins(
    *, autoload: bool | None = None, extra: Iterable[str | Any] = (), shipped: bool = True
) -> Plugins:
    """Build a plugin manager and registry.

    Parameters
    ----------
    autoload : bool, optional
        Load entry points of group ``hristudy``; default: unless the environment variable
        ``HRISTUDY_DISABLE_PLUGIN_AUTOLOAD`` is set to a non-empty value.
    extra : iterable of str or module
        Further plugins: module names or plugin objects.
    shipped : bool
        Register the shipped plugins of ``hristudy.plugins``.
    """
    from hristudy.plugins import SHIPPED

    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    if shipped:
        for module_name in SHIPPED:
            pm.register(importlib.import_module(module_name), name=module_name)
    if autoload is None:
        autoload = not os.environ.get(AUTOLOAD_OFF_ENV)
    if autoload:
        _load_entry_points(pm)
    from_env = [m for m in os.environ.get(EXTRA_PLUGINS_ENV, "").split(",") if m.strip()]
    for plugin in [*from_env, *extra]:
        _register_extra(pm, plugin)
    registry = Registry()
    for impl in pm.hook.hristudy_register_components.get_hookimpls():
        with registry.adding_for(impl.plugin_name):
            impl.function(registry=registry)
    return Plugins(pm, registry)


def _load_entry_points(pm: pluggy.PluginManager) -> None:
    for ep in metadata.entry_points(group=hookspecs.PROJECT):
        if pm.get_plugin(ep.name) is not None or pm.is_blocked(ep.name):
            continue
        try:
            plugin = ep.load()
        except Exception as exc:
            raise RegistryError(
                f"third-party plugin {ep.name!r} (entry point {ep.value!r} of "
                f"{ep.dist.name if ep.dist else 'unknown distribution'}) failed to load: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        pm.register(plugin, name=ep.name)


def _register_extra(pm: pluggy.PluginManager, plugin: str | Any) -> None:
    if isinstance(plugin, str):
        name = plugin.strip()
        if pm.get_plugin(name) is not None:
            return
        try:
            plugin = importlib.import_module(name)
        except ImportError as exc:
            raise RegistryError(f"plugin module {name!r} cannot be imported: {exc}") from exc
        if not pm.is_registered(plugin):  # e.g. also loaded through its entry point
            pm.register(plugin, name=name)
    elif not pm.is_registered(plugin):
        pm.register(plugin)
