"""Draw the README's picture of a report's verdict block with headless Chromium.

Usage::

    filter-zoo report --quick --out quick-report
    python docs/screenshot_verdicts.py quick-report/index.html docs/verdict-block.png

The page is copied with only its verdicts section kept (so the picture shows that block and nothing
else) and rendered at 1100 px wide by ``chromium --headless --screenshot``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SECTION = re.compile(r'<section id="(?P<id>[^"]+)">.*?</section>', re.DOTALL)


def verdicts_only(html: str, keep: str = "verdicts") -> str:
    """``html`` with every ``<section>`` but ``keep`` removed, and the footer too.

    Parameters
    ----------
    html : str
        A report page written by ``filter-zoo report``.
    keep : str
        The id of the section to keep.

    Returns
    -------
    str
        The trimmed page.
    """
    if f'<section id="{keep}">' not in html:
        raise ValueError(f"page: no section with id {keep!r}")
    trimmed = SECTION.sub(lambda match: match.group(0) if match.group("id") == keep else "", html)
    return re.sub(r"<footer.*?</footer>", "", trimmed, flags=re.DOTALL)


def main(argv: list[str]) -> int:
    """Write the screenshot; ``argv`` is ``[page, png]`` (optionally a third item: the window height)."""
    page, png = Path(argv[0]), Path(argv[1]).resolve()
    height = int(argv[2]) if len(argv) > 2 else 1100
    chromium = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if chromium is None:
        print("screenshot: no chromium on PATH", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / "verdicts.html"
        copy.write_text(verdicts_only(page.read_text(encoding="utf-8")), encoding="utf-8")
        subprocess.run(
            [
                chromium,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
                f"--window-size=1100,{height}",
                f"--screenshot={png}",
                copy.as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=120,
        )
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
