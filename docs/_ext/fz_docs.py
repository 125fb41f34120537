"""Sphinx directives that render filter-zoo's own registries and files into the documentation."""

from __future__ import annotations

from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive


def _table(header: list[str], rows: list[list[str]], widths: list[int]) -> nodes.table:
    """A docutils table with ``header`` over ``rows`` (cells are parsed as inline literal text)."""
    table = nodes.table()
    group = nodes.tgroup(cols=len(header))
    table += group
    for width in widths:
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    group += head
    body = nodes.tbody()
    group += body
    for target, cells in ((head, [header]), (body, rows)):
        for cells_of_row in cells:
            row = nodes.row()
            for cell in cells_of_row:
                entry = nodes.entry()
                entry += nodes.paragraph(text=cell)
                row += entry
            target += row
    return table


class KitChecks(Directive):
    """``.. fz-kit-checks::``: the conformance kit's checks, in run order, from its registry."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        """The table of checks: name, topic (module) and the check's docstring."""
        from filter_zoo.estimators.checks.runner import all_checks

        rows = []
        for check in all_checks():
            doc = " ".join((check.__doc__ or "").strip().split("\n\n")[0].split())
            rows.append([check.__name__, check.__module__.rsplit(".", 1)[-1], doc.replace("``", "")])
        return [_table(["check", "topic", "what it verifies"], rows, [30, 12, 58])]


def _cell(value: Any) -> str:
    """A bench value as the bench prints it: 4 significant digits, thousands separated, booleans as words."""
    if isinstance(value, bool):
        return "met" if value else "MISSED"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        if value != value:  # NaN: the column does not apply to this row
            return ""
        if abs(value) >= 1e6 or (value != 0 and abs(value) < 1e-3):
            return f"{value:.3e}"
        return f"{value:,.4g}" if abs(value) < 1e4 else f"{value:,.0f}"
    return str(value)


def _rows_table(rows: list[dict[str, Any]]) -> nodes.table:
    """A table of ``rows`` (dicts), with the union of their keys as columns in first-seen order."""
    columns: list[str] = []
    for row in rows:
        columns.extend(key for key in row if key not in columns)
    cells = [[_cell(row.get(column, "")) for column in columns] for row in rows]
    return _table([column.replace("_", " ") for column in columns], cells, [1] * len(columns))


class BenchTables(Directive):
    """``.. fz-bench:: FILE``: a ``filter-zoo bench --json`` file as its machine, targets and case tables."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        """The machine and run, the targets table, then one table per bench case."""
        import json
        from pathlib import Path

        env = self.state.document.settings.env
        relative, path = env.relfn2path(self.arguments[0])
        env.note_dependency(relative)
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        machine = data["machine"]
        facts = [
            ["file", Path(path).name],
            ["run", f"{data.get('date', 'not recorded')}: {data.get('command', 'filter-zoo bench --json')}"],
            ["quick", "yes" if data.get("quick") else "no"],
            ["machine", f"{machine['cpu']}, {machine['usable_cores']} usable cores, {machine['platform']}"],
            ["load average at the start (1 min)", _cell(float(machine["load_average_1min"]))],
            ["threads", ", ".join(f"{key} {value}" for key, value in machine.get("threads", {}).items())],
            ["versions", ", ".join(f"{key} {value}" for key, value in machine.get("versions", {}).items())],
        ]
        if data.get("note"):
            facts.append(["note", data["note"]])
        result: list[nodes.Node] = [_table(["", ""], facts, [25, 75])]
        targets = nodes.section(ids=["bench-targets"])
        targets += nodes.title(text="Targets")
        targets += _rows_table(data["targets"])
        result.append(targets)
        for key, case in data["sections"].items():
            section = nodes.section(ids=[f"bench-{key.replace('_', '-')}"])
            section += nodes.title(text=case["title"])
            section += _rows_table(case["rows"])
            summary = case.get("summary") or {}
            if summary:
                section += nodes.paragraph(
                    text="; ".join(f"{name} = {_cell(value)}" for name, value in summary.items())
                )
            result.append(section)
        return result


def _skip_type_aliases(app: Any, what: str, name: str, obj: Any, skip: bool, options: Any) -> bool | None:
    """Leave module-level type aliases (``Shape = tuple[int | str, ...]``) out: they are read where used."""
    import types
    import typing

    if what == "module" and isinstance(obj, (types.GenericAlias, typing._GenericAlias)):  # type: ignore[attr-defined]
        return True
    return None


def setup(app: Any) -> dict[str, Any]:
    """Register the directives and the type-alias rule."""
    app.connect("autodoc-skip-member", _skip_type_aliases)
    app.add_directive("fz-kit-checks", KitChecks)
    app.add_directive("fz-bench", BenchTables)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
