"""The method registries: one entry per cost, aggregation, optimizer and preset, with what the pipeline needs.

Each stage has one :class:`Registry` (:data:`costs`, :data:`aggregations`, :data:`optimizers`, :data:`presets`,
:data:`fillers` for the refinement's hole filling, and :data:`priors` for the inputs the ``[fuse]`` step fuses with), a read-only mapping name -> entry. A stage method is registered once, as a :class:`Method`:

- ``target``: where its function lives, ``"package.module:function"``. It is imported on first use
  (:meth:`Method.load`), so that importing :mod:`stereodepth` or its CLI imports no Numba kernel it does not run.
  An already imported callable is accepted too.
- ``bytes_per_cell``: the peak bytes the method holds per (pixel, disparity) cell, for the memory check the
  pipeline runs before it allocates anything (see :meth:`stereodepth.Pipeline.bytes_per_cell`); a function of the
  number of disparities for methods that work in chunks of disparities.
- ``returns_volume`` (optimizers): whether its :class:`~stereodepth.optimize.solution.Solution` carries a cost
  volume, which the left-right check and the uniqueness ratio need.
- ``defaults``: the parameters the pipeline uses when the method is swapped in by name (``match --cost sad``)
  without parameters of its own.
- ``optimizer_defaults`` (costs): per optimizer, the parameters tuned for this cost's units, e.g.
  ``{"sgm": {"p1": 311, "p2": 9952}}`` for SAD; a swapped-in cost brings them along.
- ``params``: the accepted parameter names. ``None`` (the usual case) reads them from the function's signature:
  every parameter except the stage's data arguments (:data:`DATA_ARGUMENTS`).

Registering a method of your own (the function follows its stage's calling convention, see the stage package)::

    from stereodepth import registry

    registry.costs.register(registry.Method(
        "my_cost", "mypackage.costs:my_cost", bytes_per_cell=4.0, description="what it measures",
        optimizer_defaults={"sgm": {"p1": 8, "p2": 120}}, extra_params=("out_of_view",)))

    registry.presets.register(registry.Preset("my_preset", {"cost": {"method": "my_cost"}, ...}))

Plugins. An installed distribution adds methods without being imported by hand: it declares an entry point in the
group :data:`ENTRY_POINT_GROUP` (``stereodepth.plugins``), e.g. in its ``pyproject.toml``::

    [project.entry-points."stereodepth.plugins"]
    mypackage = "mypackage.stereo:register"

The entry point names a callable (called once, with no argument, and it registers its methods as above) or a module
(importing it registers them). Plugins are loaded the first time a name is not found among the built-in methods or
a full listing is asked for (``list(registry.costs)``), so a run that uses built-in methods never reads the installed
distributions' metadata. A plugin that fails to load raises :class:`~stereodepth.errors.ConfigError` naming it.

The built-in entries are declared in the stage packages (``stereodepth/cost/__init__.py`` and so on) and the presets
in :mod:`stereodepth.pipeline`; a registry imports its declaring module when it is first read. The old plain dicts
(``stereodepth.cost.COSTS``, ``stereodepth.aggregate.AGGREGATIONS``, ``stereodepth.optimize.OPTIMIZERS``,
``stereodepth.pipeline.PRESETS``) remain as read-only views (name -> function, or name -> preset dict).
"""

from __future__ import annotations

import copy
import importlib
import inspect
import threading
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Generic, Literal, TypeVar

from .errors import ConfigError

__all__ = ["DATA_ARGUMENTS", "ENTRY_POINT_GROUP", "Method", "Preset", "Registry", "aggregations", "costs",
           "fillers", "load_plugins", "optimizers", "presets", "priors"]

Stage = Literal["cost", "aggregation", "optimizer", "filler", "prior", "preset"]

#: The entry-point group that outside packages use to register methods.
ENTRY_POINT_GROUP = "stereodepth.plugins"

#: The data arguments of each stage's functions (positional, given by the pipeline); every other parameter of the
#: function is a tuning parameter a configuration may set.
DATA_ARGUMENTS: dict[str, tuple[str, ...]] = {
    "cost": ("left", "right", "max_disparity", "min_disparity"),
    "aggregation": ("volume", "left", "right"),
    "optimizer": ("volume", "left"),
}


@dataclass(frozen=True)
class Method:
    """One registered method of a stage.

    Attributes:
        name: the name configurations and the CLI use (``"census"``).
        target: ``"package.module:attribute"`` of its function, imported on first use, or the function itself.
        bytes_per_cell: peak bytes per (pixel, disparity) cell of the arrays the method holds at once (its output
            volume and working copies), for the up-front memory check; or a function of the number of disparities
            giving it (for methods that work in chunks of disparities).
        returns_volume: optimizers only: whether the Solution carries a cost volume (needed by the left-right check
            and the uniqueness ratio).
        defaults: parameters used when the method is picked by name without parameters.
        optimizer_defaults: costs only: per optimizer name, the optimizer parameters tuned for this cost's units,
            e.g. ``{"sgm": {"p1": 4, "p2": 60}}``; they replace the preset's when the cost is swapped in
            (:meth:`stereodepth.Pipeline.with_methods`, ``stereodepth match --cost``).
        params: accepted parameter names; ``None`` reads them from the function's signature.
        extra_params: parameter names the pipeline itself handles for this stage (``out_of_view``), accepted on top.
        description: one line for listings.
    """

    name: str
    target: str | Callable[..., Any]
    bytes_per_cell: float | Callable[[int], float]
    returns_volume: bool = True
    defaults: Mapping[str, Any] = field(default_factory=dict)
    optimizer_defaults: Mapping[str, Any] = field(default_factory=dict)
    params: tuple[str, ...] | None = None
    extra_params: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"a method needs a non-empty name, got {self.name!r}")
        if isinstance(self.target, str) and self.target.count(":") != 1:
            raise ConfigError(f"method {self.name!r}: target must look like 'package.module:function', "
                              f"got {self.target!r}")
        if not isinstance(self.target, str) and not callable(self.target):
            raise ConfigError(f"method {self.name!r}: target must be a 'module:function' string or a callable")
        if not all(isinstance(v, Mapping) for v in self.optimizer_defaults.values()):
            raise ConfigError(f"method {self.name!r}: optimizer_defaults maps an optimizer name to its parameters, "
                              f"e.g. {{'sgm': {{'p1': 4, 'p2': 60}}}}; got {dict(self.optimizer_defaults)!r}")
        if not callable(self.bytes_per_cell) and not self.bytes_per_cell >= 0:
            raise ConfigError(f"method {self.name!r}: bytes_per_cell must be >= 0, got {self.bytes_per_cell!r}")

    def cell_bytes(self, n_disp: int) -> float:
        """Peak bytes per (pixel, disparity) cell for a volume of ``n_disp`` disparities."""
        return float(self.bytes_per_cell(n_disp) if callable(self.bytes_per_cell) else self.bytes_per_cell)

    def load(self) -> Callable[..., Any]:
        """The method's function (imported on the first call)."""
        if not isinstance(self.target, str):
            return self.target
        module_name, attribute = self.target.split(":")
        try:
            module = importlib.import_module(module_name)
            return getattr(module, attribute)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"method {self.name!r}: cannot load {self.target} ({exc})") from exc

    def parameters(self, stage: str) -> tuple[str, ...]:
        """The parameter names a configuration may give this method (its signature minus the data arguments)."""
        if self.params is not None:
            return tuple(self.params) + tuple(self.extra_params)
        data = DATA_ARGUMENTS.get(stage, ())
        names = [p.name for p in inspect.signature(self.load()).parameters.values()
                 if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD) and p.name not in data]
        return tuple(names) + tuple(self.extra_params)


@dataclass(frozen=True)
class Preset:
    """A named pipeline configuration (the dict :meth:`stereodepth.Pipeline.from_dict` reads)."""

    name: str
    config: Mapping[str, Any]
    description: str = ""


E = TypeVar("E", Method, Preset)

_plugins_lock = threading.Lock()
_plugins_loaded = False


def load_plugins(force: bool = False) -> list[str]:
    """Load every entry point of the ``stereodepth.plugins`` group once; return the names of those loaded now."""
    global _plugins_loaded
    with _plugins_lock:
        if _plugins_loaded and not force:
            return []
        _plugins_loaded = True
        from importlib.metadata import entry_points

        loaded = []
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            try:
                obj = ep.load()
                if callable(obj) and not isinstance(obj, ModuleType):
                    obj()
            except Exception as exc:  # a broken plugin names itself instead of a bare traceback
                raise ConfigError(f"stereodepth plugin {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
            loaded.append(ep.name)
        return loaded


class Registry(Mapping[str, E], Generic[E]):
    """The methods of one stage, by name: a read-only mapping name -> :class:`Method` (or :class:`Preset`) with
    :meth:`register` to add one. Reading it imports the module that declares the built-in methods; a name it does
    not hold loads the plugins first.

    Example:
        >>> from stereodepth import registry
        >>> registry.optimizers["bp"].bytes_per_cell, registry.optimizers["dp"].returns_volume
        (30.0, False)
        >>> registry.costs["sad"].optimizer_defaults["sgm"]
        {'p1': 311, 'p2': 9952}
        >>> "window" in registry.costs["census"].parameters("cost")    # read from census()'s signature
        True
    """

    def __init__(self, stage: Stage, builtins: str):
        self.stage = stage
        self._builtins = builtins
        self._entries: dict[str, E] = {}
        self._ready = False

    def _ensure(self) -> None:
        if not self._ready:
            self._ready = True
            importlib.import_module(self._builtins)

    def register(self, entry: E, *, replace: bool = False) -> E:
        """Add ``entry``; a name already taken raises ConfigError unless ``replace=True``. Returns the entry."""
        kind = Preset if self.stage == "preset" else Method
        if not isinstance(entry, kind):
            raise ConfigError(f"the {self.stage} registry takes {kind.__name__} entries, got {type(entry).__name__}")
        if entry.name == "none" and self.stage != "preset":
            raise ConfigError(f"'none' is reserved (it switches the {self.stage} stage off)")
        self._ensure()
        if entry.name in self._entries and not replace:
            raise ConfigError(f"{self.stage} method {entry.name!r} is already registered; pass replace=True")
        self._entries[entry.name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove a method (tests and plugins that replace one)."""
        self._ensure()
        self._entries.pop(name, None)

    def __getitem__(self, name: str) -> E:
        self._ensure()
        if name not in self._entries:
            load_plugins()
        try:
            return self._entries[name]
        except KeyError:
            raise KeyError(name) from None

    def get_method(self, name: str, allow_none: bool = False) -> E:
        """The entry for ``name``, or ConfigError listing the known names."""
        if name not in self:
            # registration order (built-ins first), as listings and help texts show them
            known = list(self) + (["none"] if allow_none else [])
            what = "preset" if self.stage == "preset" else f"{self.stage} method"
            raise ConfigError(f"unknown {what} {name!r}; choose one of {', '.join(known)}")
        return self[name]

    def __contains__(self, name: object) -> bool:
        self._ensure()
        if name not in self._entries:
            load_plugins()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        self._ensure()
        load_plugins()
        return iter(list(self._entries))

    def __len__(self) -> int:
        self._ensure()
        load_plugins()
        return len(self._entries)

    def builtin_names(self) -> list[str]:
        """The names registered so far, without loading plugins (for help texts that must stay fast)."""
        self._ensure()
        return list(self._entries)

    def configs(self) -> Mapping[str, dict[str, Any]]:
        """Presets only: a read-only view name -> configuration dict (a fresh copy on each lookup): the old
        ``PRESETS`` dict."""
        return _PresetView(self)

    def functions(self) -> Mapping[str, Callable[..., Any]]:
        """A read-only view name -> function (each imported when looked up): the old ``COSTS``-style dict."""
        return _FunctionView(self)

    def __repr__(self) -> str:
        return f"<{self.stage} registry: {', '.join(self.builtin_names())}>"


class _RegistryView(Mapping[str, Any]):
    """A read-only mapping over a registry's names; a subclass says what a lookup returns."""

    def __init__(self, registry: Registry):
        self._registry = registry

    def __iter__(self) -> Iterator[str]:
        return iter(self._registry)

    def __len__(self) -> int:
        return len(self._registry)


class _FunctionView(_RegistryView, Mapping[str, Callable[..., Any]]):
    """name -> function, resolved on lookup; read-only (register through the registry)."""

    def __getitem__(self, name: str) -> Callable[..., Any]:
        return self._registry[name].load()

    def __repr__(self) -> str:
        return f"<read-only view of the {self._registry.stage} registry>"


class _PresetView(_RegistryView, Mapping[str, Mapping[str, Any]]):
    """name -> preset configuration; each lookup returns a fresh copy, so the registered preset cannot change."""

    def __getitem__(self, name: str) -> dict[str, Any]:
        return copy.deepcopy(dict(self._registry[name].config))

    def __repr__(self) -> str:
        return f"<read-only view of the preset registry: {', '.join(self._registry.builtin_names())}>"


#: The matching costs: ``cost(left, right, max_disparity, min_disparity=0, *, ...) -> CostVolume``.
costs: Registry[Method] = Registry("cost", "stereodepth.cost")
#: The aggregations: ``aggregate(volume, left, right, *, ...) -> CostVolume`` ("none" skips the stage).
aggregations: Registry[Method] = Registry("aggregation", "stereodepth.aggregate")
#: The optimizers: ``optimize(volume, left, *, ...) -> Solution``.
optimizers: Registry[Method] = Registry("optimizer", "stereodepth.optimize")
#: The hole fillers of the refinement's dense output: ``fill(disparity) -> disparity``.
fillers: Registry[Method] = Registry("filler", "stereodepth.refine")
#: The priors the pipeline's ``[fuse]`` step fuses with: ``prior(settings, image) -> (prior, space)``, a map at the
#: image's size and ``"inverse_depth"`` or ``"depth"`` (the monocular networks, declared in :mod:`stereodepth.mono`).
priors: Registry[Method] = Registry("prior", "stereodepth.mono")
#: The presets of :meth:`stereodepth.Pipeline.preset`.
presets: Registry[Preset] = Registry("preset", "stereodepth.pipeline")

