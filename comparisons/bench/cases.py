"""The benchmark cases of ``filter-zoo bench``, one function each, in the order they print.

1. ``ray_casting``: the estimators' expected-reading computation
   (:meth:`filter_zoo.estimators.models.model.Model.expected_ranges`, i.e. the compiled
   :meth:`filter_zoo.world.maps.arena.Arena.cast`) against PyBullet's ``rayTestBatch``
   (:meth:`filter_zoo.world.scenes.bullet.Scene.scan`) on the same uniform valid poses and beams:
   rays per second, their ratio, and the largest disagreement on walls (where
   both are exact up to rounding).
2. ``particle_filter``: one step of ``pf`` (predict + update + resample) for
   1,000, 10,000 and 100,000 particles, with ``resample_threshold=1`` so it
   resamples every step (the worst case); ``t(100k) / t(10k)`` shows how the
   cost grows. The counts are timed in interleaved rounds, so load changes
   on a shared machine fall on all of them.
3. ``resampling``: the four schemes of :mod:`filter_zoo.estimators.particle.resampling`
   at 10,000 and 1,000,000 particles against ``rng.choice(N, N, p=w)``.
4. ``gaussian_filters``: EKF and UKF steps (predict + update) with the real
   ray-cast measurement model, the same estimators with a trivial linear
   measurement model of the same dimension (:mod:`.linear`), and bare filterpy
   filters (same motion model, no gating, repair or truncation) with the
   trivial model. The 1.5x target is reported both ways: ray-cast over linear
   in the same estimator (what the measurement model costs) and ray-cast
   estimator over bare filterpy (what the model and the shared machinery cost
   together).
5. ``gaussian_split``: each Gaussian filter's step (EKF, UKF, CKF, EnKF, ray-cast
   model) split into filterpy's algebra, the process noise, the measurement
   model and the safety layer (:mod:`filter_zoo.comparisons.measures.cost_split`).
6. ``simulator``: closed-loop :func:`filter_zoo.world.simulation.simulate` steps per second
   with each sensor back end (scene construction included).
7. ``sweep_scaling``: the sweeps of :data:`.sweeps.SWEEPS` with 1 and 2 workers:
   wall and CPU time, speed-up, trials per minute, and the serial run's
   per-trial breakdown; then the default report's sweep (one run per
   scenario) on 2 workers, for its trials per minute (:mod:`.sweeps`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from filter_zoo.comparisons.bench.harness import (
    SEED,
    BenchInputs,
    bench_case,
    clock_columns,
    median_seconds,
    time_filter_steps,
)
from filter_zoo.comparisons.bench.linear import (
    bare_filterpy_steps,
    linear_matrix,
    linear_recording,
    with_linear_model,
)
from filter_zoo.comparisons.bench.sweeps import (
    SWEEPS,
    default_report_sweep,
    run_timed,
    serial_breakdown,
    worker_start_up,
)
from filter_zoo.comparisons.measures.cost_split import split_rows
from filter_zoo.estimators.gaussian.ekf import ExtendedKalman
from filter_zoo.estimators.gaussian.ukf import UnscentedKalman
from filter_zoo.estimators.particle.resampling import RESAMPLERS
from filter_zoo.estimators.particle.sir import ParticleFilter
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.simulation import simulate

#: Particle counts of the particle-filter case.
PARTICLE_COUNTS = (1_000, 10_000, 100_000)
#: Particle counts of the resampling case.
RESAMPLING_COUNTS = (10_000, 1_000_000)
#: Surfaces numbered below this are walls (see :meth:`filter_zoo.world.maps.arena.Arena.cast`).
_FIRST_CYLINDER_SURFACE = 4


# --------------------------------------------------------------------- 1. ray casting
@bench_case("ray_casting")
def ray_casting(inputs: BenchInputs) -> dict[str, Any]:
    """Rays per second of :meth:`Model.expected_ranges` and :meth:`Scene.scan` on the same rays."""
    sizes, model = inputs.sizes, inputs.model
    from filter_zoo.world.scenes.bullet import Scene

    rng = np.random.default_rng(SEED)
    arena, rangefinder = model.arena, model.rangefinder
    if not isinstance(arena, Arena):
        raise ValueError(
            f"the ray-casting case compares the arena's caster with PyBullet's, not a {type(arena).__name__}'s"
        )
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


#: Rounds of the particle-filter case: every particle count is timed once per round.
PARTICLE_ROUNDS = 3


@bench_case("particle_filter")
def particle_filter(inputs: BenchInputs) -> dict[str, Any]:
    """``pf`` step times with forced resampling for each of :data:`PARTICLE_COUNTS`.

    The counts are timed in turn, :data:`PARTICLE_ROUNDS` times over (a share
    of the steps each time), so that a change in the machine's load during
    the run falls on every count alike. Each figure is the median over
    rounds of a round's median step; the growth ``t(100k) / t(10k)`` is the
    median over rounds of the ratio within a round.
    """
    sizes, model, recording = inputs.sizes, inputs.model, inputs.recording
    rounds: dict[int, list[dict[str, Any]]] = {count: [] for count in PARTICLE_COUNTS}
    resampled = dict.fromkeys(PARTICLE_COUNTS, True)
    for _ in range(PARTICLE_ROUNDS):
        for count in PARTICLE_COUNTS:
            # Fewer steps at 100k keep the full bench short; the median is still over many.
            steps = int(sizes["pf_steps"]) if count <= 10_000 else max(3, int(sizes["pf_steps"]) // 2)
            estimator = ParticleFilter(model, particle_count=count, resample_threshold=1.0)
            times = time_filter_steps(estimator, recording, inputs.prior(), max(2, -(-steps // PARTICLE_ROUNDS)))
            rounds[count].append(times)
            resampled[count] = resampled[count] and bool(estimator.counters["resamples"] == times["updates"])

    def over_rounds(count: int, part: str, clock: str) -> float:
        return float(np.median([getattr(times[part], clock) for times in rounds[count]]))

    def growth(clock: str) -> float:
        return float(
            np.median(
                [
                    getattr(large["step"], clock) / getattr(small["step"], clock)
                    for small, large in zip(rounds[10_000], rounds[100_000], strict=True)
                ]
            )
        )

    rows = [
        {
            "particles": count,
            "predict_ms": 1e3 * over_rounds(count, "predict", "wall"),
            "update_ms": 1e3 * over_rounds(count, "update", "wall"),
            "step_ms": 1e3 * over_rounds(count, "step", "wall"),
            "step_cpu_ms": 1e3 * over_rounds(count, "step", "cpu"),
            "us_per_particle": 1e6 * over_rounds(count, "step", "wall") / count,
            "resampled_every_step": resampled[count],
        }
        for count in PARTICLE_COUNTS
    ]
    step = {row["particles"]: row for row in rows}
    summary = {
        "step_10k_ms": step[10_000]["step_ms"],
        "growth_100k_over_10k": growth("wall"),
        "step_10k_cpu_ms": step[10_000]["step_cpu_ms"],
        "growth_100k_over_10k_cpu": growth("cpu"),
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


@bench_case("resampling")
def resampling(inputs: BenchInputs) -> dict[str, Any]:
    """Each scheme against ``rng.choice(N, N, p=w)`` on the same weights."""
    sizes = inputs.sizes
    rows = []
    summary: dict[str, float] = {}
    for count in RESAMPLING_COUNTS:
        # A million-particle draw takes long enough that fewer repeats give a stable median.
        large = count > 10_000
        repeats = int(sizes["large_repeats"]) if large else int(sizes["repeats"])
        warmup = not (large and repeats == 1)
        rng = np.random.default_rng(SEED)
        weights = _resampling_weights(count, rng)

        def baseline_draw(count: int = count, weights: np.ndarray = weights) -> object:
            return rng.choice(count, count, p=weights)

        baseline = median_seconds(baseline_draw, repeats, warmup)
        timings = {"rng.choice (baseline)": baseline}
        for name, scheme in RESAMPLERS.items():

            def draw(scheme: Any = scheme, weights: np.ndarray = weights) -> object:
                return scheme(weights, rng)

            timings[name] = median_seconds(draw, repeats, warmup)
        for name, timing in timings.items():
            speedup, speedup_cpu = baseline.wall / timing.wall, baseline.cpu / timing.cpu
            row = {"particles": count, "scheme": name, **clock_columns(timing, 1e3, "median_ms", "cpu_ms")}
            rows.append({**row, "speedup": speedup, "speedup_cpu": speedup_cpu})
            if name in RESAMPLERS:
                summary[f"{name}_speedup_{count}"] = speedup
                summary[f"{name}_speedup_{count}_cpu"] = speedup_cpu
    return {"title": "3. Resampling schemes vs rng.choice", "rows": rows, "summary": summary}


@bench_case("gaussian_filters")
def gaussian_filters(inputs: BenchInputs) -> dict[str, Any]:
    """EKF and UKF steps: ray-cast model, trivial model, bare filterpy with the trivial model."""
    sizes, model, recording = inputs.sizes, inputs.model, inputs.recording
    steps = int(sizes["gaussian_steps"])
    variance = float(model.rangefinder.noise.variance)
    matrix = linear_matrix(model.rangefinder.beam_count)
    linear = linear_recording(recording, matrix, math.sqrt(variance))
    rows = []
    summary: dict[str, float] = {}
    for kind, estimator_class in (("ekf", ExtendedKalman), ("ukf", UnscentedKalman)):
        ray_cast = time_filter_steps(estimator_class(model), recording, inputs.prior(), steps)["step"]
        trivial = time_filter_steps(
            with_linear_model(estimator_class, model, matrix, variance), linear, inputs.prior(), steps
        )["step"]
        bare = bare_filterpy_steps(kind, model, linear, matrix, variance, steps)
        for label, timing in (
            (f"filter-zoo {kind}, ray-cast model", ray_cast),
            (f"filter-zoo {kind}, linear model", trivial),
            (f"bare filterpy {kind.upper()}, linear model", bare),
        ):
            rows.append(
                {
                    "filter": kind,
                    "variant": label,
                    **clock_columns(timing, 1e6, "step_us", "step_cpu_us"),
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


# --------------------------------------------------------------------- 5. Gaussian split
@bench_case("gaussian_split")
def gaussian_split(inputs: BenchInputs) -> dict[str, Any]:
    """Mean step of each Gaussian filter by part: filterpy, process noise, measurement model, safety layer."""
    steps = int(inputs.sizes["gaussian_steps"])
    rows = split_rows(inputs.model, inputs.recording, inputs.prior(), steps)
    summary = {f"{row['filter']}_safety_share_cpu": row["safety_share_cpu"] for row in rows}
    return {
        "title": "5. Gaussian filters: mean step split into filterpy, process noise, measurement model, safety layer",
        "rows": rows,
        "summary": summary,
    }


# --------------------------------------------------------------------- 6. simulator
@bench_case("simulator")
def simulator(inputs: BenchInputs) -> dict[str, Any]:
    """Closed-loop steps per second of :func:`simulate` with each sensor."""
    sizes = inputs.sizes
    seconds = float(sizes["simulated_seconds"])
    repeats = max(3, int(sizes["repeats"]) // 3)
    rows: list[dict[str, Any]] = []
    per_wall_s, per_cpu_s = {}, {}
    for sensor in ("pybullet", "analytic"):
        steps = simulate(duration=seconds, seed=SEED, ray_caster=sensor).steps

        def run(sensor: str = sensor) -> object:
            return simulate(duration=seconds, seed=SEED, ray_caster=sensor)

        timing = median_seconds(run, repeats)
        per_wall_s[f"{sensor}_steps_per_s"] = steps / timing.wall
        per_cpu_s[f"{sensor}_steps_per_cpu_s"] = steps / timing.cpu
        row = {"sensor": sensor, "steps": steps, **clock_columns(timing, 1e3, "median_ms", "cpu_ms")}
        rows.append({**row, "steps_per_s": steps / timing.wall})
    summary = {**per_wall_s, **per_cpu_s}
    return {
        "title": "6. Closed-loop simulator (simulate, RK4, Braitenberg, scene set-up included)",
        "rows": rows,
        "summary": summary,
    }


# --------------------------------------------------------------------- 7. sweep scaling
@bench_case("sweep_scaling")
def sweep_scaling(inputs: BenchInputs) -> dict[str, Any]:
    """Each sweep of :data:`SWEEPS` with 1 and 2 workers, and the serial run's per-trial CPU breakdown."""
    quick = inputs.sizes["repeats"] < 15
    rows = []
    summary: dict[str, float] = {}
    for label in SWEEPS:
        key = label.split(" ", 1)[0]
        trials, serial, parts = serial_breakdown(label, quick)
        _, parallel = run_timed(label, 2, quick)
        for workers, timing in ((1, serial), (2, parallel)):
            rows.append(
                {
                    "sweep": label,
                    "workers": workers,
                    "trials": trials,
                    "wall_s": timing.wall,
                    "cpu_s": timing.cpu,
                    "trials_per_min": 60 * trials / timing.wall,
                    "speedup": serial.wall / timing.wall,
                }
            )
        summary[f"speedup_{key}"] = serial.wall / parallel.wall
        # What two idle cores could give at most: the 2-worker run's CPU work split evenly, no waiting.
        summary[f"speedup_{key}_cpu"] = 2 * serial.cpu / parallel.cpu
        summary[f"trials_per_min_{key}"] = 60 * trials / parallel.wall
        summary[f"trials_per_min_{key}_cpu"] = 60 * trials / (parallel.cpu / 2)
        for part, seconds in parts.items():
            summary[f"{key}_{part}_cpu_ms_per_trial"] = 1e3 * seconds / trials
        accounted = sum(parts.values())
        summary[f"{key}_other_cpu_ms_per_trial"] = max(0.0, 1e3 * (serial.cpu - accounted) / trials)
    # The default report's sweep on 2 workers, in the summary: it has no 1-worker run to be a speed-up row.
    trials, report = default_report_sweep(2, quick)
    summary["default_report_trials"] = float(trials)
    summary["default_report_wall_s"] = report.wall
    summary["trials_per_min_default_report"] = 60 * trials / report.wall
    summary["trials_per_min_default_report_cpu"] = 60 * trials / (report.cpu / 2)
    summary.update(worker_start_up(2))
    return {
        "title": "7. Sweep scaling: 1 and 2 workers (CPU includes the workers); per-trial CPU breakdown of the serial run",
        "rows": rows,
        "summary": summary,
    }
