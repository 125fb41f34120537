"""The estimator registry: short names, ``"module:Class"`` strings and installed plug-ins.

Three ways in, all resolved by :func:`make` and listed by :func:`available`:

1. ``@register("name")`` on a class, or ``register("name", "package.module:Class")``;
2. any ``"package.module:ClassName"`` string, wherever a name is accepted;
3. an installed distribution's entry point in the group ``filter_zoo.estimators``::

       [project.entry-points."filter_zoo.estimators"]
       my-filter = "my_package.filters:MyFilter"

Built-ins are registered by entry-point string, so that resolving one name
imports only its module. An estimator's description lives in one place, its
class's ``description``: :func:`available` imports each registered class to
read it (unless ``register`` was given a description). For the built-ins that
adds about 0.07 s to the 1.9 s ``filter-zoo list`` spends importing the command
line, which has loaded scipy and numba, the slow imports, by then (medians of
20 runs on a 2-core machine under a load average of 3.7: ``available()`` timed
after ``import filter_zoo.reports.cli``).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any, TypeVar, overload

from filter_zoo.estimators.interface import Estimator
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.tags import EstimatorTags

ENTRY_POINT_GROUP = "filter_zoo.estimators"
_ENTRY_POINT_PATTERN = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")

EstimatorClass = TypeVar("EstimatorClass", bound=type)


@dataclass(frozen=True)
class EstimatorSpec:
    """A registered estimator: its name, where its class lives, one line about it."""

    name: str
    entry_point: str | type
    description: str = ""

    def load(self) -> type[Estimator]:
        """Import and return the class, checking that it is an :class:`Estimator`."""
        return _resolve(self.entry_point, self.name)


_REGISTRY: dict[str, EstimatorSpec] = {}


def _resolve(target: str | type, name: str) -> type[Estimator]:
    if isinstance(target, str):
        module_name, _, attribute = target.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            raise ValueError(f"estimator {name!r}: cannot import module {module_name!r} ({error})") from None
        try:
            target = getattr(module, attribute)
        except AttributeError:
            raise ValueError(f"estimator {name!r}: module {module_name!r} has no attribute {attribute!r}") from None
    if not (isinstance(target, type) and issubclass(target, Estimator)):
        raise ValueError(
            f"estimator {name!r} resolves to {target!r}, which is not a subclass of filter_zoo.estimators.Estimator; "
            "subclass it and implement _reset, _predict, _update and _estimate"
        )
    return target


def _first_line(text: str | None) -> str:
    return (text or "").strip().splitlines()[0].strip() if (text or "").strip() else ""


@overload
def register(
    name: str, entry_point: None = None, *, description: str | None = None, overwrite: bool = False
) -> Callable[[EstimatorClass], EstimatorClass]: ...
@overload
def register(
    name: str, entry_point: str | type, *, description: str | None = None, overwrite: bool = False
) -> None: ...


def register(name, entry_point=None, *, description=None, overwrite=False):
    """Register an estimator under a short name.

    Use as a decorator (``@register("mine")``) or with a class or
    ``"module:Class"`` string. ``description`` defaults to the class's
    ``description`` attribute or its docstring's first line.

    Raises
    ------
    ValueError
        If the name is taken (pass ``overwrite=True`` to replace it) or the
        entry point is not of the form ``"package.module:ClassName"``.
    """
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][\w.\-]*", name):
        raise ValueError(f"estimator name must be letters, digits, '-', '_' or '.', got {name!r}")

    def add(target: str | type) -> None:
        if name in _REGISTRY and not overwrite:
            raise ValueError(f"estimator name {name!r} is already registered; pass overwrite=True to replace it")
        if isinstance(target, str) and not _ENTRY_POINT_PATTERN.match(target):
            raise ValueError(f"entry point must look like 'package.module:ClassName', got {target!r}")
        if not isinstance(target, str):
            _resolve(target, name)
        text = description
        if text is None and isinstance(target, type):
            text = getattr(target, "description", "") or _first_line(target.__doc__)
        _REGISTRY[name] = EstimatorSpec(name, target, text or "")

    if entry_point is None:

        def decorator(cls: EstimatorClass) -> EstimatorClass:
            add(cls)
            return cls

        return decorator
    add(entry_point)
    return None


def unregister(name: str) -> None:
    """Remove a registration (plug-in tests use this to clean up)."""
    _REGISTRY.pop(name, None)


def _entry_point_specs() -> dict[str, EstimatorSpec]:
    specs = {}
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        specs[entry.name] = EstimatorSpec(entry.name, entry.value, "")
    return specs


def spec(name: str) -> EstimatorSpec:
    """The spec for a registered name, an installed plug-in, or a ``"module:Class"`` string."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    plugins = _entry_point_specs()
    if name in plugins:
        return plugins[name]
    if isinstance(name, str) and _ENTRY_POINT_PATTERN.match(name):
        return EstimatorSpec(name, name, "")
    known = ", ".join(sorted(set(_REGISTRY) | set(plugins)))
    raise ValueError(f"unknown estimator {name!r}; available: {known} (or give 'package.module:ClassName')")


def load(name: str) -> type[Estimator]:
    """The estimator class for a name or ``"module:Class"`` string."""
    return spec(name).load()


def make(name: str, model: Model, **params: Any) -> Estimator:
    """Build an estimator by name with the given model and keyword parameters.

    Parameters are translated by the class's ``canonical_params`` first (amcl's
    ROS spellings and ``params=FILE``).

    Raises
    ------
    ValueError
        Unknown name (the message lists the available ones) or unknown parameter.
    """
    cls = load(name)
    params = cls.canonical_params(params)
    accepted = cls.parameter_names()
    for key in params:
        if key not in accepted:
            raise ValueError(f"estimator {name!r} has no parameter {key!r}; its parameters are {list(accepted)}")
    return cls(model, **params)


def validate(name: str, params: dict[str, Any] | None = None) -> dict[str, Any]:
    """Check ``params`` for the estimator ``name`` without building it (the up-front check of a sweep).

    Returns
    -------
    dict
        Every parameter, defaults filled in (a canonical form of the spec).

    Raises
    ------
    ValueError
        Unknown name, unknown parameter, or a value its class's declared
        constraints refuse; the message names the estimator, the parameter
        and the value.
    """
    try:
        return load(name).validate_params(params)
    except ValueError as error:
        raise ValueError(f"estimator {name!r}: {error}") from None


def get_tags(estimator: str | type[Estimator] | Estimator) -> EstimatorTags:
    """The :class:`~filter_zoo.estimators.tags.EstimatorTags` of a registered name, a class or an instance.

    Raises
    ------
    ValueError
        Unknown name, or something that is not an estimator.
    """
    if isinstance(estimator, str):
        cls = load(estimator)
    elif isinstance(estimator, Estimator):
        cls = type(estimator)
    elif isinstance(estimator, type) and issubclass(estimator, Estimator):
        cls = estimator
    else:
        raise ValueError(f"get_tags takes an estimator name, class or instance, got {estimator!r}")
    tags = cls.estimator_tags()
    if not isinstance(tags, EstimatorTags):
        raise ValueError(f"{cls.__name__}.estimator_tags() returned {tags!r}, not an EstimatorTags")
    return tags


def available() -> dict[str, str]:
    """Every registered and installed estimator name with its one-line description."""
    listing = {}
    for name, entry in {**_entry_point_specs(), **_REGISTRY}.items():
        text = entry.description
        if not text:
            try:
                cls = entry.load()
                text = cls.description or _first_line(cls.__doc__)
            except ValueError as error:
                text = f"(cannot load: {error})"
        listing[name] = text
    return dict(sorted(listing.items()))


#: The built-in estimators by name (each one's description is its class's ``description``).
_BUILT_INS = {
    "pf-seed": "filter_zoo.estimators.particle.assignment:AssignmentParticleFilter",
    "pf": "filter_zoo.estimators.particle.sir:ParticleFilter",
    "rpf": "filter_zoo.estimators.particle.rpf:RegularisedParticleFilter",
    "amcl": "filter_zoo.estimators.particle.amcl:AdaptiveMonteCarloLocalization",
    "grid": "filter_zoo.estimators.grid.histogram:GridLocalisation",
    "ekf": "filter_zoo.estimators.gaussian.ekf:ExtendedKalman",
    "iekf": "filter_zoo.estimators.gaussian.iekf:IteratedExtendedKalman",
    "inekf": "filter_zoo.estimators.gaussian.inekf:InvariantExtendedKalman",
    "gsf": "filter_zoo.estimators.gaussian.gsf:GaussianSumFilter",
    "ukf": "filter_zoo.estimators.gaussian.ukf:UnscentedKalman",
    "ckf": "filter_zoo.estimators.gaussian.ckf:CubatureKalman",
    "enkf": "filter_zoo.estimators.gaussian.enkf:EnsembleKalman",
}


def _register_builtins() -> None:
    for name, entry_point in _BUILT_INS.items():
        register(name, entry_point, overwrite=True)


_register_builtins()
