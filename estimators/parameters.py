"""Estimator parameters: each declared once, with its default, its constraints and its doc.

An estimator class declares each constructor parameter as an annotated class
attribute (in the spirit of Stone Soup's ``Property``, with scikit-learn's
introspection kept)::

    class MyFilter(Estimator):
        particle_count: int = param(Interval(int, 1, MAX_PARTICLES), default=500, doc="Number of particles.")
        resampler: str | Resampler = param(
            Options(("systematic", "multinomial")), Callable(), default="systematic", doc="How to resample."
        )

From the declarations :class:`~filter_zoo.estimators.Estimator` writes the
constructor ``__init__(self, model, *, particle_count=500, resampler="systematic")``,
which only stores, the constraint table ``_parameter_constraints`` and the
numpydoc Parameters section of the class docstring (:func:`parameters_section`).
A subclass inherits its parent's parameters and may restate one to change its
default (constraints and doc it leaves out are inherited).

A parameter passes if it satisfies any one of its constraints; one declared
without constraints is not checked.
:meth:`filter_zoo.estimators.Estimator.validate_params` applies them (and the
class's cross-parameter rule ``_check_parameter_relations``) without building
any state; ``reset`` calls it before making state; the comparisons' up-front
check and the conformance kit call it on the class. Scenario files use the same
constraints (:mod:`filter_zoo.comparisons.scenarios.files`).

A class may instead write its own ``__init__`` (storing each keyword parameter
under its own name) and a ``_parameter_constraints`` mapping of parameter names
to lists of constraints; the rest of the package treats both kinds alike.

Documented upper limits (:data:`MAX_PARTICLES`, :data:`MAX_ENSEMBLE_SIZE`)
keep a typo such as ``particle_count=1000000000`` (22 GiB of particles) a
one-line ``ValueError`` instead of a ``MemoryError`` minutes into a sweep.
"""

from __future__ import annotations

import inspect
import math
import numbers
import re
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol, TypeVar, overload

import numpy as np

#: Largest particle count any built-in particle filter accepts (about 22 MiB
#: of poses and weights per filter; ``filter-zoo bench`` shows what a step costs at large counts).
MAX_PARTICLES = 1_000_000
#: Largest ensemble the EnKF accepts (filterpy loops over members in Python).
MAX_ENSEMBLE_SIZE = 10_000


class Constraint(Protocol):
    """What a parameter constraint offers: a test and a phrase for error messages."""

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` satisfies the constraint."""

    def describe(self) -> str:
        """The constraint as a phrase completing "must be ..."."""


def _number(value: float) -> str:
    """A bound for messages: whole numbers in full (1000000, not 1e+06)."""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{value:g}"


def _is_integer(value: Any) -> bool:
    return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class Interval:
    """A number of type ``kind`` (``int`` or ``float``) between ``low`` and ``high``.

    ``None`` leaves a side open-ended; ``closed`` says which ends belong to the
    interval. Floats must be finite; an ``int`` passes a ``float`` interval.
    """

    kind: type
    low: float | None = None
    high: float | None = None
    closed: Literal["both", "left", "right", "neither"] = "both"

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a number of the right kind inside the interval."""
        if not (_is_integer(value) if self.kind is int else _is_real(value)):
            return False
        number = float(value)
        if not math.isfinite(number):
            return False
        if self.low is not None:
            if number < self.low or (number == self.low and self.closed in ("right", "neither")):
                return False
        if self.high is not None:
            if number > self.high or (number == self.high and self.closed in ("left", "neither")):
                return False
        return True

    def describe(self) -> str:
        """E.g. ``"an integer in [1, 1000000]"`` or ``"a finite number > 0"``."""
        noun = "an integer" if self.kind is int else "a finite number"
        low_in = self.closed in ("both", "left")
        high_in = self.closed in ("both", "right")
        if self.low is not None and self.high is not None:
            return (
                f"{noun} in {'[' if low_in else '('}{_number(self.low)}, {_number(self.high)}{']' if high_in else ')'}"
            )
        if self.low is not None:
            return f"{noun} {'>=' if low_in else '>'} {_number(self.low)}"
        if self.high is not None:
            return f"{noun} {'<=' if high_in else '<'} {_number(self.high)}"
        return noun


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values (compared with ``==``; bools never match numbers)."""

    options: tuple[Any, ...]

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is one of the options."""
        try:
            return any(type(value) is type(option) and value == option for option in self.options)
        except (TypeError, ValueError):
            return False

    def describe(self) -> str:
        """E.g. ``"one of ['a', 'b']"``."""
        return f"one of {list(self.options)}"


@dataclass(frozen=True)
class Boolean:
    """``True`` or ``False`` (numpy bools included)."""

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a bool."""
        return isinstance(value, (bool, np.bool_))

    def describe(self) -> str:
        """``"True or False"``."""
        return "True or False"


@dataclass(frozen=True)
class Callable:
    """Any callable (a user-supplied function)."""

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` can be called."""
        return callable(value)

    def describe(self) -> str:
        """``"a callable"``."""
        return "a callable"


@dataclass(frozen=True)
class Vector:
    """A sequence (list, tuple or 1-D array) of ``length`` elements (any number if None), each satisfying ``element``."""

    length: int | None
    element: Constraint

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a flat sequence of the length whose every element passes."""
        if not isinstance(value, (list, tuple, np.ndarray)):
            return False
        if self.length is not None and len(value) != self.length:
            return False
        return all(self.element.accepts(item) for item in value)

    def describe(self) -> str:
        """E.g. ``"3 values, each a finite number > 0"`` or ``"a list of values, each ..."``."""
        count = "a list of values" if self.length is None else f"{self.length} values"
        return f"{count}, each {self.element.describe()}"


@dataclass(frozen=True)
class Text:
    """A string."""

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a ``str``."""
        return isinstance(value, str)

    def describe(self) -> str:
        """``"a string"``."""
        return "a string"


#: What :class:`SafeName` accepts: a letter or digit, then letters, digits, ``.``, ``_`` or ``-``.
SAFE_NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


@dataclass(frozen=True)
class SafeName:
    """A name that is safe as one file or folder name on every system.

    Letters, digits, ``.``, ``_`` and ``-``, starting with a letter or digit,
    at most 100 characters: no path separator, never ``.`` or ``..``.
    """

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is such a name."""
        return isinstance(value, str) and SAFE_NAME_PATTERN.fullmatch(value) is not None

    def describe(self) -> str:
        """The rule in words."""
        return (
            "a name of letters, digits, '.', '_' or '-' starting with a letter or digit "
            "(at most 100 characters; usable as a folder name)"
        )


class ParameterWarning(UserWarning):
    """Parameters given that an estimator reads but does not use (e.g. ROS plumbing in an amcl parameter file).

    The command line prints each as one line.
    """


def describe(constraints: Sequence[Constraint]) -> str:
    """The alternatives of one parameter as one phrase ("a callable or one of [...]")."""
    return " or ".join(constraint.describe() for constraint in constraints)


def check_value(owner: str, name: str, value: Any, constraints: Sequence[Constraint], separator: str = ": ") -> None:
    """Raise ``ValueError`` naming ``owner``, ``name`` and ``value`` unless some constraint accepts ``value``.

    Parameters
    ----------
    owner : str
        What the parameter belongs to, for the message (an estimator's class
        name, a scenario table such as ``scenario.arena``).
    name : str
    value : object
    constraints : sequence of Constraint
        Alternatives; one passing is enough.
    separator : str
        Between owner and name: ``": "`` (``"ParticleFilter: particle_count must be ..."``)
        or ``"."`` for a dotted key (``"scenario.arena.centre must be ..."``).
    """
    if not any(constraint.accepts(value) for constraint in constraints):
        raise ValueError(f"{owner}{separator}{name} must be {describe(constraints)}, got {value!r}")


def check_values(owner: str, constraints: Mapping[str, Sequence[Constraint]], values: Mapping[str, Any]) -> None:
    """:func:`check_value` for every entry of ``values`` that ``constraints`` declares."""
    for name, value in values.items():
        if name in constraints:
            check_value(owner, name, value, constraints[name])


# --------------------------------------------------------------------- declarations
_T = TypeVar("_T")

#: Defaults that one instance could change for every other (as dataclasses refuse them).
_MUTABLE_DEFAULTS = (list, dict, set, bytearray, np.ndarray)


@dataclass(frozen=True)
class Parameter:
    """One declared estimator parameter (made by :func:`param`; see the module docstring).

    As a class attribute it is what the class says about the parameter
    (``MyFilter.particle_count.default``); an instance stores its own value
    under the same name, which is what ``instance.particle_count`` reads.

    Attributes
    ----------
    default : object
    constraints : tuple of Constraint
        Alternatives, one passing is enough; empty: not checked.
    doc : str
        What the parameter means, for the class docstring.
    name : str
        Set when the class is made.
    annotation : str
        The type written in the class (``int``, ``str | Resampler``), for the docstring.
    """

    default: Any
    constraints: tuple[Constraint, ...] = ()
    doc: str = ""
    name: str = ""
    annotation: str = ""

    @overload
    def __get__(self, instance: None, owner: type) -> Parameter: ...
    @overload
    def __get__(self, instance: object, owner: type) -> Any: ...

    def __get__(self, instance: object | None, owner: type) -> Any:
        # Only called when the instance holds no value of its own (the class-level declaration,
        # or a hand-written constructor that did not store it).
        if instance is None:
            return self
        raise AttributeError(f"{type(instance).__name__!r} object has no attribute {self.name!r}")

    def entry(self) -> str:
        """The parameter's numpydoc entry: ``name : type, default value``, its doc and its constraints in words."""
        kind = " or ".join(part.strip() for part in self.annotation.split("|")) or type(self.default).__name__
        lines = [f"{self.name} : {kind}, default {self.default!r}"]
        if self.doc.strip():
            lines.append(textwrap.fill(self.doc.strip(), 100, initial_indent="    ", subsequent_indent="    "))
        if self.constraints:
            # On a line of its own, unwrapped: an interval such as [1, 1000000] reads badly broken in two.
            lines.append(f"    Must be {describe(self.constraints)}.")
        return "\n".join(lines)


def param(*constraints: Constraint, default: _T, doc: str = "") -> _T:
    """Declare an estimator parameter: ``name: type = param(*constraints, default=..., doc="...")``.

    Parameters
    ----------
    *constraints : Constraint
        What the value may be; any one passing is enough. None: the value is
        not checked. In a subclass restating a parent's parameter, none means
        the parent's.
    default : object
        The value the constructor stores when none is given; it must pass the
        constraints. Immutable (a tuple, not a list): every instance shares it.
    doc : str
        What the parameter means (numpydoc prose; the type, the default and
        the constraints are added to the docstring from the declaration).
        In a subclass restating a parent's parameter, empty means the parent's.

    Returns
    -------
    Parameter
        Typed as the default's type, so that type checkers read
        ``self.particle_count`` as an ``int`` (the class attribute is the
        :class:`Parameter`; each instance stores its value).

    Raises
    ------
    TypeError
        A mutable default, or something that is not a constraint.
    """
    if isinstance(default, _MUTABLE_DEFAULTS):
        raise TypeError(f"param default {default!r} is mutable ({type(default).__name__}); use a tuple or a number")
    for constraint in constraints:
        if not (callable(getattr(constraint, "accepts", None)) and callable(getattr(constraint, "describe", None))):
            raise TypeError(f"param constraint {constraint!r} has no accepts(value) and describe() methods")
    declared: Any = Parameter(default, tuple(constraints), doc)
    return declared


#: Model entry that begins every generated Parameters section.
MODEL_ENTRY = "model : Model\n    What the estimator may know: the map, the motion model and the measurement model."

#: numpydoc sections that come after Parameters (a generated Parameters section goes before the first of them).
_LATER_SECTIONS = (
    "Attributes",
    "Methods",
    "Returns",
    "Yields",
    "Receives",
    "Other Parameters",
    "Raises",
    "Warns",
    "Warnings",
    "See Also",
    "Notes",
    "References",
    "Examples",
)


def parameters_section(parameters: Sequence[Parameter]) -> str:
    """The numpydoc Parameters section (heading included) for ``model`` and the declared ``parameters``."""
    return "\n".join(["Parameters", "----------", MODEL_ENTRY, *(parameter.entry() for parameter in parameters)])


def with_parameters_section(docstring: str, parameters: Sequence[Parameter]) -> str:
    """``docstring`` (cleaned) with :func:`parameters_section` before its first later section, or at its end.

    Raises
    ------
    TypeError
        If ``docstring`` already has a Parameters section: declared parameters
        are documented in their declaration only.
    """
    lines = inspect.cleandoc(docstring).splitlines()
    headings = [
        index
        for index in range(len(lines) - 1)
        if lines[index].strip() and set(lines[index + 1].strip()) == {"-"} and len(lines[index + 1].strip()) >= 3
    ]
    if any(lines[index].strip() == "Parameters" for index in headings):
        raise TypeError(
            "the docstring has a Parameters section of its own; document each parameter in its param(doc=...) "
            "(the section is generated)"
        )
    later = [index for index in headings if lines[index].strip() in _LATER_SECTIONS]
    at = later[0] if later else len(lines)
    section = parameters_section(parameters).splitlines()
    before = lines[:at]
    while before and not before[-1].strip():
        before.pop()
    return "\n".join([*before, "", *section, *([""] if at < len(lines) else []), *lines[at:]])


__all__ = [
    "SAFE_NAME_PATTERN",
    "MAX_ENSEMBLE_SIZE",
    "MAX_PARTICLES",
    "Boolean",
    "Callable",
    "Constraint",
    "Interval",
    "Options",
    "Parameter",
    "ParameterWarning",
    "SafeName",
    "Text",
    "Vector",
    "check_value",
    "check_values",
    "describe",
    "param",
    "parameters_section",
    "with_parameters_section",
]
