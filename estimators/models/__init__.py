"""The two model interfaces every built-in estimator is driven by: motion and measurement.

An estimator sees the world only through a :class:`~filter_zoo.estimators.models.model.Model`,
whose :attr:`~filter_zoo.estimators.models.model.Model.motion_model` and
:attr:`~filter_zoo.estimators.models.model.Model.measurement_model` are objects with
the members below (structural protocols: any object with these members works,
no base class needed). Poses are ``(x, y, theta)`` rows, shape (N, 3); the
control of one step is the estimator API's reported odometry ``(u, w)`` over
``dt`` seconds.

Motion (:class:`MotionModel`)
    ``propagate`` (noise-free, a batch of poses), ``sample`` (with an explicit
    ``numpy.random.Generator``), and for the Gaussian filters the Jacobians
    ``F = df/dx`` (3, 3) and ``G = df/dv`` (3, k) with respect to a
    ``k``-dimensional input noise ``v`` of covariance ``M`` (k, k), so that
    the process noise is ``Q = G M G^T``. Two implementations:

    * :class:`UnicycleMotionModel`: the exact unicycle arc with noise on the
      reported ``(u, w)`` (:class:`~filter_zoo.world.sensors.noise.OdometryNoise`), the
      default;
    * :class:`OdometryMotionModel`: amcl's odometry models (``diff``, ``omni``
      and their ``-corrected`` forms, with ``alpha1..alpha5``), for logs that
      give pose increments.

Measurement (:class:`MeasurementModel`)
    ``beams`` (indices of the scored beams into a full scan, (B',)),
    ``beam_angles`` (B',) and ``log_likelihood(poses (N, 3), readings (B,)) -> (N,)``,
    all the particle filters need. The Gaussian filters need one of two more:

    * :class:`RangeMeasurementModel` (a beam model): ``expected(poses) -> (N, B')``,
      ``jacobian(poses) -> ((N, B'), (N, B', 3))``, ``noise`` (a range noise
      with a ``variance``) and ``range_max``: the observation is the scored
      readings, ``z = readings[beams]``, ``h(x) = expected``, ``R = var I``;
    * :class:`FieldMeasurementModel` (the likelihood field's residual form):
      ``distances(poses, readings, jacobian=False)`` (end point to nearest
      obstacle, (N, B'), NaN where a reading has no end point) and
      ``sigma_hit``: the observation is ``z = 0``, ``h(x) = distance``, ``H``
      from the distance field's gradient, ``R = sigma_hit^2 I``.

    :class:`~filter_zoo.world.sensors.beam_model.BeamModel` is the first,
    :class:`~filter_zoo.world.sensors.likelihood.LikelihoodFieldModel` the second.
    A Gaussian filter adapts either form to :class:`GaussianMeasurement`
    (``variance``, ``expected``, ``expected_and_jacobian``: ``z = h(x) + v``,
    ``R = diag(variance)``), the one thing its update uses.
"""

from __future__ import annotations

from filter_zoo.estimators.models.measurement import (
    PARTICLE_BLOCK,
    FieldMeasurementModel,
    GaussianMeasurement,
    MeasurementModel,
    RangeMeasurementModel,
    particle_blocks,
    require_measurement_model,
    with_gaussian_spread,
)
from filter_zoo.estimators.models.model import Model
from filter_zoo.estimators.models.motion import (
    ODOMETRY_MODEL_TYPES,
    MotionModel,
    OdometryMotionModel,
    UnicycleMotionModel,
    move_particles,
    odometry_increment,
    positive_mod,
    require_motion_model,
)

__all__ = [
    "ODOMETRY_MODEL_TYPES",
    "PARTICLE_BLOCK",
    "FieldMeasurementModel",
    "GaussianMeasurement",
    "MeasurementModel",
    "Model",
    "MotionModel",
    "OdometryMotionModel",
    "RangeMeasurementModel",
    "UnicycleMotionModel",
    "move_particles",
    "odometry_increment",
    "particle_blocks",
    "positive_mod",
    "require_measurement_model",
    "require_motion_model",
    "with_gaussian_spread",
]
