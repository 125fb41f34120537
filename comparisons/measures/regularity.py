"""Where the Cramer-Rao bound's regularity conditions fail along a true trajectory.

The information inequality behind the posterior Cramer-Rao bound (Van Trees;
Tichavsky, Muravchik and Nehorai 1998) needs the joint density of states and
readings to be differentiable in the state over the region the posterior
occupies, with a support that does not depend on it. Three things in these
worlds break that, and an estimator that uses them can beat the "bound":

* **the free-space constraint**: the pose cannot be inside an obstacle or
  beyond a wall, and every filter here is told so (particles there get no
  weight, the Gaussian filters truncate their belief). Where the region the
  belief occupies reaches an obstacle, the posterior is cut there, and a cut
  posterior can be narrower than any smooth-likelihood bound allows;
* **range jumps**: a beam grazing a cylinder's silhouette or an obstacle's
  outer corner switches between two surfaces, and its expected range jumps.
  The Jacobian sees neither side of the jump, but a reading does. (Inner
  corners, where two walls meet, only kink the range: it stays continuous,
  and the bound holds through them.);
* **the prior and the noise**: a uniform prior has no Fisher information (its
  density is discontinuous at the walls), a kidnap restarts from it, and a
  noise model may declare itself irregular (the beam mixture,
  :meth:`~filter_zoo.world.sensors.noise.RangeNoise.information_caveat`).

"The region the belief occupies" is measured with the bound itself: at each
step the ellipsoid ``REACH`` standard deviations of the trajectory's own
``J_k^-1`` around the true pose. :func:`trajectory_regularity` probes it: the
position ellipse at :data:`CONSTRAINT_PROBES` points for validity, and the
pose ellipsoid at the 14 points of :data:`JUMP_PROBES` (the axes and the
diagonals of the whitened cube) for a change of the surface each beam hits;
a change is a jump if bisection along the segment from the truth finds the
range discontinuous there (two poses :data:`BISECTIONS` halvings apart whose
ranges differ by more than :data:`JUMP_TOLERANCE`), and a kink otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from filter_zoo.estimators.priors import Prior, UniformPrior
from filter_zoo.world.maps.protocol import DifferentiableMap
from filter_zoo.world.recording import Recording

#: Standard deviations of the bound's covariance that count as "within reach" of the truth.
REACH = 3.0
#: Points on the position ellipse probed for the free-space constraint.
CONSTRAINT_PROBES = 16
#: Halvings of a probe segment that locate a change of surface.
BISECTIONS = 40
#: Smallest range difference (m) across a located change of surface that counts as a jump.
JUMP_TOLERANCE = 1e-6
#: Largest share of steps (or beam-steps) in reach of a constraint (or a jump) a scenario may have and still be called
#: regular: the 1 in 1000 that leaves room for a single grazing event in a sweep's worth of steps and no more.
TOLERATED_SHARE = 1e-3


def _unit_directions() -> np.ndarray:
    axes = np.vstack((np.eye(3), -np.eye(3)))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) / math.sqrt(3)
    return np.vstack((axes, corners))


#: Whitened directions of the jump probes, shape (14, 3).
JUMP_PROBES = _unit_directions()


@dataclass(frozen=True)
class Regularity:
    """How one or more recordings meet the bound's regularity conditions.

    Attributes
    ----------
    steps : int
        Rows of the trajectories checked (``K + 1`` per recording).
    constrained_steps : int
        Rows at which the free-space constraint is within reach of the truth.
    beam_steps : int
        Rows times beams.
    jump_beam_steps : int
        Beam-rows with a range jump within reach.
    caveats : tuple of str
        Reasons that hold whatever the trajectory (a uniform prior, a kidnap, an irregular noise).
    """

    steps: int = 0
    constrained_steps: int = 0
    beam_steps: int = 0
    jump_beam_steps: int = 0
    caveats: tuple[str, ...] = ()

    def __add__(self, other: Regularity) -> Regularity:
        return Regularity(
            self.steps + other.steps,
            self.constrained_steps + other.constrained_steps,
            self.beam_steps + other.beam_steps,
            self.jump_beam_steps + other.jump_beam_steps,
            tuple(dict.fromkeys(self.caveats + other.caveats)),
        )

    @property
    def constrained_share(self) -> float:
        """Share of rows with the constraint in reach (NaN for no rows)."""
        return self.constrained_steps / self.steps if self.steps else math.nan

    @property
    def jump_share(self) -> float:
        """Share of beam-rows with a jump in reach (NaN for none)."""
        return self.jump_beam_steps / self.beam_steps if self.beam_steps else math.nan

    def reasons(self, tolerated: float = TOLERATED_SHARE) -> tuple[str, ...]:
        """Why the bound is not one here: the caveats, then shares above ``tolerated``; ``()`` when it is."""
        reasons = list(self.caveats)
        if self.steps and self.constrained_share > tolerated:
            reasons.append(
                f"the free-space constraint is within {REACH:g} standard deviations of the truth at "
                f"{100 * self.constrained_share:.3g} % of steps"
            )
        if self.beam_steps and self.jump_share > tolerated:
            reasons.append(
                f"a beam's range jumps (a silhouette or an outer corner) within {REACH:g} standard deviations of "
                f"the truth at {100 * self.jump_share:.3g} % of beam-steps"
            )
        return tuple(reasons)


def combine(parts: Sequence[Regularity]) -> Regularity:
    """The sum of several recordings' :class:`Regularity`."""
    total = Regularity()
    for part in parts:
        total = total + part
    return total


def static_caveats(recording: Recording, prior: Prior) -> tuple[str, ...]:
    """The reasons that do not depend on where the trajectory goes."""
    caveats = []
    if isinstance(prior, UniformPrior):
        caveats.append(
            "the prior is uniform, which has no Fisher information (the recursion starts from its moment-matched "
            "Gaussian, and the ratio is taken over the converged part of each run)"
        )
    if recording.kidnap_step >= 0:
        caveats.append(
            "the robot is kidnapped (the recursion restarts from the uniform prior's moment-matched Gaussian)"
        )
    caveat = getattr(recording.rangefinder.noise, "information_caveat", None)
    text = caveat() if callable(caveat) else ""
    if text:
        caveats.append(text)
    return tuple(caveats)


def _position_probes(poses: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Points (K, P, 2) on each step's ``REACH``-sigma position ellipse."""
    angles = np.linspace(0.0, 2 * math.pi, CONSTRAINT_PROBES, endpoint=False)
    circle = np.stack((np.cos(angles), np.sin(angles)), axis=-1)
    factor = np.linalg.cholesky(covariances[:, :2, :2])
    return poses[:, None, :2] + REACH * np.einsum("kij,pj->kpi", factor, circle)


def _pose_probes(poses: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Points (K, 14, 3) on each step's ``REACH``-sigma pose ellipsoid."""
    factor = np.linalg.cholesky(covariances)
    return poses[:, None, :] + REACH * np.einsum("kij,pj->kpi", factor, JUMP_PROBES)


def _jumps(
    arena: DifferentiableMap, angles: np.ndarray, starts: np.ndarray, ends: np.ndarray, beams: np.ndarray
) -> np.ndarray:
    """Whether beam ``beams[i]``'s range is discontinuous between ``starts[i]`` and ``ends[i]`` (M, 3), by bisection.

    The two ends hit different surfaces; each halving keeps the half whose
    ends still do, so the final ends straddle one change of surface.
    """
    rows = np.arange(len(beams))

    def cast(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ranges, _, surface = arena.cast_jacobian(poses, angles, math.inf)
        return ranges[rows, beams], surface[rows, beams]

    low, high = starts.copy(), ends.copy()
    _, low_surface = cast(low)
    for _ in range(BISECTIONS):
        middle = 0.5 * (low + high)
        _, surface = cast(middle)
        same = surface == low_surface
        low = np.where(same[:, None], middle, low)
        high = np.where(same[:, None], high, middle)
    low_range, _ = cast(low)
    high_range, _ = cast(high)
    with np.errstate(invalid="ignore"):
        return ~(np.abs(low_range - high_range) <= JUMP_TOLERANCE)


def trajectory_regularity(recording: Recording, prior: Prior, covariances: np.ndarray) -> Regularity:
    """Check one recording's true trajectory against the bound's covariances ``J_k^-1`` (K+1, 3, 3) along it.

    Raises
    ------
    ValueError
        For a map without exact range derivatives (the bound has none there either).
    """
    arena = recording.arena
    if not isinstance(arena, DifferentiableMap):
        raise ValueError(f"regularity needs exact ranges and surfaces, which a {type(arena).__name__} does not give")
    poses = np.asarray(recording.poses, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    steps = len(poses)
    # Validity of the ellipse and of the truth itself (a robot stopped against a wall is at the constraint).
    positions = _position_probes(poses, covariances)
    probe_valid = arena.is_valid(positions.reshape(-1, 2)).reshape(steps, -1)
    constrained = ~(probe_valid.all(axis=1) & arena.is_valid(poses))
    angles = recording.rangefinder.angles
    _, _, surface = arena.cast_jacobian(poses, angles, math.inf)
    probes = _pose_probes(poses, covariances)
    _, _, probe_surface = arena.cast_jacobian(probes.reshape(-1, 3), angles, math.inf)
    probe_surface = probe_surface.reshape(steps, len(JUMP_PROBES), len(angles))
    step, probe, beam = np.nonzero(probe_surface != surface[:, None, :])
    jumped = np.zeros((steps, len(angles)), dtype=bool)
    if step.size:
        is_jump = _jumps(arena, angles, poses[step], probes[step, probe], beam)
        jumped[step[is_jump], beam[is_jump]] = True
    return Regularity(
        steps=steps,
        constrained_steps=int(constrained.sum()),
        beam_steps=int(jumped.size),
        jump_beam_steps=int(jumped.sum()),
        caveats=static_caveats(recording, prior),
    )
