"""The Gaussian filters give the same numbers as before their safety layer was compiled.

``tests/data/gaussian_reference.npz`` holds every step's mean and covariance,
and the final counters, of the EKF, UKF, CKF and EnKF on a few closed-loop
recordings from three kinds of start belief (tight, wide and the uniform prior
of global localisation: the wide ones exercise gating, the continuity probes,
censoring and truncation). It was written by :func:`reference_runs` on the
code before the speed-up, in the pinned arithmetic of
:mod:`pinned_references` (``python tests/pinned_references.py write
test_perf_equivalence``); the test checks the current code against it to
1e-12 in the same arithmetic, so a faster implementation must be the same
algorithm, beam for beam.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pinned_references import flat_estimate, needs_pinned_arithmetic, pinned_runs_fixture

from filter_zoo.estimators.gaussian.ckf import CubatureKalman
from filter_zoo.estimators.gaussian.ekf import ExtendedKalman
from filter_zoo.estimators.gaussian.enkf import EnsembleKalman
from filter_zoo.estimators.gaussian.safety import BeliefWatch
from filter_zoo.estimators.gaussian.ukf import UnscentedKalman
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.simulation import simulate

REFERENCE = Path(__file__).parent / "data" / "gaussian_reference.npz"
FILTERS = {"ekf": ExtendedKalman, "ukf": UnscentedKalman, "ckf": CubatureKalman, "enkf": EnsembleKalman}
#: Recording seeds (each also draws its start pose) and the length of each run (s).
SEEDS = (11, 12)
SECONDS = 20.0
#: Start beliefs: standard deviations (m, m, rad) about the true start, or None for the uniform prior.
SPREADS = {"tight": (0.1, 0.1, 0.1), "wide": (0.6, 0.6, 0.8), "uniform": None}
TOLERANCE = 1e-12


def reference_runs() -> dict[str, np.ndarray]:
    """Every filter on every recording and start: ``{key: (K + 1, 12) means and covariances}`` and counters."""
    arena = Arena()
    model = Model(arena=arena)
    out: dict[str, np.ndarray] = {}
    for seed in SEEDS:
        start = arena.sample_valid(1, np.random.default_rng(seed))[0]
        recording = simulate(duration=SECONDS, seed=seed, ray_caster="analytic", start=tuple(start))
        for spread_name, spread in SPREADS.items():
            prior = UniformPrior() if spread is None else GaussianPrior(recording.poses[0], np.diag(np.square(spread)))
            for name, estimator_class in FILTERS.items():
                for after_predict in (False, True):
                    estimator = estimator_class(model, truncate_after_predict=after_predict)
                    estimator.reset(prior, np.random.default_rng(seed + 100))
                    estimator.update(recording.ranges[0])
                    states = [flat_estimate(estimator)]
                    for k in range(recording.steps):
                        estimator.predict(*recording.odometry[k], recording.dt)
                        estimator.update(recording.ranges[k + 1])
                        states.append(flat_estimate(estimator))
                    key = f"{name}-{seed}-{spread_name}-{int(after_predict)}"
                    out[key] = np.array(states)
                    counters = estimator.diagnostics()
                    # Counters added after the reference was recorded are not in it (and are checked elsewhere):
                    # truncation_unavailable is 0 on the arena.
                    assert counters.pop("truncation_unavailable", 0) == 0
                    for watched in BeliefWatch.COUNTERS:  # the belief watch's counts, tested in test_real_logs.py
                        counters.pop(watched, None)
                    out[f"{key}-counters"] = np.array([float(counters[c]) for c in sorted(counters)])
    return out


runs = pinned_runs_fixture("test_perf_equivalence")


@needs_pinned_arithmetic
@pytest.mark.parametrize("name", FILTERS)
def test_filters_reproduce_the_reference_to_1e_12(name: str, runs: dict[str, np.ndarray]) -> None:
    reference = np.load(REFERENCE)
    keys = [key for key in reference.files if key.startswith(f"{name}-")]
    assert len(keys) == 2 * len(SEEDS) * len(SPREADS) * 2
    for key in keys:
        np.testing.assert_allclose(runs[key], reference[key], rtol=0, atol=TOLERANCE, err_msg=key)


def test_the_reference_exercises_every_safety_rule() -> None:
    """The recordings reach gating, the continuity probes, censoring and truncation (else the pin is weak)."""
    reference = np.load(REFERENCE)
    # Counters exist from reset on; their sorted names give the order reference_runs stored them in.
    estimator = ExtendedKalman(Model(arena=Arena()))
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    skipped = {"truncation_unavailable", *BeliefWatch.COUNTERS}
    order = sorted(name for name in estimator.diagnostics() if name not in skipped)
    totals = sum(reference[key] for key in reference.files if key.endswith("-counters"))
    counted = dict(zip(order, totals, strict=True))
    for counter in ("gating_rejections", "beams_discontinuous", "beams_near_max_range", "truncations"):
        assert counted[counter] > 0, counter


# ----------------------------------------------------------------- compiled particle kernels
def test_move_particles_is_unicycle_step_bit_for_bit() -> None:
    from filter_zoo.estimators.models import move_particles
    from filter_zoo.estimators.particle.base import POSITION_LIMIT
    from filter_zoo.world.kinematics import unicycle_step

    rng = np.random.default_rng(5)
    poses = rng.normal(size=(2_000, 3)) * [1.0, 1.0, 3.0]
    u, w = rng.normal(size=2_000), 3 * rng.normal(size=2_000)
    w[:20] = 0.0  # the removable singularity of sinc
    moved, finite = move_particles(poses, u, w, 0.1, POSITION_LIMIT)
    np.testing.assert_array_equal(moved, unicycle_step(poses, u, w, 0.1))
    assert finite
    u[7] = 1e308  # an absurd step: overflows to inf, flagged
    assert not move_particles(poses, u, w, 0.1, POSITION_LIMIT)[1]


def test_position_spread_matches_the_weighted_moments() -> None:
    from filter_zoo.estimators.particle.sir import position_spread
    from filter_zoo.estimators.statistics import weighted_pose_moments

    rng = np.random.default_rng(6)
    poses = rng.normal(size=(3_000, 3))
    weights = rng.random(3_000)
    weights /= weights.sum()
    _, cov = weighted_pose_moments(poses, weights)
    assert position_spread(poses, weights) == pytest.approx(np.sqrt(cov[0, 0] + cov[1, 1]), rel=1e-12)
