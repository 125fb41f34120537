"""Motion models: how poses move under one step of reported odometry.

See :mod:`filter_zoo.estimators.models` for the interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from filter_zoo.world.kinematics import unicycle_jacobians, unicycle_step, wrap_angle
from filter_zoo.world.sensors.noise import OdometryNoise
from filter_zoo.world.validation import require_generator, require_non_negative


@numba.njit(cache=True, nogil=True, inline="always")
def positive_mod(a: float, b: float) -> float:
    """``numpy.mod(a, b)`` for ``b > 0``, bit for bit, without its general path when ``|a| < b``.

    There C's ``fmod(a, b)`` is ``a`` itself (exact), and numpy adds ``b`` to
    a negative remainder: so the result is ``a`` or ``a + b``. A wrapped
    heading almost always takes this path; zeros, NaN and larger ``|a|``
    take ``numpy.mod``'s.
    """
    if 0.0 < a < b:
        return a
    if 0.0 < -a < b:
        return a + b
    return np.mod(a, b)


@numba.njit(cache=True, nogil=True)
def move_particles(poses: np.ndarray, u: np.ndarray, w: np.ndarray, dt: float, limit: float) -> tuple[np.ndarray, bool]:
    """:func:`~filter_zoo.world.kinematics.unicycle_step` of poses (N, 3) with speeds and turn rates (N,), compiled.

    The same arithmetic in the same order (the chord ``u dt sinc(w dt / 2)``
    along ``theta + w dt / 2``, numpy's ``sinc`` and the heading wrapped to
    (-pi, pi] as ``pi - mod(pi - a, 2 pi)``) in one pass without
    temporaries; a new array, ``poses`` is not written. Also returns whether
    every moved pose is finite with ``|x|, |y| < limit`` (what a predict
    must check before keeping the step).
    """
    moved = np.empty_like(poses)
    ok = True
    for i in range(poses.shape[0]):
        half_turn = w[i] * dt / 2
        # numpy's sinc(x) = sin(pi x) / (pi x), at x = half_turn / pi.
        x = half_turn / np.pi
        y = np.pi * (x if x != 0.0 else 1.0e-20)
        chord = u[i] * dt * (math.sin(y) / y)
        direction = poses[i, 2] + half_turn
        moved[i, 0] = poses[i, 0] + chord * math.cos(direction)
        moved[i, 1] = poses[i, 1] + chord * math.sin(direction)
        moved[i, 2] = np.pi - positive_mod(np.pi - (poses[i, 2] + 2 * half_turn), 2 * np.pi)
        ok = ok and abs(moved[i, 0]) < limit and abs(moved[i, 1]) < limit and math.isfinite(moved[i, 2])
    return moved, ok


# --------------------------------------------------------------------- protocols
@runtime_checkable
class MotionModel(Protocol):
    """How poses move under one step of reported odometry ``(u, w)`` over ``dt``."""

    def propagate(self, poses: np.ndarray, u: float, w: float, dt: float) -> np.ndarray:
        """Noise-free motion of poses (N, 3) -> (N, 3), headings wrapped to (-pi, pi]."""
        ...

    def sample(self, poses: np.ndarray, u: float, w: float, dt: float, rng: np.random.Generator) -> np.ndarray:
        """One independent noisy motion per pose, (N, 3) -> (N, 3), all randomness from ``rng``."""
        ...

    def jacobians(self, mean: np.ndarray, u: float, w: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``F = df/dx`` (3, 3) and ``G = df/dv`` (3, k) at pose ``mean`` (3,)."""
        ...

    def input_covariance(self, u: float, w: float, dt: float) -> np.ndarray:
        """Covariance ``M`` (k, k) of the input noise ``v`` that ``G`` maps into the pose."""
        ...


# --------------------------------------------------------------------- the unicycle
@dataclass(frozen=True)
class UnicycleMotionModel:
    """The exact unicycle arc driven by noisy reported odometry (the default motion model).

    ``sample`` draws every pose's own ``(u_i, w_i)`` from ``odometry`` (all
    poses at once, so the random stream does not depend on blocking) and
    follows the exact arc from its own heading: the standard sample motion
    model. The input noise of the Gaussian filters is ``v = (u, w)`` noise,
    ``k = 2``, ``M = odometry.covariance(u, w)``.

    Parameters
    ----------
    odometry : OdometryNoise
        The *assumed* noise on reported odometry.
    """

    odometry: OdometryNoise = OdometryNoise()

    def __post_init__(self) -> None:
        if not isinstance(self.odometry, OdometryNoise):
            raise ValueError(f"unicycle_motion.odometry must be an OdometryNoise, got {self.odometry!r}")

    def propagate(self, poses: np.ndarray, u: float, w: float, dt: float) -> np.ndarray:
        """The exact arc for every pose (N, 3) (or one pose (3,)), headings wrapped."""
        return unicycle_step(poses, u, w, dt)

    def sample(self, poses: np.ndarray, u: float, w: float, dt: float, rng: np.random.Generator) -> np.ndarray:
        """Each pose (N, 3) moved with its own noisy ``(u_i, w_i)``; new array (N, 3)."""
        count = len(poses)
        noisy_u, noisy_w = self.odometry.sample(u, w, rng, size=count)
        # move_particles is unicycle_step compiled (bit for bit), one pass without temporaries.
        moved, _ = move_particles(
            np.asarray(poses, dtype=float),
            np.asarray(noisy_u, dtype=float),
            np.asarray(noisy_w, dtype=float),
            float(dt),
            math.inf,
        )
        return moved

    def jacobians(self, mean: np.ndarray, u: float, w: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``F`` (3, 3) and ``G = d pose / d (u, w)`` (3, 2) of the exact arc at ``mean``."""
        return unicycle_jacobians(mean, u, w, dt)

    def input_covariance(self, u: float, w: float, dt: float) -> np.ndarray:
        """``M = odometry.covariance(u, w)`` (2, 2)."""
        return self.odometry.covariance(u, w)


# --------------------------------------------------------------------- amcl's odometry models
def odometry_increment(u: float, w: float, dt: float) -> np.ndarray:
    """The pose increment ``(dx, dy, dtheta)`` (3,) in the start pose's frame of the unicycle arc."""
    return unicycle_step(np.zeros(3), u, w, dt)


#: amcl's ``odom_model_type`` values (ROS 1 names; nav2's ``DifferentialMotionModel`` is ``diff-corrected``
#: and its ``OmniMotionModel`` is ``omni-corrected``).
ODOMETRY_MODEL_TYPES = ("diff", "diff-corrected", "omni", "omni-corrected")


@dataclass(frozen=True)
class OdometryMotionModel:
    """amcl's odometry motion models (``amcl_odom.cpp``; nav2's ``DifferentialMotionModel``, ``OmniMotionModel``).

    A step is a pose increment ``delta = (dx, dy, dtheta)`` in the previous
    odometry pose's frame (as a log gives it; the estimator API's ``(u, w, dt)``
    becomes the increment of the unicycle arc, :func:`odometry_increment`).
    With ``trans = hypot(dx, dy)`` and each zero-mean Gaussian's *standard
    deviation* as amcl computes it (``pf_ran_gaussian`` takes a standard
    deviation):

    * ``diff`` (ROS 1's default): ``rot1 = atan2(dy, dx)`` (0 below 1 cm of
      translation), ``rot2 = dtheta - rot1``; deviations
      ``alpha1 rot1'^2 + alpha2 trans^2`` (rot1),
      ``alpha3 trans^2 + alpha4 (rot1'^2 + rot2'^2)`` (trans) and
      ``alpha1 rot2'^2 + alpha2 trans^2`` (rot2), with ``rot'`` the rotation
      folded to its smaller angle from 0 or pi (amcl's handling of driving
      backwards). These are Probabilistic Robotics' *variances* used as
      standard deviations, the uncorrected model's known quirk. The pose
      moves by ``trans_hat`` along ``theta + rot1_hat`` and turns by
      ``rot1_hat + rot2_hat``.
    * ``diff-corrected`` (nav2's ``DifferentialMotionModel``): the same with
      the square root of each expression, so the alphas weigh variances.
    * ``omni``: the motion's bearing ``b = theta + atan2(dy, dx)`` (no 1 cm
      rule), ``rot = dtheta``; deviations ``alpha3 trans^2 + alpha1 rot^2``
      (trans), ``alpha4 rot^2 + alpha2 trans^2`` (rot) and
      ``alpha1 rot^2 + alpha5 trans^2`` (strafe): no square root, and alpha1
      and alpha4 in each other's places, as ROS 1's uncorrected ``omni`` has
      them. The pose moves by ``trans_hat`` along ``b`` plus ``strafe_hat``
      across it (``x += trans cos b + strafe sin b``,
      ``y += trans sin b - strafe cos b``) and turns by ``rot_hat``.
    * ``omni-corrected`` (nav2's ``OmniMotionModel``):
      ``sqrt(alpha3 trans^2 + alpha4 rot^2)``, ``sqrt(alpha1 rot^2 + alpha2 trans^2)``,
      ``sqrt(alpha4 rot^2 + alpha5 trans^2)``.

    For the Gaussian filters ``v`` is the noise of the three parts,
    ``(rot1, trans, rot2)`` or ``(trans, rot, strafe)``, ``k = 3``,
    ``M = diag(deviations^2)``.

    Parameters
    ----------
    alpha1, alpha2, alpha3, alpha4, alpha5 : float
        amcl's ``odom_alpha1..5`` (nav2's ``alpha1..5``), >= 0; default 0.2
        each (both ROS's defaults). ``alpha5`` acts in the omni models only.
    model_type : {"diff", "diff-corrected", "omni", "omni-corrected"}
        amcl's ``odom_model_type``.
    """

    alpha1: float = 0.2
    alpha2: float = 0.2
    alpha3: float = 0.2
    alpha4: float = 0.2
    alpha5: float = 0.2
    model_type: str = "diff"

    #: Translation (m) below which ``rot1`` is taken as 0 (amcl, differential models).
    MIN_TRANSLATION = 0.01

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "alpha4", "alpha5"):
            require_non_negative(f"odometry_motion.{name}", getattr(self, name))
        if self.model_type not in ODOMETRY_MODEL_TYPES:
            raise ValueError(
                f"odometry_motion.model_type must be one of {list(ODOMETRY_MODEL_TYPES)}, got {self.model_type!r}"
            )

    @property
    def omni(self) -> bool:
        """Whether the model is one of the omnidirectional ones (a strafe term, no rot1/rot2 split)."""
        return self.model_type.startswith("omni")

    # The increment as three parts and amcl's standard deviations of each.
    def decompose(self, delta: np.ndarray) -> tuple[float, float, float]:
        """``(rot1, trans, rot2)`` of a pose increment (3,); for the omni models ``(bearing, trans, dtheta)``."""
        dx, dy, dtheta = (float(value) for value in np.asarray(delta, dtype=float).reshape(3))
        trans = math.hypot(dx, dy)
        if self.omni:
            return math.atan2(dy, dx), trans, float(wrap_angle(dtheta))
        rot1 = 0.0 if trans < self.MIN_TRANSLATION else math.atan2(dy, dx)
        return rot1, trans, float(wrap_angle(dtheta - rot1))

    def deviations(self, delta: np.ndarray) -> np.ndarray:
        """amcl's standard deviations (3,) of ``(rot1, trans, rot2)``, or ``(trans, rot, strafe)`` for omni."""
        a1, a2, a3, a4, a5 = self.alpha1, self.alpha2, self.alpha3, self.alpha4, self.alpha5
        first, trans, last = self.decompose(delta)
        if self.omni:
            rot2 = last * last
            trans2 = trans * trans
            if self.model_type == "omni":
                return np.array([a3 * trans2 + a1 * rot2, a4 * rot2 + a2 * trans2, a1 * rot2 + a5 * trans2])
            return np.sqrt([a3 * trans2 + a4 * rot2, a1 * rot2 + a2 * trans2, a4 * rot2 + a5 * trans2])
        rot1_noise = min(abs(wrap_angle(first)), abs(wrap_angle(first - math.pi)))
        rot2_noise = min(abs(wrap_angle(last)), abs(wrap_angle(last - math.pi)))
        expressions = np.array(
            [
                a1 * rot1_noise**2 + a2 * trans**2,
                a3 * trans**2 + a4 * (rot1_noise**2 + rot2_noise**2),
                a1 * rot2_noise**2 + a2 * trans**2,
            ]
        )
        return expressions if self.model_type == "diff" else np.sqrt(expressions)

    @staticmethod
    def _apply(poses: np.ndarray, rot1: np.ndarray | float, trans: np.ndarray | float, rot2: np.ndarray | float):
        poses = np.asarray(poses, dtype=float)
        heading = poses[..., 2] + rot1
        moved = np.empty_like(poses)
        moved[..., 0] = poses[..., 0] + trans * np.cos(heading)
        moved[..., 1] = poses[..., 1] + trans * np.sin(heading)
        moved[..., 2] = wrap_angle(heading + rot2)
        return moved

    @staticmethod
    def _apply_omni(
        poses: np.ndarray,
        bearing: float,
        trans: np.ndarray | float,
        rot: np.ndarray | float,
        strafe: np.ndarray | float = 0.0,
    ):
        poses = np.asarray(poses, dtype=float)
        direction = poses[..., 2] + bearing
        cos, sin = np.cos(direction), np.sin(direction)
        moved = np.empty_like(poses)
        moved[..., 0] = poses[..., 0] + trans * cos + strafe * sin
        moved[..., 1] = poses[..., 1] + trans * sin - strafe * cos
        moved[..., 2] = wrap_angle(poses[..., 2] + rot)
        return moved

    def propagate_increment(self, poses: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Noise-free: poses (N, 3) moved by the increment ``delta`` (3,) in each pose's frame."""
        if self.omni:
            return self._apply_omni(poses, *self.decompose(delta))
        return self._apply(poses, *self.decompose(delta))

    def sample_increment(self, poses: np.ndarray, delta: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """amcl's ``sample_motion_model_odometry``: one noisy increment per pose (N, 3) -> (N, 3)."""
        require_generator("rng", rng)
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        first, trans, last = self.decompose(delta)
        noise = rng.standard_normal((len(poses), 3)) * self.deviations(delta)
        if self.omni:
            return self._apply_omni(poses, first, trans + noise[:, 0], last + noise[:, 1], noise[:, 2])
        # amcl subtracts the translation noise; the distribution is symmetric either way.
        return self._apply(poses, first + noise[:, 0], trans - noise[:, 1], last + noise[:, 2])

    def propagate(self, poses: np.ndarray, u: float, w: float, dt: float) -> np.ndarray:
        """:meth:`propagate_increment` with the increment of the reported unicycle arc."""
        return self.propagate_increment(poses, odometry_increment(u, w, dt))

    def sample(self, poses: np.ndarray, u: float, w: float, dt: float, rng: np.random.Generator) -> np.ndarray:
        """:meth:`sample_increment` with the increment of the reported unicycle arc."""
        return self.sample_increment(poses, odometry_increment(u, w, dt), rng)

    def increment_jacobians(self, mean: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F = df/dx`` (3, 3) and ``G`` (3, 3), the derivative by the three noisy parts, at ``mean`` (3,)."""
        first, trans, _ = self.decompose(delta)
        heading = float(np.asarray(mean, dtype=float)[2]) + first
        c, s = math.cos(heading), math.sin(heading)
        F = np.array([[1.0, 0.0, -trans * s], [0.0, 1.0, trans * c], [0.0, 0.0, 1.0]])
        if self.omni:  # by (trans, rot, strafe)
            return F, np.array([[c, 0.0, s], [s, 0.0, -c], [0.0, 1.0, 0.0]])
        return F, np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])

    def jacobians(self, mean: np.ndarray, u: float, w: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`increment_jacobians` for the reported unicycle arc's increment."""
        return self.increment_jacobians(mean, odometry_increment(u, w, dt))

    def input_covariance(self, u: float, w: float, dt: float) -> np.ndarray:
        """``diag(deviations^2)`` (3, 3) of the reported arc's increment."""
        return np.diag(self.deviations(odometry_increment(u, w, dt)) ** 2)


def require_motion_model(name: str, value: object) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` has the :class:`MotionModel` members."""
    if not isinstance(value, MotionModel):
        raise ValueError(
            f"{name} must be a motion model (propagate, sample, jacobians, input_covariance), "
            f"got {type(value).__name__}"
        )
