"""``grid``: grid (histogram) localisation, the discrete Bayes filter on a 3-D pose lattice (Probabilistic Robotics 8.2).

The belief is a probability per cell of a :class:`~filter_zoo.estimators.grid.lattice.Lattice`
in ``(x, y, theta)``; a cell stands for the poses inside it, and its centre
for all of them.

Lattices. The **global lattice** covers the map's bounds with square cells of
``position_resolution`` and the whole heading circle in ``heading_cells``
(defaults 0.1 m and 36 cells of 10 degrees: 40 x 40 x 36 = 57,600 cells on
the 4 m arena); on a map so large that this exceeds ``max_cells`` the
position cells widen until it fits. A uniform prior is the uniform
distribution over its free cells. Once the belief is narrower, the lattice
follows it (a point-mass filter with a moving grid, Simandl, Kralovec and
Soderstrom 2006): after each update the *support box* is the central
``1 - support_tail`` of the mass along each axis (the heading ordered around
its circular mean), widened by a quarter of its extent on each side; it is
covered by ``window_cells`` cells along its longer position side (square
cells) and along the heading, unless that would be coarser than the global
lattice, in which case the global resolution is kept on that axis (the
heading then covers the whole circle). The belief moves to a new lattice
(trilinear interpolation of the cell masses, then the map and
normalisation) only when the support box leaves the current lattice or the
cell widths differ from the box's by more than a factor 1.5. A Gaussian prior
starts on the box of +-5 standard deviations per axis (no tail cut), with
cell masses proportional to its density at the centres.

Motion (``predict``), per heading slice ``theta_k``: the motion model's
noise-free displacement from ``(0, 0, theta_k)`` (the unicycle arc, or
amcl's increment), applied as a shift of the slice (bilinear, mass-preserving,
:func:`~filter_zoo.estimators.grid.lattice.shift_slices`), then the motion
noise as a convolution: each slice blurred along x and y by the diagonal of
``Q_k = G_k M G_k^T`` at ``theta_k`` (the correlation of the two is not
represented) less the variance the fractional shift already added,
``f (1 - f)`` cells^2, and the whole lattice blurred along the heading by
``Q_theta``. A window moves along with the mean displacement (so only the slices'
differences are shifted); a lattice at the global resolution stays aligned
with the global cells; both turn with the heading change.

Measurement (``update``): every cell holding at least ``significant`` times
the heaviest cell's mass is scored with the model's own scan likelihood at
its centre (``model.measurement_model.log_likelihood``, in blocks of
:data:`~filter_zoo.estimators.models.PARTICLE_BLOCK` cells; the compiled
casters give 25-80 M rays/s), cells whose centre is off the map get zero,
the rest are set to zero. A centre stands for its whole cell only if the
likelihood is smoothed by what the pose varies inside a cell (Probabilistic
Robotics 8.2.3 on coarse grids): the log-likelihood is multiplied by
``beta = s^2 / (s^2 + c^2)``, with ``s^2`` the assumed range variance and
``c^2 = (dx^2 + dy^2) / 12 + (r dtheta)^2 / 12`` the variance of a range
``r`` (the scan's mean finite reading) across a cell; for Gaussian noise that
is the likelihood with the variance ``s^2 + c^2``. On the narrow lattices
``beta`` tends to 1.

Estimate: the histogram's mean (circular in heading) and covariance, each
cell's mass spread uniformly over it (``d^2 / 12`` added per axis). If no
cell keeps any mass (every scored cell impossible), the belief restarts
uniform on the global lattice, weighed by that scan (``recoveries``).

Cost: on the arena the global lattice is 57,600 cells x 5 beams per update
for the first scans of global localisation; a window is at most 16^3 = 4,096
cells. Step costs as ``filter-zoo run`` measures them are in the README.

References: S. Thrun, W. Burgard and D. Fox, *Probabilistic Robotics*, MIT
Press 2005, section 8.2 (grid localisation); M. Simandl, J. Kralovec and
T. Soderstrom, "Advanced point-mass method for nonlinear state
estimation", Automatica 42(7), 2006 (the moving grid).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from filter_zoo.estimators.grid.lattice import (
    TWO_PI,
    Lattice,
    axis_cells,
    blur_headings,
    blur_slices,
    heading_support,
    resample_mass,
    shift_slices,
    support,
)
from filter_zoo.estimators.interface import Estimate, Estimator, Particles
from filter_zoo.estimators.models import PARTICLE_BLOCK, FieldMeasurementModel, MotionModel, particle_blocks
from filter_zoo.estimators.models.model import noise_variance
from filter_zoo.estimators.parameters import Interval, param
from filter_zoo.estimators.priors import GaussianPrior, Prior
from filter_zoo.estimators.statistics import symmetrise
from filter_zoo.estimators.tags import EstimatorTags
from filter_zoo.world.kinematics import wrap_angle

#: A Gaussian prior's first lattice spans this many standard deviations either side of its mean.
PRIOR_SIGMAS = 5.0
#: The support box is widened by this fraction of its extent on each side.
SUPPORT_PAD = 0.25
#: A lattice is kept while its cell widths are within this factor of the support box's.
REFIT_FACTOR = 1.5
#: Smallest cell widths (m, rad) a window may have.
SMALLEST_CELL = 1e-4


class GridLocalisation(Estimator):
    """Grid (histogram) localisation on a pose lattice that narrows to the belief (see the module docstring)."""

    description: ClassVar[str] = (
        "Grid localisation (histogram filter): the posterior on a 3-D pose lattice of the free space, motion as "
        "a shift and blur per heading slice, the scan likelihood on every cell, the lattice narrowing to the belief"
    )

    position_resolution: float = param(
        Interval(float, 0.0, None, closed="neither"),
        default=0.1,
        doc="Cell width (m) of the global lattice over the whole map.",
    )
    heading_cells: int = param(
        Interval(int, 4, 720), default=36, doc="Heading cells of the global lattice (36: 10 degrees)."
    )
    max_cells: int = param(
        Interval(int, 1000, 50_000_000),
        default=200_000,
        doc="Most cells of the global lattice; on a larger map its position cells widen until it fits.",
    )
    window_cells: int = param(
        Interval(int, 4, 200), default=16, doc="Cells along each axis of the lattice over a narrow belief."
    )
    support_tail: float = param(
        Interval(float, 0.0, 0.5, closed="neither"),
        default=1e-4,
        doc="Mass left outside the support box along each axis.",
    )
    significant: float = param(
        Interval(float, 0.0, 1.0, closed="left"),
        default=1e-12,
        doc="Cells lighter than this fraction of the heaviest are not scored (their mass becomes 0).",
    )

    @classmethod
    def estimator_tags(cls) -> EstimatorTags:
        """Grid family, deterministic, localises from a uniform prior; its cells are its weighted set."""
        return EstimatorTags(
            family="grid", stochastic=False, handles_uniform_prior=True, holds_particles=True, representation="grid"
        )

    # ----------------------------------------------------------- lattices
    def _global_lattice(self) -> Lattice:
        x_min, x_max, y_min, y_max = self.model.arena.bounds
        width = float(self.position_resolution)
        area = (x_max - x_min) * (y_max - y_min)
        if area / width**2 * self.heading_cells > self.max_cells:
            width = math.sqrt(area * self.heading_cells / self.max_cells)
        x0, nx = axis_cells(x_min, x_max, width)
        y0, ny = axis_cells(y_min, y_max, width)
        return Lattice(x0, width, nx, y0, width, ny, -math.pi, TWO_PI / self.heading_cells, self.heading_cells, True)

    def _fitted(
        self,
        x: tuple[float, float],
        y: tuple[float, float],
        theta: tuple[float, float],
        pad: float,
        anchor: Lattice | None = None,
    ) -> Lattice:
        """The lattice over the box ``x``, ``y``, ``theta`` (each ``(low, high)``) widened by ``pad`` of its extent.

        On an axis that keeps the global resolution, cells are aligned with
        ``anchor``'s (the current lattice) when it has that resolution too,
        so moving to the new box copies cells instead of interpolating them.
        """
        world = self._global
        spans = [max(high - low, SMALLEST_CELL) for low, high in (x, y, theta)]
        grown = [(low - pad * span, high + pad * span) for (low, high), span in zip((x, y, theta), spans)]
        width = max(grown[0][1] - grown[0][0], grown[1][1] - grown[1][0]) / self.window_cells
        if width >= world.dx:
            x_min, x_max, y_min, y_max = self.model.arena.bounds
            aligned = anchor if anchor is not None and anchor.dx == world.dx else world
            x0, nx = _aligned_cells(max(grown[0][0], x_min), min(grown[0][1], x_max), aligned.x0, world.dx)
            y0, ny = _aligned_cells(max(grown[1][0], y_min), min(grown[1][1], y_max), aligned.y0, world.dx)
            width = world.dx
        else:
            width = max(width, SMALLEST_CELL)
            x0, nx = axis_cells(*grown[0], width)
            y0, ny = axis_cells(*grown[1], width)
        heading_span = grown[2][1] - grown[2][0]
        heading_width = heading_span / self.window_cells
        if heading_width >= world.dt or heading_span >= TWO_PI:
            start = anchor.t0 if anchor is not None and anchor.wraps else world.t0
            t0, dt, nt, wraps = start, world.dt, world.nt, True
        else:
            dt = max(heading_width, SMALLEST_CELL)
            t0, nt = axis_cells(*grown[2], dt)
            wraps = False
        return Lattice(x0, width, nx, y0, width, ny, t0, dt, nt, wraps)

    def _set_lattice(self, lattice: Lattice, mass: np.ndarray) -> None:
        self.lattice = lattice
        self.mass = mass

    def _free(self, poses: np.ndarray) -> np.ndarray:
        """Whether each pose (N, 3) is on the map's free space, (N,) bool (the map prior of a cell is its centre's)."""
        return np.asarray(self.model.arena.is_valid(poses), dtype=bool)

    # ----------------------------------------------------------- verbs
    def _reset(self, prior: Prior) -> None:
        self.counters.update({"regrids": 0, "recoveries": 0})
        source = self.model.measurement_model
        self._variance = (
            float(source.sigma_hit) ** 2 if isinstance(source, FieldMeasurementModel) else noise_variance(self.model)
        )
        self._global = self._global_lattice()
        self._beta = 1.0
        self._scored = 0
        if isinstance(prior, GaussianPrior):
            spread = PRIOR_SIGMAS * np.sqrt(np.diag(prior.cov))
            box = [(prior.mean[axis] - spread[axis], prior.mean[axis] + spread[axis]) for axis in range(3)]
            lattice = self._fitted(box[0], box[1], box[2], 0.0)
            centres = lattice.centres()
            residual = centres - prior.mean
            residual[:, 2] = wrap_angle(residual[:, 2])
            log_density = -0.5 * np.einsum("ij,ji->i", residual, np.linalg.solve(prior.cov, residual.T))
            mass = np.exp(log_density - log_density.max()) * self._free(centres)
            self._set_lattice(lattice, mass.reshape(lattice.shape))
            if self._normalise():
                return
        self._restart_uniform()

    def _restart_uniform(self) -> None:
        """The uniform distribution over the free cells of the global lattice."""
        self._set_lattice(self._global, self._free(self._global.centres()).astype(float).reshape(self._global.shape))
        self._normalise()

    def _normalise(self) -> bool:
        """Scale the masses to sum to one; False (nothing changed) if they sum to zero or are not finite."""
        total = float(self.mass.sum())
        if not (math.isfinite(total) and total > 0.0):
            return False
        self.mass = self.mass / total
        return True

    def _predict(self, u: float, w: float, dt: float) -> None:
        lattice = self.lattice
        thetas = lattice.thetas()
        starts = np.column_stack([np.zeros((lattice.nt, 2)), wrap_angle(thetas)])
        motion = self.model.motion_model
        moved = np.asarray(motion.propagate(starts, u, w, dt), dtype=float)
        turn = float(np.mean(wrap_angle(moved[:, 2] - starts[:, 2])))
        headings = self.mass.sum(axis=(0, 1))
        # A window moves with the belief; a lattice at the global resolution stays aligned with the global cells.
        follows = lattice.dx < self._global.dx
        box_x = float(headings @ moved[:, 0]) if follows else 0.0
        box_y = float(headings @ moved[:, 1]) if follows else 0.0
        shift_x = (moved[:, 0] - box_x) / lattice.dx
        shift_y = (moved[:, 1] - box_y) / lattice.dy
        noise = _slice_process_noise(motion, wrap_angle(thetas), u, w, dt)
        fraction_x, fraction_y = shift_x - np.floor(shift_x), shift_y - np.floor(shift_y)
        variance_x = np.maximum(noise[:, 0, 0] / lattice.dx**2 - fraction_x * (1 - fraction_x), 0.0)
        variance_y = np.maximum(noise[:, 1, 1] / lattice.dy**2 - fraction_y * (1 - fraction_y), 0.0)
        mass = blur_slices(shift_slices(self.mass, shift_x, shift_y), variance_x, variance_y)
        mass = blur_headings(mass, float(np.mean(noise[:, 2, 2])) / lattice.dt**2, lattice.wraps)
        self.lattice = lattice.moved(box_x, box_y, turn)
        self.mass = mass
        if not self._normalise():
            self.counters["recoveries"] += 1
            self._restart_uniform()

    def _update(self, ranges: np.ndarray) -> None:
        lattice = self.lattice
        flat = self.mass.ravel()
        peak = float(flat.max()) if flat.size else 0.0
        if not peak > 0.0:
            self._recover(ranges)
            return
        scored = np.flatnonzero(flat >= peak * self.significant) if self.significant > 0 else np.flatnonzero(flat)
        poses = self._cell_poses(lattice, scored)
        free = self._free(poses)
        scored, poses = scored[free], poses[free]
        self._beta = self._tempering(ranges, lattice)
        log_posterior = np.log(flat[scored]) + self._beta * self._log_likelihood(ranges, poses)
        self._scored = int(scored.size)
        top = float(np.max(log_posterior)) if log_posterior.size else -math.inf
        if not math.isfinite(top):
            self._recover(ranges)
            return
        posterior = np.zeros_like(flat)
        posterior[scored] = np.exp(log_posterior - top)
        self.mass = posterior.reshape(lattice.shape)
        self._normalise()
        self._refit()

    def _tempering(self, ranges: np.ndarray, lattice: Lattice) -> float:
        """``beta = s^2 / (s^2 + c^2)``: the likelihood smoothed over a cell (module docstring)."""
        finite = ranges[np.isfinite(ranges)]
        reach = float(np.mean(finite)) if finite.size else float(self.model.rangefinder.max_range)
        cell = (lattice.dx**2 + lattice.dy**2) / 12.0 + (reach * lattice.dt) ** 2 / 12.0
        return self._variance / (self._variance + cell)

    def _cell_poses(self, lattice: Lattice, cells: np.ndarray) -> np.ndarray:
        i, j, k = np.unravel_index(cells, lattice.shape)
        return np.column_stack(
            [
                lattice.x0 + lattice.dx * (i + 0.5),
                lattice.y0 + lattice.dy * (j + 0.5),
                wrap_angle(lattice.t0 + lattice.dt * (k + 0.5)),
            ]
        )

    def _log_likelihood(self, ranges: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The model's scan log-likelihood (N,) at cell centres (N, 3), in blocks of PARTICLE_BLOCK."""
        scorer = self.model.measurement_model
        if len(poses) <= PARTICLE_BLOCK:
            return np.asarray(scorer.log_likelihood(poses, ranges), dtype=float)
        out = np.empty(len(poses))
        for block in particle_blocks(len(poses)):
            out[block] = scorer.log_likelihood(poses[block], ranges)
        return out

    def _recover(self, ranges: np.ndarray) -> None:
        """No cell explains anything: restart uniform on the global lattice and weigh it with this scan."""
        self.counters["recoveries"] += 1
        self._restart_uniform()
        flat = self.mass.ravel()
        cells = np.flatnonzero(flat)
        log_likelihood = self._log_likelihood(ranges, self._cell_poses(self._global, cells))
        finite = np.isfinite(log_likelihood)
        if finite.any():
            weights = np.zeros_like(flat)
            top = float(log_likelihood[finite].max())
            weights[cells[finite]] = np.exp(self._tempering(ranges, self._global) * (log_likelihood[finite] - top))
            self.mass = weights.reshape(self._global.shape)
            self._normalise()

    def _refit(self) -> None:
        """Move to the lattice over the support box if the belief left this one or its resolution no longer fits."""
        lattice, mass = self.lattice, self.mass
        rows = support(mass.sum(axis=(1, 2)), self.support_tail)
        columns = support(mass.sum(axis=(0, 2)), self.support_tail)
        x = (lattice.x0 + lattice.dx * rows[0], lattice.x0 + lattice.dx * (rows[1] + 1))
        y = (lattice.y0 + lattice.dy * columns[0], lattice.y0 + lattice.dy * (columns[1] + 1))
        theta = heading_support(lattice, mass.sum(axis=(0, 1)), self.support_tail)
        target = self._fitted(x, y, theta, SUPPORT_PAD, lattice)
        if _contains(lattice, self._fitted(x, y, theta, 0.0, lattice)) and _similar(lattice, target):
            return
        self.counters["regrids"] += 1
        resampled = resample_mass(mass, lattice, target)
        self._set_lattice(target, resampled * self._free(target.centres()).reshape(target.shape))
        if not self._normalise():
            self._set_lattice(lattice, mass)  # interpolation lost every cell: keep the old lattice

    # ----------------------------------------------------------- outputs
    def _estimate(self) -> Estimate:
        lattice, mass = self.lattice, self.mass
        xs, ys, thetas = lattice.xs(), lattice.ys(), lattice.thetas()
        along_x, along_y, along_t = mass.sum(axis=(1, 2)), mass.sum(axis=(0, 2)), mass.sum(axis=(0, 1))
        heading = math.atan2(float(along_t @ np.sin(thetas)), float(along_t @ np.cos(thetas)))
        centred = (xs - along_x @ xs, ys - along_y @ ys, wrap_angle(thetas - heading))
        cov = np.empty((3, 3))
        pairs = {(0, 1): mass.sum(axis=2), (0, 2): mass.sum(axis=1), (1, 2): mass.sum(axis=0)}
        for axis, marginal in enumerate((along_x, along_y, along_t)):
            cov[axis, axis] = marginal @ centred[axis] ** 2
        for (a, b), joint in pairs.items():
            cov[a, b] = cov[b, a] = centred[a] @ joint @ centred[b]
        cov += np.diag([lattice.dx**2, lattice.dy**2, lattice.dt**2]) / 12.0
        mean = np.array([along_x @ xs, along_y @ ys, wrap_angle(heading)])
        return Estimate(mean, symmetrise(cov))

    @property
    def particles(self) -> Particles | None:
        """The centres (N, 3) of the cells with mass and their masses (N,); ``None`` before reset."""
        if not getattr(self, "_ready", False):
            return None
        flat = self.mass.ravel()
        cells = np.flatnonzero(flat)
        weights = flat[cells]
        return Particles(self._cell_poses(self.lattice, cells), weights / weights.sum())

    def diagnostics(self) -> dict[str, float]:
        """Counters, the lattice's cells and widths, the cells scored at the last update and its ``beta``."""
        info = super().diagnostics()
        lattice = self.lattice
        info.update(
            {
                "cells": lattice.size,
                "scored_cells": self._scored,
                "position_cell": lattice.dx,
                "heading_cell": lattice.dt,
                "tempering": self._beta,
            }
        )
        return info


def _slice_process_noise(motion: MotionModel, thetas: np.ndarray, u: float, w: float, dt: float) -> np.ndarray:
    """``Q_k = G_k M G_k^T`` (nt, 3, 3) of one motion step from ``(0, 0, theta_k)`` for each heading (nt,).

    The model's input Jacobian ``G`` and covariance ``M`` at heading 0,
    rotated to each heading: a body-frame increment's position part turns
    with the heading (``G_k = diag(R(theta_k), 1) G_0``).
    """
    _, G = motion.jacobians(np.zeros(3), u, w, dt)
    Q = G @ motion.input_covariance(u, w, dt) @ G.T
    cosine, sine = np.cos(thetas), np.sin(thetas)
    rotations = np.zeros((len(thetas), 3, 3))
    rotations[:, 0, 0], rotations[:, 0, 1], rotations[:, 1, 0], rotations[:, 1, 1] = cosine, -sine, sine, cosine
    rotations[:, 2, 2] = 1.0
    return rotations @ Q @ np.transpose(rotations, (0, 2, 1))


def _aligned_cells(low: float, high: float, origin: float, width: float) -> tuple[float, int]:
    """Lower edge and count of the cells of a lattice with edges at ``origin + k width`` that cover ``[low, high]``."""
    first = math.floor((low - origin) / width + 1e-9)
    last = math.ceil((high - origin) / width - 1e-9)
    return origin + first * width, max(1, last - first)


def _contains(lattice: Lattice, target: Lattice) -> bool:
    """Whether ``target``'s box lies inside ``lattice``'s (headings: a full circle contains everything)."""
    inside = (
        lattice.x0 <= target.x0 + 1e-12
        and target.x0 + target.nx * target.dx <= lattice.x0 + lattice.nx * lattice.dx + 1e-12
        and lattice.y0 <= target.y0 + 1e-12
        and target.y0 + target.ny * target.dy <= lattice.y0 + lattice.ny * lattice.dy + 1e-12
    )
    if lattice.wraps:
        return inside
    if target.wraps:
        return False
    start = lattice.t0 + wrap_angle(target.t0 - lattice.t0)
    return inside and lattice.t0 <= start and start + target.nt * target.dt <= lattice.t0 + lattice.nt * lattice.dt


def _similar(lattice: Lattice, target: Lattice) -> bool:
    """Whether the cell widths agree within :data:`REFIT_FACTOR` (and both wrap or neither does)."""
    return (
        lattice.wraps == target.wraps
        and 1 / REFIT_FACTOR <= lattice.dx / target.dx <= REFIT_FACTOR
        and 1 / REFIT_FACTOR <= lattice.dt / target.dt <= REFIT_FACTOR
    )
