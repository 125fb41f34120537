"""Figure plumbing shared by the whole report: colours, arena drawing, ellipses, saving.

Every figure is drawn with matplotlib's Agg backend (no display needed), saved
as a PNG beside the HTML so it can be reused in other write-ups, and embedded
in the page as a base64 ``data:`` URI so ``index.html`` is self-contained.

Colours: each estimator *family* (the name before any ``:`` or ``[``, e.g.
``pf`` for ``pf[particles=500]``) has one hue for the whole report; variants
of a family (particle counts, ``truncate=False``) get lighter or darker shades
of it, assigned in a fixed order from the labels the report shows, so a label
has the same colour in every figure.
"""

from __future__ import annotations

import base64
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from world.arena import Arena  # noqa: E402

#: Base colour of each built-in estimator family (tab10, colour-blind friendlier order).
FAMILY_COLOURS: dict[str, str] = {
    "pf-seed": "#8c564b",
    "pf": "#1f77b4",
    "amcl": "#17becf",
    "ekf": "#d62728",
    "ukf": "#ff7f0e",
    "ckf": "#9467bd",
    "enkf": "#2ca02c",
}
_SPARE_COLOURS = ("#e377c2", "#7f7f7f", "#bcbd22", "#393b79", "#637939", "#8c6d31")
#: Colour of the Cramer-Rao bound in every figure.
BOUND_COLOUR = "#000000"
TRUTH_COLOUR = "#222222"
DPI = 110


def family(label: str) -> str:
    """The estimator family of a label: ``"pf[particles=500]"`` -> ``"pf"``, ``"ekf:truncate=False"`` -> ``"ekf"``."""
    return re.split(r"[\[:]", label, maxsplit=1)[0]


class Palette:
    """A fixed label -> colour map for one report.

    Parameters
    ----------
    labels : iterable of str
        Every estimator label the report shows, in display order.
    """

    def __init__(self, labels: Iterable[str]) -> None:
        self._colours: dict[str, str] = {}
        by_family: dict[str, list[str]] = {}
        for label in dict.fromkeys(labels):
            by_family.setdefault(family(label), []).append(label)
        spare = iter(_SPARE_COLOURS * 4)
        for name, members in by_family.items():
            base = FAMILY_COLOURS.get(name) or next(spare)
            for index, label in enumerate(members):
                self._colours[label] = _shade(base, index, len(members))

    def colour(self, label: str) -> str:
        """Hex colour of ``label`` (a label not given at construction gets its family's base colour)."""
        if label not in self._colours:
            self._colours[label] = FAMILY_COLOURS.get(family(label), _SPARE_COLOURS[len(self._colours) % len(_SPARE_COLOURS)])
        return self._colours[label]

    def items(self) -> list[tuple[str, str]]:
        """``(label, colour)`` pairs in construction order (for the HTML legend)."""
        return list(self._colours.items())


def _shade(base: str, index: int, count: int) -> str:
    """Variant ``index`` of ``count`` of a base colour: from darker to lighter, the base itself first."""
    if count == 1 or index == 0:
        return mcolors.to_hex(base)
    rgb = np.array(mcolors.to_rgb(base))
    # Alternate darker / lighter so neighbouring variants stay distinguishable.
    step = (index + 1) // 2 / (count // 2 + 1)
    target = np.zeros(3) if index % 2 else np.ones(3)
    return mcolors.to_hex(rgb + (target - rgb) * 0.75 * step)


@dataclass(frozen=True)
class SavedFigure:
    """A figure written beside the report.

    Attributes
    ----------
    name : str
        File stem (the PNG is ``<name>.png``).
    caption : str
        One or two sentences shown under the image.
    path : pathlib.Path
        The PNG file.
    data_uri : str
        ``data:image/png;base64,...`` for embedding.
    """

    name: str
    caption: str
    path: Path
    data_uri: str


class FigureWriter:
    """Saves figures as PNGs into one directory and keeps them for the HTML.

    Parameters
    ----------
    directory : path-like
        Where the PNG files go (created if needed).
    dpi : int
        Resolution; modest so the self-contained HTML stays a few MB.
    """

    def __init__(self, directory: str | Path, dpi: int = DPI) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.dpi = int(dpi)
        self.saved: list[SavedFigure] = []

    def save(self, figure: plt.Figure, name: str, caption: str) -> SavedFigure:
        """Write ``figure`` to ``<directory>/<name>.png``, close it, and return its record."""
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            raise ValueError(f"figure name must be a plain file stem, got {name!r}")
        path = self.directory / f"{name}.png"
        figure.savefig(path, dpi=self.dpi, bbox_inches="tight")
        plt.close(figure)
        encoded = base64.b64encode(path.read_bytes()).decode("ascii")
        saved = SavedFigure(name, caption, path, f"data:image/png;base64,{encoded}")
        self.saved.append(saved)
        return saved


def file_data_uri(path: str | Path, mime: str) -> str:
    """Base64 ``data:`` URI of a file (used for the animated GIF)."""
    return f"data:{mime};base64,{base64.b64encode(Path(path).read_bytes()).decode('ascii')}"


def draw_arena(ax: plt.Axes, arena: Arena) -> None:
    """Walls and cylinders of ``arena`` on ``ax`` with equal aspect and metre axes."""
    x_min, x_max, y_min, y_max = arena.bounds
    ax.add_patch(
        mpatches.Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, fill=False, edgecolor="black", linewidth=2)
    )
    for cylinder in arena.cylinders:
        ax.add_patch(mpatches.Circle((cylinder.x, cylinder.y), cylinder.radius, color="#bbbbbb", zorder=1))
    margin = 0.1 * (x_max - x_min)
    ax.set_xlim(x_min - margin, x_max + margin)
    ax.set_ylim(y_min - margin, y_max + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def ellipse_points(mean: np.ndarray, cov: np.ndarray, probability: float = 0.95, points: int = 60) -> np.ndarray:
    """Boundary of the ``probability`` confidence ellipse of a 2-D Gaussian.

    Parameters
    ----------
    mean : numpy.ndarray, shape (2,)
    cov : numpy.ndarray, shape (2, 2)
    probability : float
        Mass inside the ellipse (chi-square with 2 dof sets its size).

    Returns
    -------
    numpy.ndarray, shape (points, 2)
    """
    radius = np.sqrt(stats.chi2.ppf(probability, df=2))
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    angle = np.linspace(0.0, 2 * np.pi, points)
    circle = np.stack((np.cos(angle), np.sin(angle)), axis=-1)
    return mean + radius * (circle * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


def draw_ellipse(ax: plt.Axes, mean: np.ndarray, cov: np.ndarray, colour: str, **style) -> None:
    """The 95 % position ellipse of a pose estimate (uses the x-y block of ``cov``)."""
    boundary = ellipse_points(np.asarray(mean)[:2], np.asarray(cov)[:2, :2])
    ax.plot(boundary[:, 0], boundary[:, 1], color=colour, linewidth=1.0, **style)


def new_figure(width: float = 6.4, height: float = 4.0, ncols: int = 1, nrows: int = 1, **kwargs):
    """A figure and its axes with the report's default size (inches per panel)."""
    return plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), **kwargs)


def legend_outside(ax: plt.Axes, handles: Sequence | None = None, **kwargs) -> None:
    """A legend to the right of ``ax`` so it never hides data."""
    if handles is None:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", **kwargs)
    else:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", **kwargs)
