"""The controllers a name selects: the four built-ins and the plugins, each with what it declares.

A plugin is a subclass of :class:`controller.control.interface.ForceController` in any installed package.
It becomes known in one of two ways:

- an entry point of the group :data:`GROUP` (``millforce.controllers``) in its package's metadata, named
  like the controller (``gs-pi = "millforce_gspi:GainScheduledPI"``): loaded once, on the first question
  about a name that is no built-in or about the list (``millforce serve`` asks at start);
- a module path ``package.module:Class`` handed to :func:`load_controller` (the command line's
  ``--controller`` and ``serve --plugin``): imported there and then, named by the class.

Nothing else imports code: :func:`check_controller`, which the simulator, the scenarios and the live loop
use, accepts only names already known and refuses a module path. The class declares (class attributes,
read once at load): ``name`` (optional for an entry point: its name; else the class name in lower case),
``label`` (for people), ``tunables`` (a tuple of :class:`controller.control.tunable.Tunable`, every one
with a range, else the plugin is refused) and ``uses`` (the shared tunables of
:class:`controller.control.tuning.Tuning` it reads besides the set-point and the travel). The registry
then makes it (:func:`make_plugin`) in the order constructor ``(tuning, ts_s)``, ``set_params``,
``set_revolution``, and hands it to the simulator inside :class:`controller.run.guard.GuardedController`,
which turns whatever it does wrong into a fault the simulator reacts to.

Import lives here, in the core, because a name must mean the same controller wherever it runs: in
:func:`controller.simulate`, in a benchmark's worker process and in the live loop alike
(``importlib`` is the standard library; loading reads nothing but the installed packages). When code may
be imported is the shell's decision (app/: the command line may, a request may not).
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata as metadata
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..control.interface import ForceController
from ..control.tunable import Tunable, check_value, declaration_problem
from ..control.tuning import (
    CONTROLLER_TUNABLES,
    MACHINE_TUNABLES,
    MODE_LABELS,
    MODES,
    Tuning,
    TuningError,
    field_names,
)
from ..control.tuning import unused_tunables as builtin_unused
from .guard import GuardedController

GROUP = "millforce.controllers"
NAME_RE = re.compile(r"[a-z][a-z0-9_-]{0,39}\Z")
PATH_RE = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*\Z")
_SHARED = frozenset(field_names())


class ControllerLoadError(ValueError):
    """A plugin that cannot be loaded (not importable, not a ForceController, a tunable without a range,
    a name taken, ...): the message names it and says why. Nothing is registered."""


@dataclass(frozen=True)
class ControllerSpec:
    """What a controller declares. ``origin``: "built-in", or where the plugin came from (its entry
    point and distribution, or its module path); ``tunables``: its own (none for a built-in: they read
    the shared Tuning); ``uses``: the shared tunables it reads (besides MACHINE_TUNABLES); ``cls``: the
    plugin's class (None for a built-in, which :func:`controller.run.controllers.make_controller` makes)."""

    name: str
    label: str
    origin: str
    builtin: bool
    tunables: tuple[Tunable, ...] = ()
    uses: frozenset[str] = frozenset()
    cls: type[ForceController] | None = field(default=None, compare=False)

    def defaults(self) -> dict[str, float]:
        """Its own tunables at their defaults."""
        return {t.name: float(t.default) for t in self.tunables}


def _builtin_uses(mode: str) -> frozenset[str]:
    kinds = ("robust known-plant", "robust arx") if mode == "robust" else (mode,)
    return frozenset().union(*(CONTROLLER_TUNABLES[k][1] for k in kinds))


_BUILTINS = {m: ControllerSpec(m, MODE_LABELS[m], "built-in", True, uses=_builtin_uses(m)) for m in MODES}
_plugins: dict[str, ControllerSpec] = {}
_paths: dict[str, str] = {}  # module path -> the name it registered
_refused: dict[str, tuple[str, str]] = {}  # entry-point name -> (origin, reason)
_discovered = False


# -- what is known (never imports, but for the entry points on the first question) --------------------
def discover() -> None:
    """Load the entry points of :data:`GROUP` once (later calls do nothing). A plugin that cannot be
    loaded is refused (:func:`refused` says why) and the others are still loaded."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
        dist = getattr(ep, "dist", None)
        origin = f"entry point {ep.name} = {ep.value}" + (f" ({dist.name} {dist.version})" if dist else "")
        try:
            if ep.name in _BUILTINS or ep.name in _plugins:
                raise ControllerLoadError(f"the name {ep.name} is taken ({_known_origin(ep.name)})")
            try:
                obj = ep.load()
            except Exception as exc:
                raise ControllerLoadError(f"cannot import {ep.value}: {type(exc).__name__}: {exc}") from exc
            spec = _spec_of(obj, ep.name, origin)
        except ControllerLoadError as exc:
            _refused[ep.name] = (origin, str(exc))
            continue
        _plugins[spec.name] = spec


def _known_origin(name: str) -> str:
    spec = _BUILTINS.get(name) or _plugins.get(name)
    return spec.origin if spec is not None else "unknown"


def controller_names() -> tuple[str, ...]:
    """Every controller a name selects: the built-ins (:data:`MODES`), then the plugins as loaded."""
    discover()
    return (*MODES, *_plugins)


def controllers() -> list[ControllerSpec]:
    """The specs of :func:`controller_names`, in that order."""
    discover()
    return [*_BUILTINS.values(), *_plugins.values()]


def refused() -> list[dict[str, str]]:
    """The entry points refused at load: name, origin, reason."""
    discover()
    return [{"name": n, "origin": o, "reason": r} for n, (o, r) in _refused.items()]


def check_controller(name: Any) -> str:
    """``name`` if it names a known controller; else TuningError on ``mode`` saying what is known. A
    module path is refused here (it would import code): :func:`load_controller` loads one."""
    if isinstance(name, str) and name in _BUILTINS:
        return name
    if isinstance(name, str) and ":" in name:
        raise TuningError("mode", name, "the name of a known controller, not a module path: code is "
                          f"imported only from the command line (--controller, serve --plugin); known: "
                          f"{', '.join(controller_names())}")  # fmt: skip
    discover()
    if isinstance(name, str) and name in _plugins:
        return name
    if isinstance(name, str) and name in _refused:
        raise TuningError("mode", name, f"a loaded controller; the plugin {name} was refused at load: "
                          f"{_refused[name][1]}")  # fmt: skip
    raise TuningError("mode", name, f"one of {', '.join(controller_names())}")


def controller_spec(name: str) -> ControllerSpec:
    """The spec of a known controller (TuningError as :func:`check_controller`)."""
    name = check_controller(name)
    return _BUILTINS.get(name) or _plugins[name]


def is_builtin(name: str) -> bool:
    return isinstance(name, str) and name in _BUILTINS


# -- loading by module path (the command line) --------------------------------------------------------
def load_controller(path: str) -> str:
    """Import ``package.module:Class``, check what it declares and register it; returns its name (the
    class's ``name``, else the class name in lower case). Loading the same path again returns the same
    name. ControllerLoadError says what is wrong; nothing is registered then."""
    if not isinstance(path, str) or not PATH_RE.match(path):
        raise ControllerLoadError(f"{path!r} is no module path: give package.module:Class")
    if path in _paths:
        return _paths[path]
    discover()  # an entry point and a path naming the same class are one controller
    module, _, attr = path.partition(":")
    try:
        obj: Any = importlib.import_module(module)
    except Exception as exc:
        raise ControllerLoadError(f"{path}: cannot import {module}: {type(exc).__name__}: {exc}") from exc
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerLoadError(f"{path}: module {module} has no {attr}")
        obj = getattr(obj, part)
    spec = _spec_of(obj, None, f"module path {path}")
    known = _BUILTINS.get(spec.name) or _plugins.get(spec.name)
    if known is not None and known.cls is not obj:
        raise ControllerLoadError(f"{path}: the name {spec.name} is taken ({known.origin}); set another "
                                  "name on the class (name = ...)")  # fmt: skip
    _plugins.setdefault(spec.name, spec)
    _paths[path] = spec.name
    return spec.name


def resolve_controller(ref: str) -> str:
    """A controller's name from ``ref``: a known name as it is, a module path ``package.module:Class``
    loaded (:func:`load_controller`). For the command line and for benchmark workers (each process
    resolves for itself); TuningError or ControllerLoadError say what is wrong."""
    if isinstance(ref, str) and ":" in ref:
        return load_controller(ref)
    return check_controller(ref)


def _spec_of(obj: Any, ep_name: str | None, origin: str) -> ControllerSpec:
    """The spec a plugin class declares, checked; ControllerLoadError naming what is wrong."""
    who = ep_name or getattr(obj, "__qualname__", repr(obj))
    if not (isinstance(obj, type) and issubclass(obj, ForceController)):
        raise ControllerLoadError(f"{who}: {obj!r} is not a subclass of controller.ForceController")
    missing = [m for m in ("step", "reset", "set_limits") if getattr(obj, m) is getattr(ForceController, m)]
    if missing:
        raise ControllerLoadError(f"{who}: {obj.__name__} does not implement {', '.join(missing)}")
    declared = obj.__dict__.get("name", getattr(obj, "name", None))
    name = declared if isinstance(declared, str) else (ep_name or obj.__name__.lower())
    if ep_name is not None and name != ep_name:
        raise ControllerLoadError(f"{who}: the class is named {name!r}, its entry point {ep_name!r}")
    if not NAME_RE.match(name):
        raise ControllerLoadError(f"{who}: name {name!r} must be 1-40 of a-z, 0-9, _ and -, a letter first")
    if name in _BUILTINS:
        raise ControllerLoadError(f"{who}: the name {name} is a built-in controller's")
    label = getattr(obj, "label", None)
    if not isinstance(label, str) or not label:
        doc = (obj.__doc__ or "").strip().splitlines()
        label = f"{name}: {doc[0]}" if doc else name
    tunables = getattr(obj, "tunables", ())
    if not isinstance(tunables, tuple | list):
        raise ControllerLoadError(f"{who}: tunables must be a tuple of controller.Tunable, got {tunables!r}")
    for t in tunables:
        problem = declaration_problem(t, _SHARED)
        if problem is not None:
            raise ControllerLoadError(f"{who}: {problem}")
    names = [t.name for t in tunables]
    if len(set(names)) != len(names):
        raise ControllerLoadError(f"{who}: a tunable is declared twice: {', '.join(names)}")
    uses = getattr(obj, "uses", ())
    if not (isinstance(uses, tuple | list | frozenset | set) and all(u in _SHARED for u in uses)):
        raise ControllerLoadError(f"{who}: uses must name shared tunables (controller.Tuning), got {uses!r}")
    uses_shared = frozenset(uses) - set(MACHINE_TUNABLES)
    return ControllerSpec(name, label, origin, False, tuple(tunables), uses_shared, obj)


# -- a plugin's own tunables and the controller itself --------------------------------------------------
def check_params(name: str, changes: Mapping[str, Any]) -> dict[str, float]:
    """``changes`` to controller ``name``'s own tunables, validated (TuningError naming the field and its
    range, or saying it is unknown: the built-ins have none of their own)."""
    spec = controller_spec(name)
    own = {t.name: t for t in spec.tunables}
    out: dict[str, float] = {}
    for key, value in changes.items():
        t = own.get(key)
        if t is None:
            known = ", ".join(own) if own else "none: it reads the shared tunables (Tuning) only"
            raise TuningError(key, value, f"unknown tunable of {name}; its own: {known}")
        out[key] = check_value(t, value)
    return out


def params_of(name: str, stored: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """Every own tunable of controller ``name``: its defaults, updated with what ``stored[name]`` holds."""
    spec = controller_spec(name)
    return {**spec.defaults(), **stored.get(name, {})}


def make_plugin(name: str, tuning: Tuning, ts_s: float, samples_per_rev: float,
                params: Mapping[str, float]) -> ForceController:  # fmt: skip
    """The plugin ``name`` made and guarded: constructor ``(tuning, ts_s)``, then ``set_params(params)``
    (every own tunable), ``set_revolution(samples_per_rev)``; the caller resets it. A failure there raises
    TuningError on ``mode`` naming the plugin and the exception (nothing is changed by it)."""
    spec = controller_spec(name)
    assert spec.cls is not None, "built-ins are made by make_controller"
    try:
        inner = spec.cls(tuning, ts_s)
        inner.set_params(dict(params))
        inner.set_revolution(samples_per_rev)
    except Exception as exc:
        raise TuningError("mode", name, f"a controller that can be made; {name} raised "
                          f"{type(exc).__name__}: {exc}") from exc  # fmt: skip
    return GuardedController(inner, name, tuning, ts_s)


# -- what it means for people -------------------------------------------------------------------------
def controller_label(name: str) -> str:
    return controller_spec(name).label


def unused_tunables(mode: str, tuning: Tuning) -> dict[str, str]:
    """:func:`controller.control.tuning.unused_tunables` for any controller: a plugin uses the shared
    tunables it declares in ``uses`` (and the set-point and the travel), no other."""
    if mode in _BUILTINS:
        return builtin_unused(mode, tuning)
    return dict(_plugin_unused(controller_spec(mode)))


@functools.lru_cache(maxsize=16)
def _plugin_unused(spec: ControllerSpec) -> tuple[tuple[str, str], ...]:
    out = []
    for name in field_names():
        if name in MACHINE_TUNABLES or name in spec.uses:
            continue
        readers = [m for m in MODES if name in _BUILTINS[m].uses]
        used_by = f"; used by {' and '.join(readers)}" if readers else ""
        out.append((name, f"{spec.name} does not use it{used_by}"))
    return tuple(out)


__all__ = [
    "GROUP", "ControllerLoadError", "ControllerSpec", "check_controller", "check_params", "controller_label",
    "controller_names", "controller_spec", "controllers", "discover", "is_builtin", "load_controller",
    "make_plugin", "params_of", "refused", "resolve_controller", "unused_tunables",
]  # fmt: skip
