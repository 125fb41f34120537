r"""The results directory of a sweep: one file per trial, written atomically, and tables built from them.

Parts: :mod:`.directory` (:class:`ResultsStore`: where each file lives, the
listings, skipping and quarantine), :mod:`.files` (portable names, JSON, trial
and bound files read through size caps), :mod:`.columns` (how a trial's
per-step arrays are stored: typed columns in two xz-compressed groups, with
their precision), :mod:`.index` (``summaries.npz``, every trial's metadata in
one table), :mod:`.frames` (the summary table itself, stored there for a
directory that has not changed), :mod:`.locking` (the write lock) and :mod:`.tables` (the summary
and aggregate tables, and which runs a figure draws).

Layout of ``DIR`` (every file is written to a temporary file in the same
folder and moved into place with ``os.replace``, so a reader or a killed
sweep never sees half a file)::

    DIR/sweep.json                                 sweep configuration (see below)
    DIR/recordings/<scenario>/run-<i>.npz          one recording per scenario and run,
                                                   shared byte for byte by every estimator
    DIR/trials/<scenario>/<label>/run-<i>.npz      one trial: JSON "meta" + its per-step arrays' two column groups
    DIR/bounds/<scenario>.npz                      the Cramer-Rao bound (times, covariance, runs)
    DIR/summary.csv                                one row per trial, regenerated from the trial files
    DIR/summaries.npz                              every trial file's metadata and metrics, keyed by the
                                                   file's size, mtime and inode, and the summary table
                                                   itself (a cache: rebuilt if damaged or out of date)
    DIR/quarantine/<same relative path>            unreadable files moved aside by a resumed sweep
    DIR/.lock                                      the write lock: holder's pid and host

Healing. Every file is read through a size cap on its ``.npy`` headers and
checked (a trial file's metadata must match its own path, so a file copied
under another name is not counted twice). Readers (:meth:`ResultsStore.summary`
and the listings) skip a file they cannot use and remember it,
:meth:`ResultsStore.skipped_files`; a resumed sweep moves such files to
``quarantine/`` (:meth:`ResultsStore.quarantine_damaged`) and redoes them. A
damaged ``sweep.json`` is an error naming it and how to recover.

Locking. :meth:`ResultsStore.lock` holds an advisory ``flock`` on ``DIR/.lock``
while a sweep writes; a second sweep on the same directory is refused with
one line naming the holder, and a lock whose holder died is taken over (the
kernel drops a dead process's ``flock``).

``<label>`` is the estimator label (``pf[particle_count=2000]``) encoded by
:func:`~filter_zoo.comparisons.store.names.file_name`: characters that are
not portable in file names (``/ \ : * ? " < > |``, control and non-ASCII
ones) and ``%`` itself percent-encoded, so two labels never share a folder
(``a/b`` is ``a%2Fb``, ``a_b`` stays ``a_b``); the exact label is inside each
file and checked against its path. Folders written by earlier versions
(unportable characters replaced by ``_``) are still read, and a resumed sweep
renames them (:meth:`ResultsStore.migrate_legacy_names`).

Identity. Every trial records the sweep's root seed (``info["root_seed"]``)
and every recording a stamp, ``extra["sweep"] = {"root_seed", "scenario",
"run"}``. A recording whose stamp is not its own path's (copied or
overwritten with another run's) is skipped by readers and redone by a resumed
sweep, and a sweep refuses to add to a directory whose files were made with
another seed, even when ``sweep.json`` is gone
(:meth:`ResultsStore.check_identity`).

``sweep.json`` holds ``root_seed``, ``runs``, ``scenarios`` (name -> the
scenario's tables, :meth:`~filter_zoo.comparisons.scenarios.Scenario.to_dict`),
``estimators`` (label -> ``{"name", "params", "label", "spec", "tags"}``, ``spec``
being :attr:`~filter_zoo.comparisons.sweeps.trials.EstimatorConfig.spec`, the canonical spelling), ``spawn_keys``
(how each stream's ``numpy.random.SeedSequence`` spawn key is formed),
``command`` (the command line) and ``versions`` (Python and package versions).

A trial file's arrays are those of :class:`~filter_zoo.comparisons.sweeps.trials.TrialResult`
(``times``, ``true_poses``, ``means``, ``covs``, ``predict_wall``,
``predict_cpu``, ``update_wall``, ``update_cpu``, ``snapshot_steps``,
``snapshot_poses``, ``snapshot_weights``, and ``diagnostics/<key>`` for each
diagnostic), stored as :mod:`.columns` describes (``meta["layout"]``; files of
earlier versions, one member per array, are read as they are, or rewritten by
``filter-zoo migrate DIR``); ``meta`` is UTF-8 JSON with ``scenario``, ``label``, ``run``,
``status`` (``"ok"`` or ``"failed"``), ``error`` (the traceback of a failed
trial), ``kidnap_step``, ``info`` (estimator name, parameters, canonical
``spec``, ``class`` as ``module:QualName``, ``tags`` (the estimator's tags as a dict), spawn keys; enough to label
results without importing the estimator) and
``metrics`` (:class:`~filter_zoo.comparisons.measures.metrics.TrialMetrics`).

The summary is CSV rather than Parquet: every tool reads it, and it needs no
pyarrow. Its columns: ``scenario``, ``estimator`` (the label),
``estimator_name``, ``estimator_spec`` (the canonical spec), ``estimator_family`` (the ``family`` tag stored
at sweep time: ``particle``, ``gaussian`` or ``other``), ``run``, ``status``, ``error`` (last line of the
traceback), every :class:`~filter_zoo.comparisons.measures.metrics.TrialMetrics` field,
``bound_position_rms``, ``rmse_to_bound`` (position RMSE over the
scenario's bound, over the steps ``ratio_basis`` names: ``"whole run"``, or
``"converged part"`` where the prior is uniform or the robot is kidnapped,
see :mod:`filter_zoo.comparisons.measures.metrics`), ``ratio_rmse`` and
``ratio_bound_rms`` (the two terms of that ratio), ``truncation_share``
(share of steps the truncation changed the belief, Gaussian filters), and
for each diagnostic ``<key>`` (final value: totals for counters) and ``<key>_mean`` (mean over the run, e.g. particle count).

Public API used by the report generator (kept stable):

* ``ResultsStore(path)``
* ``.config() -> dict`` (empty if no sweep ran here)
* ``.summary() -> pandas.DataFrame``: one row per trial, read from the trial files
* ``.aggregate() -> pandas.DataFrame``: per scenario x estimator, see
  :func:`filter_zoo.comparisons.measures.metrics.aggregate`, plus ``bound_position_rms`` and
  ``pooled_rmse_to_bound`` (pooled RMSE over the bound: the headline ratio) and ``ratio_basis``
* ``.trial(scenario, label, run) -> TrialResult``
* ``.per_step(scenario, label, run, names) -> dict``: only the per-step arrays ``names`` of one trial
* ``.recording(scenario, run) -> Recording``
* ``.bound(scenario) -> Bound``
* ``.scenarios()``, ``.labels(scenario)``, ``.runs(scenario, label)``: what is stored
* ``.skipped_files() -> list[str]``: one line per unreadable file the calls above left out
"""

from __future__ import annotations

from filter_zoo.comparisons.store.directory import ResultsStore
from filter_zoo.comparisons.store.files import dumps
from filter_zoo.comparisons.store.locking import LOCK_NAME
from filter_zoo.comparisons.store.names import file_name, label_of

__all__ = ["LOCK_NAME", "ResultsStore", "dumps", "file_name", "label_of"]
