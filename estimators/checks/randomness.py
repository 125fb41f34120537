"""Checks that randomness comes from the generator given to reset, and only from it."""

from __future__ import annotations

import random
from typing import Any

import numpy as np

from filter_zoo.estimators.checks.framework import Subject, conformance_check, fail, require_same, same, small_run
from filter_zoo.estimators.checks.recordings import OTHER_RUN_SEED, RUN_SEED, small_recording
from filter_zoo.estimators.priors import UniformPrior


@conformance_check
def check_same_seed_reproducible(subject: Subject, name: str, quick: bool) -> None:
    """Two fresh instances reset with equal seeds give bit-identical estimate sequences."""
    first = small_run(subject.build(), quick)
    second = small_run(subject.build(), quick)
    require_same(
        subject,
        name,
        first,
        second,
        "two runs with the same seed differ",
        "draw all randomness from self.rng (never np.random.<fn>, random, time or unseeded "
        "default_rng()), and avoid iteration over sets or dicts keyed by ids.",
    )


@conformance_check
def check_seed_dependence(subject: Subject, name: str, quick: bool) -> None:
    """An estimator tagged stochastic changes with the seed, one tagged deterministic does not; untagged, either is fine."""
    estimator = subject.build()
    declared = subject.tags().stochastic
    if declared is None:
        return  # not declared: whichever way it behaves is what it is (reproducibility is checked elsewhere)
    first = small_run(estimator, quick, seed=RUN_SEED)
    second = small_run(estimator.clone(), quick, seed=OTHER_RUN_SEED)
    if declared and same(first, second):
        raise fail(
            subject.label,
            name,
            "it is tagged stochastic=True but two different seeds gave identical estimates",
            "draw the randomness from self.rng (reset's generator), not from a generator made in the "
            "constructor or a fixed seed; or tag it stochastic=False if the filter is deterministic.",
        )
    if not declared:
        require_same(
            subject,
            name,
            first,
            second,
            "it is tagged stochastic=False but different seeds gave different estimates",
            "tag it stochastic=True, since the output depends on the generator.",
        )


@conformance_check
def check_no_global_random_state(subject: Subject, name: str, quick: bool) -> None:
    """Building, resetting, running and cloning leave ``np.random``'s and ``random``'s global state untouched."""
    small_recording(subject.build().model)  # simulate the scenario outside the watched window
    numpy_state: Any = np.random.get_state()
    python_state = random.getstate()
    estimator = subject.build()
    small_run(estimator, quick=True)
    small_run(estimator.clone(), quick=True, prior=UniformPrior())
    after: Any = np.random.get_state()
    numpy_same = (
        numpy_state[0] == after[0] and np.array_equal(numpy_state[1], after[1]) and numpy_state[2:] == after[2:]
    )
    if not numpy_same or random.getstate() != python_state:
        raise fail(
            subject.label,
            name,
            f"the global {'numpy.random' if not numpy_same else 'random'} state changed",
            "replace np.random.<fn>(...) and random.<fn>(...) by self.rng.<fn>(...); libraries that "
            "only use the global state (e.g. filterpy.monte_carlo resamplers) need a generator-based "
            "replacement.",
        )
