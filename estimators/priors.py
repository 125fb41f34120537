"""Priors: where an estimator believes the robot starts."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from filter_zoo.world.kinematics import wrap_angle
from filter_zoo.world.maps.protocol import Map
from filter_zoo.world.validation import quoted, require_finite, require_generator

#: How far (in the prior's own standard deviations, per axis) a Gaussian prior's mean may lie outside the
#: map's bounds. A scenario's prior mean is the true start plus a draw from the prior, so a start by a wall
#: puts it outside now and then; six deviations happen once in 5e8 draws, while a mean metres away is a
#: mistake the filters would never recover from.
OUTSIDE_MARGIN = 6.0


@dataclass(frozen=True, eq=False)
class GaussianPrior:
    """A Gaussian belief about the start pose (tracking).

    Parameters
    ----------
    mean : array_like, shape (3,)
        ``(x, y, theta)``; theta is wrapped to (-pi, pi].
    cov : array_like, shape (3, 3)
        Symmetric positive definite.
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        mean = np.array(self.mean, dtype=float).reshape(-1)
        cov = np.array(self.cov, dtype=float)
        if mean.shape != (3,):
            raise ValueError(f"prior.mean must have shape (3,), got {mean.shape}")
        if cov.shape != (3, 3):
            raise ValueError(f"prior.cov must have shape (3, 3), got {cov.shape}")
        require_finite("prior.mean", mean)
        require_finite("prior.cov", cov)
        if not np.allclose(cov, cov.T, atol=1e-12):
            raise ValueError(f"prior.cov must be symmetric, got {cov.tolist()}")
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise ValueError(f"prior.cov must be positive definite, got {cov.tolist()}") from None
        mean[2] = wrap_angle(mean[2])
        mean.setflags(write=False)
        cov.setflags(write=False)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)

    def moments(self, arena: Map) -> tuple[np.ndarray, np.ndarray]:
        """Mean (3,) and covariance (3, 3)."""
        return self.mean.copy(), self.cov.copy()

    def check_within(self, world_map: Map) -> None:
        """Raise ``ValueError`` unless the mean lies within ``world_map.bounds``, up to :data:`OUTSIDE_MARGIN` sigma.

        Called by every estimator's ``reset``, so a prior centred off the map
        is refused in one line instead of leaving a filter stuck outside it.
        """
        x_min, x_max, y_min, y_max = world_map.bounds
        margin = OUTSIDE_MARGIN * np.sqrt(np.diag(self.cov)[:2])
        x, y = self.mean[:2]
        if not (x_min - margin[0] <= x <= x_max + margin[0] and y_min - margin[1] <= y <= y_max + margin[1]):
            raise ValueError(
                f"prior.mean {quoted(self.mean.tolist())} is outside the map's bounds x in [{x_min:g}, {x_max:g}], "
                f"y in [{y_min:g}, {y_max:g}] (by more than {OUTSIDE_MARGIN:g} prior standard deviations)"
            )

    def sample(self, n: int, rng: np.random.Generator, arena: Map) -> np.ndarray:
        """``n`` draws, shape (n, 3), headings wrapped. Draws may be invalid poses."""
        require_generator("rng", rng)
        draws = rng.multivariate_normal(self.mean, self.cov, size=int(n), method="cholesky")
        draws[:, 2] = wrap_angle(draws[:, 2])
        return draws

    def __repr__(self) -> str:
        return f"GaussianPrior(mean={self.mean.tolist()}, cov={self.cov.tolist()})"


@dataclass(frozen=True)
class UniformPrior:
    """No idea where the robot is: uniform over the arena's valid poses (global localisation)."""

    def moments(self, arena: Map) -> tuple[np.ndarray, np.ndarray]:
        """The moment-matched Gaussian: see :meth:`filter_zoo.world.maps.arena.Arena.uniform_moments`."""
        return arena.uniform_moments()

    def sample(self, n: int, rng: np.random.Generator, arena: Map) -> np.ndarray:
        """``n`` uniform valid poses, shape (n, 3)."""
        return arena.sample_valid(n, rng)


Prior = GaussianPrior | UniformPrior


def lattice_axis(low: float, high: float, spacing: float) -> np.ndarray:
    """Centres (M,) of ``M = ceil((high - low) / spacing)`` cells of width ``spacing`` centred on ``[low, high]``.

    The cells cover the interval and overhang it equally on both sides.
    """
    count = max(1, math.ceil((high - low) / spacing - 1e-9))
    start = 0.5 * (low + high) - 0.5 * count * spacing
    return start + spacing * (np.arange(count) + 0.5)


def heading_axis(count: int) -> np.ndarray:
    """Centres (count,) of ``count`` equal heading cells covering (-pi, pi], the first starting at -pi."""
    width = 2 * math.pi / count
    return -math.pi + width * (np.arange(count) + 0.5)


def free_space_lattice(arena: Map, spacing: float, headings: int) -> np.ndarray:
    """The valid cell centres (N, 3) of a lattice over ``arena``: ``spacing`` (m) in x and y, ``headings`` cells.

    Positions from :func:`lattice_axis` over ``arena.bounds``, headings from
    :func:`heading_axis`; a centre is kept if ``arena.is_valid`` holds there.
    Rows run over x, then y, then heading (C order of an (x, y, heading) grid).
    """
    x_min, x_max, y_min, y_max = arena.bounds
    xs, ys = lattice_axis(x_min, x_max, spacing), lattice_axis(y_min, y_max, spacing)
    grid = np.stack(np.meshgrid(xs, ys, heading_axis(headings), indexing="ij"), axis=-1).reshape(-1, 3)
    return grid[np.asarray(arena.is_valid(grid), dtype=bool)]
