"""What every check shares: the estimator forms it accepts, the failure message, and paired replays."""

from __future__ import annotations

import functools
import inspect
import traceback
import unittest
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from filter_zoo.estimators.checks.recordings import (
    QUICK_STEPS,
    RUN_SEED,
    kit_model,
    replay,
    small_recording,
    tight_prior,
)
from filter_zoo.estimators.interface import Estimator
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import Prior
from filter_zoo.estimators.registry import get_tags, load, make
from filter_zoo.estimators.tags import EstimatorTags


class ConformanceError(AssertionError):
    """A conformance check failed; the message says what is wrong and how to fix it."""


class CheckSkipped(unittest.SkipTest):
    """A check does not apply to this estimator (pytest reports it as skipped)."""


@dataclass(frozen=True)
class Subject:
    """What a check runs on: a label and a way to build fresh, unreset instances."""

    label: str
    build: Callable[[], Estimator]
    original: Estimator | None = None
    cls: type[Estimator] | None = None

    def estimator_class(self) -> type[Estimator]:
        """The class, known without building an instance except for factories."""
        return self.cls if self.cls is not None else type(self.build())

    def tags(self) -> EstimatorTags:
        """The estimator's tags (see :func:`filter_zoo.estimators.get_tags`)."""
        return get_tags(self.estimator_class())


def label_of(estimator: Any) -> str:
    """A short readable name for ids and messages (never imports anything)."""
    if isinstance(estimator, str):
        return estimator
    if isinstance(estimator, type):
        return estimator.__name__
    if isinstance(estimator, Estimator):
        return type(estimator).__name__
    return getattr(estimator, "__name__", type(estimator).__name__)


def _with_model(instance: Estimator, model: Model | None) -> Estimator:
    """``instance`` itself, or a fresh one of the same class and parameters on ``model``."""
    return instance if model is None else type(instance)(model, **instance.get_params())


def subject_of(estimator: Any, model: Model | None = None) -> Subject:
    """What the checks run on; ``model`` (optional) replaces the estimator's own model in every build."""
    label = label_of(estimator)
    if model is not None and not isinstance(model, Model):
        raise ConformanceError(f"[{label}] model must be a filter_zoo.estimators.Model, got {model!r}")
    chosen = kit_model() if model is None else model
    if isinstance(estimator, str):
        cls = load(estimator)  # fail now, with the registry's message, if the name is unknown or broken
        return Subject(label, lambda: make(estimator, chosen), cls=cls)
    if isinstance(estimator, type):
        if not issubclass(estimator, Estimator):
            raise ConformanceError(
                f"[{label}] is not a subclass of filter_zoo.estimators.Estimator. "
                "How to fix: subclass filter_zoo.estimators.Estimator and implement _reset, _predict, _update and _estimate."
            )
        return Subject(label, lambda: estimator(chosen), cls=estimator)
    if isinstance(estimator, Estimator):
        if model is None:
            return Subject(label, estimator.clone, original=estimator, cls=type(estimator))
        # The instance is on another model: the checks build (and compare) fresh ones on ``model``.
        return Subject(label, lambda: _with_model(estimator, model), cls=type(estimator))
    if callable(estimator):

        def build() -> Estimator:
            built = estimator()
            if not isinstance(built, Estimator):
                raise ConformanceError(
                    f"[{label}] the factory returned {built!r}, not a filter_zoo.estimators.Estimator. "
                    "How to fix: give a name, an Estimator subclass, an instance, or a zero-argument "
                    "callable returning a fresh instance."
                )
            return _with_model(built, model)

        return Subject(label, build)
    raise ConformanceError(
        f"[{label}] cannot check {estimator!r}. How to fix: give a registry name or 'module:Class' string, "
        "an Estimator subclass, an instance, or a zero-argument callable returning a fresh instance."
    )


def fail(label: str, check: str, problem: str, fix: str | None = None) -> ConformanceError:
    """The failure of ``check`` on ``label``: what is wrong and, where one applies, how to fix it."""
    return ConformanceError(f"[{label}] {check}: {problem}" + (f"\n  How to fix: {fix}" if fix else ""))


def skip(label: str, check: str, reason: str) -> CheckSkipped:
    """``check`` does not apply to ``label`` (e.g. its tags say so)."""
    return CheckSkipped(f"[{label}] {check}: skipped, {reason}")


_KIT_FILES = (
    str(Path(__file__).resolve().parent),
    str(Path(inspect.getfile(Estimator)).resolve()),
)


def estimator_frame(error: BaseException, cls: type | None) -> str:
    """Where ``error`` came from in the estimator's own code: ``file:line in function: source``.

    The innermost traceback frame in a file defining ``cls`` or one of its
    bases, else the innermost frame outside the kit and the interface.
    """
    frames = traceback.extract_tb(error.__traceback__)
    own_files = set()
    for klass in getattr(cls, "__mro__", ()):
        if klass in (Estimator, object) or klass.__module__ in ("abc", "builtins"):
            continue
        try:
            own_files.add(str(Path(inspect.getfile(klass)).resolve()))
        except (TypeError, OSError):
            continue
    outside_kit = [frame for frame in frames if not str(Path(frame.filename).resolve()).startswith(_KIT_FILES)]
    own = [frame for frame in frames if str(Path(frame.filename).resolve()) in own_files]
    candidates = own or outside_kit or list(frames)
    if not candidates:
        return "no traceback"
    chosen = candidates[-1]
    source = f": {chosen.line.strip()}" if chosen.line else ""
    return f"{chosen.filename}:{chosen.lineno} in {chosen.name}{source}"


def _crash_hint(error: BaseException) -> str | None:
    """A fix only for the crashes whose cause is known from the exception alone."""
    if isinstance(error, NotImplementedError):
        return "implement the method named in the location (the four verbs are _reset, _predict, _update, _estimate)."
    if isinstance(error, RuntimeError) and "call reset(prior, rng)" in str(error):
        return "do not override the public reset(); make state in _reset(prior), which it calls."
    return None


def conformance_check(function: Callable[[Subject, str, bool], None]) -> Callable[..., None]:
    """Make ``function(subject, check_name, quick)`` a public check taking any estimator form.

    An unexpected exception from the estimator becomes a ConformanceError
    naming the check, the exception's type and message, and the estimator's
    own frame (file:line); a fix is added only where the exception tells it.
    """
    name = function.__name__

    @functools.wraps(function)
    def check(estimator: Any, *, quick: bool = True, model: Model | None = None) -> None:
        subject = subject_of(estimator, model)
        try:
            function(subject, name, quick)
        except (ConformanceError, CheckSkipped):
            raise
        except Exception as error:  # the point of a check is to report any failure helpfully
            raise fail(
                subject.label,
                name,
                f"the estimator raised {type(error).__name__}: {error}\n  at {estimator_frame(error, subject.cls)}",
                _crash_hint(error),
            ) from error

    check.__doc__ = function.__doc__
    return check


def quick_steps(quick: bool) -> int | None:
    """The kit's step count for quick runs, or None (the whole recording)."""
    return QUICK_STEPS if quick else None


def small_run(
    estimator: Estimator, quick: bool, seed: int = RUN_SEED, prior: Prior | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Means (T, 3) and covariances (T, 3, 3) of ``estimator`` replayed on the kit's small recording."""
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05) if prior is None else prior
    return replay(estimator, recording, prior, np.random.default_rng(seed), steps=quick_steps(quick))


def same(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether two replays' means and covariances are bit for bit equal (NaN equal to NaN)."""
    return all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first, second))


def first_difference(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> str:
    """Where two replays first differ: the step and what differs, for a failure message."""
    differs = ~np.all(np.isclose(first[0], second[0], rtol=0, atol=0, equal_nan=True), axis=1)
    differs |= ~np.all(np.isclose(first[1], second[1], rtol=0, atol=0, equal_nan=True), axis=(1, 2))
    step = int(np.argmax(differs))
    return f"first difference at estimate {step}: mean {first[0][step].tolist()} vs {second[0][step].tolist()}"


def require_same(
    subject: Subject,
    name: str,
    first: tuple[np.ndarray, np.ndarray],
    second: tuple[np.ndarray, np.ndarray],
    problem: str,
    fix: str,
) -> None:
    """Fail check ``name`` unless two runs' ``(means, covs)`` are bit-identical; the message says where they differ."""
    if not same(first, second):
        raise fail(subject.label, name, f"{problem}; {first_difference(first, second)}", fix)


def require_refused_before_reset(
    subject: Subject, name: str, call: Callable[[], object], what: str, method: str
) -> None:
    """Fail check ``name`` unless ``call()`` raises ``RuntimeError``: the public ``method`` refuses to run before reset."""
    try:
        call()
    except RuntimeError:
        return
    raise fail(
        subject.label,
        name,
        f"{what} did not raise RuntimeError",
        f"do not override the public {method}(); it refuses to run before reset(prior, rng).",
    )


def require_reproducible(subject: Subject, name: str) -> None:
    """Checks that compare an estimator with a twin need equal seeds to give equal runs."""
    first = small_run(subject.build(), quick=True)
    second = small_run(subject.build(), quick=True)
    require_same(
        subject,
        name,
        first,
        second,
        "two fresh instances with the same seed already differ, so this check cannot compare the "
        "estimator with an identical twin",
        "make runs reproducible first (see check_same_seed_reproducible): draw all randomness from self.rng.",
    )
