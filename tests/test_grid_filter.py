"""Grid localisation against brute-force Bayes on a tiny map, and its motion step's moments.

The brute force never uses the filter's code: cell centres from their
definition, expected ranges from the arena's caster, the likelihood from
``scipy.stats.norm`` with the variance the resolution rule states
(``s^2 + (dx^2 + dy^2) / 12 + (r dtheta)^2 / 12``), Bayes' rule by explicit
products and sums, and motion as an explicit move of each cell's mass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from filter_zoo.estimators.grid.histogram import GridLocalisation
from filter_zoo.estimators.grid.lattice import Lattice, blur_headings, blur_slices, shift_slices, variance_kernel
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.priors import GaussianPrior, UniformPrior
from filter_zoo.world.maps.arena import Arena, Cylinder
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.sensors.rangefinder import Rangefinder

SIGMA = 0.05
CELL = 0.1
HEADINGS = 4


def tiny_model() -> Model:
    """A 1.2 m square room with one post: 12 x 12 x 4 cells.

    The beams point off the lattice's diagonals: a ray from a cell centre along a diagonal would
    run exactly into a corner, where the range jumps between two walls at the last bit.
    """
    arena = Arena(half_size=0.6, cylinders=(Cylinder(0.25, -0.15, 0.1),))
    rangefinder = Rangefinder(beam_angles=(0.1, -0.7, 0.9, -1.5, 1.7), max_range=3.5)
    return Model(arena=arena, rangefinder=rangefinder, odometry=OdometryNoise(0.0, 0.0, 0.0, 0.0))


def cell_centres() -> np.ndarray:
    """Cell centres (12, 12, 4, 3) of the tiny map's global lattice, from their definition."""
    xs = -0.6 + CELL * (np.arange(12) + 0.5)
    thetas = -math.pi + (2 * math.pi / HEADINGS) * (np.arange(HEADINGS) + 0.5)
    return np.stack(np.meshgrid(xs, xs, thetas, indexing="ij"), axis=-1)


def brute_likelihood(model: Model, readings: np.ndarray) -> np.ndarray:
    """p(z | cell) (12, 12, 4) with the cell-smoothed Gaussian, the map prior included."""
    centres = cell_centres().reshape(-1, 3)
    expected = model.arena.cast(centres, model.rangefinder.angles, model.rangefinder.max_range)
    finite = readings[np.isfinite(readings)]
    reach = finite.mean() if finite.size else model.rangefinder.max_range
    variance = SIGMA**2 + (2 * CELL**2) / 12 + (reach * 2 * math.pi / HEADINGS) ** 2 / 12
    clipped = np.minimum(readings, model.rangefinder.max_range)
    log_p = stats.norm.logpdf(clipped, np.minimum(expected, model.rangefinder.max_range), math.sqrt(variance)).sum(1)
    valid = model.arena.is_valid(centres)
    return np.where(valid, np.exp(log_p - log_p[valid].max()), 0.0).reshape(12, 12, HEADINGS)


def filter_masses(estimator: GridLocalisation) -> np.ndarray:
    """The filter's cell masses placed on the global lattice's cells (12, 12, 4), by each cell's centre."""
    particles = estimator.particles
    out = np.zeros((12, 12, HEADINGS))
    i = np.round((particles.poses[:, 0] + 0.6) / CELL - 0.5).astype(int)
    j = np.round((particles.poses[:, 1] + 0.6) / CELL - 0.5).astype(int)
    k = np.round((particles.poses[:, 2] + math.pi) / (2 * math.pi / HEADINGS) - 0.5).astype(int) % HEADINGS
    np.add.at(out, (i, j, k), particles.weights)
    return out


def exact_filter(model: Model) -> GridLocalisation:
    # Every cell scored, no tail cut: the lattice stays the global one and nothing is dropped.
    return GridLocalisation(
        model, position_resolution=CELL, heading_cells=HEADINGS, support_tail=1e-300, significant=0.0
    )


def scan(model: Model, pose: np.ndarray, seed: int) -> np.ndarray:
    true = model.arena.cast(pose[None, :], model.rangefinder.angles, model.rangefinder.max_range)[0]
    return model.rangefinder.measure(true, np.random.default_rng(seed))


def normalised(values: np.ndarray) -> np.ndarray:
    return values / values.sum()


def test_update_then_diagonal_move_then_update_is_bayes_rule_cell_by_cell() -> None:
    model = tiny_model()
    estimator = exact_filter(model)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    pose = np.array([-0.2, 0.25, 0.8])
    first = scan(model, pose, 1)
    estimator.update(first)
    posterior = normalised(brute_likelihood(model, first))
    np.testing.assert_allclose(filter_masses(estimator), posterior, rtol=1e-9, atol=1e-15)

    # Heading cells at +-45 and +-135 degrees: a straight move of sqrt(2) cells goes exactly one cell
    # diagonally in every slice, so (without odometry noise) each cell's mass moves to one cell.
    u, dt = math.sqrt(2) * CELL / 0.1, 0.1
    estimator.predict(u, 0.0, dt)
    moved = np.zeros_like(posterior)
    thetas = cell_centres()[0, 0, :, 2]
    for k, theta in enumerate(thetas):
        di, dj = int(round(math.cos(theta) * math.sqrt(2))), int(round(math.sin(theta) * math.sqrt(2)))
        for i in range(12):
            for j in range(12):
                if 0 <= i + di < 12 and 0 <= j + dj < 12:
                    moved[i + di, j + dj, k] += posterior[i, j, k]
    np.testing.assert_allclose(filter_masses(estimator), normalised(moved), rtol=1e-9, atol=1e-15)

    second = scan(model, pose + np.array([u * dt * math.cos(0.8), u * dt * math.sin(0.8), 0.0]), 2)
    estimator.update(second)
    expected = normalised(moved * brute_likelihood(model, second))
    np.testing.assert_allclose(filter_masses(estimator), expected, rtol=1e-9, atol=1e-15)


def test_a_gaussian_prior_is_its_density_at_the_cell_centres() -> None:
    model = tiny_model()
    prior = GaussianPrior(np.array([-0.1, 0.2, 0.5]), np.diag([0.05, 0.04, 0.1]) ** 2)
    estimator = GridLocalisation(model)
    estimator.reset(prior, np.random.default_rng(0))
    particles = estimator.particles
    residual = particles.poses - prior.mean
    density = stats.multivariate_normal(np.zeros(3), prior.cov).pdf(residual)
    np.testing.assert_allclose(particles.weights, density / density.sum(), rtol=1e-9)
    # +-5 standard deviations on every axis, 16 cells along the longer position side and the heading.
    estimate = estimator.estimate()
    np.testing.assert_allclose(estimate.mean, prior.mean, atol=2e-3)
    assert estimator.diagnostics()["cells"] <= 16**3


def test_the_estimate_is_the_histograms_moments_with_the_cells_spread() -> None:
    model = tiny_model()
    estimator = exact_filter(model)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    estimator.update(scan(model, np.array([0.1, 0.3, -2.0]), 3))
    particles, estimate = estimator.particles, estimator.estimate()
    w, poses = particles.weights, particles.poses
    heading = math.atan2(w @ np.sin(poses[:, 2]), w @ np.cos(poses[:, 2]))
    residual = poses - np.array([w @ poses[:, 0], w @ poses[:, 1], heading])
    residual[:, 2] = (residual[:, 2] + math.pi) % (2 * math.pi) - math.pi
    cov = (residual * w[:, None]).T @ residual + np.diag([CELL**2, CELL**2, (2 * math.pi / HEADINGS) ** 2]) / 12
    np.testing.assert_allclose(estimate.mean, [w @ poses[:, 0], w @ poses[:, 1], heading], atol=1e-12)
    np.testing.assert_allclose(estimate.cov, cov, atol=1e-12)


@pytest.mark.parametrize("shift", [(0.3, -1.7), (2.0, 0.0), (-0.45, 0.8)])
def test_a_slice_shift_keeps_the_mass_and_moves_the_mean_by_the_shift(shift: tuple[float, float]) -> None:
    mass = np.zeros((20, 20, 2))
    mass[8, 9, 0] = 0.6
    mass[10, 7, 1] = 0.4
    moved = shift_slices(mass, np.array([shift[0], 0.0]), np.array([shift[1], 0.0]))
    assert moved.sum() == pytest.approx(1.0, abs=1e-15)
    i, j = np.meshgrid(np.arange(20), np.arange(20), indexing="ij")
    first = moved[:, :, 0] / 0.6
    assert (first * i).sum() == pytest.approx(8 + shift[0], abs=1e-12)
    assert (first * j).sum() == pytest.approx(9 + shift[1], abs=1e-12)
    fx, fy = shift[0] % 1, shift[1] % 1
    assert (first * (i - 8 - shift[0]) ** 2).sum() == pytest.approx(fx * (1 - fx), abs=1e-12)
    assert (first * (j - 9 - shift[1]) ** 2).sum() == pytest.approx(fy * (1 - fy), abs=1e-12)
    np.testing.assert_array_equal(moved[:, :, 1], mass[:, :, 1])


@pytest.mark.parametrize("variance", [0.0, 0.2, 0.5, 1.7, 6.0])
def test_the_blur_adds_exactly_its_variance(variance: float) -> None:
    kernel = variance_kernel(variance) if variance > 0 else np.array([1.0])
    offsets = np.arange(len(kernel)) - (len(kernel) - 1) // 2
    assert kernel.sum() == pytest.approx(1.0) and (kernel >= 0).all()
    assert kernel @ offsets**2 == pytest.approx(variance, abs=1e-12)
    assert kernel @ offsets == pytest.approx(0.0, abs=1e-12)
    mass = np.zeros((41, 41, 3))
    mass[20, 20, 1] = 1.0
    blurred = blur_slices(mass, np.array([0.0, variance, 0.0]), np.array([0.0, variance, 0.0]))
    i = np.arange(41) - 20
    assert blurred.sum() == pytest.approx(1.0)
    assert blurred[:, :, 1].sum(axis=1) @ i**2 == pytest.approx(kernel @ offsets**2, abs=1e-12)
    around = blur_headings(np.ones((1, 1, 8)) * np.eye(8)[3], 0.3, wraps=True)
    assert around.sum() == pytest.approx(1.0) and around[0, 0, 2] == pytest.approx(0.15)


def test_predict_moves_the_belief_by_the_arc_and_adds_the_motion_noise() -> None:
    model = Model()  # default odometry noise
    estimator = GridLocalisation(model)
    prior = GaussianPrior(np.array([-0.5, 0.2, 0.4]), np.diag([0.01, 0.01, 0.01]) ** 2)
    estimator.reset(prior, np.random.default_rng(0))
    before = estimator.estimate()
    u, w, dt = 0.2, 0.3, 0.1
    estimator.predict(u, w, dt)
    after = estimator.estimate()
    expected = model.motion_model.propagate(before.mean, u, w, dt)
    np.testing.assert_allclose(after.mean[:2], expected[:2], atol=2e-4)
    assert after.mean[2] == pytest.approx(expected[2], abs=1e-9)
    F, G = model.motion_model.jacobians(before.mean, u, w, dt)
    linearised = F @ before.cov @ F.T + G @ model.motion_model.input_covariance(u, w, dt) @ G.T
    # Heading variance: the motion noise added exactly (but for mass shifted off the +-5 sigma window's
    # edges); positions: at least the linearised growth (the shift's own spread comes on top).
    assert after.cov[2, 2] == pytest.approx(linearised[2, 2], rel=1e-4)
    assert after.cov[0, 0] >= linearised[0, 0] * (1 - 1e-3) and after.cov[1, 1] >= linearised[1, 1] * (1 - 1e-3)


def test_the_global_lattice_widens_its_cells_on_a_large_map() -> None:
    big = Model(arena=Arena(half_size=20.0, cylinders=()))
    estimator = GridLocalisation(big, max_cells=100_000)
    estimator.reset(UniformPrior(), np.random.default_rng(0))
    info = estimator.diagnostics()
    assert info["cells"] <= 100_000 * 1.05 and info["position_cell"] > 0.1
    assert Lattice(0, 1, 2, 0, 1, 2, 0, 1, 2, False).size == 8
