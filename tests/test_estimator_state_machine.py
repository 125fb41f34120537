"""The estimator interface under random call sequences (hypothesis stateful testing), on every registered estimator.

Each machine resets, predicts, updates and asks for estimates in an order
hypothesis chooses, mixing good calls with bad ones (NaN, inf, wrong shapes,
wrong types, non-positive ``dt``, negative ranges). Two promises are checked
after every step: a rejected call raises ``ValueError`` and changes no state
(estimate, diagnostics, particles and the generator are as before), and
``estimate()`` is never NaN or inf. Kept quick: a few short sequences per
estimator; the fixed database-free settings make a failure reproducible from
hypothesis's printed example.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from filter_zoo import estimators
from filter_zoo.comparisons.scenarios import SCENARIOS
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior

MODEL = SCENARIOS["tracking"].model()
BEAMS = MODEL.rangefinder.beam_count
MAX_RANGE = MODEL.rangefinder.max_range
NAMES = sorted(estimators.available())
#: Small particle sets keep the machine quick; every other parameter is the default.
PARAMS = {
    "pf": {"particle_count": 200},
    "pf-seed": {"particle_count": 200},
    "amcl": {"min_particles": 100, "max_particles": 400},
}

speeds = st.floats(-0.3, 0.3)
turns = st.floats(-1.5, 1.5)
periods = st.floats(0.02, 0.3)
bad_scalars = st.sampled_from([np.nan, np.inf, -np.inf, "fast", None, [0.1, 0.2], np.array([0.1])])
readings = st.lists(st.one_of(st.floats(0.0, MAX_RANGE), st.just(np.inf)), min_size=BEAMS, max_size=BEAMS).map(np.array)
bad_readings = st.sampled_from(
    [
        np.full(BEAMS, np.nan),
        np.full(BEAMS, -0.5),
        np.ones(BEAMS + 1),
        np.ones((BEAMS, 1)),
        np.array(["1"] * BEAMS),
        np.ones(0),
    ]
)


def _state(estimator: estimators.Estimator) -> tuple:
    estimate = estimator.estimate()
    particles = estimator.particles
    return (
        estimate.mean.copy(),
        estimate.cov.copy(),
        estimator.diagnostics(),
        None if particles is None else (np.array(particles.poses), np.array(particles.weights)),
        estimator.rng.bit_generator.state,
    )


def _same(before: tuple, after: tuple) -> bool:
    mean, cov, diagnostics, particles, rng = before
    return (
        np.array_equal(mean, after[0])
        and np.array_equal(cov, after[1])
        and diagnostics == after[2]
        and (particles is None) == (after[3] is None)
        and (particles is None or all(np.array_equal(a, b) for a, b in zip(particles, after[3])))
        and rng == after[4]
    )


def machine_for(name: str) -> type[RuleBasedStateMachine]:
    class EstimatorMachine(RuleBasedStateMachine):
        @initialize(seed=st.integers(0, 2**32 - 1), uniform=st.booleans())
        def start(self, seed: int, uniform: bool) -> None:
            self.estimator = estimators.make(name, MODEL, **PARAMS.get(name, {}))
            prior = UniformPrior() if uniform else GaussianPrior(np.array([-1.0, -1.0, 0.5]), np.diag([0.04] * 3))
            self.estimator.reset(prior, np.random.default_rng(seed))

        @rule(u=speeds, w=turns, dt=periods)
        def predict(self, u: float, w: float, dt: float) -> None:
            self.estimator.predict(u, w, dt)

        @rule(ranges=readings)
        def update(self, ranges: np.ndarray) -> None:
            self.estimator.update(ranges)

        @rule(which=st.integers(0, 2), bad=bad_scalars)
        def predict_rejected(self, which: int, bad: object) -> None:
            args: list[object] = [0.1, 0.0, 0.1]
            args[which] = bad
            self._rejected(self.estimator.predict, *args)

        @rule(dt=st.floats(-1.0, 0.0))
        def predict_without_time(self, dt: float) -> None:
            self._rejected(self.estimator.predict, 0.1, 0.0, dt)

        @rule(ranges=bad_readings)
        def update_rejected(self, ranges: np.ndarray) -> None:
            self._rejected(self.estimator.update, ranges)

        @rule()
        def reset_rejected(self) -> None:
            self._rejected(self.estimator.reset, "a prior", np.random.default_rng(0))
            self._rejected(self.estimator.reset, UniformPrior(), 42)

        def _rejected(self, call: object, *args: object) -> None:
            before = _state(self.estimator)
            with pytest.raises(ValueError):
                call(*args)  # type: ignore[operator]
            assert _same(before, _state(self.estimator)), "a rejected call changed the state"

        @invariant()
        def estimate_is_finite(self) -> None:
            estimate = self.estimator.estimate()
            assert np.isfinite(estimate.mean).all() and np.isfinite(estimate.cov).all(), estimate

    EstimatorMachine.__name__ = f"Machine_{name}"
    return EstimatorMachine


@pytest.mark.parametrize("name", NAMES)
def test_estimator_interface_state_machine(name: str) -> None:
    machine = machine_for(name)
    machine.TestCase.settings = settings(
        max_examples=4,
        stateful_step_count=12,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    machine.TestCase().runTest()


@pytest.mark.parametrize("name", NAMES)
def test_an_absurd_predict_never_makes_the_estimate_nan(name: str) -> None:
    estimator = estimators.make(name, MODEL, **PARAMS.get(name, {}))
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    with np.errstate(all="ignore"):
        try:
            estimator.predict(0.0, 5.0, 1e308)
        except ValueError:
            pass  # refusing it is as good as undoing it
    estimate = estimator.estimate()
    assert np.isfinite(estimate.mean).all() and np.isfinite(estimate.cov).all()
