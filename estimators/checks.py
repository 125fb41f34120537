"""The conformance kit: checks every estimator, built in or third party, must pass.

In the spirit of scikit-learn's ``check_estimator`` and Gymnasium's
``check_env``. Each ``check_<name>(estimator, *, quick=True)`` function raises
:class:`ConformanceError` (an ``AssertionError``) whose message says what is
wrong and how to fix it; :func:`check_estimator` runs them all;
:func:`parametrize_with_checks` turns them into one pytest case per
(estimator, check) pair::

    from filter_zoo.estimators.checks import check_estimator, parametrize_with_checks

    check_estimator("pf")                       # a registered name
    check_estimator(MyFilter(Model(), k=3))     # an instance (cloned, never mutated)

    @parametrize_with_checks(["pf", "ekf", MyFilter])
    def test_conformance(estimator, check):
        check(estimator)

``estimator`` may be a registry name or ``"module:Class"`` string, an
:class:`~filter_zoo.estimators.interface.Estimator` subclass, an instance, or a
zero-argument factory returning a fresh instance. Names and classes are built
with the default :class:`~filter_zoo.estimators.model.Model` and default parameters; an
instance or factory keeps its own model and parameters. The scenarios are
simulated in the estimator's own arena with its own beam geometry.

Scenarios (simulated once per process, analytic sensor, ``dt = 0.1`` s):

* the small recording, :func:`small_recording`: a Braitenberg run of
  :data:`SMALL_DURATION` s with default odometry noise and 5 cm range noise;
* the straight recording, :func:`straight_recording`: ``Constant(0.1, 0)``
  for :data:`STRAIGHT_DURATION` s from a pose with free space ahead, no
  odometry noise and :data:`STRAIGHT_RANGE_SIGMA` m range noise.

``quick=True`` (the default) replays the first :data:`QUICK_STEPS` steps of the
small recording in the checks that use it; ``quick=False`` replays all of it.
The two tracking checks always replay whole runs (straight and small) from a
tight Gaussian prior at the true start; both bound the mean position error by
:data:`TRACKING_MEAN_ERROR` (0.15 m). The built-ins stay below 0.01 m on the
straight run and 0.03 m on the small one.
"""

from __future__ import annotations

import functools
import inspect
import math
import random
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from filter_zoo.estimators.interface import Estimate, Estimator, Particles
from filter_zoo.estimators.model import Model
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior
from filter_zoo.estimators.registry import load, make
from filter_zoo.world.arena import Arena
from filter_zoo.world.noise import GaussianRangeNoise, OdometryNoise
from filter_zoo.world.rangefinder import DEFAULT_BEAM_ANGLES, Rangefinder
from filter_zoo.world.recording import Recording

#: Length of the small (Braitenberg) recording (s).
SMALL_DURATION = 16.0
#: Length of the straight recording (s); at 0.1 m/s the robot covers 1.6 m.
STRAIGHT_DURATION = 16.0
#: Speed of the straight run (m/s).
STRAIGHT_SPEED = 0.1
#: True range noise of the straight recording (m).
STRAIGHT_RANGE_SIGMA = 0.005
#: Steps of the small recording replayed when ``quick=True``.
QUICK_STEPS = 40
#: Bound on the mean position error (m) over the straight and the small run from a tight prior.
TRACKING_MEAN_ERROR = 0.15
#: Standard deviations of the tight Gaussian prior: position (m) and heading (rad).
TIGHT_POSITION_STD = 0.02
TIGHT_HEADING_STD = 0.02
#: Control period of the scenarios (s).
DT = 0.1

_SEED_SMALL = 101
_SEED_STRAIGHT = 102
_RUN_SEED = 7
_OTHER_RUN_SEED = 8
# Symmetry and PSD tolerances are relative to the covariance's scale, so a
# filter is not failed for round-off left by a 1e-16 relative asymmetry.
_RELATIVE_TOLERANCE = 1e-9


class ConformanceError(AssertionError):
    """A conformance check failed; the message says what is wrong and how to fix it."""


# =========================================================================== subjects
@dataclass(frozen=True)
class _Subject:
    """What a check runs on: a label and a way to build fresh, unreset instances."""

    label: str
    build: Callable[[], Estimator]
    original: Estimator | None = None
    cls: type[Estimator] | None = None

    def estimator_class(self) -> type[Estimator]:
        """The class, known without building an instance except for factories."""
        return self.cls if self.cls is not None else type(self.build())


def kit_model() -> Model:
    """The model names and classes are built with: the default :class:`~filter_zoo.estimators.model.Model`."""
    return Model()


def label_of(estimator: Any) -> str:
    """A short readable name for ids and messages (never imports anything)."""
    if isinstance(estimator, str):
        return estimator
    if isinstance(estimator, type):
        return estimator.__name__
    if isinstance(estimator, Estimator):
        return type(estimator).__name__
    return getattr(estimator, "__name__", type(estimator).__name__)


def _subject(estimator: Any) -> _Subject:
    label = label_of(estimator)
    if isinstance(estimator, str):
        cls = load(estimator)  # fail now, with the registry's message, if the name is unknown or broken
        return _Subject(label, lambda: make(estimator, kit_model()), cls=cls)
    if isinstance(estimator, type):
        if not issubclass(estimator, Estimator):
            raise ConformanceError(
                f"[{label}] is not a subclass of filter_zoo.estimators.Estimator. "
                "How to fix: subclass filter_zoo.estimators.Estimator and implement _reset, _predict, _update and _estimate."
            )
        return _Subject(label, lambda: estimator(kit_model()), cls=estimator)
    if isinstance(estimator, Estimator):
        return _Subject(label, estimator.clone, original=estimator, cls=type(estimator))
    if callable(estimator):

        def build() -> Estimator:
            built = estimator()
            if not isinstance(built, Estimator):
                raise ConformanceError(
                    f"[{label}] the factory returned {built!r}, not a filter_zoo.estimators.Estimator. "
                    "How to fix: give a name, an Estimator subclass, an instance, or a zero-argument "
                    "callable returning a fresh instance."
                )
            return built

        return _Subject(label, build)
    raise ConformanceError(
        f"[{label}] cannot check {estimator!r}. How to fix: give a registry name or 'module:Class' string, "
        "an Estimator subclass, an instance, or a zero-argument callable returning a fresh instance."
    )


def _fail(label: str, check: str, problem: str, fix: str) -> ConformanceError:
    return ConformanceError(f"[{label}] {check}: {problem}\n  How to fix: {fix}")


def _check(fix: str) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Make ``function(subject, check_name)`` a public check taking any estimator form.

    An unexpected exception from the estimator becomes a ConformanceError that
    names the check and carries ``fix`` as the generic advice.
    """

    def decorate(function: Callable[..., None]) -> Callable[..., None]:
        name = function.__name__

        @functools.wraps(function)
        def check(estimator: Any, *, quick: bool = True) -> None:
            subject = _subject(estimator)
            try:
                function(subject, name, quick)
            except ConformanceError:
                raise
            except Exception as error:  # the point of a check is to report any failure helpfully
                raise _fail(
                    subject.label, name, f"the estimator raised {type(error).__name__}: {error}", fix
                ) from error

        check.__doc__ = function.__doc__
        return check

    return decorate


# =========================================================================== scenarios
def _lateral_offsets(poses: np.ndarray, offset: float) -> np.ndarray:
    shifted = poses.copy()
    shifted[:, 0] -= offset * np.sin(poses[:, 2])
    shifted[:, 1] += offset * np.cos(poses[:, 2])
    return shifted


def _candidate_poses(arena: Arena, headings: int) -> np.ndarray:
    x_min, x_max, y_min, y_max = arena.bounds
    fractions = np.linspace(0.1, 0.9, 9)
    xs, ys, thetas = np.meshgrid(
        x_min + fractions * (x_max - x_min),
        y_min + fractions * (y_max - y_min),
        np.linspace(-math.pi, math.pi, headings, endpoint=False) + 2 * math.pi / headings,
        indexing="ij",
    )
    candidates = np.column_stack([xs.ravel(), ys.ravel(), thetas.ravel()])
    return candidates[arena.is_valid(candidates)]


def straight_start(arena: Arena, distance: float) -> np.ndarray:
    """A valid pose from which the robot disc can drive ``distance`` m straight ahead, well clear.

    Deterministic: the grid candidate with the most free space ahead that is
    also farthest from side obstacles.
    """
    candidates = _candidate_poses(arena, headings=8)
    reach = 4 * arena.half_size
    lanes = [0.0, arena.robot_radius + 0.1, -(arena.robot_radius + 0.1)]
    ahead = np.min([arena.cast(_lateral_offsets(candidates, lane), np.zeros(1), reach)[:, 0] for lane in lanes], axis=0)
    sides = arena.cast(candidates, np.array([-math.pi / 2, math.pi / 2]), reach).min(axis=1)
    usable = ahead >= distance + 0.3
    if not usable.any():
        raise ValueError(f"arena {arena!r} has no straight lane of {distance + 0.3:.2f} m for the kit's straight run")
    score = np.where(usable, np.minimum(sides, 1.0) + 1e-3 * ahead, -np.inf)
    return candidates[int(np.argmax(score))]


def open_pose(arena: Arena) -> np.ndarray:
    """A valid pose with the most clearance in every direction (for turn-in-place checks), heading 0."""
    candidates = _candidate_poses(arena, headings=1)
    clearance = arena.cast(candidates, np.linspace(-math.pi, math.pi, 16, endpoint=False), 4 * arena.half_size)
    best = candidates[int(np.argmax(clearance.min(axis=1)))].copy()
    best[2] = 0.0
    return best


@functools.lru_cache(maxsize=16)
def _scenario(kind: str, arena: Arena, beam_angles: tuple[float, ...], max_range: float) -> Recording:
    # Imported here so that importing the kit (and the pytest plugin) stays light.
    from filter_zoo.world.controllers import Braitenberg, Constant
    from filter_zoo.world.simulation import simulate

    if kind == "straight":
        rangefinder = Rangefinder(beam_angles, max_range, GaussianRangeNoise(STRAIGHT_RANGE_SIGMA))
        start = straight_start(arena, STRAIGHT_SPEED * STRAIGHT_DURATION)
        return simulate(
            arena=arena,
            rangefinder=rangefinder,
            odometry_noise=OdometryNoise(0.0, 0.0, 0.0, 0.0),
            controller=Constant(STRAIGHT_SPEED, 0.0),
            duration=STRAIGHT_DURATION,
            dt=DT,
            start=tuple(start),
            seed=_SEED_STRAIGHT,
            sensor="analytic",
        )
    rangefinder = Rangefinder(beam_angles, max_range, GaussianRangeNoise(0.05))
    if len(beam_angles) == len(DEFAULT_BEAM_ANGLES) and np.allclose(beam_angles, DEFAULT_BEAM_ANGLES):
        controller: Any = Braitenberg(max_range=max_range)
    else:
        # Braitenberg's weights assume the default beams; other fans drive a gentle circle.
        controller = Constant(0.1, 0.25)
    start = straight_start(arena, 0.5)
    return simulate(
        arena=arena,
        rangefinder=rangefinder,
        odometry_noise=OdometryNoise(),
        controller=controller,
        duration=SMALL_DURATION,
        dt=DT,
        start=tuple(start),
        seed=_SEED_SMALL,
        sensor="analytic",
    )


def _model_key(model: Model | None) -> tuple[Arena, tuple[float, ...], float]:
    model = kit_model() if model is None else model
    return model.arena, model.rangefinder.beam_angles, model.rangefinder.max_range


def small_recording(model: Model | None = None) -> Recording:
    """The kit's small Braitenberg recording in ``model``'s arena and beam geometry (default model if None).

    Analytic sensor, default odometry noise, 5 cm Gaussian range noise,
    :data:`SMALL_DURATION` s at ``dt = 0.1``; cached per process.
    """
    return _scenario("small", *_model_key(model))


def straight_recording(model: Model | None = None) -> Recording:
    """The kit's straight, noise-free-odometry run in ``model``'s arena and beam geometry.

    ``Constant(0.1, 0)`` for :data:`STRAIGHT_DURATION` s from
    :func:`straight_start`, zero odometry noise and
    :data:`STRAIGHT_RANGE_SIGMA` m range noise; cached per process.
    """
    return _scenario("straight", *_model_key(model))


def tight_prior(
    pose: np.ndarray, position_std: float = TIGHT_POSITION_STD, heading_std: float = TIGHT_HEADING_STD
) -> GaussianPrior:
    """A diagonal Gaussian prior centred on ``pose`` (3,) with the given standard deviations."""
    return GaussianPrior(np.asarray(pose, dtype=float), np.diag([position_std**2, position_std**2, heading_std**2]))


def replay(
    estimator: Estimator,
    recording: Recording,
    prior: Prior,
    rng: np.random.Generator,
    *,
    steps: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``estimator`` over ``recording`` on the recording timeline and collect its estimates.

    ``reset(prior, rng)``, ``update(ranges[0])``, then for each step ``k``
    ``predict(*odometry[k], dt_k)`` and ``update(ranges[k + 1])``.

    Parameters
    ----------
    estimator : Estimator
    recording : Recording
    prior : Prior
    rng : numpy.random.Generator
    steps : int, optional
        Replay only the first ``steps`` control steps (default all ``K``).

    Returns
    -------
    means : numpy.ndarray, shape (steps + 1, 3)
        Copies of ``estimate().mean``; row ``k`` is compared with ``poses[k]``.
    covs : numpy.ndarray, shape (steps + 1, 3, 3)
    """
    steps = recording.steps if steps is None else min(int(steps), recording.steps)
    intervals = np.diff(recording.times)
    means = np.empty((steps + 1, 3))
    covs = np.empty((steps + 1, 3, 3))
    estimator.reset(prior, rng)
    estimator.update(recording.ranges[0])
    first = estimator.estimate()
    means[0], covs[0] = first.mean, first.cov
    for k in range(steps):
        estimator.predict(float(recording.odometry[k, 0]), float(recording.odometry[k, 1]), float(intervals[k]))
        estimator.update(recording.ranges[k + 1])
        current = estimator.estimate()
        means[k + 1], covs[k + 1] = current.mean, current.cov
    return means, covs


def _quick_steps(quick: bool) -> int | None:
    return QUICK_STEPS if quick else None


def _small_run(
    estimator: Estimator, quick: bool, seed: int = _RUN_SEED, prior: Prior | None = None
) -> tuple[np.ndarray, np.ndarray]:
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05) if prior is None else prior
    return replay(estimator, recording, prior, np.random.default_rng(seed), steps=_quick_steps(quick))


def _same(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> bool:
    return all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first, second))


def _first_difference(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> str:
    differs = ~np.all(np.isclose(first[0], second[0], rtol=0, atol=0, equal_nan=True), axis=1)
    differs |= ~np.all(np.isclose(first[1], second[1], rtol=0, atol=0, equal_nan=True), axis=(1, 2))
    step = int(np.argmax(differs))
    return f"first difference at estimate {step}: mean {first[0][step].tolist()} vs {second[0][step].tolist()}"


def _require_reproducible(subject: _Subject, name: str) -> None:
    """Checks that compare an estimator with a twin need equal seeds to give equal runs."""
    first = _small_run(subject.build(), quick=True)
    second = _small_run(subject.build(), quick=True)
    if not _same(first, second):
        raise _fail(
            subject.label,
            name,
            "two fresh instances with the same seed already differ, so this check cannot compare the "
            f"estimator with an identical twin; {_first_difference(first, second)}",
            "make runs reproducible first (see check_same_seed_reproducible): draw all randomness from self.rng.",
        )


# =========================================================================== checks: construction
@_check("make the class attributes and the constructor signature follow filter_zoo.estimators.Estimator's conventions.")
def check_class_attributes(subject: _Subject, name: str, quick: bool) -> None:
    """``description`` is a one-line string, ``stochastic`` a bool; every parameter is a keyword with a default."""
    cls = subject.estimator_class()
    if not isinstance(cls.description, str) or "\n" in cls.description.strip():
        raise _fail(
            subject.label,
            name,
            f"description is {cls.description!r}, not a one-line string",
            "set the class attribute description = 'One line for listings'.",
        )
    if not isinstance(cls.stochastic, bool):
        raise _fail(
            subject.label,
            name,
            f"stochastic is {cls.stochastic!r}, not a bool",
            "set the class attribute stochastic = True (uses the rng) or False (deterministic).",
        )
    try:
        names = cls.parameter_names()
    except TypeError as error:
        raise _fail(subject.label, name, str(error), "list every parameter as a keyword argument.") from error
    signature = inspect.signature(cls.__init__)
    for parameter_name in names:
        parameter = signature.parameters[parameter_name]
        if parameter.default is inspect.Parameter.empty:
            raise _fail(
                subject.label,
                name,
                f"parameter {parameter_name!r} has no default",
                f"give it one (def __init__(self, model, *, {parameter_name}=...)) so make(name, model) works.",
            )
        if parameter.kind is not inspect.Parameter.KEYWORD_ONLY:
            raise _fail(
                subject.label,
                name,
                f"parameter {parameter_name!r} may be passed by position",
                "make the parameters keyword-only: def __init__(self, model, *, ...).",
            )


@_check("store each constructor argument unchanged under its own name and do all work in _reset.")
def check_constructor_stores_params(subject: _Subject, name: str, quick: bool) -> None:
    """The constructor stores ``model`` and each parameter, unchanged and nothing else (no work, no state)."""
    estimator = subject.build()
    cls = type(estimator)
    names = cls.parameter_names()
    attributes = set(vars(estimator))
    expected = {"model", *names}
    if "model" not in attributes:
        raise _fail(
            subject.label,
            name,
            "the constructor did not store the model",
            "call super().__init__(model) first in __init__.",
        )
    missing = sorted(set(names) - attributes)
    if missing:
        raise _fail(
            subject.label,
            name,
            f"parameters {missing} are not stored under their own names",
            f"write self.{missing[0]} = {missing[0]} in __init__ (get_params reads them back by name).",
        )
    extra = sorted(attributes - expected)
    if extra:
        raise _fail(
            subject.label,
            name,
            f"the constructor set attributes {extra} besides the model and the parameters {list(names)}",
            "the constructor must only store parameters; create state (particles, means, caches, "
            "derived values) in _reset(prior), which every Monte Carlo run calls.",
        )
    params = estimator.get_params()
    if set(params) != set(names):
        raise _fail(
            subject.label,
            name,
            f"get_params() returned keys {sorted(params)}, not {sorted(names)}",
            "do not override get_params; store each parameter under its own name.",
        )
    for parameter_name, value in params.items():
        rebuilt = cls(estimator.model, **{parameter_name: value})
        if getattr(rebuilt, parameter_name) is not value:
            raise _fail(
                subject.label,
                name,
                f"{cls.__name__}(model, {parameter_name}={value!r}) stored {getattr(rebuilt, parameter_name)!r}, "
                "not the object passed",
                "store the argument unchanged (no conversion or validation in __init__); "
                "convert and validate it in _reset.",
            )
        if rebuilt.model is not estimator.model:
            raise _fail(
                subject.label,
                name,
                "the constructor stored a different model object than it was given",
                "store the model unchanged: super().__init__(model).",
            )


@_check("rely on Estimator.clone (type(self)(self.model, **self.get_params())) and keep state out of __init__.")
def check_clone_is_fresh(subject: _Subject, name: str, quick: bool) -> None:
    """``clone()`` is a new, unreset instance with the same model and the very same parameter objects."""
    estimator = subject.build()
    _small_run(estimator, quick=True)
    clone = estimator.clone()
    if clone is estimator or type(clone) is not type(estimator):
        raise _fail(
            subject.label,
            name,
            f"clone() returned {clone!r}, not a new {type(estimator).__name__}",
            "do not override clone.",
        )
    if clone.model is not estimator.model:
        raise _fail(subject.label, name, "the clone has a different model object", "do not override clone.")
    for key, value in estimator.get_params().items():
        if clone.get_params()[key] is not value:
            raise _fail(
                subject.label,
                name,
                f"the clone's parameter {key!r} is not the original's object",
                "do not override clone or get_params.",
            )
    fresh = subject.build()
    if set(vars(clone)) != set(vars(fresh)):
        raise _fail(
            subject.label,
            name,
            f"a clone of a used estimator carries attributes {sorted(set(vars(clone)) - set(vars(fresh)))}",
            "do not copy state in clone; it must be as fresh as a newly built estimator.",
        )
    try:
        clone.estimate()
    except RuntimeError:
        pass
    else:
        raise _fail(
            subject.label,
            name,
            "estimate() on a clone that was never reset did not raise RuntimeError",
            "do not override the public estimate(); it refuses to run before reset(prior, rng).",
        )
    parameters = estimator.parameter_names()
    if parameters:
        first = parameters[0]
        override = clone.clone(**{first: estimator.get_params()[first]})
        if override.get_params()[first] is not estimator.get_params()[first]:
            raise _fail(subject.label, name, f"clone({first}=...) did not use the override", "do not override clone.")
    try:
        estimator.clone(not_a_parameter_of_anything=1)
    except ValueError:
        pass
    else:
        raise _fail(
            subject.label,
            name,
            "clone(not_a_parameter_of_anything=1) did not raise ValueError",
            "do not override clone; unknown parameters must be rejected.",
        )


# =========================================================================== checks: estimates
def _check_estimate_object(label: str, name: str, estimate: Any, where: str) -> None:
    if not isinstance(estimate, Estimate):
        raise _fail(
            label,
            name,
            f"estimate() {where} returned {type(estimate).__name__}, not filter_zoo.estimators.Estimate",
            "return Estimate(mean, cov) from _estimate.",
        )
    for field_name, shape in (("mean", (3,)), ("cov", (3, 3))):
        value = getattr(estimate, field_name)
        if not isinstance(value, np.ndarray):
            raise _fail(
                label,
                name,
                f"estimate().{field_name} {where} is a {type(value).__name__}, not a numpy array",
                f"return numpy arrays: np.asarray({field_name}, dtype=float).",
            )
        if value.shape != shape:
            raise _fail(
                label,
                name,
                f"estimate().{field_name} {where} has shape {value.shape}, not {shape}",
                f"return {field_name} with shape {shape} (x, y, theta).",
            )
        if not np.issubdtype(value.dtype, np.floating):
            raise _fail(
                label,
                name,
                f"estimate().{field_name} {where} has dtype {value.dtype}, not float",
                "build it with dtype=float.",
            )
        if not np.all(np.isfinite(value)):
            raise _fail(
                label,
                name,
                f"estimate().{field_name} {where} is not finite: {value.tolist()}",
                "guard degenerate cases (all weights zero, singular innovation covariance, inf readings): "
                "recover (re-initialise from the prior, reset weights, skip the update) instead of emitting NaN/inf.",
            )


def _check_covariance(label: str, name: str, cov: np.ndarray, where: str) -> None:
    scale = max(float(np.max(np.abs(cov))), 1e-12)
    asymmetry = float(np.max(np.abs(cov - cov.T)))
    if asymmetry > _RELATIVE_TOLERANCE * scale:
        raise _fail(
            label,
            name,
            f"estimate().cov {where} is not symmetric: max |P - P^T| = {asymmetry:.3g} (scale {scale:.3g})",
            "symmetrise after each step (filter_zoo.estimators.statistics.symmetrise: P = (P + P.T) / 2) "
            "or use the Joseph-form update.",
        )
    smallest = float(np.linalg.eigvalsh(0.5 * (cov + cov.T)).min())
    if smallest < -_RELATIVE_TOLERANCE * scale:
        raise _fail(
            label,
            name,
            f"estimate().cov {where} is not positive semi-definite: smallest eigenvalue {smallest:.3g}",
            "repair it (filter_zoo.estimators.statistics.nearest_positive_definite) or use a numerically stable "
            "update (Joseph form, square-root filter).",
        )


def _check_heading(label: str, name: str, theta: float, where: str) -> None:
    if not -math.pi < theta <= math.pi:
        raise _fail(
            label,
            name,
            f"estimate().mean[2] {where} is {theta!r}, outside (-pi, pi]",
            "wrap the heading with filter_zoo.world.kinematics.wrap_angle after every predict and update "
            "(and use a circular mean for particles: filter_zoo.estimators.statistics.circular_mean).",
        )


@_check("return Estimate(mean (3,), cov (3, 3)) of finite floats from _estimate at every step.")
def check_estimate_shapes_and_types(subject: _Subject, name: str, quick: bool) -> None:
    """``estimate()`` returns an ``Estimate`` with finite float ``mean`` (3,) and ``cov`` (3, 3) at every step."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    estimator.reset(tight_prior(recording.poses[0], 0.05, 0.05), np.random.default_rng(_RUN_SEED))
    _check_estimate_object(subject.label, name, estimator.estimate(), "right after reset")
    steps = QUICK_STEPS if quick else recording.steps
    estimator.update(recording.ranges[0])
    _check_estimate_object(subject.label, name, estimator.estimate(), "after the first update")
    for k in range(steps):
        estimator.predict(*map(float, recording.odometry[k]), DT)
        _check_estimate_object(subject.label, name, estimator.estimate(), f"after predict {k}")
        estimator.update(recording.ranges[k + 1])
        _check_estimate_object(subject.label, name, estimator.estimate(), f"after update {k + 1}")


@_check("keep the covariance symmetric positive semi-definite.")
def check_covariance_symmetric_psd(subject: _Subject, name: str, quick: bool) -> None:
    """Every ``estimate().cov`` is symmetric and positive semi-definite (relative tolerance 1e-9)."""
    estimator = subject.build()
    _, covs = _small_run(estimator, quick)
    for step, cov in enumerate(covs):
        _check_covariance(subject.label, name, cov, f"at step {step} of the small recording")
    _, covs = _small_run(estimator.clone(), quick, prior=UniformPrior())
    for step, cov in enumerate(covs):
        _check_covariance(subject.label, name, cov, f"at step {step} from a uniform prior")


@_check("wrap the heading to (-pi, pi] after every step.")
def check_heading_wrapped(subject: _Subject, name: str, quick: bool) -> None:
    """``estimate().mean[2]`` stays in (-pi, pi] while the robot turns through +-pi, both ways."""
    estimator = subject.build()
    model = estimator.model
    pose = open_pose(model.arena)
    for start_heading, turn in ((math.pi - 0.05, 1.0), (-math.pi + 0.05, -1.0), (math.pi, 0.5), (-math.pi, -0.5)):
        pose[2] = start_heading
        estimator.reset(tight_prior(pose), np.random.default_rng(_RUN_SEED))
        _check_heading(
            subject.label, name, float(estimator.estimate().mean[2]), f"after reset at heading {start_heading:.4f}"
        )
        truth = pose.copy()
        for step in range(12):
            estimator.predict(0.0, turn, DT)
            truth[2] += turn * DT
            _check_heading(
                subject.label,
                name,
                float(estimator.estimate().mean[2]),
                f"after predict {step} (turning {turn:+} rad/s)",
            )
            estimator.update(model.expected_ranges(truth[None, :])[0])
            _check_heading(
                subject.label,
                name,
                float(estimator.estimate().mean[2]),
                f"after update {step} (turning {turn:+} rad/s)",
            )
    means, _ = _small_run(estimator.clone(), quick)
    for step, theta in enumerate(means[:, 2]):
        _check_heading(subject.label, name, float(theta), f"at step {step} of the small recording")


@_check("return copies from _estimate (e.g. Estimate(self._mean.copy(), self._cov.copy())).")
def check_estimate_not_aliased(subject: _Subject, name: str, quick: bool) -> None:
    """An ``Estimate`` already returned never changes: it is not a view of the filter's state."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    estimator.reset(tight_prior(recording.poses[0], 0.05, 0.05), np.random.default_rng(_RUN_SEED))
    estimator.update(recording.ranges[0])
    returned = estimator.estimate()
    snapshot = (returned.mean.copy(), returned.cov.copy())
    for k in range(5):
        estimator.predict(*map(float, recording.odometry[k]), DT)
        estimator.update(recording.ranges[k + 1])
        if not (np.array_equal(returned.mean, snapshot[0]) and np.array_equal(returned.cov, snapshot[1])):
            raise _fail(
                subject.label,
                name,
                f"an Estimate returned before step {k} changed when the filter moved on "
                f"(mean {snapshot[0].tolist()} became {returned.mean.tolist()})",
                "return copies of the internal arrays from _estimate, not the arrays themselves.",
            )
    current = estimator.estimate()
    before = (current.mean.copy(), current.cov.copy())
    if current.mean.flags.writeable:
        current.mean[:] += 1.0
    if current.cov.flags.writeable:
        current.cov[:] += 1.0
    again = estimator.estimate()
    if not (np.array_equal(again.mean, before[0]) and np.array_equal(again.cov, before[1])):
        raise _fail(
            subject.label,
            name,
            "writing into a returned Estimate changed the filter's next estimate",
            "return copies of the internal arrays from _estimate (or read-only arrays).",
        )


# =========================================================================== checks: randomness
@_check("draw every random number from self.rng (set by reset) and nothing else.")
def check_same_seed_reproducible(subject: _Subject, name: str, quick: bool) -> None:
    """Two fresh instances reset with equal seeds give bit-identical estimate sequences."""
    first = _small_run(subject.build(), quick)
    second = _small_run(subject.build(), quick)
    if not _same(first, second):
        raise _fail(
            subject.label,
            name,
            f"two runs with the same seed differ; {_first_difference(first, second)}",
            "draw all randomness from self.rng (never np.random.<fn>, random, time or unseeded "
            "default_rng()), and avoid iteration over sets or dicts keyed by ids.",
        )


@_check("use self.rng for every random draw; a deterministic filter sets stochastic = False.")
def check_seed_dependence(subject: _Subject, name: str, quick: bool) -> None:
    """A stochastic estimator's output changes with the seed; a deterministic one's does not."""
    estimator = subject.build()
    first = _small_run(estimator, quick, seed=_RUN_SEED)
    second = _small_run(estimator.clone(), quick, seed=_OTHER_RUN_SEED)
    if type(estimator).stochastic and _same(first, second):
        raise _fail(
            subject.label,
            name,
            "stochastic = True but two different seeds gave identical estimates",
            "draw the randomness from self.rng (reset's generator), not from a generator made in the "
            "constructor or a fixed seed; or set stochastic = False if the filter is deterministic.",
        )
    if not type(estimator).stochastic and not _same(first, second):
        raise _fail(
            subject.label,
            name,
            f"stochastic = False but different seeds gave different estimates; {_first_difference(first, second)}",
            "set stochastic = True, since the output depends on the generator.",
        )


@_check("never use numpy's or Python's global random state; use self.rng.")
def check_no_global_random_state(subject: _Subject, name: str, quick: bool) -> None:
    """Building, resetting, running and cloning leave ``np.random``'s and ``random``'s global state untouched."""
    small_recording(subject.build().model)  # simulate the scenario outside the watched window
    numpy_state = np.random.get_state()
    python_state = random.getstate()
    estimator = subject.build()
    _small_run(estimator, quick=True)
    _small_run(estimator.clone(), quick=True, prior=UniformPrior())
    after = np.random.get_state()
    numpy_same = (
        numpy_state[0] == after[0] and np.array_equal(numpy_state[1], after[1]) and numpy_state[2:] == after[2:]
    )
    if not numpy_same or random.getstate() != python_state:
        raise _fail(
            subject.label,
            name,
            f"the global {'numpy.random' if not numpy_same else 'random'} state changed",
            "replace np.random.<fn>(...) and random.<fn>(...) by self.rng.<fn>(...); libraries that "
            "only use the global state (e.g. filterpy.monte_carlo resamplers) need a generator-based "
            "replacement.",
        )


# =========================================================================== checks: inputs
@_check("copy inputs before modifying them; never write into the caller's arrays or the prior.")
def check_inputs_not_mutated(subject: _Subject, name: str, quick: bool) -> None:
    """``update`` does not write into or keep the caller's ranges array; the prior is left as given."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05)
    prior_mean, prior_cov = prior.mean.copy(), prior.cov.copy()
    steps = min(QUICK_STEPS if quick else recording.steps, 20)
    estimator.reset(prior, np.random.default_rng(_RUN_SEED))
    outputs = []
    for k in range(steps + 1):
        if k:
            estimator.predict(*map(float, recording.odometry[k - 1]), DT)
        readings = np.array(recording.ranges[k], dtype=float)  # writable, unlike the recording's
        if k % 3 == 0:
            readings[0] = np.inf
        given = readings.copy()
        estimator.update(readings)
        if not np.array_equal(readings, given):
            raise _fail(
                subject.label,
                name,
                f"update() changed the ranges it was given: {given.tolist()} became {readings.tolist()}",
                "work on a copy (np.minimum(ranges, max_range) makes one) instead of writing in place.",
            )
        readings[:] = 0.123  # a filter that kept a reference would now see these
        estimate = estimator.estimate()
        outputs.append((estimate.mean.copy(), estimate.cov.copy()))
    if not (np.array_equal(prior.mean, prior_mean) and np.array_equal(prior.cov, prior_cov)):
        raise _fail(
            subject.label, name, "the prior's mean or covariance changed", "copy prior.moments() before editing."
        )
    _require_reproducible(subject, name)
    twin = subject.build()
    twin.reset(prior, np.random.default_rng(_RUN_SEED))
    for k in range(steps + 1):
        if k:
            twin.predict(*map(float, recording.odometry[k - 1]), DT)
        readings = np.array(recording.ranges[k], dtype=float)
        if k % 3 == 0:
            readings[0] = np.inf
        twin.update(readings)
        estimate = twin.estimate()
        if not (np.array_equal(estimate.mean, outputs[k][0]) and np.array_equal(estimate.cov, outputs[k][1])):
            raise _fail(
                subject.label,
                name,
                f"overwriting a ranges array after update() changed later estimates (step {k})",
                "copy the readings you keep: self._last = np.array(ranges) rather than self._last = ranges.",
            )


@_check(
    "treat inf (no return) and max-range readings as valid: clip to max range or gate them, and recover from degenerate weights."
)
def check_inf_and_max_range_readings(subject: _Subject, name: str, quick: bool) -> None:
    """All-``inf``, all-max-range, all-zero and mixed scans are accepted and the estimate stays finite and PSD."""
    estimator = subject.build()
    model = estimator.model
    beams = model.rangefinder.beam_count
    max_range = model.rangefinder.max_range
    pose = open_pose(model.arena)
    mixed = model.expected_ranges(pose[None, :])[0].copy()
    mixed[::2] = np.inf
    scans = {
        "all inf": np.full(beams, np.inf),
        "all max_range": np.full(beams, max_range),
        "all zero": np.zeros(beams),
        "mixed inf/finite": mixed,
        "just above max_range": np.full(beams, np.nextafter(max_range, np.inf)),
    }
    for prior_name, prior in (("a tight Gaussian prior", tight_prior(pose)), ("a uniform prior", UniformPrior())):
        estimator.reset(prior, np.random.default_rng(_RUN_SEED))
        for scan_name, scan in scans.items():
            where = f"after an {scan_name} scan from {prior_name}"
            estimator.update(scan)
            estimate = estimator.estimate()
            _check_estimate_object(subject.label, name, estimate, where)
            _check_covariance(subject.label, name, estimate.cov, where)
            _check_heading(subject.label, name, float(estimate.mean[2]), where)
            estimator.predict(0.1, 0.0, DT)
            estimate = estimator.estimate()
            _check_estimate_object(subject.label, name, estimate, f"after a predict following the {scan_name} scan")
        # The filter must still work normally after the extremes.
        estimator.update(model.expected_ranges(pose[None, :])[0])
        _check_estimate_object(
            subject.label, name, estimator.estimate(), f"after a normal scan following the extremes ({prior_name})"
        )


def _bad_calls(beams: int, prior: Prior) -> list[tuple[str, str, Callable[[Estimator], Any]]]:
    """(description, argument the message must name, call) for every malformed call."""
    good = np.ones(beams)
    nan = good.copy()
    nan[0] = np.nan
    negative = good.copy()
    negative[-1] = -0.1
    return [
        ("update with one reading too many", "ranges", lambda e: e.update(np.ones(beams + 1))),
        ("update with one reading too few", "ranges", lambda e: e.update(np.ones(max(beams - 1, 0)))),
        ("update with a 2-D array", "ranges", lambda e: e.update(np.ones((1, beams)))),
        ("update with a NaN reading", "ranges", lambda e: e.update(nan)),
        ("update with a negative reading", "ranges", lambda e: e.update(negative)),
        ("update with text readings", "ranges", lambda e: e.update(["far"] * beams)),
        ("update with complex readings", "ranges", lambda e: e.update(good * (1 + 1j))),
        ("update with None", "ranges", lambda e: e.update(None)),
        ("predict with dt = 0", "dt", lambda e: e.predict(0.1, 0.0, 0.0)),
        ("predict with dt < 0", "dt", lambda e: e.predict(0.1, 0.0, -0.1)),
        ("predict with dt = NaN", "dt", lambda e: e.predict(0.1, 0.0, math.nan)),
        ("predict with u = inf", "u", lambda e: e.predict(math.inf, 0.0, DT)),
        ("predict with w = NaN", "w", lambda e: e.predict(0.1, math.nan, DT)),
        ("predict with an array u", "u", lambda e: e.predict(np.array([0.1, 0.2]), 0.0, DT)),
        ("predict with u = None", "u", lambda e: e.predict(None, 0.0, DT)),
        ("predict with a text w", "w", lambda e: e.predict(0.1, "left", DT)),
        ("predict with a complex dt", "dt", lambda e: e.predict(0.1, 0.0, 0.1 + 0j)),
        ("predict with a bool u", "u", lambda e: e.predict(True, 0.0, DT)),
        ("reset with a prior that is not a Prior", "prior", lambda e: e.reset("uniform", np.random.default_rng(0))),
        ("reset with an int seed as rng", "rng", lambda e: e.reset(prior, 42)),
        ("reset with a legacy RandomState", "rng", lambda e: e.reset(prior, np.random.RandomState(0))),
    ]


@_check(
    "validate in the public verbs (do not override reset/predict/update) and change nothing before validation passes."
)
def check_bad_input_rejected(subject: _Subject, name: str, quick: bool) -> None:
    """Malformed calls raise ``ValueError`` naming the argument, and leave the state exactly as it was."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05)
    try:
        estimator.predict(0.1, 0.0, DT)
    except RuntimeError:
        pass
    else:
        raise _fail(
            subject.label,
            name,
            "predict() before reset() did not raise RuntimeError",
            "do not override the public predict(); it refuses to run before reset(prior, rng).",
        )
    _require_reproducible(subject, name)
    twin = subject.build()
    for instance in (estimator, twin):
        instance.reset(prior, np.random.default_rng(_RUN_SEED))
        instance.update(recording.ranges[0])
        instance.predict(*map(float, recording.odometry[0]), DT)
    for description, argument, call in _bad_calls(estimator.model.rangefinder.beam_count, prior):
        try:
            call(estimator)
        except ValueError as error:
            if argument not in str(error):
                raise _fail(
                    subject.label,
                    name,
                    f"{description} raised ValueError({str(error)!r}), which does not name {argument!r}",
                    f"name the argument in the message, e.g. ValueError(f'{argument} must ..., got {{value!r}}').",
                ) from error
        except Exception as error:
            raise _fail(
                subject.label,
                name,
                f"{description} raised {type(error).__name__}: {error}, not ValueError",
                "validate the arguments first and raise ValueError naming the argument.",
            ) from error
        else:
            raise _fail(
                subject.label,
                name,
                f"{description} was accepted",
                "reject it with ValueError naming the argument (the base class's public verbs do this; "
                "do not override them).",
            )
    for k in range(1, 6):
        for instance in (estimator, twin):
            instance.update(recording.ranges[k])
            instance.predict(*map(float, recording.odometry[k]), DT)
        mine, theirs = estimator.estimate(), twin.estimate()
        if not (np.array_equal(mine.mean, theirs.mean) and np.array_equal(mine.cov, theirs.cov)):
            raise _fail(
                subject.label,
                name,
                f"after rejected calls the estimator no longer matches an identical twin that never got them "
                f"(step {k}: mean {mine.mean.tolist()} vs {theirs.mean.tolist()})",
                "validate every argument before touching state or drawing from self.rng.",
            )


# =========================================================================== checks: priors
@_check("initialise from prior.moments() / prior.sample() in _reset.")
def check_gaussian_prior(subject: _Subject, name: str, quick: bool) -> None:
    """Right after ``reset`` from a Gaussian prior the estimate matches it; a run from it stays finite."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = GaussianPrior(recording.poses[0], np.diag([0.1**2, 0.05**2, 0.1**2]))
    estimator.reset(prior, np.random.default_rng(_RUN_SEED))
    estimate = estimator.estimate()
    _check_estimate_object(subject.label, name, estimate, "right after reset from a Gaussian prior")
    residual = estimate.mean - prior.mean
    residual[2] = (residual[2] + math.pi) % (2 * math.pi) - math.pi
    distance = float(np.sqrt(residual @ np.linalg.solve(prior.cov, residual)))
    # One prior standard deviation: a particle set of 20 or more draws lands well inside it.
    if distance > 1.0:
        raise _fail(
            subject.label,
            name,
            f"the estimate right after reset is {distance:.2f} prior standard deviations from the prior mean "
            f"({estimate.mean.tolist()} vs {prior.mean.tolist()})",
            "start from the prior: particles = prior.sample(n, self.rng, arena), or mean, cov = prior.moments(arena).",
        )
    ratio = float(np.trace(estimate.cov) / np.trace(prior.cov))
    if not 0.5 <= ratio <= 2.0:
        raise _fail(
            subject.label,
            name,
            f"the covariance right after reset has {ratio:.2f} times the prior's trace (expected about 1)",
            "start from the prior's covariance (or samples of it).",
        )
    means, covs = _small_run(estimator.clone(), quick, prior=prior)
    for step in range(len(means)):
        _check_estimate_object(
            subject.label, name, Estimate(means[step], covs[step]), f"at step {step} from a Gaussian prior"
        )


@_check("accept UniformPrior: sample it (particles) or use prior.moments(arena) (moment matching) in _reset.")
def check_uniform_prior(subject: _Subject, name: str, quick: bool) -> None:
    """From a uniform prior the estimate is finite, inside the arena and not over-confident; a run from it stays finite."""
    estimator = subject.build()
    arena = estimator.model.arena
    estimator.reset(UniformPrior(), np.random.default_rng(_RUN_SEED))
    estimate = estimator.estimate()
    _check_estimate_object(subject.label, name, estimate, "right after reset from a uniform prior")
    x_min, x_max, y_min, y_max = arena.bounds
    if not (x_min <= estimate.mean[0] <= x_max and y_min <= estimate.mean[1] <= y_max):
        raise _fail(
            subject.label,
            name,
            f"the uniform prior's estimate {estimate.mean.tolist()} lies outside the arena {arena.bounds}",
            "sample the prior with prior.sample(n, self.rng, arena) or use prior.moments(arena).",
        )
    _, uniform_cov = arena.uniform_moments()
    ratio = float(np.trace(estimate.cov[:2, :2]) / np.trace(uniform_cov[:2, :2]))
    if ratio < 0.5:
        raise _fail(
            subject.label,
            name,
            f"right after a uniform reset the position covariance has only {ratio:.2f} times the uniform "
            "distribution's trace: the filter claims knowledge it does not have",
            "represent the uniform prior honestly: samples of it, or its moment-matched Gaussian prior.moments(arena).",
        )
    means, covs = _small_run(estimator.clone(), quick, prior=UniformPrior())
    for step in range(len(means)):
        _check_estimate_object(
            subject.label, name, Estimate(means[step], covs[step]), f"at step {step} from a uniform prior"
        )


# =========================================================================== checks: lifecycle
@_check("rebuild all state in _reset (particle counts, caches, adaptive rates, counters included).")
def check_reset_restarts(subject: _Subject, name: str, quick: bool) -> None:
    """An estimator reset after a run behaves exactly like a fresh one: no state leaks between runs."""
    _require_reproducible(subject, name)
    used = subject.build()
    _small_run(used, quick, seed=_OTHER_RUN_SEED, prior=UniformPrior())
    again = _small_run(used, quick)
    fresh = _small_run(subject.build(), quick)
    if not _same(again, fresh):
        raise _fail(
            subject.label,
            name,
            f"a run after an earlier run differs from the same run on a fresh instance; {_first_difference(again, fresh)}",
            "make every piece of run state in _reset, not lazily on first use or in the constructor.",
        )


@_check("keep all run state out of the constructor and out of clone.")
def check_clone_behaves_like_original(subject: _Subject, name: str, quick: bool) -> None:
    """A fresh clone of an estimator, used or not, gives exactly the original's estimates."""
    _require_reproducible(subject, name)
    original = subject.original if subject.original is not None else subject.build()
    clone_before = original.clone()
    # A clone is run before the original so that an instance the user passed in is never touched.
    reference = _small_run(clone_before, quick)
    clone_after = clone_before.clone()
    repeated = _small_run(clone_after, quick)
    if not _same(reference, repeated):
        raise _fail(
            subject.label,
            name,
            f"a clone of a used estimator behaves differently from the estimator; {_first_difference(reference, repeated)}",
            "clone must give a fresh estimator: keep state in _reset, parameters in the constructor.",
        )
    built = subject.build()
    if not _same(reference, _small_run(built, quick)):
        raise _fail(
            subject.label,
            name,
            "a clone behaves differently from a freshly built instance",
            "do not let parameters be changed by running (store them unchanged and never reassign them).",
        )


@_check("propagate uncertainty through predict: add the assumed odometry noise (model.odometry).")
def check_predict_grows_uncertainty(subject: _Subject, name: str, quick: bool) -> None:
    """Without measurements, the position covariance does not shrink over 20 predicts (straight motion)."""
    estimator = subject.build()
    pose = straight_start(estimator.model.arena, 0.5)
    estimator.reset(tight_prior(pose, 0.02, 0.05), np.random.default_rng(_RUN_SEED))
    start = float(np.trace(estimator.estimate().cov[:2, :2]))
    for step in range(20):
        estimator.predict(0.2, 0.0, DT)
        estimate = estimator.estimate()
        _check_estimate_object(subject.label, name, estimate, f"after predict {step} without updates")
    end = float(np.trace(estimate.cov[:2, :2]))
    if end < start * (1 - 1e-6):
        raise _fail(
            subject.label,
            name,
            f"20 predicts without updates shrank the position covariance trace from {start:.3g} to {end:.3g} m^2",
            "add the process noise from model.odometry (covariance(u, w) or sample(u, w, self.rng)) in _predict.",
        )


@_check("expose particles as Particles(poses (N, 3), weights (N,) normalised) built from copies.")
def check_particles(subject: _Subject, name: str, quick: bool) -> None:
    """If ``particles`` is not None: finite poses (N, 3) with wrapped headings, weights (N,) >= 0 summing to 1."""
    estimator = subject.build()
    _small_run(estimator, quick=True)
    particles = estimator.particles
    if particles is None:
        return
    if not isinstance(particles, Particles):
        raise _fail(
            subject.label,
            name,
            f"particles is a {type(particles).__name__}, not filter_zoo.estimators.Particles",
            "return Particles(poses, weights) or None.",
        )
    poses, weights = np.asarray(particles.poses), np.asarray(particles.weights)
    if poses.ndim != 2 or poses.shape[1] != 3 or weights.shape != (poses.shape[0],) or poses.shape[0] < 1:
        raise _fail(
            subject.label,
            name,
            f"particles have poses {poses.shape} and weights {weights.shape}",
            "poses must be (N, 3) and weights (N,) with N >= 1.",
        )
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(weights))):
        raise _fail(
            subject.label,
            name,
            "particle poses or weights are not finite",
            "recover degenerate weights before exposing them.",
        )
    if (weights < 0).any() or not math.isclose(float(weights.sum()), 1.0, rel_tol=0, abs_tol=1e-9):
        raise _fail(
            subject.label,
            name,
            f"weights are not a normalised distribution (sum {weights.sum():.12g}, min {weights.min():.3g})",
            "normalise: weights = np.exp(log_weights - scipy.special.logsumexp(log_weights)).",
        )
    outside = (poses[:, 2] <= -math.pi) | (poses[:, 2] > math.pi)
    if outside.any():
        raise _fail(
            subject.label,
            name,
            f"{int(outside.sum())} particle headings lie outside (-pi, pi]",
            "wrap particle headings with filter_zoo.world.kinematics.wrap_angle after each motion step.",
        )


@_check("return a dict of counter names to numbers from diagnostics().")
def check_diagnostics(subject: _Subject, name: str, quick: bool) -> None:
    """``diagnostics()`` after a run is a dict mapping strings to finite real numbers."""
    estimator = subject.build()
    _small_run(estimator, quick=True)
    report = estimator.diagnostics()
    if not isinstance(report, dict):
        raise _fail(
            subject.label,
            name,
            f"diagnostics() returned {type(report).__name__}, not dict",
            "return a dict (the base class returns dict(self.counters)).",
        )
    for key, value in report.items():
        if (
            not isinstance(key, str)
            or isinstance(value, bool)
            or not isinstance(value, (int, float, np.integer, np.floating))
            or not np.isfinite(value)
        ):
            raise _fail(
                subject.label,
                name,
                f"diagnostics() entry {key!r}: {value!r} is not a string mapped to a finite number",
                "report counts and sizes as plain numbers, e.g. self.counters['recoveries'] += 1.",
            )


# =========================================================================== checks: accuracy
@_check(
    "check the motion model (unicycle_step with the reported odometry) and the measurement model (model.expected_ranges)."
)
def check_tracks_straight_run(subject: _Subject, name: str, quick: bool) -> None:
    """From a tight Gaussian prior at the true start, the mean position error over the straight run is at most ``TRACKING_MEAN_ERROR`` (0.15 m)."""
    estimator = subject.build()
    _require_tracking(
        subject,
        name,
        estimator,
        straight_recording(estimator.model),
        "a straight, noise-free-odometry run of {steps} steps",
        "a filter given perfect odometry and near-perfect ranges must follow the robot: check that "
        "predict moves by unicycle_step(pose, u, w, dt), that headings are in radians, and that the "
        "likelihood uses model.expected_ranges of each hypothesis.",
    )


@_check(
    "check the turn direction and units in the motion model (w > 0 turns counter-clockwise, radians) and the beam angles in the likelihood."
)
def check_tracks_small_run(subject: _Subject, name: str, quick: bool) -> None:
    """From a tight Gaussian prior, the mean position error over the whole small (turning, noisy) run is at most ``TRACKING_MEAN_ERROR``.

    The straight run cannot see a sign or unit error in the turn rate; this
    run turns both ways with 10 % odometry noise and 5 cm range noise.
    """
    estimator = subject.build()
    _require_tracking(
        subject,
        name,
        estimator,
        small_recording(estimator.model),
        "the small Braitenberg run ({steps} steps, turning both ways)",
        "a filter started at the truth must follow a gently turning robot: check the sign and units of "
        "w in predict (filter_zoo.world.kinematics.unicycle_step), the heading wrap, and that beam angles are "
        "taken relative to each hypothesis' heading (model.expected_ranges).",
    )


def _require_tracking(
    subject: _Subject, name: str, estimator: Estimator, recording: Recording, run: str, how_to_fix: str
) -> None:
    """Fail unless the mean position error replaying ``recording`` from a tight prior is within the bound."""
    means, _ = replay(estimator, recording, tight_prior(recording.poses[0]), np.random.default_rng(_RUN_SEED))
    errors = np.linalg.norm(means[:, :2] - recording.poses[:, :2], axis=1)
    mean_error = float(np.mean(errors))
    if not mean_error <= TRACKING_MEAN_ERROR:
        worst = int(np.nanargmax(errors)) if np.isfinite(errors).any() else 0
        raise _fail(
            subject.label,
            name,
            f"on {run.format(steps=recording.steps)} from a tight prior at the true start, the mean position "
            f"error is {mean_error:.3f} m (bound {TRACKING_MEAN_ERROR} m; worst {errors[worst]:.3f} m at step "
            f"{worst}, final {errors[-1]:.3f} m)",
            how_to_fix,
        )


# =========================================================================== running them all
_CHECKS: tuple[Callable[..., None], ...] = (
    check_class_attributes,
    check_constructor_stores_params,
    check_clone_is_fresh,
    check_estimate_shapes_and_types,
    check_covariance_symmetric_psd,
    check_heading_wrapped,
    check_estimate_not_aliased,
    check_same_seed_reproducible,
    check_seed_dependence,
    check_no_global_random_state,
    check_inputs_not_mutated,
    check_inf_and_max_range_readings,
    check_bad_input_rejected,
    check_gaussian_prior,
    check_uniform_prior,
    check_reset_restarts,
    check_clone_behaves_like_original,
    check_predict_grows_uncertainty,
    check_particles,
    check_diagnostics,
    check_tracks_straight_run,
    check_tracks_small_run,
)


def all_checks() -> tuple[Callable[..., None], ...]:
    """Every check, in the order :func:`check_estimator` runs them."""
    return _CHECKS


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one check: its name, whether it passed, the failure message, and its run time (s)."""

    check: str
    passed: bool
    message: str = ""
    seconds: float = 0.0


@dataclass(frozen=True)
class ConformanceReport:
    """Every check's result for one estimator."""

    estimator: str
    results: tuple[CheckResult, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """Whether every check passed."""
        return all(result.passed for result in self.results)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        """The checks that failed."""
        return tuple(result for result in self.results if not result.passed)

    def __str__(self) -> str:
        lines = [
            f"conformance of {self.estimator}: {len(self.results) - len(self.failures)}/{len(self.results)} checks passed"
        ]
        for result in self.results:
            lines.append(f"  {'PASS' if result.passed else 'FAIL'}  {result.check}  ({result.seconds:.2f} s)")
        for result in self.failures:
            lines.append("")
            lines.append(result.message)
        return "\n".join(lines)


def check_estimator(estimator: Any, *, quick: bool = True, raise_on_failure: bool = True) -> ConformanceReport:
    """Run every check in :func:`all_checks` on ``estimator``.

    All checks run, even after a failure, so one call shows everything that
    needs fixing.

    Parameters
    ----------
    estimator : str, Estimator subclass, Estimator instance, or zero-argument factory
        An instance is never reset or run; checks work on its clones.
    quick : bool
        Replay :data:`QUICK_STEPS` steps of the small recording instead of all.
    raise_on_failure : bool
        Raise :class:`ConformanceError` listing every failure (default), or
        just return the report.

    Returns
    -------
    ConformanceReport
    """
    results = []
    for check in _CHECKS:
        started = time.perf_counter()
        try:
            check(estimator, quick=quick)
        except ConformanceError as error:
            results.append(CheckResult(check.__name__, False, str(error), time.perf_counter() - started))
        else:
            results.append(CheckResult(check.__name__, True, "", time.perf_counter() - started))
    report = ConformanceReport(label_of(estimator), tuple(results))
    if raise_on_failure and not report.passed:
        raise ConformanceError(str(report))
    return report


def parametrize_with_checks(estimators: Iterable[Any] | Any, *, quick: bool = True) -> Any:
    """A ``pytest.mark.parametrize`` decorator over every (estimator, check) pair.

    The test receives ``estimator`` (as given: names are resolved when the
    check runs, so a broken plug-in fails its cases instead of the collection)
    and ``check``, a callable to apply to it::

        @parametrize_with_checks(["pf", "ekf"])
        def test_conformance(estimator, check):
            check(estimator)

    Ids read ``<estimator>-<check name>``, e.g. ``pf-check_heading_wrapped``.
    """
    import pytest  # only needed when parametrising, so the package does not depend on pytest

    if isinstance(estimators, (str, type, Estimator)) or not isinstance(estimators, Iterable):
        estimators = [estimators]
    estimators = list(estimators)
    cases, ids = [], []
    for estimator in estimators:
        label = label_of(estimator)
        for check in _CHECKS:
            cases.append((estimator, functools.partial(check, quick=quick)))
            ids.append(f"{label}-{check.__name__}")
    return pytest.mark.parametrize(("estimator", "check"), cases, ids=ids)


__all__: Sequence[str] = (
    "CheckResult",
    "ConformanceError",
    "ConformanceReport",
    "QUICK_STEPS",
    "TRACKING_MEAN_ERROR",
    "all_checks",
    "check_estimator",
    "kit_model",
    "label_of",
    "open_pose",
    "parametrize_with_checks",
    "replay",
    "small_recording",
    "straight_recording",
    "straight_start",
    "tight_prior",
    *(check.__name__ for check in _CHECKS),
)
