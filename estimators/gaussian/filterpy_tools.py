"""Adapting filterpy without patching it: rebinding a function's module globals per copy."""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any


def with_globals(function: Callable[..., Any], **replacements: Any) -> Callable[..., Any]:
    """A copy of ``function`` that sees ``replacements`` instead of some of its module's globals.

    filterpy's algebra sometimes calls a module-level name we must redirect
    (``numpy.random.multivariate_normal`` in the EnKF, ``scipy.linalg.inv`` in
    the CKF). Rebinding a copy keeps filterpy's code as it is, changes nothing
    for other users of the module and, unlike patching the module attribute,
    is safe when several filters run in threads.
    """
    namespace = dict(function.__globals__)
    namespace.update(replacements)
    copy = types.FunctionType(
        function.__code__, namespace, function.__name__, function.__defaults__, function.__closure__
    )
    copy.__kwdefaults__ = function.__kwdefaults__
    copy.__doc__ = function.__doc__
    copy.__qualname__ = function.__qualname__
    return copy
