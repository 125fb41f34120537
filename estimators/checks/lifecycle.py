"""Checks of the run lifecycle: reset restarts, clones behave like the original, predict adds uncertainty."""

from __future__ import annotations

import numpy as np

from filter_zoo.estimators.checks.estimates import require_estimate_object
from filter_zoo.estimators.checks.framework import (
    Subject,
    conformance_check,
    fail,
    require_reproducible,
    require_same,
    same,
    small_run,
)
from filter_zoo.estimators.checks.recordings import DT, OTHER_RUN_SEED, RUN_SEED, straight_start, tight_prior
from filter_zoo.estimators.priors import UniformPrior


@conformance_check
def check_reset_restarts(subject: Subject, name: str, quick: bool) -> None:
    """An estimator reset after a run behaves exactly like a fresh one: no state leaks between runs."""
    require_reproducible(subject, name)
    used = subject.build()
    small_run(used, quick, seed=OTHER_RUN_SEED, prior=UniformPrior())
    again = small_run(used, quick)
    fresh = small_run(subject.build(), quick)
    require_same(
        subject,
        name,
        again,
        fresh,
        "a run after an earlier run differs from the same run on a fresh instance",
        "make every piece of run state in _reset, not lazily on first use or in the constructor.",
    )


@conformance_check
def check_clone_behaves_like_original(subject: Subject, name: str, quick: bool) -> None:
    """A fresh clone of an estimator, used or not, gives exactly the original's estimates."""
    require_reproducible(subject, name)
    original = subject.original if subject.original is not None else subject.build()
    clone_before = original.clone()
    # A clone is run before the original so that an instance the user passed in is never touched.
    reference = small_run(clone_before, quick)
    clone_after = clone_before.clone()
    repeated = small_run(clone_after, quick)
    require_same(
        subject,
        name,
        reference,
        repeated,
        "a clone of a used estimator behaves differently from the estimator",
        "clone must give a fresh estimator: keep state in _reset, parameters in the constructor.",
    )
    built = subject.build()
    if not same(reference, small_run(built, quick)):
        raise fail(
            subject.label,
            name,
            "a clone behaves differently from a freshly built instance",
            "do not let parameters be changed by running (store them unchanged and never reassign them).",
        )


@conformance_check
def check_predict_grows_uncertainty(subject: Subject, name: str, quick: bool) -> None:
    """Without measurements, the position covariance does not shrink over 20 predicts (straight motion)."""
    estimator = subject.build()
    pose = straight_start(estimator.model.arena, 0.5)
    estimator.reset(tight_prior(pose, 0.02, 0.05), np.random.default_rng(RUN_SEED))
    start = float(np.trace(estimator.estimate().cov[:2, :2]))
    for step in range(20):
        estimator.predict(0.2, 0.0, DT)
        estimate = estimator.estimate()
        require_estimate_object(subject.label, name, estimate, f"after predict {step} without updates")
    end = float(np.trace(estimate.cov[:2, :2]))
    if end < start * (1 - 1e-6):
        raise fail(
            subject.label,
            name,
            f"20 predicts without updates shrank the position covariance trace from {start:.3g} to {end:.3g} m^2",
            "add the process noise from model.odometry (covariance(u, w) or sample(u, w, self.rng)) in _predict.",
        )
