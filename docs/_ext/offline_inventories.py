"""Small intersphinx inventories used when the real ones cannot be downloaded (an offline build).

Each project's real ``objects.inv`` is tried first; where it cannot be reached, intersphinx falls back to
the inventory written here, which lists only the objects this site's docstrings link to, so their links
still resolve to the project's pages and an offline ``sphinx-build -W`` does not fail on the download.
"""

from __future__ import annotations

import zlib
from pathlib import Path

#: Project -> (base URL, the objects this site links to as (name, role, path within the site)).
OBJECTS: dict[str, tuple[str, tuple[tuple[str, str, str], ...]]] = {
    "python": (
        "https://docs.python.org/3",
        (("pathlib.Path", "py:class", "library/pathlib.html#pathlib.Path"),),
    ),
    "numpy": (
        "https://numpy.org/doc/stable",
        (
            ("numpy.ndarray", "py:class", "reference/generated/numpy.ndarray.html#numpy.ndarray"),
            (
                "numpy.random.Generator",
                "py:class",
                "reference/random/generator.html#numpy.random.Generator",
            ),
        ),
    ),
    "scipy": (
        "https://docs.scipy.org/doc/scipy",
        (
            (
                "scipy.special.logsumexp",
                "py:function",
                "reference/generated/scipy.special.logsumexp.html#scipy.special.logsumexp",
            ),
        ),
    ),
    "filterpy": (
        "https://filterpy.readthedocs.io/en/latest",
        tuple(
            (f"filterpy.kalman.{name}", role, f"kalman/{page}.html#filterpy.kalman.{name}")
            for name, role, page in (
                ("ExtendedKalmanFilter", "py:class", "ExtendedKalmanFilter"),
                ("UnscentedKalmanFilter", "py:class", "UnscentedKalmanFilter"),
                ("EnsembleKalmanFilter", "py:class", "EnsembleKalmanFilter"),
                ("CubatureKalmanFilter", "py:class", "CubatureKalmanFilter"),
                ("unscented_transform", "py:function", "UnscentedKalmanFilter"),
            )
        ),
    ),
    "pandas": (
        "https://pandas.pydata.org/docs",
        (("pandas.DataFrame", "py:class", "reference/api/pandas.DataFrame.html#pandas.DataFrame"),),
    ),
}


def write(folder: Path) -> dict[str, tuple[str, tuple[str | None, str]]]:
    """Write one fallback inventory per project into ``folder``; return the ``intersphinx_mapping``.

    Parameters
    ----------
    folder : Path
        Where the ``<project>.inv`` files go (created if missing).

    Returns
    -------
    dict
        ``intersphinx_mapping``: each project's URL with its real inventory first and the fallback second.
    """
    folder.mkdir(parents=True, exist_ok=True)
    mapping: dict[str, tuple[str, tuple[str | None, str]]] = {}
    for project, (url, objects) in OBJECTS.items():
        header = f"# Sphinx inventory version 2\n# Project: {project}\n# Version: \n"
        header += "# The remainder of this file is compressed using zlib.\n"
        body = "".join(f"{name} {role} 1 {path} -\n" for name, role, path in objects)
        path = folder / f"{project}.inv"
        path.write_bytes(header.encode() + zlib.compress(body.encode()))
        mapping[project] = (url, (None, str(path)))
    return mapping
