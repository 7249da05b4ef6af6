"""The plugin system: pluggy hooks over the ``lila`` entry-point group, filling typed registries."""
from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any, Protocol

import pluggy
from pydantic import BaseModel, ConfigDict

from .errors import ConfigError
from .robot import RobotConfig

PROJECT = "lila"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: component kinds, in the order ``lila plugins`` lists them; each has a ``register_<kind>`` hook
KINDS = ("inputs", "robots", "scenes", "groundings", "models", "controllers", "displays", "datasets")
#: keyword arguments a kind's ``register`` takes beyond ``name, factory, config``
EXTRAS = {"inputs": ("plays_person",), "robots": ("preset",), "models": ("network",),
          "scenes": ("default_robot", "models")}
SINGULAR = {"inputs": "input", "robots": "robot", "scenes": "scene", "groundings": "grounding",
            "models": "model", "controllers": "controller", "displays": "display", "datasets": "dataset format"}


if TYPE_CHECKING:
    from .cli.main import Commands


class Register(Protocol):
    """The ``register`` callable every ``register_<kind>`` hook receives (all kinds but models).

    The core checks what it is given (a pydantic config class, a unique name), so plugins need not.
    """

    def __call__(self, name: str, factory: Callable[[Any], Any], config: type[BaseModel] | None = None) -> None: ...


class RobotRegister(Protocol):
    """``register`` of ``register_robots``: the config class subclasses :class:`lila_core.RobotConfig`; a
    ``preset`` (a partial setup: ``scene``, ``input``, ``controller``, ``grounding``, ``session`` sections) is
    what ``--robot NAME`` brings with it."""

    def __call__(self, name: str, factory: Callable[[Any], Any], config: type[RobotConfig] | None = None,
                 preset: dict[str, Any] | None = None) -> None: ...


class ModelRegister(Protocol):
    """``register`` of ``register_models``: ``factory(config)`` loads a model folder (the config has ``path``)
    into a :class:`lila_core.LatentActionModel`; ``network``, when given, lets ``lila train --arch NAME`` train
    the architecture (see :class:`lila_core.TrainableNetwork`)."""

    def __call__(self, name: str, factory: Callable[[Any], Any], config: type[BaseModel] | None = None,
                 network: Callable[..., Any] | None = None) -> None: ...


class HookSpecs:
    """The hooks a plugin may implement. `docs/interfaces.md` has one heading per hook with its signature,
    and a test keeps the two in step."""

    @hookspec
    def register_inputs(self, register: Register) -> None:
        """Register input devices (`lila_core.InputDevice`), chosen by `input.type`.

        :param register: `register(name, factory, config=Model, plays_person=None)`; `factory(config)` returns
            the device; `plays_person` declares a factory function's device a study's operator.
        """

    @hookspec
    def register_robots(self, register: RobotRegister) -> None:
        """Register robot backends (`lila_core.RobotBackend`), chosen by `robot.type`.

        :param register: `register(name, factory, config=Model, preset=None)`; `Model` subclasses
            `lila_core.RobotConfig`; `preset` is the partial setup `--robot NAME` brings.
        """

    @hookspec
    def register_scenes(self, register: Register) -> None:
        """Register scenes (`lila_core.Scene`), chosen by `robot.scene`.

        :param register: `register(name, factory, config=Model)`.
        """

    @hookspec
    def register_groundings(self, register: Register) -> None:
        """Register language groundings (`lila_core.Grounding`), chosen by `grounding.type`.

        :param register: `register(name, factory, config=Model)`.
        """

    @hookspec
    def register_models(self, register: ModelRegister) -> None:
        """Register latent-action model architectures; a model folder's `model.json` names its `arch`.

        :param register: `register(arch, factory, config=Model, network=None)`; `factory(config)` with
            `config.path` the folder returns a `lila_core.LatentActionModel`; `network(spec)` builds
            a trainable network for `lila train --arch`.
        """

    @hookspec
    def register_controllers(self, register: Register) -> None:
        """Register controllers (`lila_core.Controller`), chosen by `controller.type`.

        :param register: `register(name, factory, config=Model)`.
        """

    @hookspec
    def register_displays(self, register: Register) -> None:
        """Register displays (`lila_core.Display`): what watches a session and talks back, chosen by `ui.type`.

        :param register: `register(name, factory, config=Model)`; `factory(config)` returns the display.
        """

    @hookspec
    def register_datasets(self, register: Register) -> None:
        """Register dataset formats that `lila_core.Dataset.load` reads beside its own (a folder without `index.json`).

        :param register: `register(name, factory)`; `factory(folder)` returns a `lila_core.datasets.Dataset`, or
            None when the folder is not in that format (cheaply: every format is asked in turn).
        """

    @hookspec
    def register_commands(self, cli: Any) -> None:
        """Add `lila` sub-commands.

        :param cli: `cli.add_command(name, help=...)` and `cli.add_bench(name, help=...)` return argparse
            parsers; `parser.set_defaults(handler=fn)` with `fn(args) -> int`, the exit status.
        """


class NoConfig(BaseModel):
    """The config of a component that takes none: any key is an error."""

    model_config = ConfigDict(extra="forbid")


@dataclass(frozen=True)
class Component:
    kind: str
    name: str
    factory: Callable[[Any], Any]
    config: type[BaseModel]
    plugin: str
    #: what the kind's register accepts beyond the factory: ``preset`` (robots), ``network`` (models)
    extras: dict[str, Any] = field(default_factory=dict)

    def build(self, config: BaseModel) -> Any:
        return self.factory(config)

    def declared(self, interface: type, name: str) -> Any:
        """A class attribute ``interface`` declares (``Controller.needs_language``, ``Scene.default_robot``), read
        before anything is built: as given to ``register`` (a function factory's), else as the factory class
        sets it, else the interface's default."""
        if not any(name in vars(base) for base in interface.__mro__):
            raise AttributeError(f"{interface.__name__} declares no {name!r}")
        if name in self.extras:
            return self.extras[name]
        factory = self.factory
        cls = factory if isinstance(factory, type) and issubclass(factory, interface) else interface
        return getattr(cls, name)


@dataclass
class PluginInfo:
    name: str
    dist: str
    version: str
    provides: dict[str, list[str]] = field(default_factory=lambda: {k: [] for k in KINDS})

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "version": self.version, "provides": self.provides}


class Registry:
    """Name → component, per kind."""

    def __init__(self) -> None:
        self._by_kind: dict[str, dict[str, Component]] = {k: {} for k in KINDS}

    def add(self, component: Component) -> None:
        self._by_kind[component.kind][component.name] = component

    def find(self, kind: str, name: str) -> Component | None:
        return self._by_kind[kind].get(name)

    def get(self, kind: str, name: str, where: str | None = None) -> Component:
        """The component, or a ConfigError naming the available ones."""
        found = self.find(kind, name)
        if found is None:
            available = ", ".join(self.names(kind)) or "none installed"
            prefix = f"{where}: " if where else ""
            raise ConfigError(f"{prefix}unknown {SINGULAR[kind]} {name!r}; available: {available}")
        return found

    def names(self, kind: str) -> list[str]:
        return sorted(self._by_kind[kind])


_active: PluginManager | None = None


def registry() -> Registry:
    """The registry of the installed plugins this process loaded last (loading them now if it has not).

    Components that compose others by name use it: a learned controller loads a model folder's ``arch``, a
    sip-and-puff device builds the CAN input it reads pressure from.
    """
    return (_active or PluginManager()).registry


class PluginManager:
    """Loads plugins, reports the ones that fail as one line each, and keeps the rest usable."""

    def __init__(self, entry_points: bool = True, disabled: set[str] | None = None):
        self.pm = pluggy.PluginManager(PROJECT)
        self.pm.add_hookspecs(HookSpecs)
        if disabled is None:
            disabled = {n.strip() for n in os.environ.get("LILA_DISABLE_PLUGINS", "").split(",") if n.strip()}
        self.disabled = disabled
        self.registry = Registry()
        self.plugins: list[PluginInfo] = []
        self.errors: list[str] = []
        self._info: dict[str, PluginInfo] = {}
        if entry_points:
            self._load_entry_points()
        self._collect()
        if entry_points:  # a manager of the installed plugins (not a test's hand-filled one) serves registry()
            global _active
            _active = self

    def _load_entry_points(self) -> None:
        seen: set[str] = set()
        # built-ins first, so a third-party plugin cannot take over a built-in name; then by name
        def order(ep: metadata.EntryPoint) -> tuple[bool, str]:
            return (ep.dist is None or ep.dist.name != PROJECT, ep.name)

        for ep in sorted(metadata.entry_points(group=PROJECT), key=order):
            if ep.name in seen or ep.name in self.disabled:
                continue
            seen.add(ep.name)
            dist = ep.dist.name if ep.dist else "?"
            version = ep.dist.version if ep.dist else "?"
            try:
                module = ep.load()
                self._add(module, ep.name, dist, version)
            except Exception as exc:  # a broken plugin must not take the others down
                self._fail(ep.name, dist, version, exc)

    def _add(self, plugin: object, name: str, dist: str, version: str) -> None:
        self.pm.register(plugin, name=name)
        self.pm.check_pending()  # a misspelt hook name is a load error, not a silent no-op
        self._info[name] = PluginInfo(name, dist, version)

    def _fail(self, name: str, dist: str, version: str, exc: BaseException) -> None:
        if self.pm.has_plugin(name):
            self.pm.unregister(name=name)
        self._info.pop(name, None)
        reason = str(exc) or type(exc).__name__
        self.errors.append(f'Error loading plugin "{name}" ({dist} {version}): {reason}')

    def add_plugin(self, plugin: object, name: str, dist: str = "local", version: str = "0") -> None:
        """Register a plugin object directly (tests, embedding applications) and collect what it provides."""
        if name in self.disabled:
            return
        try:
            self._add(plugin, name, dist, version)
        except Exception as exc:
            self._fail(name, dist, version, exc)
            return
        self._collect(only=name)

    def _collect(self, only: str | None = None) -> None:
        impls: dict[str, list[tuple[str, Callable[..., Any]]]] = defaultdict(list)
        for kind in KINDS:
            for impl in getattr(self.pm.hook, f"register_{kind}").get_hookimpls():
                if only is None or impl.plugin_name == only:
                    impls[impl.plugin_name].append((kind, impl.function))
        for name, info in list(self._info.items()):
            if only is not None and name != only:
                continue
            pending: list[Component] = []
            try:
                for kind, function in impls.get(name, []):
                    function(register=self._registrar(kind, name, pending))
                for comp in pending:
                    other = self.registry.find(comp.kind, comp.name)
                    if other is not None:
                        raise ConfigError(f"{SINGULAR[comp.kind]} {comp.name!r} is registered by both plugin "
                                          f"\"{other.plugin}\" and plugin \"{name}\"")
            except Exception as exc:
                self._fail(name, info.dist, info.version, exc)
                continue
            for comp in pending:
                self.registry.add(comp)
                info.provides[comp.kind].append(comp.name)
            self.plugins.append(info)

    @staticmethod
    def _registrar(kind: str, plugin: str, pending: list[Component]) -> Callable[..., None]:
        allowed = EXTRAS.get(kind, ())

        def register(name: str, factory: Callable[[Any], Any], config: type[BaseModel] | None = None,
                     **extras: Any) -> None:
            config = config or NoConfig
            unknown = sorted(set(extras) - set(allowed))
            if unknown:
                raise TypeError(f"{SINGULAR[kind]} {name!r}: register() got unexpected argument(s) "
                                f"{', '.join(unknown)}" + (f"; it takes {', '.join(allowed)}" if allowed else ""))
            if not (isinstance(config, type) and issubclass(config, BaseModel)):
                raise TypeError(f"{SINGULAR[kind]} {name!r}: config must be a pydantic model class")
            if kind == "robots" and not issubclass(config, RobotConfig):
                raise TypeError(f"robot {name!r}: config must subclass lila_core.RobotConfig")
            if extras.get("preset") is not None and not isinstance(extras["preset"], dict):
                raise TypeError(f"robot {name!r}: preset must be a mapping of setup sections")
            if extras.get("network") is not None and not callable(extras["network"]):
                raise TypeError(f"model {name!r}: network must be callable")
            if any(c.kind == kind and c.name == name for c in pending):
                raise ConfigError(f"{SINGULAR[kind]} {name!r} is registered twice by plugin \"{plugin}\"")
            pending.append(Component(kind, name, factory, config, plugin,
                                     {k: v for k, v in extras.items() if v is not None}))
        return register

    def call_commands(self, cli: Commands) -> None:
        """Let every plugin add its sub-commands (listed under ``commands`` by ``lila plugins``); a failing
        plugin is reported and skipped."""
        for impl in self.pm.hook.register_commands.get_hookimpls():
            before = set(cli.names)
            info = self._info.get(impl.plugin_name)
            try:
                impl.function(cli=cli)
            except Exception as exc:
                self.errors.append(f'Error loading plugin "{impl.plugin_name}" '
                                   f'({info.dist if info else "?"} {info.version if info else "?"}): {exc}')
                continue
            if info is not None:
                info.provides.setdefault("commands", []).extend(sorted(cli.names - before))
