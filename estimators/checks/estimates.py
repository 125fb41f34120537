"""Checks of what an estimator returns: estimates, covariances, headings, particles, diagnostics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from filter_zoo.estimators.checks.framework import Subject, conformance_check, fail, small_run
from filter_zoo.estimators.checks.recordings import (
    DT,
    QUICK_STEPS,
    RELATIVE_TOLERANCE,
    RUN_SEED,
    open_pose,
    small_recording,
    tight_prior,
)
from filter_zoo.estimators.interface import Estimate, Particles
from filter_zoo.estimators.priors import UniformPrior


def require_estimate_object(label: str, name: str, estimate: Any, where: str) -> None:
    """Raise the kit's failure unless ``estimate`` (``name`` of ``label``, at ``where``) is an ``Estimate``."""
    if not isinstance(estimate, Estimate):
        raise fail(
            label,
            name,
            f"estimate() {where} returned {type(estimate).__name__}, not filter_zoo.estimators.Estimate",
            "return Estimate(mean, cov) from _estimate.",
        )
    for field_name, shape in (("mean", (3,)), ("cov", (3, 3))):
        value = getattr(estimate, field_name)
        if not isinstance(value, np.ndarray):
            raise fail(
                label,
                name,
                f"estimate().{field_name} {where} is a {type(value).__name__}, not a numpy array",
                f"return numpy arrays: np.asarray({field_name}, dtype=float).",
            )
        if value.shape != shape:
            raise fail(
                label,
                name,
                f"estimate().{field_name} {where} has shape {value.shape}, not {shape}",
                f"return {field_name} with shape {shape} (x, y, theta).",
            )
        if not np.issubdtype(value.dtype, np.floating):
            raise fail(
                label,
                name,
                f"estimate().{field_name} {where} has dtype {value.dtype}, not float",
                "build it with dtype=float.",
            )
        if not np.all(np.isfinite(value)):
            raise fail(
                label,
                name,
                f"estimate().{field_name} {where} is not finite: {value.tolist()}",
                "guard degenerate cases (all weights zero, singular innovation covariance, inf readings): "
                "recover (re-initialise from the prior, reset weights, skip the update) instead of emitting NaN/inf.",
            )


def require_covariance(label: str, name: str, cov: np.ndarray, where: str) -> None:
    """Raise the kit's failure unless ``cov`` (3, 3) is symmetric and positive semi-definite (relative tolerance)."""
    scale = max(float(np.max(np.abs(cov))), 1e-12)
    asymmetry = float(np.max(np.abs(cov - cov.T)))
    if asymmetry > RELATIVE_TOLERANCE * scale:
        raise fail(
            label,
            name,
            f"estimate().cov {where} is not symmetric: max |P - P^T| = {asymmetry:.3g} (scale {scale:.3g})",
            "symmetrise after each step (filter_zoo.estimators.statistics.symmetrise: P = (P + P.T) / 2) "
            "or use the Joseph-form update.",
        )
    smallest = float(np.linalg.eigvalsh(0.5 * (cov + cov.T)).min())
    if smallest < -RELATIVE_TOLERANCE * scale:
        raise fail(
            label,
            name,
            f"estimate().cov {where} is not positive semi-definite: smallest eigenvalue {smallest:.3g}",
            "repair it (filter_zoo.estimators.statistics.nearest_positive_definite) or use a numerically stable "
            "update (Joseph form, square-root filter).",
        )


def require_heading(label: str, name: str, theta: float, where: str) -> None:
    """Raise the kit's failure unless the heading ``theta`` is in (-pi, pi]."""
    if not -math.pi < theta <= math.pi:
        raise fail(
            label,
            name,
            f"estimate().mean[2] {where} is {theta!r}, outside (-pi, pi]",
            "wrap the heading with filter_zoo.world.kinematics.wrap_angle after every predict and update "
            "(and use a circular mean for particles: filter_zoo.estimators.statistics.circular_mean).",
        )


@conformance_check
def check_estimate_shapes_and_types(subject: Subject, name: str, quick: bool) -> None:
    """``estimate()`` returns an ``Estimate`` with finite float ``mean`` (3,) and ``cov`` (3, 3) at every step."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    estimator.reset(tight_prior(recording.poses[0], 0.05, 0.05), np.random.default_rng(RUN_SEED))
    require_estimate_object(subject.label, name, estimator.estimate(), "right after reset")
    steps = QUICK_STEPS if quick else recording.steps
    estimator.update(recording.ranges[0])
    require_estimate_object(subject.label, name, estimator.estimate(), "after the first update")
    for k in range(steps):
        u, w = map(float, recording.odometry[k])
        estimator.predict(u, w, DT)
        require_estimate_object(subject.label, name, estimator.estimate(), f"after predict {k}")
        estimator.update(recording.ranges[k + 1])
        require_estimate_object(subject.label, name, estimator.estimate(), f"after update {k + 1}")


@conformance_check
def check_covariance_symmetric_psd(subject: Subject, name: str, quick: bool) -> None:
    """Every ``estimate().cov`` is symmetric and positive semi-definite (relative tolerance 1e-9)."""
    estimator = subject.build()
    _, covs = small_run(estimator, quick)
    for step, cov in enumerate(covs):
        require_covariance(subject.label, name, cov, f"at step {step} of the small recording")
    _, covs = small_run(estimator.clone(), quick, prior=UniformPrior())
    for step, cov in enumerate(covs):
        require_covariance(subject.label, name, cov, f"at step {step} from a uniform prior")


@conformance_check
def check_heading_wrapped(subject: Subject, name: str, quick: bool) -> None:
    """``estimate().mean[2]`` stays in (-pi, pi] while the robot turns through +-pi, both ways."""
    estimator = subject.build()
    model = estimator.model
    pose = open_pose(model.arena)
    for start_heading, turn in ((math.pi - 0.05, 1.0), (-math.pi + 0.05, -1.0), (math.pi, 0.5), (-math.pi, -0.5)):
        pose[2] = start_heading
        estimator.reset(tight_prior(pose), np.random.default_rng(RUN_SEED))
        require_heading(
            subject.label, name, float(estimator.estimate().mean[2]), f"after reset at heading {start_heading:.4f}"
        )
        truth = pose.copy()
        for step in range(12):
            estimator.predict(0.0, turn, DT)
            truth[2] += turn * DT
            require_heading(
                subject.label,
                name,
                float(estimator.estimate().mean[2]),
                f"after predict {step} (turning {turn:+} rad/s)",
            )
            estimator.update(model.expected_ranges(truth[None, :])[0])
            require_heading(
                subject.label,
                name,
                float(estimator.estimate().mean[2]),
                f"after update {step} (turning {turn:+} rad/s)",
            )
    means, _ = small_run(estimator.clone(), quick)
    for step, theta in enumerate(means[:, 2]):
        require_heading(subject.label, name, float(theta), f"at step {step} of the small recording")


@conformance_check
def check_estimate_not_aliased(subject: Subject, name: str, quick: bool) -> None:
    """An ``Estimate`` already returned never changes: it is not a view of the filter's state."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    estimator.reset(tight_prior(recording.poses[0], 0.05, 0.05), np.random.default_rng(RUN_SEED))
    estimator.update(recording.ranges[0])
    returned = estimator.estimate()
    snapshot = (returned.mean.copy(), returned.cov.copy())
    for k in range(5):
        u, w = map(float, recording.odometry[k])
        estimator.predict(u, w, DT)
        estimator.update(recording.ranges[k + 1])
        if not (np.array_equal(returned.mean, snapshot[0]) and np.array_equal(returned.cov, snapshot[1])):
            raise fail(
                subject.label,
                name,
                f"an Estimate returned before step {k} changed when the filter moved on "
                f"(mean {snapshot[0].tolist()} became {returned.mean.tolist()})",
                "return copies of the internal arrays from _estimate, not the arrays themselves.",
            )
    current = estimator.estimate()
    before = (current.mean.copy(), current.cov.copy())
    if current.mean.flags.writeable:
        current.mean[:] += 1.0
    if current.cov.flags.writeable:
        current.cov[:] += 1.0
    again = estimator.estimate()
    if not (np.array_equal(again.mean, before[0]) and np.array_equal(again.cov, before[1])):
        raise fail(
            subject.label,
            name,
            "writing into a returned Estimate changed the filter's next estimate",
            "return copies of the internal arrays from _estimate (or read-only arrays).",
        )


@conformance_check
def check_particles(subject: Subject, name: str, quick: bool) -> None:
    """If ``particles`` is not None: finite poses (N, 3) with wrapped headings, weights (N,) >= 0 summing to 1."""
    estimator = subject.build()
    small_run(estimator, quick=True)
    particles = estimator.particles
    if particles is None:
        if subject.tags().holds_particles:
            raise fail(
                subject.label,
                name,
                "it is tagged holds_particles=True but particles is None after a run",
                "return Particles(poses, weights) from the particles property, or drop the tag.",
            )
        return
    if not isinstance(particles, Particles):
        raise fail(
            subject.label,
            name,
            f"particles is a {type(particles).__name__}, not filter_zoo.estimators.Particles",
            "return Particles(poses, weights) or None.",
        )
    poses, weights = np.asarray(particles.poses), np.asarray(particles.weights)
    if poses.ndim != 2 or poses.shape[1] != 3 or weights.shape != (poses.shape[0],) or poses.shape[0] < 1:
        raise fail(
            subject.label,
            name,
            f"particles have poses {poses.shape} and weights {weights.shape}",
            "poses must be (N, 3) and weights (N,) with N >= 1.",
        )
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(weights))):
        raise fail(
            subject.label,
            name,
            "particle poses or weights are not finite",
            "recover degenerate weights before exposing them.",
        )
    if (weights < 0).any() or not math.isclose(float(weights.sum()), 1.0, rel_tol=0, abs_tol=1e-9):
        raise fail(
            subject.label,
            name,
            f"weights are not a normalised distribution (sum {weights.sum():.12g}, min {weights.min():.3g})",
            "normalise: weights = np.exp(log_weights - scipy.special.logsumexp(log_weights)).",
        )
    outside = (poses[:, 2] <= -math.pi) | (poses[:, 2] > math.pi)
    if outside.any():
        raise fail(
            subject.label,
            name,
            f"{int(outside.sum())} particle headings lie outside (-pi, pi]",
            "wrap particle headings with filter_zoo.world.kinematics.wrap_angle after each motion step.",
        )


@conformance_check
def check_diagnostics(subject: Subject, name: str, quick: bool) -> None:
    """``diagnostics()`` after a run is a dict mapping strings to finite real numbers."""
    estimator = subject.build()
    small_run(estimator, quick=True)
    report = estimator.diagnostics()
    if not isinstance(report, dict):
        raise fail(
            subject.label,
            name,
            f"diagnostics() returned {type(report).__name__}, not dict",
            "return a dict (the base class returns dict(self.counters)).",
        )
    for key, value in report.items():
        if (
            not isinstance(key, str)
            or isinstance(value, bool)
            or not isinstance(value, (int, float, np.integer, np.floating))
            or not np.isfinite(value)
        ):
            raise fail(
                subject.label,
                name,
                f"diagnostics() entry {key!r}: {value!r} is not a string mapped to a finite number",
                "report counts and sizes as plain numbers, e.g. self.counters['recoveries'] += 1.",
            )
