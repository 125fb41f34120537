"""``filter-zoo bench``: what the estimators and the simulator cost, measured side by side.

One process, one run, the same inputs for everything that is compared:

1. ``ray_casting``: the estimators' expected-reading computation
   (:meth:`filter_zoo.estimators.model.Model.expected_ranges`, i.e. the compiled
   :meth:`filter_zoo.world.arena.Arena.cast`) against PyBullet's ``rayTestBatch``
   (:meth:`filter_zoo.world.scene.Scene.scan`) on the same uniform valid poses and beams:
   rays per second, their ratio, and the largest disagreement on walls (where
   both are exact up to rounding).
2. ``particle_filter``: one step of ``pf`` (predict + update + resample) for
   1,000, 10,000 and 100,000 particles, with ``resample_threshold=1`` so it
   resamples every step (the worst case); ``t(100k) / t(10k)`` shows how the
   cost grows.
3. ``resampling``: the four schemes of :mod:`filter_zoo.estimators.particle.resampling`
   at 10,000 and 1,000,000 particles against ``rng.choice(N, N, p=w)``.
4. ``gaussian_filters``: EKF and UKF steps (predict + update) with the real
   ray-cast measurement model, the same estimators with a trivial linear
   measurement model of the same dimension, and bare filterpy filters (same
   motion model, no gating, repair or truncation) with the trivial model. The
   issue's 1.5x target is reported both ways: ray-cast over linear in the same
   estimator (what the measurement model costs) and ray-cast estimator over
   bare filterpy (what the model and the shared machinery cost together).
5. ``simulator``: closed-loop :func:`filter_zoo.world.simulation.simulate` steps per second
   with each sensor back end (scene construction included).

Every figure is the median over repeats after a warm-up, timed with
:func:`time.perf_counter`; fast calls are timed in batches long enough for
the clock's resolution. Each is also taken on this process's CPU time
(:func:`time.process_time`), which leaves out the time spent waiting for a
core: on a machine busy with other work (as a shared CI runner or a
parallel test run makes it), the wall time of a millisecond step is mostly
preemption, and the CPU time is the better guide to what an idle machine
gives. Machine, load average and library versions are printed with the
figures; the ratios, comparing runs made moments apart, carry over to other
machines better than the absolute times. Nothing here asserts a time; the
targets are printed as met or missed, on both clocks, for the README.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import platform
import statistics
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from threadpoolctl import threadpool_limits

from filter_zoo.estimators.gaussian.ekf import ExtendedKalman, UnicycleExtendedKalmanFilter
from filter_zoo.estimators.gaussian.ukf import UnscentedKalman, unicycle_transition
from filter_zoo.estimators.model import Model
from filter_zoo.estimators.particle.resampling import RESAMPLERS
from filter_zoo.estimators.particle.sir import ParticleFilter
from filter_zoo.estimators.priors import GaussianPrior
from filter_zoo.world.arena import Arena
from filter_zoo.world.kinematics import unicycle_jacobians
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import simulate

#: Root seed of every input the bench draws.
SEED = 2026
#: Particle counts of the particle-filter section.
PARTICLE_COUNTS = (1_000, 10_000, 100_000)
#: Particle counts of the resampling section.
RESAMPLING_COUNTS = (10_000, 1_000_000)
#: Section names, in the order they are printed.
SECTIONS = ("ray_casting", "particle_filter", "resampling", "gaussian_filters", "simulator")
#: Libraries whose versions are reported (distribution names).
LIBRARIES = ("numpy", "scipy", "filterpy", "pybullet", "numba", "pandas")
#: Initial belief of the tracking runs: the true start with this standard deviation (m, m, rad).
_TRACKING_SPREAD = np.array([0.1, 0.1, 0.1])
#: Offset of the trivial linear measurement model (m): keeps its readings positive.
LINEAR_OFFSET = 10.0
#: Surfaces numbered below this are walls (see :meth:`filter_zoo.world.arena.Arena.cast`).
_FIRST_CYLINDER_SURFACE = 4


# --------------------------------------------------------------------- sizes
def _sizes(quick: bool, repeats: int | None) -> dict[str, int | float]:
    """How much work each section does. ``--quick`` shrinks repeats, rays and durations, never the row labels."""
    sizes: dict[str, int | float] = (
        {
            "repeats": 3,
            "large_repeats": 1,
            "ray_poses": 2_000,
            "pf_steps": 5,
            "gaussian_steps": 10,
            "simulated_seconds": 2.0,
        }
        if quick
        else {
            "repeats": 15,
            "large_repeats": 5,
            "ray_poses": 20_000,
            "pf_steps": 40,
            "gaussian_steps": 150,
            "simulated_seconds": 20.0,
        }
    )
    if repeats is not None:
        if isinstance(repeats, bool) or int(repeats) != repeats or repeats < 1:
            raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
        sizes["repeats"] = int(repeats)
        sizes["large_repeats"] = max(1, int(repeats) // 3)
        sizes["pf_steps"] = max(int(repeats), 2)
        sizes["gaussian_steps"] = max(int(repeats), 2)
    return sizes


# --------------------------------------------------------------------- timing
class Timing(NamedTuple):
    """One figure on two clocks (s): wall time (:func:`time.perf_counter`) and this process's CPU time.

    The wall time is the benchmark's figure. The CPU time
    (:func:`time.process_time`, all threads of the process) leaves out the
    time the process waited for a core, so on a machine busy with other work
    it stays close to what the wall time would be on an idle one.
    """

    wall: float
    cpu: float


def _now() -> Timing:
    return Timing(time.perf_counter(), time.process_time())


def _median(samples: list[Timing]) -> Timing:
    return Timing(statistics.median(t.wall for t in samples), statistics.median(t.cpu for t in samples))


def median_seconds(function: Callable[[], object], repeats: int, warmup: bool = True, budget: float = 2e-3) -> Timing:
    """Median time of one call of ``function`` (s) on both clocks.

    A first call, timed, sizes the batches: calls are timed ``number`` at a
    time so that a batch lasts about ``budget`` seconds (well above the
    clocks' resolution), and ``repeats`` batches are timed. With ``warmup`` the
    first call is discarded (compilation, caches, first allocations); without
    it, it is one of the samples and only ``repeats - 1`` more are taken (for
    calls too slow to repeat in ``--quick``).
    """
    start = _now()
    function()
    end = _now()
    once = Timing(end.wall - start.wall, end.cpu - start.cpu)
    number = max(1, min(1000, int(budget / max(once.wall, 1e-7))))
    samples = [] if warmup else [once]
    calls = range(number)
    while len(samples) < repeats:
        start = _now()
        for _ in calls:
            function()
        end = _now()
        samples.append(Timing((end.wall - start.wall) / number, (end.cpu - start.cpu) / number))
    return _median(samples)


# --------------------------------------------------------------------- machine
def machine_info() -> dict[str, Any]:
    """CPU model, core counts, load average, Python and library versions of this process's machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info: dict[str, Any] = {
        "cpu": cpu,
        "logical_cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }
    for library in LIBRARIES:
        try:
            info[library] = importlib.metadata.version(library)
        except importlib.metadata.PackageNotFoundError:
            info[library] = "not installed"
    return info


# --------------------------------------------------------------------- inputs
def _tracking_recording(seconds: float, seed: int = SEED) -> Recording:
    """A closed-loop run on the analytic sensor (the inputs the filters are timed on)."""
    return simulate(duration=seconds, seed=seed, sensor="analytic")


def _tracking_prior(recording: Recording) -> GaussianPrior:
    return GaussianPrior(recording.poses[0], np.diag(_TRACKING_SPREAD**2))


# --------------------------------------------------------------------- 1. ray casting
def bench_ray_casting(sizes: dict[str, int | float], model: Model) -> dict[str, Any]:
    """Rays per second of :meth:`Model.expected_ranges` and :meth:`Scene.scan` on the same rays."""
    from filter_zoo.world.scene import Scene

    rng = np.random.default_rng(SEED)
    arena, rangefinder = model.arena, model.rangefinder
    poses = arena.sample_valid(int(sizes["ray_poses"]), rng)
    rays = poses.shape[0] * rangefinder.beam_count
    repeats = int(sizes["repeats"])

    analytic = median_seconds(lambda: model.expected_ranges(poses), repeats)
    with Scene(arena, rangefinder) as scene:
        bullet = median_seconds(
            lambda: scene.scan(poses, rangefinder.angles, rangefinder.max_range), max(3, repeats // 3)
        )
        bullet_ranges, bullet_surface = scene.scan(
            poses, rangefinder.angles, rangefinder.max_range, return_surface=True
        )
    analytic_ranges, analytic_surface = arena.cast(
        poses, rangefinder.angles, rangefinder.max_range, return_surface=True
    )

    walls = (
        (analytic_surface == bullet_surface) & (analytic_surface >= 0) & (analytic_surface < _FIRST_CYLINDER_SURFACE)
    )
    cylinders = (analytic_surface == bullet_surface) & (analytic_surface >= _FIRST_CYLINDER_SURFACE)
    wall_difference = float(np.max(np.abs(analytic_ranges[walls] - bullet_ranges[walls]), initial=0.0))
    cylinder_difference = (
        float(np.median(np.abs(analytic_ranges[cylinders] - bullet_ranges[cylinders]))) if cylinders.any() else 0.0
    )
    rows = [
        {
            "caster": caster,
            "rays": rays,
            "median_ms": 1e3 * timing.wall,
            "cpu_ms": 1e3 * timing.cpu,
            "rays_per_s": rays / timing.wall,
            "speedup_vs_rayTestBatch": bullet.wall / timing.wall,
        }
        for caster, timing in (
            ("Model.expected_ranges (Arena.cast, numba)", analytic),
            ("Scene.scan (PyBullet rayTestBatch)", bullet),
        )
    ]
    rows[1]["speedup_vs_rayTestBatch"] = 1.0
    summary = {
        "speedup": bullet.wall / analytic.wall,
        "speedup_cpu": bullet.cpu / analytic.cpu,
        "rays_per_cpu_s": rays / analytic.cpu,
        "max_wall_difference_m": wall_difference,
        "median_cylinder_difference_m": cylinder_difference,
        "surface_agreement": float(np.mean(analytic_surface == bullet_surface)),
    }
    return {"title": "1. Particle ray casting (same poses and beams)", "rows": rows, "summary": summary}


# --------------------------------------------------------------------- 2. particle filter
def time_filter_steps(estimator: Any, recording: Recording, prior: Any, steps: int, warmup: int = 2) -> dict[str, Any]:
    """Median predict, update and step (predict + update) :class:`Timing` of ``estimator`` over ``recording``.

    Also returns ``"updates"``, the number of ``update`` calls made since reset.
    The estimator follows the recording's timeline (reset, first update, then
    predict/update per interval); the first ``warmup`` intervals are not timed.
    The recording is cycled if it is shorter than ``warmup + steps`` intervals
    (the belief then jumps back, which costs the same).
    """
    estimator.reset(prior, np.random.default_rng(SEED))
    estimator.update(recording.ranges[0])
    predicts, updates, totals = [], [], []
    for index in range(warmup + steps):
        k = index % recording.steps
        u, w = recording.odometry[k]
        start = _now()
        estimator.predict(u, w, recording.dt)
        middle = _now()
        estimator.update(recording.ranges[k + 1])
        end = _now()
        if index >= warmup:
            predicts.append(Timing(middle.wall - start.wall, middle.cpu - start.cpu))
            updates.append(Timing(end.wall - middle.wall, end.cpu - middle.cpu))
            totals.append(Timing(end.wall - start.wall, end.cpu - start.cpu))
    return {
        "predict": _median(predicts),
        "update": _median(updates),
        "step": _median(totals),
        "updates": 1 + warmup + steps,
    }


def bench_particle_filter(sizes: dict[str, int | float], model: Model, recording: Recording) -> dict[str, Any]:
    """``pf`` step times with forced resampling for each of :data:`PARTICLE_COUNTS`."""
    rows = []
    for count in PARTICLE_COUNTS:
        # Fewer steps at 100k keep the full bench short; the median is still over many.
        steps = int(sizes["pf_steps"]) if count <= 10_000 else max(3, int(sizes["pf_steps"]) // 2)
        estimator = ParticleFilter(model, particle_count=count, resample_threshold=1.0)
        times = time_filter_steps(estimator, recording, _tracking_prior(recording), steps)
        rows.append(
            {
                "particles": count,
                "predict_ms": 1e3 * times["predict"].wall,
                "update_ms": 1e3 * times["update"].wall,
                "step_ms": 1e3 * times["step"].wall,
                "step_cpu_ms": 1e3 * times["step"].cpu,
                "us_per_particle": 1e6 * times["step"].wall / count,
                "resampled_every_step": bool(estimator.counters["resamples"] == times["updates"]),
            }
        )
    step = {row["particles"]: row for row in rows}
    summary = {
        "step_10k_ms": step[10_000]["step_ms"],
        "growth_100k_over_10k": step[100_000]["step_ms"] / step[10_000]["step_ms"],
        "step_10k_cpu_ms": step[10_000]["step_cpu_ms"],
        "growth_100k_over_10k_cpu": step[100_000]["step_cpu_ms"] / step[10_000]["step_cpu_ms"],
    }
    return {
        "title": "2. Particle-filter step, pf (predict + update + forced resample)",
        "rows": rows,
        "summary": summary,
    }


# --------------------------------------------------------------------- 3. resampling
def _resampling_weights(count: int, rng: np.random.Generator) -> np.ndarray:
    """Weights like a filter's after a scan: log-likelihoods of a spread of errors, normalised."""
    log_weights = -0.5 * rng.chisquare(5, count)
    weights = np.exp(log_weights - log_weights.max())
    return weights / weights.sum()


def bench_resampling(sizes: dict[str, int | float]) -> dict[str, Any]:
    """Each scheme against ``rng.choice(N, N, p=w)`` on the same weights."""
    rows = []
    summary: dict[str, float] = {}
    for count in RESAMPLING_COUNTS:
        # A million-particle draw takes long enough that fewer repeats give a stable median.
        large = count > 10_000
        repeats = int(sizes["large_repeats"]) if large else int(sizes["repeats"])
        warmup = not (large and repeats == 1)
        rng = np.random.default_rng(SEED)
        weights = _resampling_weights(count, rng)
        baseline = median_seconds(lambda: rng.choice(count, count, p=weights), repeats, warmup)
        rows.append(
            {
                "particles": count,
                "scheme": "rng.choice (baseline)",
                "median_ms": 1e3 * baseline.wall,
                "cpu_ms": 1e3 * baseline.cpu,
                "speedup": 1.0,
                "speedup_cpu": 1.0,
            }
        )
        for name, scheme in RESAMPLERS.items():
            timing = median_seconds(lambda scheme=scheme: scheme(weights, rng), repeats, warmup)
            rows.append(
                {
                    "particles": count,
                    "scheme": name,
                    "median_ms": 1e3 * timing.wall,
                    "cpu_ms": 1e3 * timing.cpu,
                    "speedup": baseline.wall / timing.wall,
                    "speedup_cpu": baseline.cpu / timing.cpu,
                }
            )
            summary[f"{name}_speedup_{count}"] = baseline.wall / timing.wall
            summary[f"{name}_speedup_{count}_cpu"] = baseline.cpu / timing.cpu
    return {"title": "3. Resampling schemes vs rng.choice", "rows": rows, "summary": summary}


# --------------------------------------------------------------------- 4. Gaussian filters
class LinearMeasurement:
    """A trivial measurement model with the rangefinder's dimension: ``z = A x + c`` for fixed ``A`` (B, 3).

    Stands in for :class:`~filter_zoo.estimators.gaussian.measurement.RangeMeasurement`
    (same members), so the estimators' own cost can be told from the ray
    caster's. The offset ``c`` (:data:`LINEAR_OFFSET` m) keeps the readings
    positive, as the estimator interface requires of ranges.
    """

    def __init__(self, matrix: np.ndarray, variance: float) -> None:
        self.matrix = np.asarray(matrix, dtype=float)
        self._variance = np.full(self.matrix.shape[0], float(variance))

    @property
    def variance(self) -> np.ndarray:
        """Noise variance of each component, shape (B,)."""
        return self._variance

    def expected(self, states: np.ndarray) -> np.ndarray:
        """``A x + c`` for each state, shape (N, B)."""
        return np.atleast_2d(states) @ self.matrix.T + LINEAR_OFFSET

    def expected_and_jacobian(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A x + c`` (B,) and its Jacobian ``A`` (B, 3)."""
        return self.matrix @ state + LINEAR_OFFSET, self.matrix


def _linear_matrix(beams: int) -> np.ndarray:
    """``beams`` fixed directions in (x, y, theta) space: positions, their diagonals and the heading."""
    directions = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.0]])
    rows = directions[np.arange(beams) % len(directions)]
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def _linear_recording(recording: Recording, matrix: np.ndarray, sigma: float) -> Recording:
    """``recording`` with its scans replaced by ``A x + c + noise`` from the true poses."""
    rng = np.random.default_rng(SEED + 1)
    readings = (
        recording.poses @ matrix.T
        + LINEAR_OFFSET
        + sigma * rng.standard_normal((len(recording.poses), matrix.shape[0]))
    )
    return Recording(
        times=recording.times,
        poses=recording.poses,
        executed=recording.executed,
        odometry=recording.odometry,
        ranges=readings,
        collisions=recording.collisions,
        arena=recording.arena,
        rangefinder=recording.rangefinder,
        odometry_noise=recording.odometry_noise,
        kidnap_step=recording.kidnap_step,
        seed=recording.seed,
    )


def _with_linear_model(estimator_class: type, model: Model, matrix: np.ndarray, variance: float) -> Any:
    """An instance of ``estimator_class`` whose measurement model is :class:`LinearMeasurement`."""
    subclass = type(
        f"Linear{estimator_class.__name__}",
        (estimator_class,),
        {"make_measurement": lambda self: LinearMeasurement(matrix, variance)},
    )
    return subclass(model)


def _bare_filterpy_steps(
    kind: str, model: Model, recording: Recording, matrix: np.ndarray, variance: float, steps: int, warmup: int = 2
) -> Timing:
    """Median predict + update :class:`Timing` of a bare filterpy filter with ``hx(x) = A x + c``.

    Same motion as the estimators (the exact unicycle arc, ``Q = G M G^T``),
    no gating, repair or truncation: filterpy's own cost.
    """
    start = recording.poses[0]
    cov = np.diag(_TRACKING_SPREAD**2)
    R = np.diag(np.full(matrix.shape[0], variance))
    hx = lambda x, *args: matrix @ x + LINEAR_OFFSET  # noqa: E731 - filterpy's hx
    if kind == "ekf":
        kalman = UnicycleExtendedKalmanFilter(dim_x=3, dim_z=matrix.shape[0])
    else:
        points = MerweScaledSigmaPoints(3, alpha=1.0, beta=2.0, kappa=0.0)
        kalman = UnscentedKalmanFilter(
            dim_x=3, dim_z=matrix.shape[0], dt=recording.dt, hx=hx, fx=unicycle_transition, points=points
        )
    kalman.x, kalman.P, kalman.R = start.copy(), cov.copy(), R

    def step(k: int) -> None:
        u, w = recording.odometry[k]
        F, G = unicycle_jacobians(kalman.x, u, w, recording.dt)
        kalman.Q = G @ model.odometry.covariance(u, w) @ G.T
        if kind == "ekf":
            kalman.F = F
            kalman.predict(u=(u, w, recording.dt))
            kalman.update(recording.ranges[k + 1], HJacobian=lambda x: matrix, Hx=hx)
        else:
            kalman.predict(dt=recording.dt, u=u, w=w)
            kalman.update(recording.ranges[k + 1])

    times = []
    for index in range(warmup + steps):
        begin = _now()
        step(index % recording.steps)
        end = _now()
        if index >= warmup:
            times.append(Timing(end.wall - begin.wall, end.cpu - begin.cpu))
    return _median(times)


def bench_gaussian_filters(sizes: dict[str, int | float], model: Model, recording: Recording) -> dict[str, Any]:
    """EKF and UKF steps: ray-cast model, trivial model, bare filterpy with the trivial model."""
    steps = int(sizes["gaussian_steps"])
    variance = model.rangefinder.noise.variance
    matrix = _linear_matrix(model.rangefinder.beam_count)
    linear = _linear_recording(recording, matrix, math.sqrt(variance))
    rows = []
    summary: dict[str, float] = {}
    for kind, estimator_class in (("ekf", ExtendedKalman), ("ukf", UnscentedKalman)):
        ray_cast = time_filter_steps(estimator_class(model), recording, _tracking_prior(recording), steps)["step"]
        trivial = time_filter_steps(
            _with_linear_model(estimator_class, model, matrix, variance), linear, _tracking_prior(recording), steps
        )["step"]
        bare = _bare_filterpy_steps(kind, model, linear, matrix, variance, steps)
        for label, timing in (
            (f"filter-zoo {kind}, ray-cast model", ray_cast),
            (f"filter-zoo {kind}, linear model", trivial),
            (f"bare filterpy {kind.upper()}, linear model", bare),
        ):
            rows.append(
                {
                    "filter": kind,
                    "variant": label,
                    "step_us": 1e6 * timing.wall,
                    "step_cpu_us": 1e6 * timing.cpu,
                    "ratio_to_bare_filterpy": timing.wall / bare.wall,
                    "ratio_to_linear_model": timing.wall / trivial.wall,
                }
            )
        summary[f"{kind}_ray_cast_over_bare_filterpy"] = ray_cast.wall / bare.wall
        summary[f"{kind}_ray_cast_over_linear_model"] = ray_cast.wall / trivial.wall
        summary[f"{kind}_ray_cast_over_bare_filterpy_cpu"] = ray_cast.cpu / bare.cpu
        summary[f"{kind}_ray_cast_over_linear_model_cpu"] = ray_cast.cpu / trivial.cpu
    return {
        "title": "4. Gaussian filters: step (predict + update) by measurement model",
        "rows": rows,
        "summary": summary,
    }


# --------------------------------------------------------------------- 5. simulator
def bench_simulator(sizes: dict[str, int | float]) -> dict[str, Any]:
    """Closed-loop steps per second of :func:`simulate` with each sensor."""
    seconds = float(sizes["simulated_seconds"])
    repeats = max(3, int(sizes["repeats"]) // 3)
    rows = []
    for sensor in ("pybullet", "analytic"):
        steps = simulate(duration=seconds, seed=SEED, sensor=sensor).steps
        timing = median_seconds(lambda sensor=sensor: simulate(duration=seconds, seed=SEED, sensor=sensor), repeats)
        rows.append(
            {
                "sensor": sensor,
                "steps": steps,
                "median_ms": 1e3 * timing.wall,
                "cpu_ms": 1e3 * timing.cpu,
                "steps_per_s": steps / timing.wall,
            }
        )
    summary = {
        "pybullet_steps_per_s": rows[0]["steps_per_s"],
        "analytic_steps_per_s": rows[1]["steps_per_s"],
        "pybullet_steps_per_cpu_s": rows[0]["steps"] / (1e-3 * rows[0]["cpu_ms"]),
        "analytic_steps_per_cpu_s": rows[1]["steps"] / (1e-3 * rows[1]["cpu_ms"]),
    }
    return {
        "title": "5. Closed-loop simulator (simulate, RK4, Braitenberg, scene set-up included)",
        "rows": rows,
        "summary": summary,
    }


# --------------------------------------------------------------------- targets
def _targets(sections: dict[str, Any]) -> list[dict[str, Any]]:
    """Issue 7's targets against the measured figures, on the wall clock and on CPU time."""
    casting = sections["ray_casting"]
    analytic = casting["rows"][0]
    pf = sections["particle_filter"]["summary"]
    resampling = sections["resampling"]["summary"]
    gaussian = sections["gaussian_filters"]["summary"]
    checks = [
        ("ray casting rays/s (one thread)", analytic["rays_per_s"], casting["summary"]["rays_per_cpu_s"], ">=", 25e6),
        (
            "ray casting speed-up vs rayTestBatch",
            casting["summary"]["speedup"],
            casting["summary"]["speedup_cpu"],
            ">=",
            50.0,
        ),
        (
            "ray casting max |wall difference| vs Bullet (m)",
            casting["summary"]["max_wall_difference_m"],
            casting["summary"]["max_wall_difference_m"],
            "<=",
            1e-9,
        ),
        ("pf step at 10k particles (ms)", pf["step_10k_ms"], pf["step_10k_cpu_ms"], "<=", 2.0),
        ("pf step growth 10k -> 100k", pf["growth_100k_over_10k"], pf["growth_100k_over_10k_cpu"], "<=", 11.0),
        (
            "systematic vs rng.choice at 10k",
            resampling["systematic_speedup_10000"],
            resampling["systematic_speedup_10000_cpu"],
            ">=",
            3.0,
        ),
        (
            "systematic vs rng.choice at 1M",
            resampling["systematic_speedup_1000000"],
            resampling["systematic_speedup_1000000_cpu"],
            ">=",
            8.0,
        ),
    ]
    for kind in ("ekf", "ukf"):
        checks += [
            (
                f"{kind} ray-cast / linear model, same estimator",
                gaussian[f"{kind}_ray_cast_over_linear_model"],
                gaussian[f"{kind}_ray_cast_over_linear_model_cpu"],
                "<=",
                1.5,
            ),
            (
                f"{kind} ray-cast model / bare filterpy linear",
                gaussian[f"{kind}_ray_cast_over_bare_filterpy"],
                gaussian[f"{kind}_ray_cast_over_bare_filterpy_cpu"],
                "<=",
                1.5,
            ),
        ]

    def met(value: float, relation: str, bound: float) -> bool:
        return bool(value >= bound if relation == ">=" else value <= bound)

    return [
        {
            "target": name,
            "bound": f"{relation} {bound:g}",
            "measured": wall,
            "met": met(wall, relation, bound),
            "measured_cpu": cpu,
            "met_cpu": met(cpu, relation, bound),
        }
        for name, wall, cpu, relation, bound in checks
    ]


# --------------------------------------------------------------------- entry points
@threadpool_limits.wrap(limits=1)
def run_benchmarks(quick: bool = False, repeats: int | None = None) -> dict[str, Any]:
    """Run all five sections on one thread and return plain data (JSON-serialisable).

    BLAS and OpenMP pools are limited to one thread, as in every trial of a
    sweep (:func:`filter_zoo.comparisons.trials.run_trial`), so the figures are
    one-thread costs and wall and CPU time measure the same work.

    Parameters
    ----------
    quick : bool
        Fewer repeats, rays and simulated seconds (a few seconds in all); the
        same sections, rows and columns.
    repeats : int, optional
        Override the number of timed repeats (and filter steps).

    Returns
    -------
    dict
        ``{"quick", "machine", "sections": {name: {"title", "rows": [dict], "summary": dict}}, "targets": [dict]}``.
    """
    sizes = _sizes(quick, repeats)
    model = Model(arena=Arena())
    recording = _tracking_recording(10.0 if not quick else 2.0)
    sections = {
        "ray_casting": bench_ray_casting(sizes, model),
        "particle_filter": bench_particle_filter(sizes, model, recording),
        "resampling": bench_resampling(sizes),
        "gaussian_filters": bench_gaussian_filters(sizes, model, recording),
        "simulator": bench_simulator(sizes),
    }
    return {
        "quick": bool(quick),
        "sizes": sizes,
        "machine": machine_info(),
        "sections": sections,
        "targets": _targets(sections),
    }


def _format_number(value: float) -> str:
    if not math.isfinite(value) or value == 0:
        return f"{value:g}"
    magnitude = abs(value)
    if magnitude >= 1e6:
        return f"{value:.3e}"
    if magnitude >= 100:
        return f"{value:,.0f}"
    if magnitude >= 1e-3:
        return f"{value:.3g}"
    return f"{value:.2e}"


def format_results(results: dict[str, Any]) -> str:
    """The benchmark as printed: machine, one aligned table per section with its summary, the targets."""
    lines = ["filter-zoo bench" + (" --quick" if results["quick"] else ""), ""]
    machine = results["machine"]
    lines.append(
        f"machine: {machine['cpu']}, {machine['usable_cores']} usable of {machine['logical_cores']} cores, "
        f"load average {machine['load_average_1min']:.2f} (1 min)"
    )
    lines.append(f"  Python {machine['python']}; " + ", ".join(f"{name} {machine[name]}" for name in LIBRARIES))
    formatters = {"rays_per_s": _format_number}
    for name in SECTIONS:
        section = results["sections"][name]
        lines += ["", section["title"]]
        frame = pd.DataFrame(section["rows"])
        lines.append(frame.to_string(index=False, float_format=_format_number, formatters=formatters))
        summary = "; ".join(f"{key} = {_format_number(value)}" for key, value in section["summary"].items())
        lines += textwrap.wrap(summary, width=118, initial_indent="  ", subsequent_indent="  ")
    lines += ["", "Targets (issue 7)"]
    targets = pd.DataFrame(results["targets"])
    for column in ("met", "met_cpu"):
        targets[column] = targets[column].map({True: "met", False: "MISSED"})
    lines.append(targets.to_string(index=False, float_format=_format_number))
    return "\n".join(lines)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Add the ``bench`` options to its sub-command parser."""
    parser.description = (
        "Time ray casting (analytic vs PyBullet rayTestBatch), particle-filter steps, resampling schemes, "
        "EKF/UKF steps by measurement model and the closed-loop simulator, side by side in one process."
    )
    parser.add_argument("--quick", action="store_true", help="few repeats and small inputs (a few seconds); same table")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    parser.add_argument("--repeats", type=_positive_int, help="timed repeats per figure (default 15; 3 with --quick)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def run(args: argparse.Namespace) -> int:
    """Handler of ``filter-zoo bench``: run, print, optionally write JSON. Returns the exit status."""
    json_path = Path(args.json) if getattr(args, "json", None) else None
    if json_path is not None and not json_path.parent.exists():
        raise ValueError(f"--json directory {str(json_path.parent)!r} does not exist")
    results = run_benchmarks(quick=bool(args.quick), repeats=getattr(args, "repeats", None))
    print(format_results(results))
    if json_path is not None:
        json_path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        print(f"\nwrote {json_path}")
    return 0
