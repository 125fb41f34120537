"""The report's sections, one module each, ordered on the page by their ``ORDER``.

Each module defines ``ID`` (the HTML anchor), ``TITLE``, ``ORDER`` (its place:
sections are sorted by it) and either ``build(context: ReportData) -> Section
| None``, a function from the stored results
(:class:`filter_zoo.reports.report_data.ReportData`) to the section's content
(:mod:`filter_zoo.reports.page`; ``None`` leaves the section out), or, for a
section with one block per scenario, ``INTRO`` (its opening paragraph) and
``scenario_block(context, scenario) -> Block | None``.

Adding a section is writing such a module: a module in this package is found
by itself; one of your own is added with :func:`register_section`. The page
numbers sections by their order, and the reproducibility footer comes last.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from filter_zoo.reports.page import Section
from filter_zoo.reports.report_data import ReportData
from filter_zoo.reports.sections.common import per_scenario


@dataclass(frozen=True)
class SectionSpec:
    """One registered section: anchor, title and builder."""

    id: str
    title: str
    build: Callable[[ReportData], Section | None]

    @classmethod
    def of(cls, module: ModuleType) -> SectionSpec:
        """The spec of a section module (its ``ID``, ``TITLE`` and ``build`` or ``scenario_block``)."""
        if hasattr(module, "build"):
            return cls(module.ID, module.TITLE, module.build)
        return cls(
            module.ID,
            module.TITLE,
            functools.partial(
                per_scenario,
                section_id=module.ID,
                title=module.TITLE,
                intro=module.INTRO,
                block=module.scenario_block,
                needs_truth=getattr(module, "NEEDS_TRUTH", False),
            ),
        )


#: Modules of this package that are not sections.
_NOT_SECTIONS = frozenset({"common"})
_REGISTERED: dict[str, tuple[float, SectionSpec]] = {}


def _builtin_modules() -> list[ModuleType]:
    return [
        importlib.import_module(f"{__name__}.{info.name}")
        for info in pkgutil.iter_modules(__path__)
        if info.name not in _NOT_SECTIONS
    ]


def register_section(module: ModuleType) -> None:
    """Add a section module of your own to every report built in this process (see the module docstring).

    Raises
    ------
    ValueError
        The module lacks ``ID``, ``TITLE``, ``ORDER`` or a builder, or its ``ID`` is taken.
    """
    missing = [name for name in ("ID", "TITLE", "ORDER") if not hasattr(module, name)]
    if missing or not (hasattr(module, "build") or hasattr(module, "scenario_block")):
        raise ValueError(
            f"section module {module.__name__!r} needs ID, TITLE, ORDER and build() or scenario_block(); "
            f"it lacks {missing or ['a builder']}"
        )
    taken = {spec.id for spec in sections()}
    if module.ID in taken and module.ID not in _REGISTERED:
        raise ValueError(f"section id {module.ID!r} is taken; give the section another ID")
    _REGISTERED[module.ID] = (float(module.ORDER), SectionSpec.of(module))


def unregister_section(section_id: str) -> None:
    """Remove a section added by :func:`register_section` (unknown ids are ignored)."""
    _REGISTERED.pop(section_id, None)


def sections() -> tuple[SectionSpec, ...]:
    """Every section, in page order: this package's and the registered ones, sorted by ``ORDER``."""
    ordered = [(float(module.ORDER), SectionSpec.of(module)) for module in _builtin_modules()]
    ordered += list(_REGISTERED.values())
    return tuple(spec for _, spec in sorted(ordered, key=lambda item: item[0]))


def section_titles() -> dict[str, str]:
    """Section anchors and titles, in page order (the reproducibility footer follows them)."""
    return {spec.id: spec.title for spec in sections()}
