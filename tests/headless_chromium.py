"""Headless Chromium for the browser tests: where it is, and a page's DOM after its scripts ran.

In CI (``CI=true``, as ``.ci/run`` sets it after installing Chromium) a missing browser is a failure, not
a skip.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
IN_CI = os.environ.get("CI", "").lower() == "true"


def _chromium() -> str | None:
    for candidate in CANDIDATES:
        if Path(candidate).exists():
            return candidate
    return shutil.which("chromium") or shutil.which("chromium-browser")


CHROMIUM = _chromium()


def require_chromium(otherwise: str) -> None:
    """Skip (fail in CI) the calling test when Chromium is missing; ``otherwise`` says what still checks it."""
    if CHROMIUM is not None:
        return
    message = "headless Chromium is not installed (looked for /usr/bin/chromium and on PATH)"
    if IN_CI:
        pytest.fail(f"{message}; .ci/run installs it from the distribution's packages")
    pytest.skip(f"{message}; {otherwise}")


def dump_dom(path: Path) -> subprocess.CompletedProcess:
    """The DOM of the page at ``path`` as headless Chromium renders it (``stdout``), offline."""
    assert CHROMIUM is not None
    return subprocess.run(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-extensions",
            "--no-first-run",
            "--dump-dom",
            path.resolve().as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
