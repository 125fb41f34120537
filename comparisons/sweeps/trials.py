"""One trial: one estimator run step by step over one recording of one scenario.

:func:`run_trial` follows the :class:`~filter_zoo.world.recording.Recording` timeline:
``reset(prior, rng)``, ``update(ranges[0])``, then for each step ``k``
``predict(*odometry[k], dt)`` and ``update(ranges[k + 1])``; an estimator
whose ``wants_truth_heading`` attribute is true also gets the robot's true
heading at the start of the step, ``predict(..., truth_heading=poses[k, 2])``
(pf-seed, reproducing the assignment's filter). After every
update it keeps the estimate (mean, covariance) and the estimator's
diagnostics, and it times predict and update separately, in wall time
(``time.perf_counter``) and CPU time (``time.process_time``).

Every per-step array has ``K + 1`` rows aligned with ``recording.times``; the
predict costs of row 0 are NaN (there is no predict before the first update).

:class:`EstimatorConfig` is an estimator choice: a registry name or
``"package.module:ClassName"``, its parameters, and the label that names its
results (``pf[particle_count=2000]``).
"""

from __future__ import annotations

import ast
import inspect
import time
import traceback
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from threadpoolctl import threadpool_limits

from filter_zoo import estimators
from filter_zoo.comparisons.measures.metrics import TrialMetrics, heading_errors, nees, position_errors, trial_metrics
from filter_zoo.world.recording import Recording

if TYPE_CHECKING:
    from filter_zoo.comparisons.scenarios import Scenario

#: Fraction points of the run at which particle sets are kept for figures.
SNAPSHOT_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Most particles kept per snapshot (evenly spaced by index, with their weights): enough to draw a cloud,
#: and a fifth of a trial file's bytes for a particle filter.
SNAPSHOT_PARTICLES = 200


def _parse_value(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _is_registered(name: str) -> bool:
    try:
        estimators.spec(name)
    except ValueError:
        return False
    return True


def _format_value(value: Any) -> str:
    return value if isinstance(value, str) else repr(value)


_NONE = object()


def _defaults(name: str) -> dict[str, Any]:
    """The constructor defaults of estimator ``name`` (``{}`` if its class cannot be loaded)."""
    try:
        cls = estimators.load(name)
        signature = inspect.signature(cls.__init__)
    except Exception:  # an unloadable estimator fails later with its own message
        return {}
    return {
        key: parameter.default
        for key, parameter in signature.parameters.items()
        if key in cls.parameter_names() and parameter.default is not parameter.empty
    }


def _canonical(name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` under the canonical names of estimator ``name``'s class (as given if it cannot be loaded)."""
    try:
        cls = estimators.load(name)
    except ValueError:
        return dict(params)
    return cls.canonical_params(params)


def _same(default: Any, value: Any) -> bool:
    try:
        return default is not _NONE and type(default) is type(value) and bool(default == value)
    except Exception:  # values without a plain equality are never "the default"
        return False


def _spelled(name: str, params: Mapping[str, Any]) -> str:
    inner = ",".join(f"{key}={_format_value(params[key])}" for key in sorted(params))
    return f"{name}[{inner}]" if inner else name


@dataclass(frozen=True)
class EstimatorConfig:
    """An estimator choice: what to build and the label its results are filed under.

    Parameters
    ----------
    name : str
        A registry name (``"pf"``) or ``"package.module:ClassName"``.
    params : mapping
        Keyword parameters for the constructor, stored under the canonical
        names its class's ``canonical_params`` gives (amcl's ROS spellings
        and ``params=FILE`` expanded).
    label : str, optional
        Defaults to ``name`` or ``name[k=v,...]`` with the parameters that
        differ from their defaults; a parameter file given as ``params=FILE``
        appears as ``params=<its file name>`` instead of its values (which
        the spec holds, so a results folder refuses another file of that name).
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"estimator name must be a non-empty string, got {self.name!r}")
        typed = dict(self.params)
        object.__setattr__(self, "params", _canonical(self.name, typed))
        if not self.label:
            defaults = _defaults(self.name)
            named = self.params
            if "params" in typed:  # a parameter file: named by its file name, its values are in the spec
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    named = _canonical(self.name, {key: value for key, value in typed.items() if key != "params"})
            given = {key: value for key, value in named.items() if not _same(defaults.get(key, _NONE), value)}
            if "params" in typed:
                given["params"] = Path(str(typed["params"])).name
            object.__setattr__(self, "label", _spelled(self.name, given))

    @property
    def spec(self) -> str:
        """The canonical spec: every constructor parameter, defaults filled in, sorted by name.

        Two spellings of one estimator (``ekf`` and ``ekf:truncate=True``, or
        parameters in another order) have the same spec, and by default the
        same label (the spec without the parameters left at their default).
        An estimator whose class cannot be loaded keeps its given parameters.
        """
        return _spelled(self.name, {**_defaults(self.name), **self.params})

    @classmethod
    def parse(cls, text: str) -> EstimatorConfig:
        """Parse ``name``, ``name:key=value:key=value`` or ``package.module:Class:key=value``.

        Parameter segments may also be separated by commas within one segment
        (``pf:particle_count=2000,resampler=systematic``). Values are Python
        literals (``ast.literal_eval``), falling back to plain strings.

        Raises
        ------
        ValueError
            Empty text, a parameter without ``=`` or a repeated parameter.
        """
        text = text.strip()
        if not text:
            raise ValueError("estimator spec must not be empty")
        segments = text.split(":")
        name_parts = [segments[0]]
        rest = segments[1:]
        # "package.module:Class" keeps its colon; after a registered name, or from a
        # segment with "=" on, the segments are parameters.
        if rest and "=" not in rest[0] and not _is_registered(segments[0]):
            name_parts.append(rest.pop(0))
        params: dict[str, Any] = {}
        for segment in rest:
            for item in segment.split(","):
                key, equals, value = item.partition("=")
                key = key.strip()
                if not equals or not key.isidentifier():
                    raise ValueError(f"estimator parameter {item!r} in {text!r} must look like name=value")
                if key in params:
                    raise ValueError(f"estimator parameter {key!r} given twice in {text!r}")
                params[key] = _parse_value(value.strip())
        return cls(":".join(name_parts), params)

    def build(self, model: estimators.Model) -> estimators.Estimator:
        """A fresh estimator through :func:`filter_zoo.estimators.make` (unknown name or parameter: ``ValueError``)."""
        return estimators.make(self.name, model, **self.params)

    def check(self, model: estimators.Model) -> None:
        """Build the estimator and reset it once, so bad parameters fail before a sweep starts.

        Estimators validate their parameters in ``reset`` (constructors only
        store them), so a plain ``build`` would accept ``particle_count=-3``
        and every trial would then fail. The throwaway reset uses a uniform
        prior, which every estimator accepts, and a fixed generator. Any other
        exception is left for the trials, which record it with its traceback.

        Raises
        ------
        ValueError
            Naming this estimator's label and what is wrong.
        """
        instance = self.build(model)
        try:
            instance.reset(estimators.UniformPrior(), np.random.default_rng(0))
        except ValueError as error:
            raise ValueError(f"estimator {self.label!r}: {error}") from None
        except Exception:  # a broken estimator is the trials' to record, not a parameter error
            pass

    def to_dict(self) -> dict[str, Any]:
        """``{"name", "params", "label", "spec"}`` for sweep records (parameters must be JSON-friendly)."""
        return {"name": self.name, "params": dict(self.params), "label": self.label, "spec": self.spec}


@dataclass(frozen=True, eq=False)
class TrialResult:
    """Everything one trial produced (see the module docstring for the timeline).

    Attributes
    ----------
    scenario, label : str
    run : int
    status : {"ok", "failed"}
    error : str
        The traceback of a failed trial ("" if ok).
    times : numpy.ndarray, shape (T,)
    true_poses, means : numpy.ndarray, shape (T, 3)
    covs : numpy.ndarray, shape (T, 3, 3)
    predict_wall, predict_cpu, update_wall, update_cpu : numpy.ndarray, shape (T,)
        Seconds per call (predict of row 0 is NaN).
    diagnostics : dict of str to numpy.ndarray, shape (T,)
        Each diagnostic key the estimator reported (cumulative counters such
        as ``gating_rejections`` and ``recoveries``, or sizes such as
        ``particles``), NaN where it did not report it.
    snapshot_steps : numpy.ndarray of int, shape (S,)
    snapshot_poses : numpy.ndarray, shape (S, N, 3)
    snapshot_weights : numpy.ndarray, shape (S, N)
        Particle sets at a few instants (NaN poses / zero weights pad sets
        smaller than ``N``); empty for estimators without particles.
    kidnap_step : int
    info : dict
        Estimator name, parameters, spawn keys and other JSON metadata.
    """

    scenario: str
    label: str
    run: int
    status: str = "ok"
    error: str = ""
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    true_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    means: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    covs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    predict_wall: np.ndarray = field(default_factory=lambda: np.zeros(0))
    predict_cpu: np.ndarray = field(default_factory=lambda: np.zeros(0))
    update_wall: np.ndarray = field(default_factory=lambda: np.zeros(0))
    update_cpu: np.ndarray = field(default_factory=lambda: np.zeros(0))
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    snapshot_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    snapshot_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    snapshot_weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    kidnap_step: int = -1
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the trial ran to the end."""
        return self.status == "ok"

    @property
    def position_errors(self) -> np.ndarray:
        """Position error per step (m), shape (T,)."""
        return position_errors(self.true_poses, self.means)

    @property
    def heading_errors(self) -> np.ndarray:
        """Wrapped heading error per step (rad), shape (T,)."""
        return heading_errors(self.true_poses, self.means)

    @property
    def nees(self) -> np.ndarray:
        """NEES per step, shape (T,)."""
        return nees(self.true_poses, self.means, self.covs)

    def metrics(self, **options: Any) -> TrialMetrics | None:
        """Per-trial metrics (:func:`filter_zoo.comparisons.measures.metrics.trial_metrics`); ``None`` for a failed trial."""
        if not self.ok:
            return None
        return trial_metrics(
            self.times,
            self.true_poses,
            self.means,
            self.covs,
            self.predict_wall,
            self.update_wall,
            self.predict_cpu,
            self.update_cpu,
            **options,
        )

    def same_estimates(self, other: TrialResult) -> bool:
        """Bit-for-bit equality of everything except timings (what determinism promises)."""
        arrays = ("times", "true_poses", "means", "covs", "snapshot_steps", "snapshot_poses", "snapshot_weights")
        return (
            (self.scenario, self.label, self.run, self.status) == (other.scenario, other.label, other.run, other.status)
            and all(np.array_equal(getattr(self, a), getattr(other, a), equal_nan=True) for a in arrays)
            and self.diagnostics.keys() == other.diagnostics.keys()
            and all(np.array_equal(v, other.diagnostics[k], equal_nan=True) for k, v in self.diagnostics.items())
        )


def failed_trial(
    scenario: str, label: str, run: int, error: BaseException | str, info: dict | None = None
) -> TrialResult:
    """A ``status="failed"`` result carrying the traceback of ``error``."""
    text = error if isinstance(error, str) else "".join(traceback.format_exception(error))
    return TrialResult(scenario=scenario, label=label, run=run, status="failed", error=text, info=dict(info or {}))


def snapshot_steps(steps: int, kidnap_step: int = -1) -> np.ndarray:
    """Steps at which particles are kept: :data:`SNAPSHOT_FRACTIONS` of the run, plus just after a kidnap."""
    chosen = {int(round(fraction * steps)) for fraction in SNAPSHOT_FRACTIONS}
    if kidnap_step >= 0:
        chosen.add(min(kidnap_step + 1, steps))
    return np.array(sorted(chosen), dtype=int)


@threadpool_limits.wrap(limits=1)
class TruthFreeScorer:
    """Per-step scores that need no ground truth, for recordings of logs without a truth topic.

    Before each update: the scan's log-likelihood under the estimator's predicted belief
    (:func:`~filter_zoo.comparisons.measures.truth_free.predictive_log_likelihood`) and, for Gaussian
    filters, the NIS of the scan and its degrees of freedom. They are stored as per-step
    diagnostics (``predictive_log_likelihood``, ``nis``, ``nis_dof``). Scoring draws from its
    own fixed-seed generator, so the estimator's random stream is the same with or without it.
    """

    def __init__(self, instance: estimators.Estimator, rows: int) -> None:
        self.instance = instance
        self.gaussian = estimators.get_tags(instance).family == "gaussian"
        self.rng = np.random.default_rng(0)
        self.values = {name: np.full(rows, np.nan) for name in ("predictive_log_likelihood", "nis", "nis_dof")}

    def score(self, row: int, ranges: np.ndarray) -> None:
        """Score step ``row``'s scan ``ranges`` (B,) against the estimator's predicted belief."""
        from filter_zoo.comparisons.measures.truth_free import normalised_innovation_squared, predictive_log_likelihood

        estimate, model = self.instance.estimate(), self.instance.model
        self.values["predictive_log_likelihood"][row] = predictive_log_likelihood(
            model, estimate, self.instance.particles, ranges, self.rng
        )
        if self.gaussian:
            nis, dof = normalised_innovation_squared(model, estimate, ranges)
            self.values["nis"][row], self.values["nis_dof"][row] = nis, dof

    def columns(self) -> dict[str, np.ndarray]:
        """The scores so far, one array per column."""
        return self.values


def replay_calls(instance: Any, recording: Recording) -> Iterator[tuple[int, str, Any, tuple, dict]]:
    """The calls that replay ``recording`` through a reset estimator, in order: ``(row, kind, function, args, kwargs)``.

    ``update(ranges[0])``, then per step ``k`` ``predict(odometry[k], dt_k)``
    and ``update(ranges[k + 1])``; ``row`` is the estimate's row after the
    call, ``kind`` ``"predict"`` or ``"update"``. Ground truth reaches only an
    estimator that asks for it (``pf-seed``'s ``truth_heading``, the
    assignment's ``theta_true``). Trials time each call; the timing pass
    (:mod:`filter_zoo.comparisons.sweeps.timing`) times the whole replay.
    """
    yield 0, "update", instance.update, (recording.ranges[0],), {}
    dts = np.diff(recording.times)  # a log's scans are not evenly spaced
    wants_truth = getattr(instance, "wants_truth_heading", False) and recording.has_truth
    for k in range(recording.steps):
        u, w = recording.odometry[k]
        truth = {"truth_heading": float(recording.poses[k, 2])} if wants_truth else {}
        yield k + 1, "predict", instance.predict, (float(u), float(w), float(dts[k])), truth
        yield k + 1, "update", instance.update, (recording.ranges[k + 1],), {}


#: ``(estimator spec, scenario)`` pairs whose code this process has already run (compiled or loaded kernels).
_WARM: set[tuple[str, str]] = set()
#: Steps of the warm-up replay.
WARM_UP_STEPS = 3


def is_warm(scenario: Scenario, estimator: EstimatorConfig) -> bool:
    """Whether :func:`warm_up` has run ``estimator`` on ``scenario`` in this process."""
    return (estimator.spec, scenario.name) in _WARM


def warm_up(scenario: Scenario, estimator: EstimatorConfig, recording: Recording) -> None:
    """Run a throw-away copy of the estimator over the first steps of ``recording``, once per process.

    numba compiles a kernel (or loads it from its on-disk cache) at its first
    call; without this the first timed step of a fresh process carries that
    cost (hundreds of milliseconds), which then inflates the trial's mean step
    cost. The copy has its own generator, so the trial's random stream is untouched.
    """
    key = (estimator.spec, scenario.name)
    if is_warm(scenario, estimator):
        return
    instance = estimator.build(scenario.model())
    instance.reset(scenario.prior(recording), np.random.default_rng(0))
    for row, _, function, args, kwargs in replay_calls(instance, recording):
        if row > WARM_UP_STEPS:
            break
        function(*args, **kwargs)
    _WARM.add(key)


def run_trial(
    scenario: Scenario,
    estimator: EstimatorConfig,
    recording: Recording,
    seed: int | np.random.SeedSequence,
    run: int = 0,
    info: dict | None = None,
) -> TrialResult:
    """Run ``estimator`` over ``recording`` and keep everything per step.

    Parameters
    ----------
    scenario : comparisons.scenarios.Scenario
        Supplies the model the estimator assumes and its prior.
    estimator : EstimatorConfig
    recording : Recording
        Shared by every estimator of this scenario and run.
    seed : int or numpy.random.SeedSequence
        The estimator's own stream.
    run : int
        Run index, for labelling.
    info : dict, optional
        Extra JSON metadata stored with the result (spawn keys, say).

    Raises
    ------
    Exception
        Whatever the estimator raises; :mod:`filter_zoo.comparisons.sweeps.runner` records it
        as a failed trial.

    Notes
    -----
    The trial runs with BLAS and OpenMP thread pools limited to one thread,
    so step costs compare algorithms rather than thread pools: with several
    workers on a small machine, scipy's OpenBLAS threads otherwise spin
    against each other and a 5x5 ``scipy.linalg.inv`` (which filterpy's EKF
    calls every update) ran orders of magnitude slower than single-threaded.
    """
    instance = estimator.build(scenario.model())
    prior = scenario.prior(recording)
    rng = np.random.default_rng(seed)
    steps = recording.steps
    rows = steps + 1
    means = np.full((rows, 3), np.nan)
    covs = np.full((rows, 3, 3), np.nan)
    timings = {name: np.full(rows, np.nan) for name in ("predict_wall", "predict_cpu", "update_wall", "update_cpu")}
    diagnostics: dict[str, np.ndarray] = {}
    keep = snapshot_steps(steps, recording.kidnap_step)
    snapshots: list[tuple[int, np.ndarray, np.ndarray]] = []

    def record(row: int) -> None:
        estimate = instance.estimate()
        means[row] = estimate.mean
        covs[row] = estimate.cov
        for key, value in instance.diagnostics().items():
            if key not in diagnostics:
                diagnostics[key] = np.full(rows, np.nan)
            diagnostics[key][row] = float(value)
        if row in keep:
            particles = instance.particles
            if particles is not None:
                count = len(particles.weights)
                chosen = np.linspace(0, count - 1, min(count, SNAPSHOT_PARTICLES)).round().astype(int)
                snapshots.append((row, np.asarray(particles.poses)[chosen], np.asarray(particles.weights)[chosen]))

    def timed(row: int, kind: str, call: Any, *args: Any, **keywords: Any) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        call(*args, **keywords)
        timings[f"{kind}_cpu"][row] = time.process_time() - cpu
        timings[f"{kind}_wall"][row] = time.perf_counter() - wall

    warm_up(scenario, estimator, recording)
    instance.reset(prior, rng)
    scores = None if recording.has_truth else TruthFreeScorer(instance, rows)
    for row, kind, function, args, kwargs in replay_calls(instance, recording):
        if kind == "update" and row > 0 and scores is not None:
            scores.score(row, args[0])
        timed(row, kind, function, *args, **kwargs)
        if kind == "update":
            record(row)
    if scores is not None:
        diagnostics.update(scores.columns())

    width = max((len(poses) for _, poses, _ in snapshots), default=0)
    snapshot_poses = np.full((len(snapshots), width, 3), np.nan)
    snapshot_weights = np.zeros((len(snapshots), width))
    for index, (_, poses, weights) in enumerate(snapshots):
        snapshot_poses[index, : len(poses)] = poses
        snapshot_weights[index, : len(weights)] = weights
    details = {
        "estimator": estimator.name,
        "params": dict(estimator.params),
        "spec": estimator.spec,
        "class": f"{type(instance).__module__}:{type(instance).__qualname__}",
        **dict(info or {}),
    }
    return TrialResult(
        scenario=scenario.name,
        label=estimator.label,
        run=int(run),
        times=np.array(recording.times),
        true_poses=np.array(recording.poses),
        means=means,
        covs=covs,
        diagnostics=diagnostics,
        snapshot_steps=np.array([row for row, _, _ in snapshots], dtype=int),
        snapshot_poses=snapshot_poses,
        snapshot_weights=snapshot_weights,
        kidnap_step=recording.kidnap_step,
        info=details,
        predict_wall=timings["predict_wall"],
        predict_cpu=timings["predict_cpu"],
        update_wall=timings["update_wall"],
        update_cpu=timings["update_cpu"],
    )


def split_estimators(text: str) -> list[EstimatorConfig]:
    """Parse a comma-separated estimator list: ``name``, ``name:key=value,key=value``, ``module:Class``, ...

    A token with ``=`` but no ``:`` before it continues the previous spec's parameters.
    """
    specs: list[str] = []
    for token in (part.strip() for part in text.split(",")):
        if not token:
            raise ValueError(f"empty estimator in {text!r}")
        if specs and "=" in token and ":" not in token.split("=", 1)[0]:
            specs[-1] = f"{specs[-1]},{token}"
        else:
            specs.append(token)
    return [EstimatorConfig.parse(spec) for spec in specs]
