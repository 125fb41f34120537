"""The censored-beam information the Cramer-Rao bound adds up, against numerical Fisher information.

A reading beyond max range is reported as no return and one below 0 as 0
(``Rangefinder.measure``); the bound counts what each of the three outcomes
says about the true range. Checked three independent ways: the closed forms
against quadrature of the score's square (scipy's own densities and
distribution functions), the base class's numerical default against the
closed forms, and the bound's per-pose matrix against a Monte Carlo average
of the squared score of readings drawn by the simulator's own sensor path.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from scipy import integrate, stats

from filter_zoo.comparisons.measures import bound
from filter_zoo.world.maps.arena import Arena
from filter_zoo.world.sensors.noise import BeamMixtureNoise, GaussianRangeNoise, RangeNoise, StudentTRangeNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

MAX_RANGE = 3.5
SIGMA = 0.05
#: True ranges probed: near 0, well inside, near and beyond max range, far beyond.
RANGES = np.array([0.03, 0.1, 1.7, 3.3, 3.45, 3.5, 3.55, 3.65, 3.9, 6.0])


Law = Callable[[float], Any]  # location -> a frozen scipy distribution


def _quadrature(law: Law, r: float, step: float = 1e-6) -> float:
    """``i(r)`` from a scipy location-scale law: quadrature of the score's square plus the censored masses' terms."""

    def returned(z: float) -> float:
        score = (law(r + step).logpdf(z) - law(r - step).logpdf(z)) / (2 * step)
        return score * score * law(r).pdf(z)

    inner = integrate.quad(returned, 0.0, MAX_RANGE, points=[min(max(r, 0.0), MAX_RANGE)], limit=400)[0]
    censored = 0.0
    for mass in (lambda loc: law(loc).sf(MAX_RANGE), lambda loc: law(loc).cdf(0.0)):
        slope = (mass(r + step) - mass(r - step)) / (2 * step)
        if mass(r) > 0:
            censored += slope * slope / mass(r)
    return inner + censored


def _gaussian(loc: float) -> Any:
    return stats.norm(loc, SIGMA)


def _student(dof: float) -> Law:
    return lambda loc: stats.t(dof, loc, SIGMA)


@pytest.mark.parametrize(
    ("noise", "law"),
    [
        (GaussianRangeNoise(SIGMA), _gaussian),
        (StudentTRangeNoise(SIGMA, 3.0), _student(3.0)),
        (StudentTRangeNoise(SIGMA, 1.5), _student(1.5)),
    ],
    ids=["gaussian", "student-t-3", "student-t-1.5"],
)
def test_closed_forms_equal_quadrature_of_the_squared_score(noise: RangeNoise, law: Law) -> None:
    closed = noise.censored_information(RANGES, MAX_RANGE)
    numeric = np.array([_quadrature(law, float(r)) for r in RANGES])
    np.testing.assert_allclose(closed, numeric, rtol=1e-5, atol=1e-9 * noise.fisher_information())
    # Well inside the range it is the noise's plain information (less the Student-t's far tail below 0, 1e-5 of
    # it at 34 scales); beyond it, it falls away to nothing.
    assert closed[2] == pytest.approx(noise.fisher_information(), rel=1e-5)
    assert closed[-1] < 1e-3 * noise.fisher_information()
    assert noise.censored_information(np.array(np.inf), MAX_RANGE) == 0.0


@dataclass(frozen=True)
class PlainGaussian(RangeNoise):
    """A Gaussian known only by its logpdf: the base class integrates its information numerically."""

    sigma: float = SIGMA

    def sample(self, true_ranges: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return true_ranges + self.sigma * rng.standard_normal(np.shape(true_ranges))

    def logpdf(self, readings: np.ndarray, expected: np.ndarray) -> np.ndarray:
        z = (np.asarray(readings) - np.asarray(expected)) / self.sigma
        return -0.5 * z * z - math.log(self.sigma * math.sqrt(2 * math.pi))

    @property
    def variance(self) -> float:
        return self.sigma**2

    def fisher_information(self) -> float:
        return 1 / self.sigma**2


def test_the_numerical_default_equals_the_closed_form() -> None:
    dense = np.linspace(0.0, 2 * MAX_RANGE, 2001)
    numeric = PlainGaussian().censored_information(dense, MAX_RANGE)
    closed = GaussianRangeNoise(SIGMA).censored_information(dense, MAX_RANGE)
    # The table is linear between points a tenth of sigma apart: 4e-4 of the information at worst (at max range).
    np.testing.assert_allclose(numeric, closed, rtol=0, atol=4e-4 / SIGMA**2)


def test_the_beam_mixture_counts_its_hit_inside_the_range_and_says_it_is_irregular() -> None:
    noise = BeamMixtureNoise(sigma_hit=0.1, max_range=MAX_RANGE)
    values = noise.censored_information(np.array([1.0, 3.4, 3.6]), MAX_RANGE)
    np.testing.assert_allclose(values, [noise.fisher_information()] * 2 + [0.0])
    assert "not regular" in noise.information_caveat()
    assert GaussianRangeNoise().information_caveat() == ""


@pytest.mark.parametrize(
    ("noise", "law"),
    [(GaussianRangeNoise(SIGMA), _gaussian), (StudentTRangeNoise(SIGMA, 3.0), _student(3.0))],
    ids=["gaussian", "student-t"],
)
def test_the_bound_matrix_is_the_mean_squared_score_of_simulated_readings(noise: RangeNoise, law: Law) -> None:
    """Monte Carlo: readings drawn by ``Rangefinder.measure``, the score by differences of their log-likelihood.

    One beam, slanted against the wall it hits, whose true range is 0.4 sigma beyond max range: about a third
    of the readings return, the rest are "no return". (Its wall is vertical, so the range does not depend on
    ``y``: that entry is 0 both ways.) The score of a reading ``y`` with respect to the pose is
    ``d/dx log p(y | r(x))`` with ``p`` the censored law (density for a return, ``P(z > max range)`` for none)
    and ``r(x)`` cast anew at each shifted pose, so neither the Jacobian nor the censored formula of the
    package is used. 100,000 draws; each diagonal entry must lie within 4 standard errors of the mean.
    """
    arena = Arena(cylinders=())
    rangefinder = Rangefinder(beam_angles=(0.4,), max_range=MAX_RANGE, noise=noise)
    pose = np.array([-1.6, -0.8, 0.0])
    true_range = float(arena.cast(pose[None], rangefinder.angles, math.inf)[0, 0])
    shifted_range = true_range - (MAX_RANGE + 0.4 * SIGMA)
    pose[0] += shifted_range * math.cos(0.4)  # move along the beam so its range is 0.4 sigma beyond max range
    pose[1] += shifted_range * math.sin(0.4)
    r0 = float(arena.cast(pose[None], rangefinder.angles, math.inf)[0, 0])
    assert r0 == pytest.approx(MAX_RANGE + 0.4 * SIGMA, abs=1e-9)
    draws = 100_000
    readings = rangefinder.measure(np.full(draws, r0), np.random.default_rng(3))
    returned = np.isfinite(readings)
    assert 0.2 < returned.mean() < 0.5

    def log_likelihood(at: np.ndarray) -> np.ndarray:
        r = float(arena.cast(at[None], rangefinder.angles, math.inf)[0, 0])
        values = np.full(draws, float(law(r).logsf(MAX_RANGE)))
        values[returned] = law(r).logpdf(readings[returned])
        return values

    step = 1e-6
    scores = np.empty((draws, 3))
    for axis in range(3):
        shift = np.zeros(3)
        shift[axis] = step
        scores[:, axis] = (log_likelihood(pose + shift) - log_likelihood(pose - shift)) / (2 * step)
    squared = scores * scores
    monte_carlo, standard_error = squared.mean(axis=0), squared.std(axis=0) / math.sqrt(draws)
    information = np.diag(bound.measurement_information(arena, rangefinder, pose[None])[0])
    assert (np.abs(information - monte_carlo) <= 4 * standard_error).all(), (information, monte_carlo, standard_error)
    # Not vacuous: the bound before censoring was counted gave this beam nothing (its true range is beyond max
    # range), and the no-return readings carry a large share of what it says.
    assert information[1] == 0 and (information[[0, 2]] > 0).all()
    no_return_share = squared[~returned][:, [0, 2]].sum(axis=0) / draws / monte_carlo[[0, 2]]
    assert (no_return_share > 0.25).all(), no_return_share
