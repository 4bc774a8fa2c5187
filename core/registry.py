"""Plugin manager and component registry, built per run (no module-level global).

Shipped plugins are registered explicitly; third-party plugins load from the entry point
group ``hristudy`` unless ``HRISTUDY_DISABLE_PLUGIN_AUTOLOAD`` is set. ``HRISTUDY_PLUGINS``
(comma-separated module names) registers further modules explicitly, and ``HRISTUDY_BLOCK``
(comma-separated plugin names, as ``hristudy plugins`` lists them; also ``--block NAME``)
keeps plugins out, like pytest's ``-p no:NAME``.

Every hook is called through pluggy (``pm.hook``), so wrappers and ``tryfirst``/``trylast``
work, and :meth:`pluggy.PluginManager.check_pending` rejects a misspelt hook name.

A plugin's heavy libraries are imported with :func:`lazy_import`: the plugin module imports
without them, and the registry answers a lookup of a component whose library is missing
with the ``pip install`` command of the extra that provides it.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from types import ModuleType
from typing import Any

import pluggy

from . import hookspecs
from .components import KINDS, Component
from .metrics import Metric
from .suggest import did_you_mean

__all__ = [
    "MissingLibrary",
    "PluginConfig",
    "Plugins",
    "Registry",
    "RegistryError",
    "lazy_import",
    "load_plugins",
]

AUTOLOAD_OFF_ENV = "HRISTUDY_DISABLE_PLUGIN_AUTOLOAD"
EXTRA_PLUGINS_ENV = "HRISTUDY_PLUGINS"
BLOCK_ENV = "HRISTUDY_BLOCK"


class MissingLibrary:
    """Stands in for a library that is not installed; any use says how to install it.

    Attributes
    ----------
    name : str
        The module that could not be found.
    install : str
        What to install, as a pip requirement (e.g. ``"hristudy[field]"``).
    """

    def __init__(self, name: str, install: str) -> None:
        self.name = name
        self.install = install

    @property
    def hint(self) -> str:
        """The sentence naming the library and the command that installs it."""
        return f"needs {self.name}, which is not installed: pip install '{self.install}'"

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)
        raise ModuleNotFoundError(f"this component {self.hint}", name=self.name)

    def __repr__(self) -> str:
        return f"<missing library {self.name!r}: pip install '{self.install}'>"


def lazy_import(name: str, *, install: str) -> ModuleType | MissingLibrary:
    """Import ``name`` on first use; a :class:`MissingLibrary` when it is not installed.

    Use it for a plugin's heavy or optional libraries, at module level::

        pymunk = lazy_import("pymunk", install="hristudy[field]")

    The plugin module then imports (and registers its components) without the library;
    the registry refuses a component whose module holds a missing library, with the
    ``pip install`` command (``install``) in the message, when a study names it.

    Parameters
    ----------
    name : str
        Module name (``"pymunk"``, ``"scipy.sparse"``).
    install : str
        The pip requirement that provides it (``"hristudy[field]"``).
    """
    if name in sys.modules:
        return sys.modules[name]
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is None or spec.loader is None:
        return MissingLibrary(name, install)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    parent, _, child = name.rpartition(".")
    if parent:
        setattr(sys.modules[parent], child, module)
    return module


def _missing_libraries(cls: type) -> list[MissingLibrary]:
    """Missing libraries held by the modules that define ``cls`` and its bases."""
    found: dict[str, MissingLibrary] = {}
    for klass in cls.__mro__:
        module = sys.modules.get(klass.__module__)
        for value in vars(module).values() if module is not None else ():
            if type(value) is MissingLibrary:  # isinstance would load a lazy module
                found.setdefault(value.name, value)
    return list(found.values())


class RegistryError(LookupError):
    """Unknown or duplicate component or metric names, or a plugin that failed to load."""


class Registry:
    """Component and metric classes by kind and name, with the plugin that added each."""

    def __init__(self) -> None:
        self._items: dict[str, dict[str, type]] = {kind: {} for kind in (*KINDS, "metric")}
        self._origin: dict[tuple[str, str], str] = {}
        self._missing: dict[tuple[str, str], list[MissingLibrary]] = {}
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
        missing = _missing_libraries(cls)
        if missing:
            self._missing[(kind, name)] = missing
        return cls

    def get(self, kind: str, name: str, where: str = "") -> type:
        """Return the class registered as ``name``, or raise with a near-miss suggestion.

        A component whose library is not installed is an error with the pip command.
        """
        place = f"{where}: " if where else ""
        try:
            cls = self._items[kind][name]
        except KeyError:
            hint = did_you_mean(name, self._items[kind])
            raise RegistryError(f"{place}unknown {kind} {name!r}{hint}") from None
        problem = self.missing(kind, name)
        if problem:
            raise RegistryError(f"{place}{kind} {name!r} {problem}")
        return cls

    def missing(self, kind: str, name: str) -> str:
        """Why ``name`` cannot be used (a library it needs is not installed), or ``""``."""
        return "; ".join(lib.hint for lib in self._missing.get((kind, name), ()))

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
class PluginConfig:
    """How to build a run's plugins again, e.g. in a worker process.

    Attributes
    ----------
    autoload : bool | None
        Load entry points; None: unless ``HRISTUDY_DISABLE_PLUGIN_AUTOLOAD`` is set.
    extra : tuple of str
        Further plugin modules by import name.
    block : tuple of str
        Plugin names not to register.
    shipped : bool
        Register the shipped plugins.
    """

    autoload: bool | None = None
    extra: tuple[str, ...] = ()
    block: tuple[str, ...] = ()
    shipped: bool = True

    def resolved(self) -> PluginConfig:
        """This configuration with the environment variables read (in this process), so
        another process builds the same plugins whatever its environment."""
        autoload = self.autoload
        if autoload is None:
            autoload = not os.environ.get(AUTOLOAD_OFF_ENV)
        extra = tuple(dict.fromkeys([*_from_env(EXTRA_PLUGINS_ENV), *self.extra]))
        block = tuple(dict.fromkeys([*self.block, *_from_env(BLOCK_ENV)]))
        return PluginConfig(autoload, extra, block, self.shipped)

    def load(self) -> Plugins:
        """Build the plugins of this (resolved) configuration, ignoring the environment."""
        config = self.resolved() if self.autoload is None else self
        return _load(config, objects=())


def _from_env(variable: str) -> list[str]:
    return [n.strip() for n in os.environ.get(variable, "").split(",") if n.strip()]


@dataclass(frozen=True)
class Plugins:
    """A run's plugin manager and the registry its plugins filled.

    Attributes
    ----------
    pm : pluggy.PluginManager
        The run's plugin manager; call hooks as ``pm.hook.NAME(...)``.
    registry : Registry
        Component and metric classes.
    config : PluginConfig | None
        How to build the same plugins in another process (None when plugin objects, not
        module names, were registered).
    """

    pm: pluggy.PluginManager
    registry: Registry
    config: PluginConfig | None = field(default=None)

    @property
    def key(self) -> Any:
        """What names these plugins in plain data: their configuration, or for plugins
        registered as objects an identity of this process (see :func:`plugins_by_key`)."""
        return self.config if self.config is not None else ("objects", id(self))

    @property
    def blocked(self) -> tuple[str, ...]:
        """Plugin names kept out (``--block`` / ``HRISTUDY_BLOCK``)."""
        return self.config.block if self.config else ()

    def plugin_names(self) -> list[str]:
        """Names of the registered plugins, in registration order."""
        return [name for name, plugin in self.pm.list_name_plugin() if plugin is not None]

    def distributions(self) -> dict[str, str]:
        """Distribution name -> version of every package that contributed a plugin."""
        names = tuple(self._plugin_distributions())
        return dict(_cached(("versions", names), lambda: _versions(names)))

    def dependencies(self, components: Iterable[type] = ()) -> dict[str, str]:
        """Distribution name -> version of the libraries a run depends on, for the manifest.

        These are the packages that contributed a plugin (hristudy included), what they
        require unconditionally (not their extras), and the installed libraries that the
        modules of ``components`` (component or metric classes) import, at module level or
        with :func:`lazy_import`, e.g. ``pymunk`` for the field world. Only these
        distributions' metadata is read, never every installed one.
        """
        names = tuple(self._plugin_distributions())
        libraries = tuple(
            dict.fromkeys(
                dist
                for module in self.libraries(components)
                for dist in _owners(module.split(".")[0])
            )
        )
        key = ("requires", names, libraries)
        return dict(_cached(key, lambda: _requirements(names, libraries)))

    def session_classes(self, sessions: Iterable[Any]) -> list[type]:
        """The component and metric classes ``sessions`` (:class:`~.spec.SessionSpec`) use,
        each once, in order."""
        found: dict[type, None] = {}
        for spec in sessions:
            choices = [("simulator", spec.world), *spec.condition.components.items()]
            choices += [("metric", metric) for metric in spec.metrics]
            for kind, choice in choices:
                found[self.registry.get(kind, choice.name)] = None
        return list(found)

    def libraries(self, components: Iterable[type]) -> list[str]:
        """Names of the modules outside the standard library and hristudy that the modules
        of ``components`` (and of their bases, and of the plugin package that registered
        them) hold at module level: ``import x`` and :func:`lazy_import` alike, a library
        not installed excluded. Found without importing anything (a lazy library stays
        lazy)."""
        modules: dict[str, None] = {}
        for cls in components:
            for klass in cls.__mro__:
                modules[klass.__module__] = None
            modules.update(dict.fromkeys(self._package_modules(cls)))
        found: dict[str, None] = {}
        for name in modules:
            module = sys.modules.get(name)
            for value in vars(module).values() if module is not None else ():
                if not issubclass(type(value), ModuleType):  # type(): no attribute access
                    continue
                held = object.__getattribute__(value, "__dict__").get("__name__")
                if isinstance(held, str) and _is_library(held):
                    found[held] = None
        return list(found)

    def _package_modules(self, cls: type) -> list[str]:
        """The loaded modules of the plugin package that registered ``cls`` (a plugin that
        is a package, e.g. ``hristudy.plugins.mpc``, keeps its libraries in submodules)."""
        kind = "metric" if issubclass(cls, Metric) else getattr(cls, "kind", None)
        name = getattr(cls, "name", None)
        try:
            plugin = self.pm.get_plugin(self.registry.origin(kind, name))
        except KeyError:
            return []
        if not isinstance(plugin, ModuleType) or not hasattr(plugin, "__path__"):
            return []
        root = plugin.__name__
        return [m for m in list(sys.modules) if m == root or m.startswith(f"{root}.")]

    def _plugin_distributions(self) -> list[str]:
        found: list[str] = []
        for plugin in self.pm.get_plugins():
            module = getattr(plugin, "__name__", type(plugin).__module__)
            for dist in _owners(module.split(".")[0]):
                if dist not in found:
                    found.append(dist)
        return found


_INSTALLED: dict[tuple, Any] = {}


def _cached(key: tuple, compute: Callable[[], Any]) -> Any:
    """``compute()`` once per ``key``, process and import path (``sys.path``).

    What is installed is read from distributions' metadata files (about a millisecond
    each); within one process it answers the same for the same import path, so a run's
    manifest and the runs after it in the same process reuse the answer.
    """
    full = (tuple(sys.path), *key)
    if full not in _INSTALLED:
        _INSTALLED[full] = compute()
    return _INSTALLED[full]


def _is_library(module: str) -> bool:
    top = module.split(".")[0]
    return top not in sys.stdlib_module_names and top not in ("hristudy", "builtins", "__main__")


def _owners(top: str) -> list[str]:
    """Names of the distributions that provide the top-level import name ``top``.

    Looked up by name first (a distribution is mostly named as its import name, and its
    ``top_level.txt``, when it has one, must list it): only that distribution's metadata
    is read. Otherwise the map of every installed distribution's top-level names
    (:func:`importlib.metadata.packages_distributions`, a quarter of a second), once.
    """
    return list(_cached(("owner", top), lambda: _owners_uncached(top)))


def _owners_uncached(top: str) -> list[str]:
    dist = _distribution(top)
    if dist is not None:
        listed = dist.read_text("top_level.txt")
        if listed is None or top in listed.split():
            return [_metadata(top)["Name"]]
    return list(_cached(("owners",), metadata.packages_distributions).get(top, []))


def _requirements(names: Iterable[str], libraries: Iterable[str] = ()) -> dict[str, str]:
    """Name -> version of the distributions ``names``, what they require unconditionally
    (a requirement with an ``extra`` marker is an extra's; one not installed is left out),
    and the distributions ``libraries``."""
    seen: dict[str, str] = {}
    todo = [*libraries, *names]
    direct = set(names)
    while todo:
        name = todo.pop()
        key = _normalise(name)
        if key in seen:
            continue
        meta = _metadata(name)
        if meta is None:
            continue
        seen[key] = meta["Version"]
        if name not in direct:
            continue
        for requirement in meta.get_all("Requires-Dist") or ():
            marker = requirement.partition(";")[2]
            dep = _requirement_name(requirement)
            if dep and "extra" not in marker and _normalise(dep) not in seen:
                todo.append(dep)
    return dict(sorted(seen.items()))


def _normalise(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def _requirement_name(requirement: str) -> str:
    """The distribution a requirement line names (``"numpy>=1.26; extra == 'x'"``)."""
    head = requirement.split(";", 1)[0].strip()
    for stop in "[<>=!~ (":
        head = head.split(stop, 1)[0]
    return head.strip()


def _versions(names: Iterable[str]) -> dict[str, str]:
    found = {}
    for dist in names:
        meta = _metadata(dist)
        if meta is not None:
            found[dist] = meta["Version"]
    return dict(sorted(found.items()))


def _distribution(name: str) -> metadata.Distribution | None:
    """The installed distribution ``name`` (found by name: no other is read), or None."""
    try:
        return metadata.distribution(name)
    except (metadata.PackageNotFoundError, ValueError):
        return None


def _metadata(name: str) -> Any:
    """The parsed metadata of distribution ``name`` (once per process), or None."""

    def parse() -> Any:
        dist = _distribution(name)
        return None if dist is None else dist.metadata

    return _cached(("metadata", _normalise(name)), parse)


class _PluginManager(pluggy.PluginManager):
    """pluggy's manager that never touches a plugin's module attributes while scanning it
    (a lazily imported library would be imported by the scan)."""

    def parse_hookimpl_opts(self, plugin: Any, name: str) -> Any:
        value = inspect.getattr_static(plugin, name, None)
        if issubclass(type(value), ModuleType | MissingLibrary):  # type(): no attribute access
            return None
        return super().parse_hookimpl_opts(plugin, name)


def load_plugins(
    *,
    autoload: bool | None = None,
    extra: Iterable[str | Any] = (),
    shipped: bool = True,
    block: Iterable[str] = (),
) -> Plugins:
    """Build a plugin manager and registry.

    Parameters
    ----------
    autoload : bool, optional
        Load entry points of group ``hristudy``; default: unless the environment variable
        ``HRISTUDY_DISABLE_PLUGIN_AUTOLOAD`` is set to a non-empty value.
    extra : iterable of str or module
        Further plugins: module names or plugin objects (besides those in
        ``HRISTUDY_PLUGINS``).
    shipped : bool
        Register the shipped plugins of ``hristudy.plugins``.
    block : iterable of str
        Plugin names not to register (shipped module names such as
        ``hristudy.plugins.field``, entry point names, module names), besides those in
        ``HRISTUDY_BLOCK``.

    Raises
    ------
    RegistryError
        A plugin that cannot be imported, implements an unknown hook (a misspelt name) or
        a hook with wrong arguments, or registers a bad or duplicate component.
    """
    extra = list(extra)
    names = tuple(e for e in extra if isinstance(e, str))
    objects = tuple(e for e in extra if not isinstance(e, str))
    config = PluginConfig(autoload, names, tuple(block), shipped).resolved()
    return _load(config, objects)


def _load(config: PluginConfig, objects: tuple[Any, ...]) -> Plugins:
    pm = _PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    for name in config.block:
        pm.set_blocked(name)
    if config.shipped:
        from hristudy.plugins import SHIPPED  # by name, at run time: core never imports it

        for module_name in SHIPPED:
            if not pm.is_blocked(module_name):
                _register(pm, importlib.import_module(module_name), module_name)
    if config.autoload:
        _load_entry_points(pm)
    for plugin in [*config.extra, *objects]:
        _register_extra(pm, plugin)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise RegistryError(
            f"plugin {pm.get_name(exc.plugin)!r}: {exc}; hooks are: "
            + ", ".join(n for n in dir(hookspecs) if n.startswith(f"{hookspecs.PROJECT}_"))
        ) from None
    registry = Registry()
    hook = "hristudy_register_components"
    implementers = {id(i.plugin) for i in pm.hook.hristudy_register_components.get_hookimpls()}
    for name, plugin in pm.list_name_plugin():
        if plugin is None or id(plugin) not in implementers:
            continue
        # One plugin at a time, through pluggy, so every class is attributed to its plugin.
        others = [p for p in pm.get_plugins() if p is not plugin]
        with registry.adding_for(name):
            pm.subset_hook_caller(hook, remove_plugins=others)(registry=registry)
    plugins = Plugins(pm, registry, None if objects else config)
    _BUILT[plugins.key] = plugins
    return plugins


# The plugins built in this process, by key: a study plan names its plugins by key (plain
# data, so a plan never carries a live plugin manager) and finds them here.
_BUILT: dict[Any, Plugins] = {}


def plugins_by_key(key: Any) -> Plugins:
    """The plugins built in this process under ``key`` (see :attr:`Plugins.key`)."""
    try:
        return _BUILT[key]
    except KeyError:
        if isinstance(key, PluginConfig):
            return _BUILT.setdefault(key, key.load())
        raise LookupError(f"no plugins with key {key!r} were built in this process") from None


def _register(pm: pluggy.PluginManager, plugin: Any, name: str | None) -> None:
    try:
        pm.register(plugin, name=name)
    except pluggy.PluginValidationError as exc:
        raise RegistryError(f"plugin {name or plugin!r}: {exc}") from None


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
        _register(pm, plugin, ep.name)


def _register_extra(pm: pluggy.PluginManager, plugin: str | Any) -> None:
    if isinstance(plugin, str):
        name = plugin.strip()
        if pm.get_plugin(name) is not None or pm.is_blocked(name):
            return
        try:
            plugin = importlib.import_module(name)
        except ImportError as exc:
            raise RegistryError(f"plugin module {name!r} cannot be imported: {exc}") from exc
        if not pm.is_registered(plugin):  # e.g. also loaded through its entry point
            _register(pm, plugin, name)
    elif not pm.is_registered(plugin):
        _register(pm, plugin, None)
