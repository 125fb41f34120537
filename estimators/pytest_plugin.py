"""The filter-zoo pytest plugin: fixtures and assertion helpers for estimator tests.

Installed with the package (entry point ``pytest11: filter_zoo``), so any
project that has filter-zoo installed gets, in its own tests:

Fixtures
    ``rng``
        A seeded ``numpy.random.Generator``. The seed is
        :data:`DEFAULT_SEED` unless the test carries
        ``@pytest.mark.filter_zoo_seed(N)`` or pytest runs with
        ``--filter-zoo-seed N`` (the marker wins).
    ``default_model``
        :class:`filter_zoo.estimators.models.model.Model` with the default arena, rangefinder
        and odometry noise.
    ``small_recording``
        The conformance kit's small recorded scenario (a Braitenberg run in
        the default arena, analytic sensor, default noise), simulated once per
        process; see :func:`filter_zoo.estimators.checks.small_recording`.
    ``straight_recording``
        The kit's straight run: 0.1 m/s for 16 s, noise-free odometry, 5 mm
        range noise; see :func:`filter_zoo.estimators.checks.straight_recording`.

Assertion helpers (plain functions; import them from this module)
    :func:`assert_nees_consistent`, :func:`assert_success_rate`,
    :func:`assert_tracks`.

Sizing statistical tests
    :func:`required_runs` (runs a success-rate test needs for a stated power)
    and :func:`binomial_power`, the same rule :func:`assert_success_rate` uses.

The module imports only numpy at load time (pytest loads it in every session);
the kit, scipy and the simulator are imported when a fixture or helper is used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

if TYPE_CHECKING:
    from filter_zoo.estimators.interface import Estimator
    from filter_zoo.estimators.models.model import Model
    from filter_zoo.estimators.priors import Prior
    from filter_zoo.world.recording import Recording

if TYPE_CHECKING:
    from filter_zoo.estimators.power import RunRequirement


def required_runs(claimed: float, shortfall: float, alpha: float = 0.05, power: float = 0.8) -> RunRequirement:
    """Runs a one-sided exact binomial test of ``rate >= claimed`` needs to detect ``claimed - shortfall``.

    Returns ``(runs, critical_count, power, size)``: fail the claim at ``critical_count``
    successes or fewer. See :func:`filter_zoo.estimators.power.required_runs`; e.g.
    ``required_runs(0.9, 0.1)`` asks for 78 runs that fail at 65 or fewer.
    """
    from filter_zoo.estimators.power import required_runs as compute

    return compute(claimed, shortfall, alpha=alpha, power=power)


def binomial_power(runs: int, claimed: float, true_rate: float, alpha: float = 0.05) -> float:
    """Power of :func:`assert_success_rate`'s test with ``runs`` runs when the true rate is ``true_rate``."""
    from filter_zoo.estimators.power import binomial_power as compute

    return compute(runs, claimed, true_rate, alpha=alpha)


#: Seed of the ``rng`` fixture when neither the marker nor the option sets one.
DEFAULT_SEED = 20240917
_MARKER = "filter_zoo_seed"


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--filter-zoo-seed``, the seed of the plugin's ``rng`` fixture."""
    group = parser.getgroup("filter-zoo")
    group.addoption(
        "--filter-zoo-seed",
        action="store",
        type=int,
        default=None,
        help=f"seed of the filter-zoo 'rng' fixture (default {DEFAULT_SEED}; a filter_zoo_seed marker wins)",
    )


def pytest_configure(config: pytest.Config) -> None:
    """Declare the plugin's seed marker."""
    config.addinivalue_line(
        "markers", f"{_MARKER}(seed): seed the filter-zoo 'rng' fixture for this test (an int >= 0)"
    )


def _requested_seed(request: pytest.FixtureRequest) -> int:
    marker = request.node.get_closest_marker(_MARKER)
    if marker is not None:
        if len(marker.args) != 1 or marker.kwargs:
            raise ValueError(
                f"@pytest.mark.{_MARKER} takes exactly one seed, got args={marker.args} kwargs={marker.kwargs}"
            )
        seed = marker.args[0]
    else:
        option = request.config.getoption("--filter-zoo-seed", default=None)
        seed = DEFAULT_SEED if option is None else option
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"filter-zoo seed must be an int >= 0, got {seed!r}")
    return int(seed)


@pytest.fixture
def rng(request: pytest.FixtureRequest) -> np.random.Generator:
    """A fresh ``numpy.random.Generator`` seeded by marker, option, or :data:`DEFAULT_SEED`."""
    return np.random.default_rng(_requested_seed(request))


@pytest.fixture
def default_model() -> Model:
    """The default :class:`~filter_zoo.estimators.models.model.Model` (default arena, rangefinder, odometry noise)."""
    from filter_zoo.estimators.models.model import Model

    return Model()


@pytest.fixture
def small_recording() -> Recording:
    """The conformance kit's small scenario, simulated once per process (read-only arrays)."""
    from filter_zoo.estimators.checks import small_recording as kit_recording

    return kit_recording()


@pytest.fixture
def straight_recording() -> Recording:
    """The kit's straight run (0.1 m/s, noise-free odometry, 5 mm range noise), simulated once per process."""
    from filter_zoo.estimators.checks import straight_recording as kit_recording

    return kit_recording()


# --------------------------------------------------------------------------- assertion helpers
def assert_nees_consistent(
    nees: np.ndarray, dof: int = 3, confidence: float = 0.95, min_fraction: float = 0.9
) -> tuple[float, float]:
    """Assert that the normalised estimation error squared is chi-square consistent.

    For ``R`` independent runs of a consistent filter, ``R`` times the
    run-averaged NEES at each step is chi-square with ``R * dof`` degrees of
    freedom (Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to
    Tracking and Navigation*, 5.4.2). The average must fall inside the
    two-sided ``confidence`` band at no fewer than ``min_fraction`` of the steps.

    Parameters
    ----------
    nees : array_like, shape (runs, steps)
        ``e^T P^-1 e`` per run and step (heading residual wrapped).
    dof : int
        State dimension (3 for ``x, y, theta``).
    confidence : float
        Two-sided probability of the band, in (0, 1).
    min_fraction : float
        Required fraction of steps inside the band, in [0, 1].

    Returns
    -------
    (low, high) : tuple of float
        The band of the run-averaged NEES.

    Raises
    ------
    AssertionError
        If too few steps are inside the band; the message gives the fraction,
        the band and whether the filter is over- or under-confident.
    ValueError
        If an argument is malformed.
    """
    from filter_zoo.estimators.statistics import nees_band

    values = np.asarray(nees, dtype=float)
    if values.ndim != 2 or values.shape[0] < 1 or values.shape[1] < 1:
        raise ValueError(f"nees must have shape (runs, steps) with both >= 1, got {values.shape}")
    if np.isnan(values).any() or (values < 0).any():
        raise ValueError("nees must hold non-negative numbers (no NaN); a NaN means the filter produced one")
    if isinstance(dof, bool) or int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not 0 <= min_fraction <= 1:
        raise ValueError(f"min_fraction must be in [0, 1], got {min_fraction!r}")
    runs = values.shape[0]
    low, high = nees_band(runs, int(dof), confidence)
    average = values.mean(axis=0)
    inside = (average >= low) & (average <= high)
    fraction = float(inside.mean())
    if fraction < min_fraction:
        above = float((average > high).mean())
        below = float((average < low).mean())
        verdict = (
            "over-confident (covariance too small: inflate process noise or measurement noise)"
            if above >= below
            else "under-confident (covariance too large: the assumed noise is too pessimistic)"
        )
        raise AssertionError(
            f"NEES inconsistent: run-averaged NEES over {runs} runs was inside the {confidence:.0%} chi-square "
            f"band [{low:.3f}, {high:.3f}] (dof={dof}) at {fraction:.1%} of {values.shape[1]} steps, "
            f"need >= {min_fraction:.1%}; {above:.1%} of steps above, {below:.1%} below; "
            f"median average NEES {float(np.median(average)):.3f} (ideal {dof}). The filter looks {verdict}."
        )
    return float(low), float(high)


def assert_success_rate(successes: Any, runs: int | None = None, at_least: float = 0.9, alpha: float = 0.05) -> Any:
    """Assert that a success rate is not significantly below ``at_least``.

    One-sided exact binomial test (``scipy.stats.binomtest``, alternative
    ``"less"``) of H0 "the true rate is at least ``at_least``": the assertion
    fails when the p-value is below ``alpha``. Use ``alpha=1`` to demand the
    observed fraction itself reach ``at_least`` (the literal "in at least 90 %
    of 50 runs" reading), since then any observed shortfall fails.

    Parameters
    ----------
    successes : int or array_like of bool
        The number of successful runs, or one flag per run (then ``runs`` may
        be omitted).
    runs : int, optional
        Number of runs.
    at_least : float
        Claimed minimum success probability, in [0, 1].
    alpha : float
        Significance level, in (0, 1].

    Returns
    -------
    scipy.stats BinomTestResult
        With ``pvalue`` and ``proportion_ci()``.
    """
    from scipy import stats

    if np.ndim(successes) == 0:
        count = successes
        if runs is None:
            raise ValueError("runs must be given when successes is a count")
    else:
        flags = np.asarray(successes)
        if flags.ndim != 1 or flags.dtype != bool:
            raise ValueError(
                f"successes must be a count or a 1-D array of bools, got dtype {flags.dtype} shape {flags.shape}"
            )
        count = int(flags.sum())
        if runs is not None and runs != flags.size:
            raise ValueError(f"runs={runs!r} does not match the {flags.size} flags given")
        runs = flags.size
    if isinstance(runs, bool) or int(runs) != runs or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    if isinstance(count, bool) or int(count) != count or not 0 <= count <= runs:
        raise ValueError(f"successes must be an integer in [0, runs={runs}], got {count!r}")
    if not 0 <= at_least <= 1:
        raise ValueError(f"at_least must be in [0, 1], got {at_least!r}")
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
    result = stats.binomtest(int(count), int(runs), at_least, alternative="less")
    # alpha = 1 is the literal reading (any observed shortfall fails); below it, the binomial test decides.
    failed = count / runs < at_least if alpha >= 1 else result.pvalue < alpha
    if failed:
        interval = result.proportion_ci(confidence_level=1 - min(alpha, 0.5))
        raise AssertionError(
            f"success rate {count}/{runs} = {count / runs:.1%} is below the required {at_least:.1%} "
            f"(one-sided binomial p = {result.pvalue:.3g}, alpha = {alpha}; "
            f"upper confidence bound of the true rate {interval.high:.1%})"
        )
    return result


def assert_tracks(
    estimator: Estimator,
    recording: Recording,
    max_rmse: float,
    *,
    prior: Prior | None = None,
    rng: np.random.Generator | None = None,
) -> float:
    """Run ``estimator`` over ``recording`` and assert its position RMSE is at most ``max_rmse``.

    Parameters
    ----------
    estimator : Estimator
        Reset by this call.
    recording : Recording
    max_rmse : float
        Bound on the root-mean-square position error (m) over all estimates.
    prior : Prior, optional
        Default: a tight Gaussian (2 cm, 0.02 rad) at the true start pose.
    rng : numpy.random.Generator, optional
        Default: seeded with :data:`DEFAULT_SEED`.

    Returns
    -------
    float
        The position RMSE (m).
    """
    from filter_zoo.estimators.checks.accuracy import describe_errors, position_errors
    from filter_zoo.estimators.checks.recordings import replay, tight_prior

    if not max_rmse > 0:
        raise ValueError(f"max_rmse must be > 0, got {max_rmse!r}")
    prior = tight_prior(recording.poses[0]) if prior is None else prior
    rng = np.random.default_rng(DEFAULT_SEED) if rng is None else rng
    means, _ = replay(estimator, recording, prior, rng)
    errors = position_errors(means, recording)
    rmse = float(np.sqrt(np.mean(errors**2)))
    if not rmse <= max_rmse:
        raise AssertionError(
            f"{type(estimator).__name__} position RMSE {rmse:.3f} m over {recording.steps} steps exceeds "
            f"{max_rmse} m ({describe_errors(errors)})"
        )
    return rmse
