"""Checks of the inputs an estimator is given: malformed, extreme, or shared with the caller; and both priors."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from filter_zoo.estimators.checks.estimates import require_covariance, require_estimate_object, require_heading
from filter_zoo.estimators.checks.framework import (
    Subject,
    conformance_check,
    fail,
    require_refused_before_reset,
    require_reproducible,
    small_run,
)
from filter_zoo.estimators.checks.recordings import DT, QUICK_STEPS, RUN_SEED, open_pose, small_recording, tight_prior
from filter_zoo.estimators.interface import Estimate, Estimator
from filter_zoo.estimators.priors import GaussianPrior, Prior, UniformPrior


@conformance_check
def check_inputs_not_mutated(subject: Subject, name: str, quick: bool) -> None:
    """``update`` does not write into or keep the caller's ranges array; the prior is left as given."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05)
    prior_mean, prior_cov = prior.mean.copy(), prior.cov.copy()
    steps = min(QUICK_STEPS if quick else recording.steps, 20)
    estimator.reset(prior, np.random.default_rng(RUN_SEED))
    outputs = []
    for k in range(steps + 1):
        if k:
            u, w = map(float, recording.odometry[k - 1])
            estimator.predict(u, w, DT)
        readings = np.array(recording.ranges[k], dtype=float)  # writable, unlike the recording's
        if k % 3 == 0:
            readings[0] = np.inf
        given = readings.copy()
        estimator.update(readings)
        if not np.array_equal(readings, given):
            raise fail(
                subject.label,
                name,
                f"update() changed the ranges it was given: {given.tolist()} became {readings.tolist()}",
                "work on a copy (np.minimum(ranges, max_range) makes one) instead of writing in place.",
            )
        readings[:] = 0.123  # a filter that kept a reference would now see these
        estimate = estimator.estimate()
        outputs.append((estimate.mean.copy(), estimate.cov.copy()))
    if not (np.array_equal(prior.mean, prior_mean) and np.array_equal(prior.cov, prior_cov)):
        raise fail(
            subject.label, name, "the prior's mean or covariance changed", "copy prior.moments() before editing."
        )
    require_reproducible(subject, name)
    twin = subject.build()
    twin.reset(prior, np.random.default_rng(RUN_SEED))
    for k in range(steps + 1):
        if k:
            u, w = map(float, recording.odometry[k - 1])
            twin.predict(u, w, DT)
        readings = np.array(recording.ranges[k], dtype=float)
        if k % 3 == 0:
            readings[0] = np.inf
        twin.update(readings)
        estimate = twin.estimate()
        if not (np.array_equal(estimate.mean, outputs[k][0]) and np.array_equal(estimate.cov, outputs[k][1])):
            raise fail(
                subject.label,
                name,
                f"overwriting a ranges array after update() changed later estimates (step {k})",
                "copy the readings you keep: self._last = np.array(ranges) rather than self._last = ranges.",
            )


@conformance_check
def check_inf_and_max_range_readings(subject: Subject, name: str, quick: bool) -> None:
    """All-``inf``, all-max-range, all-zero and mixed scans are accepted and the estimate stays finite and PSD."""
    estimator = subject.build()
    model = estimator.model
    beams = model.rangefinder.beam_count
    max_range = model.rangefinder.max_range
    pose = open_pose(model.arena)
    mixed = model.expected_ranges(pose[None, :])[0].copy()
    mixed[::2] = np.inf
    scans = {
        "all inf": np.full(beams, np.inf),
        "all max_range": np.full(beams, max_range),
        "all zero": np.zeros(beams),
        "mixed inf/finite": mixed,
        "just above max_range": np.full(beams, np.nextafter(max_range, np.inf)),
    }
    for prior_name, prior in (("a tight Gaussian prior", tight_prior(pose)), ("a uniform prior", UniformPrior())):
        estimator.reset(prior, np.random.default_rng(RUN_SEED))
        for scan_name, scan in scans.items():
            where = f"after an {scan_name} scan from {prior_name}"
            estimator.update(scan)
            estimate = estimator.estimate()
            require_estimate_object(subject.label, name, estimate, where)
            require_covariance(subject.label, name, estimate.cov, where)
            require_heading(subject.label, name, float(estimate.mean[2]), where)
            estimator.predict(0.1, 0.0, DT)
            estimate = estimator.estimate()
            require_estimate_object(subject.label, name, estimate, f"after a predict following the {scan_name} scan")
        # The filter must still work normally after the extremes.
        estimator.update(model.expected_ranges(pose[None, :])[0])
        require_estimate_object(
            subject.label, name, estimator.estimate(), f"after a normal scan following the extremes ({prior_name})"
        )


def _bad_calls(beams: int, prior: Prior) -> list[tuple[str, str, Callable[[Estimator], Any]]]:
    """(description, argument the message must name, call) for every malformed call."""
    good = np.ones(beams)
    nan = good.copy()
    nan[0] = np.nan
    negative = good.copy()
    negative[-1] = -0.1
    return [
        ("update with one reading too many", "ranges", lambda e: e.update(np.ones(beams + 1))),
        ("update with one reading too few", "ranges", lambda e: e.update(np.ones(max(beams - 1, 0)))),
        ("update with a 2-D array", "ranges", lambda e: e.update(np.ones((1, beams)))),
        ("update with a NaN reading", "ranges", lambda e: e.update(nan)),
        ("update with a negative reading", "ranges", lambda e: e.update(negative)),
        ("update with text readings", "ranges", lambda e: e.update(["far"] * beams)),
        ("update with complex readings", "ranges", lambda e: e.update(good * (1 + 1j))),
        ("update with None", "ranges", lambda e: e.update(None)),
        ("predict with dt = 0", "dt", lambda e: e.predict(0.1, 0.0, 0.0)),
        ("predict with dt < 0", "dt", lambda e: e.predict(0.1, 0.0, -0.1)),
        ("predict with dt = NaN", "dt", lambda e: e.predict(0.1, 0.0, math.nan)),
        ("predict with u = inf", "u", lambda e: e.predict(math.inf, 0.0, DT)),
        ("predict with w = NaN", "w", lambda e: e.predict(0.1, math.nan, DT)),
        ("predict with an array u", "u", lambda e: e.predict(np.array([0.1, 0.2]), 0.0, DT)),
        ("predict with u = None", "u", lambda e: e.predict(None, 0.0, DT)),
        ("predict with a text w", "w", lambda e: e.predict(0.1, "left", DT)),
        ("predict with a complex dt", "dt", lambda e: e.predict(0.1, 0.0, 0.1 + 0j)),
        ("predict with a bool u", "u", lambda e: e.predict(True, 0.0, DT)),
        ("reset with a prior that is not a Prior", "prior", lambda e: e.reset("uniform", np.random.default_rng(0))),
        ("reset with an int seed as rng", "rng", lambda e: e.reset(prior, 42)),
        ("reset with a legacy RandomState", "rng", lambda e: e.reset(prior, np.random.RandomState(0))),
    ]


@conformance_check
def check_bad_input_rejected(subject: Subject, name: str, quick: bool) -> None:
    """Malformed calls raise ``ValueError`` naming the argument, and leave the state exactly as it was."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = tight_prior(recording.poses[0], 0.05, 0.05)
    require_refused_before_reset(
        subject, name, lambda: estimator.predict(0.1, 0.0, DT), "predict() before reset()", "predict"
    )
    require_reproducible(subject, name)
    twin = subject.build()
    for instance in (estimator, twin):
        instance.reset(prior, np.random.default_rng(RUN_SEED))
        instance.update(recording.ranges[0])
        u, w = map(float, recording.odometry[0])
        instance.predict(u, w, DT)
    for description, argument, call in _bad_calls(estimator.model.rangefinder.beam_count, prior):
        try:
            call(estimator)
        except ValueError as error:
            if argument not in str(error):
                raise fail(
                    subject.label,
                    name,
                    f"{description} raised ValueError({str(error)!r}), which does not name {argument!r}",
                    f"name the argument in the message, e.g. ValueError(f'{argument} must ..., got {{value!r}}').",
                ) from error
        except Exception as error:
            raise fail(
                subject.label,
                name,
                f"{description} raised {type(error).__name__}: {error}, not ValueError",
                "validate the arguments first and raise ValueError naming the argument.",
            ) from error
        else:
            raise fail(
                subject.label,
                name,
                f"{description} was accepted",
                "reject it with ValueError naming the argument (the base class's public verbs do this; "
                "do not override them).",
            )
    for k in range(1, 6):
        for instance in (estimator, twin):
            instance.update(recording.ranges[k])
            u, w = map(float, recording.odometry[k])
            instance.predict(u, w, DT)
        mine, theirs = estimator.estimate(), twin.estimate()
        if not (np.array_equal(mine.mean, theirs.mean) and np.array_equal(mine.cov, theirs.cov)):
            raise fail(
                subject.label,
                name,
                f"after rejected calls the estimator no longer matches an identical twin that never got them "
                f"(step {k}: mean {mine.mean.tolist()} vs {theirs.mean.tolist()})",
                "validate every argument before touching state or drawing from self.rng.",
            )


# =========================================================================== checks: priors
@conformance_check
def check_gaussian_prior(subject: Subject, name: str, quick: bool) -> None:
    """Right after ``reset`` from a Gaussian prior the estimate matches it; a run from it stays finite."""
    estimator = subject.build()
    recording = small_recording(estimator.model)
    prior = GaussianPrior(recording.poses[0], np.diag([0.1**2, 0.05**2, 0.1**2]))
    estimator.reset(prior, np.random.default_rng(RUN_SEED))
    estimate = estimator.estimate()
    require_estimate_object(subject.label, name, estimate, "right after reset from a Gaussian prior")
    residual = estimate.mean - prior.mean
    residual[2] = (residual[2] + math.pi) % (2 * math.pi) - math.pi
    distance = float(np.sqrt(residual @ np.linalg.solve(prior.cov, residual)))
    # One prior standard deviation: a particle set of 20 or more draws lands well inside it.
    if distance > 1.0:
        raise fail(
            subject.label,
            name,
            f"the estimate right after reset is {distance:.2f} prior standard deviations from the prior mean "
            f"({estimate.mean.tolist()} vs {prior.mean.tolist()})",
            "start from the prior: particles = prior.sample(n, self.rng, arena), or mean, cov = prior.moments(arena).",
        )
    ratio = float(np.trace(estimate.cov) / np.trace(prior.cov))
    if not 0.5 <= ratio <= 2.0:
        raise fail(
            subject.label,
            name,
            f"the covariance right after reset has {ratio:.2f} times the prior's trace (expected about 1)",
            "start from the prior's covariance (or samples of it).",
        )
    means, covs = small_run(estimator.clone(), quick, prior=prior)
    for step in range(len(means)):
        require_estimate_object(
            subject.label, name, Estimate(means[step], covs[step]), f"at step {step} from a Gaussian prior"
        )


@conformance_check
def check_uniform_prior(subject: Subject, name: str, quick: bool) -> None:
    """From a uniform prior the estimate is finite, inside the arena and not over-confident; a run from it stays finite."""
    estimator = subject.build()
    arena = estimator.model.arena
    estimator.reset(UniformPrior(), np.random.default_rng(RUN_SEED))
    estimate = estimator.estimate()
    require_estimate_object(subject.label, name, estimate, "right after reset from a uniform prior")
    x_min, x_max, y_min, y_max = arena.bounds
    if not (x_min <= estimate.mean[0] <= x_max and y_min <= estimate.mean[1] <= y_max):
        raise fail(
            subject.label,
            name,
            f"the uniform prior's estimate {estimate.mean.tolist()} lies outside the arena {arena.bounds}",
            "sample the prior with prior.sample(n, self.rng, arena) or use prior.moments(arena).",
        )
    _, uniform_cov = arena.uniform_moments()
    ratio = float(np.trace(estimate.cov[:2, :2]) / np.trace(uniform_cov[:2, :2]))
    if ratio < 0.5:
        raise fail(
            subject.label,
            name,
            f"right after a uniform reset the position covariance has only {ratio:.2f} times the uniform "
            "distribution's trace: the filter claims knowledge it does not have",
            "represent the uniform prior honestly: samples of it, or its moment-matched Gaussian prior.moments(arena).",
        )
    means, covs = small_run(estimator.clone(), quick, prior=UniformPrior())
    for step in range(len(means)):
        require_estimate_object(
            subject.label, name, Estimate(means[step], covs[step]), f"at step {step} from a uniform prior"
        )
