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


def setup(app: Any) -> dict[str, Any]:
    """Register the directives."""
    app.add_directive("fz-kit-checks", KitChecks)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
