"""The page model (:mod:`filter_zoo.reports.page`) to one self-contained HTML file, through Jinja2."""

from __future__ import annotations

import datetime as _datetime
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import jinja2

from filter_zoo.comparisons.environment import machine_info
from filter_zoo.reports.page import Footer, Section
from filter_zoo.world.files import atomic_write

TEMPLATE = "report.html.j2"


def make_footer(command: Sequence[str] | str | None, root_seed: Any, files: Sequence[str], number: int = 0) -> Footer:
    """The reproducibility footer for this machine and run (``number``: its section number)."""
    if command is None:
        command = ["filter-zoo", *sys.argv[1:]]
    if not isinstance(command, str):
        command = shlex.join(str(part) for part in command)
    machine = machine_info()
    return Footer(
        command=command,
        root_seed=root_seed,
        generated=_datetime.datetime.now(_datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        cpu=f"{machine['cpu']} ({machine['logical_cores']} logical cores)",
        platform=machine["platform"],
        versions=list(machine["versions"].items()),
        files=list(files),
        threads=list(machine["threads"].items()),
        number=number,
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
    data = page.encode("utf-8")

    def write(stream: IO[bytes]) -> None:
        stream.write(data)

    return atomic_write(path, write)
