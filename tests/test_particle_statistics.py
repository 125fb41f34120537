"""Success rates of the particle filters over seeded simulated runs (the issue's "done when" figures).

Scenario: the default world (4 m arena, one cylinder, five beams with 5 cm
Gaussian noise, 10 % odometry noise), Braitenberg controller, 60 s at 10 Hz,
analytic ray caster (the same geometry PyBullet casts, much faster). Each
filter assumes the true noise models. A run succeeds when the position error
of the estimate after the last scan is below 0.2 m.

* Convergence: from a uniform prior (global localisation).
* Kidnap: the classic kidnapped-robot sequence. Global localisation from a
  uniform prior, then at t = 30 s the robot is teleported to a uniform random
  valid pose without telling the odometry; success is being found again by
  the end of the run (30 s later). The slow test also prints the rates when
  the start is known instead (Gaussian prior, 0.1 m / 0.1 rad); measured
  over the 50 seeds, amcl relocalised in 46/50 runs after global
  localisation and 40/50 from a known start (pf: 20/50 and 5/50, pf-seed
  2/50, from the uniform prior).

The default-run tests use a few seeds and a one-sided binomial test at the
1 % level against the claimed rate; the slow ones (``-m slow``) run 50
seeds per filter and require the claimed fraction itself. They took 13 min
wall time on the shared 2-core machine (about 6 min of one core unloaded).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from filter_zoo.estimators import GaussianPrior, Model, UniformPrior, make
from filter_zoo.estimators.pytest_plugin import assert_success_rate
from filter_zoo.world.recording import Recording
from filter_zoo.world.simulation import Kidnap, simulate

SUCCESS_RADIUS = 0.2
KIDNAP_TIME = 30.0
KNOWN_START = GaussianPrior([0.0, 0.0, 0.0], np.diag([0.1**2, 0.1**2, 0.1**2]))


@functools.cache
def _recording(seed: int, kidnap: bool) -> Recording:
    return simulate(seed=seed, sensor="analytic", kidnap=Kidnap(KIDNAP_TIME) if kidnap else None)


def position_errors(name: str, recording: Recording, prior, seed: int, **params) -> np.ndarray:
    """Run one filter through a recording (its timeline) and return the position error after each step (K,)."""
    model = Model(recording.arena, recording.rangefinder, recording.odometry_noise)
    estimator = make(name, model, **params)
    estimator.reset(prior, np.random.default_rng(10_000 + seed))
    estimator.update(recording.ranges[0])
    errors = np.empty(recording.steps)
    for k in range(recording.steps):
        estimator.predict(*recording.odometry[k], recording.dt)
        estimator.update(recording.ranges[k + 1])
        errors[k] = np.hypot(*(estimator.estimate().mean[:2] - recording.poses[k + 1, :2]))
    return errors


def success_flags(name: str, seeds, kidnap: bool, prior=None) -> np.ndarray:
    prior = UniformPrior() if prior is None else prior
    return np.array(
        [position_errors(name, _recording(seed, kidnap), prior, seed)[-1] < SUCCESS_RADIUS for seed in seeds]
    )


def _report(label: str, flags: np.ndarray) -> None:
    print(f"{label}: {int(flags.sum())}/{flags.size} = {flags.mean():.0%} of runs below {SUCCESS_RADIUS} m at the end")


def test_kidnap_recording_really_teleports():
    recording = _recording(0, True)
    step = recording.kidnap_step
    assert step == int(round(KIDNAP_TIME / recording.dt)) - 1
    jump = np.hypot(*(recording.poses[step + 1, :2] - recording.poses[step, :2]))
    assert jump > 0.1  # far more than one control step's 2 cm


def test_pf_converges_from_uniform_prior_quick():
    flags = success_flags("pf", range(10), kidnap=False)
    _report("pf convergence (quick)", flags)
    # H0: rate >= 0.9; with 10 runs this fails on 5 or fewer successes (p < 0.01).
    assert_success_rate(flags, at_least=0.9, alpha=0.01)


def test_amcl_relocalises_after_kidnap_quick():
    flags = success_flags("amcl", range(6), kidnap=True)
    _report("amcl kidnap (quick)", flags)
    # H0: rate >= 0.8; with 6 runs this fails on 1 or fewer successes (p < 0.01).
    assert_success_rate(flags, at_least=0.8, alpha=0.01)


def test_pf_tracks_known_start_without_kidnap_quick():
    # Tracking from a known start must not lose the robot: every one of 5 runs ends within 0.2 m.
    flags = np.array(
        [position_errors("pf", _recording(seed, False), KNOWN_START, seed)[-1] < SUCCESS_RADIUS for seed in range(5)]
    )
    assert flags.all(), flags


@pytest.mark.slow
def test_pf_converges_from_uniform_prior_in_90_percent_of_50_runs():
    flags = {name: success_flags(name, range(50), kidnap=False) for name in ("pf-seed", "pf", "amcl")}
    for name, values in flags.items():
        _report(f"{name} convergence from uniform prior", values)
    assert_success_rate(flags["pf"], at_least=0.9, alpha=1.0)


@pytest.mark.slow
def test_amcl_relocalises_after_kidnap_in_80_percent_of_50_runs():
    flags = {name: success_flags(name, range(50), kidnap=True) for name in ("pf-seed", "pf", "amcl")}
    for name, values in flags.items():
        _report(f"{name} after kidnap", values)
    for name in ("pf", "amcl"):
        _report(f"{name} after kidnap, known start", success_flags(name, range(50), kidnap=True, prior=KNOWN_START))
    assert_success_rate(flags["amcl"], at_least=0.8, alpha=1.0)
