"""The HTML report: content model, section builders and the Jinja2 rendering.

:func:`build_report` turns a results directory (see :mod:`filter_zoo.comparisons.store`)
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
import importlib.metadata
import math
import os
import platform
import shlex
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import pandas as pd

from filter_zoo.reports.figures import SavedFigure
from filter_zoo.world.files import atomic_write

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
    if abs(number) >= 10**digits or abs(number) < 1e-3:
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
        Column -> ``function(value, record)`` giving the displayed text (default
        :func:`format_number` of the value); ``record`` is the row (a Series).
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
            text = formats[column](raw, record) if column in formats else format_number(raw)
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
        loader=jinja2.PackageLoader("filter_zoo.reports", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"], default=True),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    page = environment.get_template(TEMPLATE).render(
        title=title, intro=intro, sections=list(sections), footer=footer, palette=list(palette), notes=list(notes)
    )
    return atomic_write(path, lambda stream: stream.write(page.encode("utf-8")))


# --------------------------------------------------------------------------- section 7


def experiments_section(writer, *, quick: bool = False, context: ReportContext | None = None) -> Section:
    """Section 7: Exercises 1-3 of the assignment (see :mod:`filter_zoo.reports.experiments`).

    ``quick`` shortens Exercise 2 (fewer seeds, shorter runs) for smoke runs;
    Exercise 1 always runs in full (it takes about two seconds). Exercise 3
    reads ``context``'s pf-seed trials.
    """
    from filter_zoo.reports import experiments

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
        tables=[
            table_from_frame(
                "exercise1",
                table,
                text_columns=("system", "method"),
                formats={"derivative evaluations": lambda v, _: str(int(v))},
            )
        ],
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
            tables=[
                table_from_frame(
                    "exercise2", summary, text_columns=("controller",), formats={"seeds": lambda v, _: str(int(v))}
                )
            ],
            figures=experiments.exercise_two_figures(two, writer),
        )
    )
    section.blocks.append(exercise_three_block(writer, context))
    return section


def _exercise_two_findings(summary: pd.DataFrame) -> list[Paragraph]:
    """Sentences comparing the controllers, computed from the robustness table."""
    paragraphs = []
    means = summary.groupby("controller", sort=False).mean(numeric_only=True)
    if len(means) == 2:
        (first, a), (second, b) = means.iterrows()
        for column, what in (
            ("mean |dw/dt| (rad/s^2)", "command change rate"),
            ("mean |dtheta/dt| (rad/s)", "heading-change rate"),
            ("time stuck (s)", "time stuck per run"),
            ("collisions", "collision episodes per run"),
        ):
            if a[column] == b[column]:
                paragraphs.append(Paragraph(f"Both controllers have {format_number(a[column])} {what} on average."))
                continue
            smaller, larger = (first, second) if a[column] < b[column] else (second, first)
            low, high = sorted((a[column], b[column]))
            paragraphs.append(
                Paragraph(
                    f"Averaged over noise levels, the {smaller} controller has the lower {what} "
                    f"({format_number(low)} vs {format_number(high)} for {larger})."
                )
            )
    for controller, group in summary.groupby("controller", sort=False):
        ordered = group.sort_values("range noise sigma (m)")
        low, high = ordered.iloc[0], ordered.iloc[-1]
        paragraphs.append(
            Paragraph(
                f"{controller}: raising the range noise from {low['range noise sigma (m)']:g} m to "
                f"{high['range noise sigma (m)']:g} m changes the command change rate from "
                f"{format_number(low['mean |dw/dt| (rad/s^2)'])} to {format_number(high['mean |dw/dt| (rad/s^2)'])} rad/s^2 "
                f"and the time stuck from {format_number(low['time stuck (s)'])} to {format_number(high['time stuck (s)'])} s."
            )
        )
    return paragraphs


def exercise_three_block(writer, context: Any) -> Block:
    """Exercise 3 from the store's ``pf-seed`` trials (a note when the sweep has none)."""
    from filter_zoo.reports import experiments

    block = Block("Exercise 3: the seed particle filter")
    if context is None:
        block.paragraphs.append(
            Paragraph(
                "No comparison results were available, so Exercise 3 (which reads the pf-seed trials) is not shown.",
                "contradiction",
            )
        )
        return block
    scenario = next(
        (
            name
            for name in ("global", "offset-arena", *context.scenarios)
            if name in context.scenarios and "pf-seed" in context.scenario_labels(name)
        ),
        None,
    )
    if scenario is None:
        block.paragraphs.append(
            Paragraph("The sweep did not run pf-seed, so Exercise 3 is not shown.", "contradiction")
        )
        return block
    runs = context.ok_runs(scenario, "pf-seed")
    trials = [context.trial(scenario, "pf-seed", run) for run in runs]
    result = experiments.exercise_three(scenario, "pf-seed", trials)
    representative = context.representative_run(scenario)
    arena = context.store.recording(scenario, runs[0]).arena
    figures = experiments.exercise_three_figures(result, representative, arena, writer, context.palette)
    table = result.runs
    converged = np.isfinite(table["convergence time (s)"].astype(float))
    localised = int(table["localised"].sum())
    row = context.aggregate_row(scenario, "pf-seed")
    settings = context.effective_params(scenario, "pf-seed")
    setting_text = ", ".join(f"{key} = {value!r}" for key, value in settings.items())
    block.paragraphs.append(
        Paragraph(
            f"The assignment's particle filter (pf-seed: {setting_text}) in the {scenario} scenario, {len(table)} runs "
            f"from uniformly drawn starts with a uniform prior."
        )
    )
    summary = (
        f"It converged (error below {result.threshold:g} m for the rest of the run) in {int(converged.sum())} "
        f"of {len(table)} runs and was localised at the end in {localised}"
    )
    if row is not None:
        summary += (
            f" (success rate {format_number(row['success_rate'] * 100)} %, 95 % Wilson interval "
            f"{format_number(row['success_low'] * 100)} to {format_number(row['success_high'] * 100)} %)"
        )
    if converged.any():
        summary += (
            f"; median convergence time "
            f"{format_number(float(np.median(table.loc[converged, 'convergence time (s)'])))} s"
        )
    block.paragraphs.append(Paragraph(summary + "."))
    # The assignment's part (f): "repetitions of the experiment lead to consistent convergence".
    if 2 * localised < len(table):
        block.paragraphs.append(
            Paragraph(
                f"The assignment reports consistent convergence over repeated runs; here pf-seed localised in only "
                f"{localised} of {len(table)}, which contradicts it.",
                "contradiction",
            )
        )
    else:
        block.paragraphs.append(
            Paragraph(
                f"This agrees with the assignment's report of consistent convergence over repeated runs "
                f"({localised} of {len(table)} localised)."
            )
        )
    block.tables.append(table_from_frame("exercise3", table, formats={"run": lambda v, _: str(int(v))}))
    block.figures += figures
    return block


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

    from filter_zoo.reports.figures import FigureWriter

    out = Path(out)
    writer = FigureWriter(out)
    context = None
    steps: list[tuple[str, Callable[[], Section | None]]] = []
    files: list[str] = []
    notes: list[str] = []
    palette: list[tuple[str, str]] = []
    root_seed: Any = "n/a"
    if results is not None:
        context = ReportContext.open(results, out, writer)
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
        notes.append(
            "No comparison results were given: sections 1-6 need a results directory "
            "(`filter-zoo report` runs a sweep first; `filter-zoo report DIR` reads one)."
        )
    steps.append(("assignment experiments", lambda: experiments_section(writer, quick=quick, context=context)))
    sections = []
    with tqdm(
        steps, desc="report", unit="section", disable=None if progress is None else not progress, leave=False
    ) as bar:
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
        intro=(
            "Which estimator should you trust, how accurate is it, and what does it cost? Each estimator ran on "
            "identical simulated recordings; accuracy is compared with the posterior Cramer-Rao bound."
        ),
        sections=sections,
        footer=make_footer(command, root_seed, files),
        palette=palette,
        notes=notes,
    )


# --------------------------------------------------------------------------- sections 1-6 (from a results store)

#: Summary table: displayed column -> (aggregate column, best direction or None, scale for display).
SUMMARY_COLUMNS = {
    "position RMSE (m)": ("position_rmse", "min", 1.0),
    "pooled RMSE (m)": ("position_rmse_pooled", "min", 1.0),
    "ratio to bound": ("pooled_rmse_to_bound", "min", 1.0),
    "success rate (%)": ("success_rate", "max", 100.0),
    "convergence time (s)": ("convergence_time", "min", 1.0),
    "mean step cost (ms)": ("step_cost_mean", "min", 1000.0),
    "p95 step cost (ms)": ("step_cost_p95", "min", 1000.0),
    "mean step CPU (ms)": ("step_cpu_mean", "min", 1000.0),
    "mean NEES": ("mean_nees", None, 1.0),
    "runs": ("runs", None, 1.0),
    "failed": ("failed", None, 1.0),
}
_INTERVALS = {
    "position_rmse": ("position_rmse_low", "position_rmse_high"),
    "success_rate": ("success_low", "success_high"),
    "convergence_time": ("convergence_time_low", "convergence_time_high"),
    "step_cost_mean": ("step_cost_mean_low", "step_cost_mean_high"),
    "step_cpu_mean": ("step_cpu_mean_low", "step_cpu_mean_high"),
}


class ReportContext:
    """Everything sections 1-6 read from one results directory, loaded once.

    Parameters
    ----------
    store : comparisons.store.ResultsStore
    out : pathlib.Path
        Output directory of the report.
    writer : reports.figures.FigureWriter
    """

    def __init__(self, store: Any, out: Path, writer: Any) -> None:
        from filter_zoo.reports.figures import Palette

        self.store = store
        self.out = Path(out)
        self.writer = writer
        self.config = store.config()
        self.summary = store.summary()
        self.aggregate = store.aggregate()
        if self.summary.empty:
            raise ValueError(f"results directory {str(store.path)!r} holds no trials")
        self.root_seed = self.config.get("root_seed", "n/a")
        configured = list(self.config.get("estimators", {}))
        stored = list(dict.fromkeys(self.summary["estimator"]))
        self.labels = [label for label in configured if label in stored] + [l for l in stored if l not in configured]
        self.params = {label: entry.get("params", {}) for label, entry in self.config.get("estimators", {}).items()}
        self.names = {label: entry.get("name", label) for label, entry in self.config.get("estimators", {}).items()}
        configured_scenarios = list(self.config.get("scenarios", {}))
        stored_scenarios = list(dict.fromkeys(self.summary["scenario"]))
        self.scenarios = [name for name in configured_scenarios if name in stored_scenarios] + [
            name for name in stored_scenarios if name not in configured_scenarios
        ]
        self.palette = Palette(self.labels)
        self.notes: list[str] = []
        failed = self.summary[self.summary["status"] != "ok"]
        if len(failed):
            self.notes.append(
                f"{len(failed)} trial(s) failed and are excluded from the statistics: "
                + "; ".join(
                    f"{row.scenario}/{row.estimator}/run {row.run}: {row.error}" for row in failed.head(5).itertuples()
                )
            )
        self._trials: dict[tuple[str, str, int], Any] = {}

    @classmethod
    def open(cls, results: str | Path, out: str | Path, writer: Any) -> ReportContext:
        """Load the store at ``results`` (``ValueError`` if it is not a results directory)."""
        from filter_zoo.comparisons.store import ResultsStore

        path = Path(results)
        if not (path / "trials").is_dir():
            raise ValueError(f"{str(path)!r} is not a results directory (no trials/ folder)")
        return cls(ResultsStore(path), Path(out), writer)

    # ------------------------------------------------------------ data access
    def trial(self, scenario: str, label: str, run: int) -> Any:
        key = (scenario, label, int(run))
        if key not in self._trials:
            self._trials[key] = self.store.trial(scenario, label, int(run))
        return self._trials[key]

    def ok_runs(self, scenario: str, label: str) -> list[int]:
        rows = self.summary[
            (self.summary["scenario"] == scenario)
            & (self.summary["estimator"] == label)
            & (self.summary["status"] == "ok")
        ]
        return sorted(int(run) for run in rows["run"])

    def scenario_labels(self, scenario: str) -> list[str]:
        present = set(self.summary.loc[self.summary["scenario"] == scenario, "estimator"])
        return [label for label in self.labels if label in present]

    def aggregate_row(self, scenario: str, label: str) -> pd.Series | None:
        rows = self.aggregate[(self.aggregate["scenario"] == scenario) & (self.aggregate["estimator"] == label)]
        return None if rows.empty else rows.iloc[0]

    def is_particle(self, label: str) -> bool:
        """Whether ``label`` is a particle filter: a built-in particle family, or it reported a particle count."""
        from filter_zoo.reports.part_i import PARTICLE_FAMILIES

        if self.names.get(label, label) in PARTICLE_FAMILIES or label.split("[")[0] in PARTICLE_FAMILIES:
            return True
        rows = self.summary[self.summary["estimator"] == label]
        return "particles_mean" in rows and bool(rows["particles_mean"].notna().any())

    def particle_count(self, label: str) -> int | None:
        """The particle count of a particle filter label (its parameter, else the mean count it reported)."""
        if not self.is_particle(label):
            return None
        params = self.params.get(label, {})
        for key in ("particle_count", "particles", "max_particles"):
            if key in params:
                return int(params[key])
        rows = self.summary[self.summary["estimator"] == label]
        if "particles_mean" in rows and rows["particles_mean"].notna().any():
            return int(round(float(rows["particles_mean"].mean())))
        return None

    def effective_params(self, scenario: str, label: str) -> dict[str, Any]:
        """Every parameter of ``label`` as it ran (defaults included), from a freshly built estimator.

        Falls back to the parameters stored in ``sweep.json`` when the estimator cannot be built here.
        """
        try:
            return self._rebuild_estimator(scenario, label).get_params()
        except (ImportError, KeyError, ValueError):
            return dict(self.params.get(label, {}))

    def _rebuild_estimator(self, scenario: str, label: str) -> Any:
        from filter_zoo.comparisons.scenarios import scenario_from_dict
        from filter_zoo.comparisons.trials import EstimatorConfig

        entry = self.config["estimators"][label]
        config = EstimatorConfig(entry["name"], entry.get("params", {}), entry.get("label", label))
        return config.build(scenario_from_dict(self.config["scenarios"][scenario]).model())

    def representative_run(self, scenario: str) -> int:
        """The run whose mean log position RMSE over estimators is the median one (ties: lowest run)."""
        rows = self.summary[(self.summary["scenario"] == scenario) & (self.summary["status"] == "ok")]
        if rows.empty:
            return 0
        score = np.log(rows["position_rmse"].astype(float).clip(lower=1e-12)).groupby(rows["run"]).mean().sort_values()
        return int(score.index[(len(score) - 1) // 2])

    def export_trials_csv(self) -> Path:
        """The per-trial table as ``OUT/trials.csv``."""
        path = self.out / "trials.csv"
        self.out.mkdir(parents=True, exist_ok=True)
        self.summary.to_csv(path, index=False)
        return path

    # ------------------------------------------------------------ sections
    def summary_section(self) -> Section:
        """Section 1: per scenario, every estimator's headline numbers; best values highlighted."""
        section = Section(
            "summary",
            SECTION_TITLES["summary"],
            paragraphs=[
                Paragraph(
                    "Means over runs with 95 % Student-t intervals in brackets; pooled RMSE = root mean square position "
                    "error over every step of every run, the quantity the bound limits; ratio to bound = pooled RMSE / "
                    "whole-run posterior Cramer-Rao bound (about 1 is as good as possible); success = localised (error "
                    "below the threshold over the last 10 % of the run) with a Wilson interval; convergence time averages "
                    "the runs that converged. Step cost is wall time of one predict plus one update; step CPU is its "
                    "process CPU time, which other programs on a busy machine do not inflate. Best values per column are "
                    "highlighted."
                )
            ],
        )
        for scenario in self.scenarios:
            records = []
            for label in self.scenario_labels(scenario):
                row = self.aggregate_row(scenario, label)
                if row is None:
                    continue
                record = {
                    "estimator": label,
                    "parameters": _parameters_text(
                        self.names.get(label, label), self.effective_params(scenario, label)
                    ),
                }
                for title, (column, _, _) in SUMMARY_COLUMNS.items():
                    record[title] = row.get(column, math.nan)
                records.append((record, row))
            if not records:
                continue
            frame = pd.DataFrame([record for record, _ in records])
            rows_by_label = {record["estimator"]: row for record, row in records}

            def formatter(column: str, scale: float) -> Callable[[Any, pd.Series], str]:
                def show(value: Any, record: pd.Series) -> str:
                    if column in ("runs", "failed"):
                        return str(int(value))
                    text = format_number(float(value) * scale)
                    if column in _INTERVALS:
                        low_name, high_name = _INTERVALS[column]
                        row = rows_by_label[record["estimator"]]
                        low, high = row.get(low_name, math.nan), row.get(high_name, math.nan)
                        if np.isfinite(low) and np.isfinite(high):
                            text += f" [{format_number(low * scale)}, {format_number(high * scale)}]"
                    if column == "convergence_time":
                        rate = rows_by_label[record["estimator"]].get("converged_rate", math.nan)
                        if np.isfinite(rate) and rate < 1:
                            text += f" ({format_number(rate * 100)} % converged)"
                    return text

                return show

            formats = {title: formatter(column, scale) for title, (column, _, scale) in SUMMARY_COLUMNS.items()}
            best = {title: direction for title, (_, direction, _) in SUMMARY_COLUMNS.items() if direction}
            table = table_from_frame(
                f"summary-{scenario}",
                frame,
                key="estimator",
                formats=formats,
                best=best,
                text_columns=("estimator", "parameters"),
            )
            description = self.config.get("scenarios", {}).get(scenario, {}).get("description", "")
            bound = self.aggregate.loc[self.aggregate["scenario"] == scenario, "bound_position_rms"]
            bound_text = (
                f" Whole-run position bound: {format_number(float(bound.iloc[0]))} m."
                if len(bound) and np.isfinite(bound.iloc[0])
                else ""
            )
            section.blocks.append(
                Block(f"Scenario {scenario}", [Paragraph(f"{description}.{bound_text}".lstrip("."))], tables=[table])
            )
        return section

    def accuracy_cost_section(self) -> Section:
        """Section 2: RMSE vs step cost per scenario (particle counts as a frontier, bound as a line)."""
        from filter_zoo.reports.figures import accuracy_cost_figure, family

        section = Section(
            "accuracy-cost",
            SECTION_TITLES["accuracy-cost"],
            paragraphs=[
                Paragraph(
                    "Position RMSE (mean over runs, 95 % interval) against mean step cost on log axes. Particle filters "
                    "are circles labelled with their particle count and joined per family (the cost-accuracy frontier); "
                    "Gaussian filters are squares; the dashed line is the whole-run Cramer-Rao bound."
                )
            ],
        )
        for scenario in self.scenarios:
            rows = []
            for label in self.scenario_labels(scenario):
                row = self.aggregate_row(scenario, label)
                if row is None or not np.isfinite(row.get("position_rmse", math.nan)):
                    continue
                rows.append(
                    {
                        "label": label,
                        "family": family(label),
                        "cost": float(row["step_cost_mean"]),
                        "rmse": float(row["position_rmse"]),
                        "rmse_low": float(row["position_rmse_low"]),
                        "rmse_high": float(row["position_rmse_high"]),
                        "particles": self.particle_count(label),
                    }
                )
            if not rows:
                continue
            bound = self.aggregate.loc[self.aggregate["scenario"] == scenario, "bound_position_rms"]
            figure = accuracy_cost_figure(
                rows, float(bound.iloc[0]) if len(bound) else math.nan, self.palette, f"Accuracy vs cost: {scenario}"
            )
            section.blocks.append(
                Block(
                    figures=[
                        self.writer.save(
                            figure,
                            f"accuracy-cost-{_slug(scenario)}",
                            f"Accuracy vs cost in {scenario} ({int(self.aggregate_row(scenario, rows[0]['label'])['runs'])} runs).",
                        )
                    ]
                )
            )
        return section

    def error_over_time_section(self) -> Section:
        """Section 3: median and inter-quartile band of the position error over time, with the bound."""
        from filter_zoo.reports.figures import error_over_time_figure

        section = Section(
            "error-over-time",
            SECTION_TITLES["error-over-time"],
            paragraphs=[
                Paragraph(
                    "Position error of every run over time: the line is the median over runs, the band the 25-75 % "
                    "quantiles; the dashed line is the Cramer-Rao bound on the RMSE at each step."
                )
            ],
        )
        for scenario in self.scenarios:
            errors, times, kidnap = {}, None, None
            for label in self.scenario_labels(scenario):
                runs = self.ok_runs(scenario, label)
                if not runs:
                    continue
                trials = [self.trial(scenario, label, run) for run in runs]
                times = trials[0].times
                errors[label] = np.stack([trial.position_errors for trial in trials])
                if trials[0].kidnap_step >= 0:
                    kidnap = float(times[trials[0].kidnap_step + 1])
            if not errors:
                continue
            bound = self._bound(scenario)
            figure = error_over_time_figure(
                times,
                errors,
                None if bound is None else bound.position,
                self.palette,
                f"Position error: {scenario}",
                kidnap,
            )
            section.blocks.append(
                Block(
                    figures=[
                        self.writer.save(
                            figure, f"error-over-time-{_slug(scenario)}", f"Position error over time in {scenario}."
                        )
                    ]
                )
            )
        return section

    def _bound(self, scenario: str) -> Any:
        try:
            return self.store.bound(scenario)
        except (OSError, KeyError, ValueError):
            return None

    def _tracks(self, scenario: str, run: int, labels: Sequence[str]) -> dict[str, dict]:
        tracks = {}
        for label in labels:
            if run not in self.ok_runs(scenario, label):
                continue
            trial = self.trial(scenario, label, run)
            steps = np.asarray(trial.snapshot_steps, dtype=int)
            if steps.size == 0:
                from filter_zoo.comparisons.trials import snapshot_steps

                steps = snapshot_steps(len(trial.times) - 1, trial.kidnap_step)
            tracks[label] = {
                "means": trial.means,
                "covs": trial.covs,
                "snapshot_steps": steps,
                "snapshot_poses": trial.snapshot_poses,
                "particles": self.is_particle(label),
            }
        return tracks

    def trajectories_section(self) -> Section:
        """Section 4: one representative run per scenario, and the global-localisation animation."""
        from filter_zoo.reports.figures import trajectory_figure

        section = Section(
            "trajectories",
            SECTION_TITLES["trajectories"],
            paragraphs=[
                Paragraph(
                    "One representative run per scenario (the run with the median mean log RMSE over estimators): true "
                    "path in black, each estimator's mean path, particle clouds (up to 500 particles) and 95 % position "
                    "ellipses of the Gaussian filters at the snapshot instants (crosses on the true path)."
                )
            ],
        )
        for scenario in self.scenarios:
            run = self.representative_run(scenario)
            labels = self._trajectory_labels(scenario)
            tracks = self._tracks(scenario, run, labels)
            if not tracks:
                continue
            recording = self.store.recording(scenario, run)
            figure = trajectory_figure(recording.arena, recording.poses, tracks, self.palette, f"{scenario}, run {run}")
            section.blocks.append(
                Block(
                    figures=[
                        self.writer.save(
                            figure, f"trajectory-{_slug(scenario)}", f"Trajectories in {scenario}, run {run}."
                        )
                    ]
                )
            )
        animation = self._animation_block()
        if animation is not None:
            section.blocks.append(animation)
        return section

    def _trajectory_labels(self, scenario: str) -> list[str]:
        """At most one label per family (the default configuration if present) so the figure stays readable."""
        from filter_zoo.reports.figures import family

        chosen: dict[str, str] = {}
        for label in self.scenario_labels(scenario):
            name = family(label)
            if name not in chosen or label == name:
                chosen[name] = label
        return list(chosen.values())

    def _animation_block(self) -> Block | None:
        from filter_zoo.reports import animation
        from filter_zoo.reports.figures import file_data_uri

        scenario = next((name for name in ("global", "offset-arena") if name in self.scenarios), None)
        if scenario is None:
            return None
        labels = self._trajectory_labels(scenario)
        particle = next(
            (
                label
                for label in labels
                if self.is_particle(label) and label.startswith("pf") and not label.startswith("pf-seed")
            ),
            None,
        ) or next((label for label in labels if self.is_particle(label)), None)
        if particle is None:
            return None
        run = self.representative_run(scenario)
        try:
            estimator, prior, recording, rng = self._rebuild(scenario, particle, run)
        except (ImportError, KeyError, ValueError) as error:
            self.notes.append(f"animation skipped: {error}")
            return None
        steps = animation.frame_steps(recording.steps, 16)
        frames = animation.particle_frames(estimator, prior, recording, steps, rng)
        gaussian = {
            label: (self.trial(scenario, label, run).means, self.trial(scenario, label, run).covs)
            for label in labels
            if not self.is_particle(label) and run in self.ok_runs(scenario, label)
        }
        path = animation.write_animation(
            self.out / f"animation-{_slug(scenario)}.gif", recording, particle, frames, steps, gaussian, self.palette
        )
        caption = (
            f"Global localisation ({scenario}, run {run}): {particle}'s particle cloud collapsing onto the "
            f"robot (left) and the Gaussian filters' 95 % ellipses (right), {len(steps)} frames spaced "
            f"geometrically in time."
        )
        return Block(
            "Animation: global localisation", animation=Animation(file_data_uri(path, "image/gif"), caption, path.name)
        )

    def _rebuild(self, scenario: str, label: str, run: int) -> tuple[Any, Any, Any, np.random.Generator]:
        """The estimator, prior, recording and generator of a stored trial, to re-run it (same stream)."""
        from filter_zoo.comparisons.runner import estimator_seed
        from filter_zoo.comparisons.scenarios import scenario_from_dict

        scenario_object = scenario_from_dict(self.config["scenarios"][scenario])
        recording = self.store.recording(scenario, run)
        estimator = self._rebuild_estimator(scenario, label)
        rng = np.random.default_rng(estimator_seed(int(self.root_seed), scenario, run, label))
        return estimator, scenario_object.prior(recording), recording, rng

    def consistency_section(self) -> Section:
        """Section 5: run-averaged NEES against the chi-square band."""
        from filter_zoo.reports.figures import nees_band, nees_figure

        section = Section(
            "consistency",
            SECTION_TITLES["consistency"],
            paragraphs=[
                Paragraph(
                    "Normalised estimation error squared (3 dof: x, y, heading) averaged over runs. A consistent filter "
                    "stays inside the shaded band most of the time; above it, the filter is over-confident (its "
                    "covariance is too small for its errors); below, it is pessimistic."
                )
            ],
        )
        for scenario in self.scenarios:
            values, times = {}, None
            for label in self._trajectory_labels(scenario):
                runs = self.ok_runs(scenario, label)
                if not runs:
                    continue
                trials = [self.trial(scenario, label, run) for run in runs]
                times = trials[0].times
                values[label] = np.stack([trial.nees for trial in trials])
            if not values:
                continue
            figure = nees_figure(times, values, self.palette, f"NEES: {scenario}")
            fractions = []
            for label, nees_values in values.items():
                low, high = nees_band(nees_values.shape[0])
                average = np.nanmean(nees_values, axis=0)
                inside = float(np.mean((average >= low) & (average <= high)))
                fractions.append(f"{label} {format_number(inside * 100)} %")
            section.blocks.append(
                Block(
                    paragraphs=[
                        Paragraph(f"{scenario}: share of steps inside the band: " + ", ".join(fractions) + ".")
                    ],
                    figures=[
                        self.writer.save(figure, f"nees-{_slug(scenario)}", f"Average NEES over time in {scenario}.")
                    ],
                )
            )
        return section

    def part_i_section(self) -> Section:
        """Section 6: the part (i) claims, checked (see :mod:`filter_zoo.reports.part_i`)."""
        from filter_zoo.reports import part_i

        section = Section(
            "part-i",
            SECTION_TITLES["part-i"],
            paragraphs=[
                Paragraph(
                    "The assignment's part (i) argues that Kalman filters are cheaper, that truncating the Gaussian avoids "
                    "collapse near obstacles, that a particle filter can exploit non-Gaussian noise, and (by the Gaussian "
                    "prior) that a uniform prior hurts Kalman filters. Each statement below is generated from this run's "
                    "aggregate table."
                )
            ],
        )
        for finding in part_i.findings(self.aggregate, self.params):
            css = {"contradicts": "contradiction"}.get(finding.verdict, "")
            section.paragraphs.append(Paragraph(f"{finding.text} [verdict: {finding.verdict}]", css))
        return section


def _parameters_text(name: str, params: Mapping[str, Any]) -> str:
    inner = ", ".join(f"{key}={value!r}" for key, value in params.items() if key != "model")
    return f"{name}({inner})"


def _slug(text: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "unnamed"
