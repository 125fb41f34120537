"""Comparisons: scenarios, Monte Carlo trials, metrics, the Cramer-Rao bound, a resumable results store and the CLI.

Modules (imported on demand, so ``import comparisons`` stays cheap):

* :mod:`comparisons.scenarios`: :class:`~comparisons.scenarios.Scenario`, the
  built-ins (:data:`~comparisons.scenarios.SCENARIOS`) and TOML scenario files;
* :mod:`comparisons.trials`: one estimator over one recording
  (:func:`~comparisons.trials.run_trial`, :class:`~comparisons.trials.TrialResult`);
* :mod:`comparisons.metrics`: per-step, per-trial and across-seed metrics;
* :mod:`comparisons.bound`: the posterior Cramer-Rao lower bound;
* :mod:`comparisons.runner`: sweeps over scenarios x estimators x runs
  (:func:`~comparisons.runner.run_sweep`);
* :mod:`comparisons.store`: the results directory
  (:class:`~comparisons.store.ResultsStore`);
* :mod:`comparisons.cli`: ``filter-zoo list | simulate | run | bench``.
"""
