"""The HTML report: content model, section builders and the Jinja2 rendering.

:func:`build_report` turns a results directory (see :mod:`comparisons.store`)
into ``OUT/index.html`` - one self-contained file (figures embedded as base64,
inline CSS, no scripts, no network) - plus every figure as a PNG, the
animated GIF and the per-trial table ``trials.csv`` beside it.

Sections, in order: 1 summary tables, 2 accuracy vs cost, 3 error over time,
4 trajectories (and the animation), 5 consistency (NEES), 6 part (i) measured,
7 the assignment's experiments, 8 reproducibility (the page footer).

Numbers in tables carry their unrounded value in a ``data-value`` attribute,
so tests (and anyone scraping the page) can compare them with the store.
"""

from __future__ import annotations

import datetime as _datetime
import html
import importlib.metadata
import math
import os
import platform
import shlex
import sys
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import pandas as pd

from reports.figures import SavedFigure

TEMPLATE = "report.html.j2"
#: Section ids and titles, in page order (the footer is section 8).
SECTION_TITLES = {
    "summary": "Summary",
    "accuracy-cost": "Accuracy vs cost",
    "error-over-time": "Error over time",
    "trajectories": "Trajectories",
    "consistency": "Consistency",
    "part-i": "Part (i), measured",
    "experiments": "The assignment's experiments",
}
_PACKAGES = ("filter-zoo", "numpy", "scipy", "filterpy", "pybullet", "matplotlib", "pandas", "jinja2", "tqdm", "pillow")


@dataclass
class Paragraph:
    """One paragraph of text (plain text; the template escapes it)."""

    text: str
    css: str = ""


@dataclass
class Cell:
    """A table cell: displayed ``text``, unrounded ``value`` (numbers only), CSS class, column key."""

    text: str
    value: float | None = None
    css: str = ""
    column: str = ""


@dataclass
class Column:
    """A table header."""

    title: str
    css: str = ""


@dataclass
class Row:
    """A table row; ``key`` identifies it (e.g. the estimator label)."""

    cells: list[Cell]
    key: str = ""


@dataclass
class Table:
    """A rendered table; ``name`` becomes ``data-table`` so it can be found in the page."""

    name: str
    columns: list[Column]
    rows: list[Row]
    css_class: str = ""


@dataclass
class Animation:
    """The embedded GIF."""

    data_uri: str
    caption: str
    file: str


@dataclass
class Block:
    """A sub-section: optional heading, paragraphs, tables, figures, an animation."""

    heading: str = ""
    paragraphs: list[Paragraph] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[SavedFigure] = field(default_factory=list)
    animation: Animation | None = None


@dataclass
class Section:
    """A numbered section of the page."""

    id: str
    title: str
    paragraphs: list[Paragraph] = field(default_factory=list)
    blocks: list[Block] = field(default_factory=list)

    @property
    def number(self) -> int:
        """Fixed section number from :data:`SECTION_TITLES` (so numbering never shifts)."""
        return list(SECTION_TITLES).index(self.id) + 1 if self.id in SECTION_TITLES else 0


@dataclass
class Footer:
    """Section 8: what is needed to reproduce the page."""

    command: str
    root_seed: Any
    generated: str
    cpu: str
    platform: str
    versions: list[tuple[str, str]]
    files: list[str]


def format_number(value: Any, digits: int = 3) -> str:
    """A compact display form: ``nan``/``inf`` spelled out, ``digits`` significant figures."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(number):
        return "n/a"
    if math.isinf(number):
        return "never" if number > 0 else "-inf"
    if number == 0:
        return "0"
    if abs(number) >= 10 ** digits or abs(number) < 1e-3:
        return f"{number:.{digits - 1}e}"
    return f"{number:.{digits}g}"


def table_from_frame(
    name: str,
    frame: pd.DataFrame,
    *,
    key: str | None = None,
    formats: Mapping[str, Callable[[Any], str]] | None = None,
    best: Mapping[str, str] | None = None,
    text_columns: Sequence[str] = (),
) -> Table:
    """A :class:`Table` from a DataFrame.

    Parameters
    ----------
    name : str
        The table's ``data-table`` name.
    frame : pandas.DataFrame
        One row per table row; column names become headers.
    key : str or None
        Column whose value becomes each row's ``data-key``.
    formats : mapping
        Column -> function giving the displayed text (default :func:`format_number`).
    best : mapping
        Column -> ``"min"`` or ``"max"``: the cell(s) holding that extreme of the
        column (ignoring NaN) are highlighted.
    text_columns : sequence of str
        Left-aligned, non-numeric columns.
    """
    formats = dict(formats or {})
    best = dict(best or {})
    winners: dict[str, float] = {}
    for column, direction in best.items():
        if direction not in ("min", "max"):
            raise ValueError(f"best[{column!r}] must be 'min' or 'max', got {direction!r}")
        values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
        finite = values[np.isfinite(values)]
        if finite.size:
            winners[column] = float(finite.min() if direction == "min" else finite.max())
    columns = [Column(str(column), "text" if column in text_columns else "") for column in frame.columns]
    rows = []
    for _, record in frame.iterrows():
        cells = []
        for column in frame.columns:
            raw = record[column]
            if column in text_columns:
                cells.append(Cell(str(raw), None, "text", str(column)))
                continue
            numeric = _as_float(raw)
            css = "best" if column in winners and numeric is not None and numeric == winners[column] else ""
            text = formats[column](raw) if column in formats else format_number(raw)
            cells.append(Cell(text, numeric, css, str(column)))
        rows.append(Row(cells, str(record[key]) if key else ""))
    return Table(name, columns, rows)


def _as_float(value: Any) -> float | None:
    if isinstance(value, (bool, np.bool_)):
        return float(value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def cpu_model() -> str:
    """The machine's CPU model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`) and core count."""
    name = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{name or platform.processor() or 'unknown CPU'} ({os.cpu_count()} logical cores)"


def package_versions(packages: Sequence[str] = _PACKAGES) -> list[tuple[str, str]]:
    """``(package, version)`` for Python and each installed package (``not installed`` otherwise)."""
    versions = [("python", platform.python_version())]
    for package in packages:
        try:
            versions.append((package, importlib.metadata.version(package)))
        except importlib.metadata.PackageNotFoundError:
            versions.append((package, "not installed"))
    return versions


def make_footer(command: Sequence[str] | str | None, root_seed: Any, files: Sequence[str]) -> Footer:
    """Section 8 for this machine and run."""
    if command is None:
        command = ["filter-zoo", *sys.argv[1:]]
    if not isinstance(command, str):
        command = shlex.join(str(part) for part in command)
    return Footer(
        command=command,
        root_seed=root_seed,
        generated=_datetime.datetime.now(_datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        cpu=cpu_model(),
        platform=f"{platform.system()} {platform.release()} ({platform.machine()})",
        versions=package_versions(),
        files=list(files),
    )


def render(
    path: str | Path,
    *,
    title: str,
    intro: str,
    sections: Sequence[Section],
    footer: Footer,
    palette: Sequence[tuple[str, str]] = (),
    notes: Sequence[str] = (),
) -> Path:
    """Render the template to ``path`` atomically (temp file, then rename)."""
    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("reports", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    page = environment.get_template(TEMPLATE).render(
        title=title, intro=intro, sections=list(sections), footer=footer, palette=list(palette), notes=list(notes)
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(page)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def escape(text: str) -> str:
    """HTML-escape (for callers composing attribute values outside the template)."""
    return html.escape(text, quote=True)


# --------------------------------------------------------------------------- section 7


def experiments_section(writer, *, quick: bool = False, store: Any = None, exercise_three_source: Any = None) -> Section:
    """Section 7: Exercises 1-3 of the assignment (see :mod:`reports.experiments`).

    ``quick`` shortens Exercise 2 (fewer seeds, shorter runs) for smoke runs;
    Exercise 1 always runs in full (it takes about two seconds).
    """
    from reports import experiments

    section = Section("experiments", SECTION_TITLES["experiments"])
    one = experiments.exercise_one()
    table = one.table()
    euler = experiments.observed_order(one.select("continuous", "Euler")[-2:])
    rk4 = experiments.observed_order(one.select("continuous", "RK4")[1:3])
    loop = table[table["system"] == "1 Hz loop"].set_index(["method", "dt (s)"])
    adaptive_rk4 = loop.loc[("adaptive RK4", max(experiments.LOOP_STEPS))]
    fixed_rk4 = loop.loc[("RK4", max(experiments.LOOP_STEPS))]
    fine_rk4 = table[(table["system"] == "continuous") & (table["method"] == "RK4")].iloc[-1]
    block = Block(
        "Exercise 1: integration",
        paragraphs=[
            Paragraph(
                f"Unicycle with u = 1 m/s and w = cos(t) over {one.duration:g} s, integrated with Euler and RK4, "
                f"and with the 1 Hz perception-action loop w = cos(floor t). Errors are final-position distances "
                f"to a solve_ivp (DOP853, rtol = atol = 1e-12) reference, integrated piecewise across the loop's jumps."
            ),
            Paragraph(
                f"Observed order of convergence on the continuous system: Euler {euler:.2f} (dt = 0.1 to 0.01), "
                f"RK4 {rk4:.2f} (dt = 0.5 to 0.1); theory says 1 and 4. RK4 at dt = {fine_rk4['dt (s)']:g} s is "
                f"{format_number(fine_rk4['final position error (m)'])} m off after "
                f"{int(fine_rk4['derivative evaluations'])} evaluations."
            ),
            Paragraph(
                f"On the 1 Hz loop with dt = {max(experiments.LOOP_STEPS):g} s the fixed RK4 step under-samples the "
                f"command ({format_number(fixed_rk4['final position error (m)'])} m error, "
                f"{int(fixed_rk4['derivative evaluations'])} evaluations); adaptive step doubling (tolerance "
                f"{experiments.ADAPTIVE_TOLERANCE:g} m/s) brings it to "
                f"{format_number(adaptive_rk4['final position error (m)'])} m with "
                f"{int(adaptive_rk4['derivative evaluations'])} evaluations: it refines around every jump of the command."
            ),
        ],
        tables=[table_from_frame("exercise1", table, text_columns=("system", "method"),
                                 formats={"derivative evaluations": lambda v: str(int(v))})],
        figures=experiments.exercise_one_figures(one, writer),
    )
    section.blocks.append(block)
    two = experiments.exercise_two(seeds=2 if quick else 6, duration=30.0 if quick else 60.0)
    summary = two.table()
    section.blocks.append(
        Block(
            "Exercise 2: Braitenberg and rule-based control",
            paragraphs=[
                Paragraph(
                    f"Both controllers drive the default arena for {two.duration:g} s; figures 7-8 start at (0, 0, 0). "
                    f"The robustness table averages {int(summary['seeds'].iloc[0])} runs per row from uniformly drawn "
                    f"valid starts (the same starts and noise streams for both controllers). "
                    f"Stuck: moved less than {experiments.STUCK_DISTANCE} m in {experiments.STUCK_WINDOW:g} s; "
                    f"smoothness: mean |dw/dt| of the command and mean heading-change rate."
                ),
                *_exercise_two_findings(summary),
            ],
            tables=[table_from_frame("exercise2", summary, text_columns=("controller",),
                                     formats={"seeds": lambda v: str(int(v))})],
            figures=experiments.exercise_two_figures(two, writer),
        )
    )
    section.blocks.append(exercise_three_block(writer, store))
    return section


def _exercise_two_findings(summary: pd.DataFrame) -> list[Paragraph]:
    """Sentences comparing the controllers, computed from the robustness table."""
    paragraphs = []
    means = summary.groupby("controller", sort=False).mean(numeric_only=True)
    if len(means) == 2:
        (first, a), (second, b) = means.iterrows()
        for column, what in (("mean |dw/dt| (rad/s^2)", "command change rate"),
                             ("mean |dtheta/dt| (rad/s)", "heading-change rate"),
                             ("time stuck (s)", "time stuck per run"),
                             ("collisions", "collision episodes per run")):
            if a[column] == b[column]:
                paragraphs.append(Paragraph(f"Both controllers have {format_number(a[column])} {what} on average."))
                continue
            smaller, larger = (first, second) if a[column] < b[column] else (second, first)
            low, high = sorted((a[column], b[column]))
            paragraphs.append(Paragraph(
                f"Averaged over noise levels, the {smaller} controller has the lower {what} "
                f"({format_number(low)} vs {format_number(high)} for {larger})."
            ))
    for controller, group in summary.groupby("controller", sort=False):
        ordered = group.sort_values("range noise sigma (m)")
        low, high = ordered.iloc[0], ordered.iloc[-1]
        paragraphs.append(Paragraph(
            f"{controller}: raising the range noise from {low['range noise sigma (m)']:g} m to "
            f"{high['range noise sigma (m)']:g} m changes the command change rate from "
            f"{format_number(low['mean |dw/dt| (rad/s^2)'])} to {format_number(high['mean |dw/dt| (rad/s^2)'])} rad/s^2 "
            f"and the time stuck from {format_number(low['time stuck (s)'])} to {format_number(high['time stuck (s)'])} s."
        ))
    return paragraphs


def exercise_three_block(writer, store: Any) -> Block:
    """Exercise 3 from the store's ``pf-seed`` trials (placeholder text when the sweep has none)."""
    block = Block("Exercise 3: the seed particle filter")
    if store is None:
        block.paragraphs.append(Paragraph(
            "No comparison results were available, so Exercise 3 (which reads the pf-seed trials) is not shown.",
            "contradiction"))
        return block
    from reports import experiments

    return experiments.exercise_three_block(store, writer, block)


# --------------------------------------------------------------------------- the whole page


def build_report(
    results: str | Path | None,
    out: str | Path,
    *,
    command: Sequence[str] | str | None = None,
    quick: bool = False,
    progress: bool | None = None,
) -> Path:
    """Write ``OUT/index.html`` (and PNGs, GIF, ``trials.csv``) from a results directory.

    Parameters
    ----------
    results : path-like or None
        A directory written by the comparisons runner; ``None`` builds only the
        sections that need no comparison results (section 7's Exercises 1-2).
    out : path-like
        Output directory (created).
    command : sequence of str or str, optional
        The command line to print in the footer (default: ``sys.argv``).
    quick : bool
        Smoke-sized experiments (section 7).
    progress : bool or None
        Show a progress bar on stderr (``None``: only on a terminal).

    Returns
    -------
    pathlib.Path
        The ``index.html`` written.
    """
    from tqdm import tqdm

    from reports.figures import FigureWriter

    out = Path(out)
    writer = FigureWriter(out)
    store = None
    steps: list[tuple[str, Callable[[], Section | None]]] = []
    files: list[str] = []
    notes: list[str] = []
    palette: list[tuple[str, str]] = []
    root_seed: Any = "n/a"
    if results is not None:
        context = ReportContext.open(results, out, writer)
        store = context.store
        root_seed = context.root_seed
        palette = context.palette.items()
        files.append(context.export_trials_csv().name)
        steps += [
            ("summary", context.summary_section),
            ("accuracy vs cost", context.accuracy_cost_section),
            ("error over time", context.error_over_time_section),
            ("trajectories", context.trajectories_section),
            ("consistency", context.consistency_section),
            ("part (i)", context.part_i_section),
        ]
        notes += context.notes
    else:
        notes.append("No comparison results were given: sections 1-6 need a results directory "
                     "(`filter-zoo report` runs a sweep first; `filter-zoo report DIR` reads one).")
    steps.append(("assignment experiments", lambda: experiments_section(writer, quick=quick, store=store)))
    sections = []
    with tqdm(steps, desc="report", unit="section", disable=progress is False if progress is not None else None,
              leave=False) as bar:
        for name, build in bar:
            bar.set_postfix_str(name)
            section = build()
            if section is not None:
                sections.append(section)
    files += [figure.path.name for figure in writer.saved]
    files += [path.name for path in sorted(out.glob("*.gif"))]
    return render(
        out / "index.html",
        title="filter-zoo report",
        intro=("Which estimator should you trust, how accurate is it, and what does it cost? Each estimator ran on "
               "identical simulated recordings; accuracy is compared with the posterior Cramer-Rao bound."),
        sections=sections,
        footer=make_footer(command, root_seed, files),
        palette=palette,
        notes=notes,
    )
