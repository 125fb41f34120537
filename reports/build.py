"""``filter-zoo report``'s page: a results directory in, ``OUT/index.html`` out, from stored results alone.

:func:`build_report` turns a results directory (see
:mod:`filter_zoo.comparisons.store`; the exercises beside it, see
:mod:`filter_zoo.comparisons.exercises.store`) into ``OUT/index.html``: one
self-contained file (figures embedded as base64, inline CSS, no scripts, no
network), plus every figure as a PNG, the animated GIF and the per-trial table
``trials.csv`` beside it. The sections are those of
:func:`filter_zoo.reports.sections.sections`, in that order, then the
reproducibility footer. Nothing is simulated, and no estimator named in the
results is imported (labels and families come from the stored results; see
:mod:`filter_zoo.comparisons.store.catalogue`): rebuilding from the same
directory gives the same page (but for the time it was generated).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from filter_zoo.reports.page import Section
from filter_zoo.reports.render import make_footer, render
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections import sections, verdicts
from filter_zoo.world.files import atomic_write, naming

TITLE = "filter-zoo report"
#: The verdict block as plain text, beside the page (``filter-zoo report`` prints it).
VERDICT_TEXT = "verdicts.txt"
INTRO = (
    "Which estimator should you trust, how accurate is it, and what does it cost? Each estimator ran on "
    "identical simulated recordings; accuracy is compared with the posterior Cramer-Rao bound."
)


def build_report(
    results: str | Path,
    out: str | Path,
    *,
    command: Sequence[str] | str | None = None,
    progress: bool | None = None,
    allow_plugins: bool = False,
) -> Path:
    """Write ``OUT/index.html`` (and PNGs, GIF, ``trials.csv``) from a results directory.

    Parameters
    ----------
    results : path-like
        A directory written by the comparisons runner (``ValueError`` if it is not one).
    out : path-like
        Output directory (created).
    command : sequence of str or str, optional
        The command line to print in the footer (default: ``sys.argv``).
    progress : bool or None
        Show a progress bar on stderr (``None``: only on a terminal).
    allow_plugins : bool
        Allow importing plug-in estimators named in the results (only the animation re-runs one);
        by default nothing named in the results directory is imported.

    Returns
    -------
    pathlib.Path
        The ``index.html`` written.

    Raises
    ------
    OSError
        Naming the file that could not be written; nothing of this report is
        left in ``out`` (its files are moved there only once all are written).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # Everything is written to a private folder in OUT and moved into place once the page is complete, so a
    # report that fails half way (a full disk, a damaged input) leaves OUT as it was.
    staging = Path(tempfile.mkdtemp(dir=out, prefix=".report-"))
    try:
        _build(results, staging, command, progress, allow_plugins)
        for path in sorted(staging.iterdir()):
            os.replace(path, out / path.name)
    except OSError as error:
        name = Path(error.filename).name if error.filename else None
        raise naming(error, out / name if name else out) from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out / "index.html"


def _build(
    results: str | Path, out: Path, command: Sequence[str] | str | None, progress: bool | None, allow_plugins: bool
) -> Path:
    """:func:`build_report` into ``out`` directly."""
    from filter_zoo.comparisons.sweeps.progress import ProgressBar
    from filter_zoo.reports.figures import FigureWriter

    writer = FigureWriter(out)
    context = ReportData.open(results, out, writer, allow_plugins=allow_plugins)
    files = [context.export_trials_csv().name]
    specs = sections()
    built: list[Section] = []
    with ProgressBar(
        specs, desc="report", unit="section", disable=None if progress is None else not progress, leave=False
    ) as bar:
        for spec in bar:
            bar.set_postfix_str(spec.title)
            section = spec.build(context)
            if section is not None:  # a section left out leaves no gap in the numbering
                section.number = len(built) + 1
                built.append(section)
                if section.id == verdicts.ID:
                    text = verdicts.plain_text(section).encode()
                    atomic_write(out / VERDICT_TEXT, lambda stream: stream.write(text))
                    files.append(VERDICT_TEXT)
    files += [figure.path.name for figure in writer.saved]
    files += [path.name for path in sorted(out.glob("*.gif"))]
    # Sections skip damaged recordings and exercise files as they meet them: list every skip once, at the end.
    for line in context.skipped:
        print(f"filter-zoo: warning: {line}", file=sys.stderr)
    note = context.skipped_note()
    return render(
        out / "index.html",
        title=TITLE,
        intro=INTRO,
        sections=built,
        footer=make_footer(command, context.root_seed, files, number=len(built) + 1),
        palette=list(context.palette.items()),
        notes=([note] if note else []) + context.notes,
    )
