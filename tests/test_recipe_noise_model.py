"""The README's recipe "Add a noise model", followed from outside the package.

The test module defines a Laplace range noise itself, as a user's module would,
and never edits filter_zoo: one class statement must make it readable in a
scenario file, storable in a recording, known to the Cramer-Rao bound and
usable by a particle filter and a Gaussian filter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import integrate

from filter_zoo.comparisons.measures import bound
from filter_zoo.comparisons.scenarios import Scenario, load_scenario, scenario_from_dict
from filter_zoo.comparisons.sweeps.trials import EstimatorConfig, run_trial
from filter_zoo.estimators.gaussian.measurement import noise_variance
from filter_zoo.world.config import from_dict, to_dict
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.recording import Recording
from filter_zoo.world.sensors.noise import RANGE_NOISES, GaussianRangeNoise, RangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder
from filter_zoo.world.validation import require_positive


# --------------------------------------------------------------------- the recipe: one class
@dataclass(frozen=True)
class LaplaceRangeNoise(RangeNoise, tag="laplace"):
    """Additive Laplace range noise of scale ``scale`` (m): ``p(z | r) = exp(-|z - r| / b) / (2 b)``."""

    scale: float = 0.05

    def __post_init__(self) -> None:
        require_positive("noise.scale", self.scale)

    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        true_ranges = np.asarray(true_ranges, dtype=float)
        return true_ranges + rng.laplace(0.0, self.scale, true_ranges.shape)

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        return -np.abs(np.asarray(readings) - np.asarray(expected)) / self.scale - math.log(2 * self.scale)

    @property
    def variance(self) -> float:
        return 2 * self.scale**2

    def fisher_information(self) -> float:
        return 1 / self.scale**2


SCALE = 0.04
NOISE = LaplaceRangeNoise(SCALE)
SCENARIO_FILE = """\
name = "laplace-tracking"
description = "Laplace range noise, tracking from a known start"
duration = 4.0
ray_caster = "analytic"

[rangefinder]
noise = { type = "laplace", scale = 0.04 }

[start]
kind = "fixed"
pose = [-1.0, -1.0, 0.5]

[prior]
kind = "gaussian"
std = [0.05, 0.05, 0.05]
"""


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    path = tmp_path_factory.mktemp("scenario") / "laplace.toml"
    path.write_text(SCENARIO_FILE, encoding="utf-8")
    return load_scenario(path)


@pytest.fixture(scope="module")
def recording(scenario: Scenario) -> Recording:
    return scenario.simulate(seed=11)


# --------------------------------------------------------------------- what it must give
def test_the_class_statement_registers_the_tag() -> None:
    assert RANGE_NOISES["laplace"] is LaplaceRangeNoise and LaplaceRangeNoise.tag == "laplace"
    assert to_dict(NOISE) == {"type": "laplace", "scale": SCALE}
    assert from_dict({"type": "laplace", "scale": SCALE}) == NOISE
    with pytest.raises(ValueError, match="already taken"):

        class Other(RangeNoise, tag="laplace"):
            pass


def test_a_scenario_file_names_it_by_its_tag(scenario: Scenario, tmp_path) -> None:
    assert scenario.rangefinder.noise == NOISE
    # A sweep stores a scenario as its plain-data definition and rebuilds it from there.
    assert scenario_from_dict(scenario.to_dict()).rangefinder.noise == NOISE
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO_FILE.replace("scale = 0.04", "sigma = 0.04"), encoding="utf-8")
    with pytest.raises(ValueError, match=r"rangefinder\.noise\.sigma is not allowed"):
        load_scenario(bad)
    bad.write_text(SCENARIO_FILE.replace("scale = 0.04", "scale = -0.04"), encoding="utf-8")
    with pytest.raises(ValueError, match="noise.scale"):
        load_scenario(bad)


def test_a_recording_keeps_it_through_save_and_load(recording: Recording, tmp_path) -> None:
    path = tmp_path / "laplace.npz"
    recording.save(path)
    loaded = Recording.load(path)
    assert loaded.rangefinder.noise == NOISE
    np.testing.assert_array_equal(loaded.ranges, recording.ranges)


def test_the_readings_follow_the_laplace_law(recording: Recording) -> None:
    # With its beams' true ranges known, each residual is one Laplace draw: E|e| = b.
    # 41 scans x 5 beams; the finite ones (inside max range) are i.i.d. with sd(|e|) = b,
    # so their mean is within 4 standard errors of b unless sample() is wrong (p < 1e-4).
    true = recording.rangefinder.expected(recording.arena, recording.poses)
    finite = np.isfinite(recording.ranges) & np.isfinite(true)
    residual = recording.ranges[finite] - true[finite]
    assert residual.size > 100
    assert abs(np.abs(residual).mean() - SCALE) < 4 * SCALE / math.sqrt(residual.size)


def test_the_bound_reads_its_fisher_information_and_it_is_the_numerical_one() -> None:
    expected, step = 1.3, 1e-6

    def score_squared_density(reading: float) -> float:
        # (d/dr log p(z | r))^2 p(z | r), the derivative by central differences of the class's own logpdf.
        up, down = (
            NOISE.logpdf(np.array(reading), np.array(expected + step)),
            NOISE.logpdf(np.array(reading), np.array(expected - step)),
        )
        score = float(up - down) / (2 * step)
        return score * score * math.exp(float(NOISE.logpdf(np.array(reading), np.array(expected))))

    # The density has a kink at the expected range: integrate each side separately.
    numerical = sum(
        integrate.quad(score_squared_density, a, b, epsabs=1e-12, limit=200)[0]
        for a, b in ((-np.inf, expected), (expected, np.inf))
    )
    # The difference quotient is wrong only within `step` of the kink: relative error ~ step / b.
    assert numerical == pytest.approx(1 / SCALE**2, rel=1e-4)
    assert bound.range_fisher_information(NOISE) == pytest.approx(1 / SCALE**2)
    # The bound reads each reading's censored information, which the base class integrates from logpdf alone.
    # Inside the range a Laplace reading loses nothing to censoring at 0 (its score is +-1/b on both sides), so
    # with the range limit out of reach Laplace(b) and Gaussian(b) carry the same information, 1 / b^2, and the
    # bound's matrices agree to the accuracy of the numerical table (1e-4 relative).
    far = Rangefinder(noise=NOISE, max_range=20.0)
    assert NOISE.censored_information(np.array([0.3, 1.3, 5.0]), far.max_range) == pytest.approx(1 / SCALE**2, rel=1e-4)
    poses = np.array([[-1.0, -1.0, 0.5], [0.4, -0.6, 2.0]])
    laplace = bound.measurement_information(Arena(), far, poses)
    gaussian = bound.measurement_information(
        Arena(), Rangefinder(noise=GaussianRangeNoise(SCALE), max_range=20.0), poses
    )
    np.testing.assert_allclose(laplace, gaussian, rtol=1e-4)


def test_the_scenario_bound_uses_that_information(scenario: Scenario, recording: Recording) -> None:
    result = bound.scenario_bound([recording], [scenario.prior(recording)])
    assert np.isfinite(result.position).all() and result.position_rms > 0
    # With the range limit out of reach, the same trajectory with Gaussian noise of the same Fisher information
    # has the same bound (to the numerical table's accuracy).
    far = {"rangefinder": Rangefinder(noise=NOISE, max_range=20.0)}
    twin = {"rangefinder": Rangefinder(noise=GaussianRangeNoise(SCALE), max_range=20.0)}
    laplace, gaussian = (
        bound.scenario_bound([dataclasses.replace(recording, **fields)], [scenario.prior(recording)])
        for fields in (far, twin)
    )
    scale = np.abs(gaussian.covariance).max()
    np.testing.assert_allclose(laplace.covariance, gaussian.covariance, rtol=1e-4, atol=1e-4 * scale)
    # At the scenario's own 3.5 m, beams near max range count by what no return says, which the two laws say
    # differently: the bounds differ, by the censored information each noise gives.
    assert not np.allclose(result.covariance, gaussian.covariance, rtol=1e-3, atol=1e-3 * scale)


@pytest.mark.parametrize("name", ["pf", "ekf"])
def test_pf_and_ekf_run_on_it(name: str, scenario: Scenario, recording: Recording) -> None:
    model = scenario.model()
    if name == "pf":
        # The particle filter weights by the class's own density: the scan's log-likelihood is the beams' Laplace sum.
        poses = np.array([[-1.0, -1.0, 0.5], [-0.9, -1.1, 0.4]])
        readings = np.minimum(recording.ranges[0], model.rangefinder.max_range)
        expected = np.minimum(model.expected_ranges(poses), model.rangefinder.max_range)
        by_hand = (-np.abs(readings - expected) / SCALE - math.log(2 * SCALE)).sum(axis=1)
        np.testing.assert_allclose(model.measurement_model.log_likelihood(poses, recording.ranges[0]), by_hand)
    else:
        # A Gaussian filter assumes the Laplace variance, 2 b^2.
        assert noise_variance(model) == pytest.approx(2 * SCALE**2)
    result = run_trial(scenario, EstimatorConfig(name), recording, seed=3)
    assert result.ok, result.error
    metrics = result.metrics()
    assert metrics is not None and np.isfinite(result.means).all()
    # Tracking from a 5 cm prior on 4 cm noise: the kit's tolerance for a tracking run is 10 cm.
    assert metrics.position_rmse < 0.1, metrics.position_rmse
