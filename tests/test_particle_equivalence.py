"""The particle filters give the same numbers as before their step was compiled.

``tests/data/particle_reference.npz`` holds every step's mean and covariance,
and the final counters, of ``pf``, ``amcl`` and ``pf-seed`` on closed-loop
recordings with the three range noise models (Gaussian, Student-t, the beam
mixture), a tight and a uniform start belief (the uniform one exercises the
wide set, tempering and shedding), resampling at every step, and more
particles than one :data:`~filter_zoo.estimators.models.PARTICLE_BLOCK` (the
blocked motion and scoring). It was written by :func:`reference_runs` on the
code before the speed-up, in the pinned arithmetic of
:mod:`pinned_references` (``python tests/pinned_references.py write
test_particle_equivalence``); the test checks the current code against it to
1e-12 in the same arithmetic, so a faster implementation must consume the
same random stream and compute the same weights, particle for particle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from amcl_configs import AMCL_AS_WRITTEN
from pinned_references import flat_estimate, needs_pinned_arithmetic, pinned_runs_fixture

from filter_zoo.estimators import registry
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.sensors.noise import BeamMixtureNoise, GaussianRangeNoise, OdometryNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.simulation import simulate

REFERENCE = Path(__file__).parent / "data" / "particle_reference.npz"
SEED = 21
SECONDS = 8.0
TOLERANCE = 1e-12
NOISES = {
    "gauss": GaussianRangeNoise(0.05),
    "student": StudentTRangeNoise(0.05, 3.0),
    "mixture": BeamMixtureNoise(),
}
#: What ``pf`` and ``amcl`` are given on top of each case's parameters: the filters as the reference recorded them,
#: without regularisation or progressive correction (not part of the case's key).
PLAIN = {"progressive_ess": 0.0, "regularise": False}
# amcl's reference was written at its defaults of the time, which AMCL_AS_WRITTEN spells; its keys keep
# the names they were written under.
#: (estimator, noise, prior, parameters): the runs of the reference file.
CASES = (
    ("pf", "gauss", "tight", {}),
    ("pf", "gauss", "uniform", {}),
    ("pf", "gauss", "tight", {"particle_count": 20_000, "resample_threshold": 1.0}),
    ("pf", "student", "tight", {"particle_count": 3000}),
    ("pf", "mixture", "tight", {"resample_threshold": 1.0}),
    ("pf", "mixture", "uniform", {"wide_particle_count": 5000}),
    ("amcl", "gauss", "tight", AMCL_AS_WRITTEN),
    ("amcl", "gauss", "uniform", AMCL_AS_WRITTEN),
    ("amcl", "mixture", "tight", AMCL_AS_WRITTEN),
    ("pf-seed", "gauss", "tight", {}),
    ("pf-seed", "gauss", "uniform", {}),
)


def _key(case: tuple) -> str:
    name, noise, prior, params = case
    if name == "amcl":
        params = {key: value for key, value in params.items() if AMCL_AS_WRITTEN.get(key, object()) != value}
    return "-".join([name, noise, prior, *(f"{k}={v}" for k, v in sorted(params.items()))])


def reference_runs() -> dict[str, np.ndarray]:
    """Every case: ``{key: (K + 1, 12) means and covariances}`` and ``{key-counters: (C,)}``."""
    arena = Arena()
    start = arena.sample_valid(1, np.random.default_rng(SEED))[0]
    recording = simulate(duration=SECONDS, seed=SEED, ray_caster="analytic", start=tuple(start))
    intervals = np.diff(recording.times)
    out: dict[str, np.ndarray] = {}
    for case in CASES:
        name, noise, prior_name, params = case
        model = Model(arena=arena, rangefinder=Rangefinder(noise=NOISES[noise]))
        prior = (
            UniformPrior()
            if prior_name == "uniform"
            else GaussianPrior(recording.poses[0], np.diag(np.square([0.1, 0.1, 0.1])))
        )
        estimator = registry.make(name, model, **{**(PLAIN if name in ("pf", "amcl") else {}), **params})
        estimator.reset(prior, np.random.default_rng(SEED + 1))
        estimator.update(recording.ranges[0])
        states = [flat_estimate(estimator)]
        for k in range(recording.steps):
            estimator.predict(float(recording.odometry[k, 0]), float(recording.odometry[k, 1]), float(intervals[k]))
            estimator.update(recording.ranges[k + 1])
            states.append(flat_estimate(estimator))
        out[_key(case)] = np.array(states)
        counters = estimator.diagnostics()
        out[f"{_key(case)}-counters"] = np.array([float(counters[c]) for c in sorted(counters)])
    return out


runs = pinned_runs_fixture("test_particle_equivalence")


@needs_pinned_arithmetic
@pytest.mark.parametrize("case", CASES, ids=_key)
def test_particle_filter_estimates_equal_the_reference(runs: dict[str, np.ndarray], case: tuple) -> None:
    reference = np.load(REFERENCE)
    key = _key(case)
    assert runs[key].shape == reference[key].shape
    np.testing.assert_allclose(runs[key], reference[key], rtol=0, atol=TOLERANCE)
    # Counters, particle counts and the effective sample size (a float, hence the tolerance).
    np.testing.assert_allclose(runs[f"{key}-counters"], reference[f"{key}-counters"], rtol=TOLERANCE, atol=0)


def test_the_reference_runs_exercise_resampling_and_tempering() -> None:
    """The reference is not vacuous: the forced run resampled at every update, the uniform run tempered and converged."""
    reference = np.load(REFERENCE)
    # Sorted counter names: effective_sample_size, particles, resamples[, tempered_updates].
    forced = reference[f"{_key(CASES[2])}-counters"]
    assert forced[1] == 20_000 and forced[2] == reference[_key(CASES[2])].shape[0] == 81
    wide_counters = reference[f"{_key(CASES[1])}-counters"]
    assert wide_counters[1] == 2000 and wide_counters[3] > 0
    # The wide start is far from the tight one's estimate at first and converges onto it by the end.
    wide, tight = reference[_key(CASES[1])], reference[_key(CASES[0])]
    assert np.hypot(*(wide[0, :2] - tight[0, :2])) > 0.2
    assert np.hypot(*(wide[-1, :2] - tight[-1, :2])) < 0.1


@pytest.mark.parametrize("sigma", [0.05, 0.3])
def test_the_fused_arena_likelihood_is_cast_then_score_bit_for_bit(sigma: float) -> None:
    """The beam model's one-pass Gaussian likelihood on the arena equals casting, then the rangefinder's scoring."""
    model = Model(rangefinder=Rangefinder(noise=GaussianRangeNoise(sigma)))
    beam = model.measurement_model
    rng = np.random.default_rng(5)
    odd = [[0, 0, 0], [0, 0, np.pi / 2], [0, 0, -np.pi], [0.5, 0.6, 0.3], [5, 5, 1], [np.nan, 0, 0], [0, np.inf, 0]]
    poses = np.concatenate([model.arena.sample_valid(3000, rng), rng.uniform(-3, 3, (1000, 3)), odd])
    scans = (np.array([1.0, 0.5, np.inf, 3.0, 0.2]), np.zeros(5), np.array([np.nan, 1, 1, 1, 9.0]))
    fused = [beam.log_likelihood(poses, readings) for readings in scans]
    for readings, scored in zip(scans, fused, strict=True):
        two_step = beam._scorer.logpdf(readings, model.arena.cast(poses, beam.beam_angles, beam.range_max))
        np.testing.assert_array_equal(scored, two_step)
    # Not vacuous: finite and spread out for a finite scan, NaN throughout for a NaN reading.
    assert np.isfinite(fused[0][:4000]).all() and np.ptp(fused[0][:3000]) > 10
    assert np.isnan(fused[2]).all()


def test_odometry_noise_draws_u_then_w_from_one_stream() -> None:
    """One generator call: the u noise is the first N standard normals, the w noise the next N."""
    noise = OdometryNoise(0.1, 0.2, 0.01, 0.02)
    noisy_u, noisy_w = noise.sample(0.3, -0.5, np.random.default_rng(8), size=500)
    standard = np.random.default_rng(8).standard_normal(1000)
    std_u, std_w = noise.std(0.3, -0.5)
    np.testing.assert_array_equal(noisy_u, 0.3 + std_u * standard[:500])
    np.testing.assert_array_equal(noisy_w, -0.5 + std_w * standard[500:])
    scalar_u, scalar_w = noise.sample(0.3, -0.5, np.random.default_rng(8))
    assert (scalar_u, scalar_w) == (0.3 + std_u * standard[0], -0.5 + std_w * standard[1])
