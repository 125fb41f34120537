"""Display forms of numbers and tables: what every section uses to turn values into page content."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from filter_zoo.reports.page import Cell, Column, Row, Table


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
    formats: Mapping[str, Callable[[Any, pd.Series], str]] | None = None,
    best: Mapping[str, str] | None = None,
    text_columns: Sequence[str] = (),
    details: Mapping[str, Callable[[Any, pd.Series], str]] | None = None,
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
    details : mapping
        Text column -> ``function(value, record)`` giving what its cells show in a
        collapsible ``<details>`` element ("" for none).
    """
    formats = dict(formats or {})
    details = dict(details or {})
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
                more = details[column](raw, record) if column in details else ""
                cells.append(Cell(str(raw), None, "text", str(column), details=more))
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


def parameters_text(name: str, params: Mapping[str, Any]) -> str:
    """``name(key=value, ...)`` of an estimator's parameters (the model left out)."""
    inner = ", ".join(f"{key}={value!r}" for key, value in params.items() if key != "model")
    return f"{name}({inner})"


def non_default_text(params: Mapping[str, Any]) -> str:
    """``key=value, ...`` of the parameters that differ from the defaults, or ``"defaults"``."""
    return ", ".join(f"{key}={value!r}" for key, value in params.items()) or "defaults"


def slug(text: str) -> str:
    """``text`` as a file-name part."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "unnamed"
