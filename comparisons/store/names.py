"""File names of labels: an injective, reversible encoding, so two labels can never share a file.

:func:`file_name` keeps every printable ASCII character that is portable in
file names as itself (so ``pf[particle_count=2000]`` is its own folder name)
and percent-encodes the rest as UTF-8 bytes: the path separators and
Windows' reserved ``: * ? " < > |``, control and non-ASCII characters, a
leading ``.`` (hidden files, ``.`` and ``..``), a trailing ``.`` or space
(which Windows drops), and ``%`` and ``~`` themselves. Every ``%`` in a name
therefore starts an escape, and :func:`label_of` gives the label back:
distinct labels give distinct names by construction. A name longer than
:data:`MAX_NAME` keeps its first characters and ends in ``~`` and 16 hex
digits of the label's SHA-256 (a ``~`` appears in no other name); such a
name is not decoded, the label inside the file is what counts, and the
store checks it against the file's path on every read.

:func:`legacy_name` is the rule results directories were written with
before (unportable characters replaced by ``_``, which let ``a/b`` and
``a_b`` collide); the store still reads files named by it.
"""

from __future__ import annotations

import functools
import hashlib
import re
import urllib.parse

#: Longest name :func:`file_name` gives (characters; file systems allow 255 bytes).
MAX_NAME = 120
_DIGITS = 16
#: What is percent-encoded anywhere in a name.
_ENCODED = re.compile(r'[/\\:*?"<>|%~\x00-\x1f\x7f-\U0010ffff]')
_LEGACY_UNSAFE = re.compile(r'[/\\:*?"<>|\x00-\x1f]')


def _escape(text: str) -> str:
    return "".join(f"%{byte:02X}" for byte in text.encode("utf-8"))


@functools.lru_cache(maxsize=4096)  # a store names the same few labels once per trial file
def file_name(label: str) -> str:
    """The file or folder name of ``label`` (see the module docstring); ``ValueError`` for an empty label."""
    if not isinstance(label, str) or not label:
        raise ValueError(f"a label must be non-empty text to name a file, got {label!r}")
    # Spaces are kept inside a name, escaped only at its ends (below): "x[v=(1, 2)]" stays readable.
    name = _ENCODED.sub(lambda match: _escape(match.group()), label)
    if name.startswith("."):
        name = "%2E" + name[1:]
    if name[0] == " ":
        name = "%20" + name[1:]
    if name[-1] in ". ":
        name = name[:-1] + _escape(name[-1])
    if len(name) > MAX_NAME:
        digest = hashlib.sha256(label.encode("utf-8")).hexdigest()[:_DIGITS]
        name = f"{name[: MAX_NAME - _DIGITS - 1]}~{digest}"
    return name


def label_of(name: str) -> str | None:
    """The label :func:`file_name` made ``name`` from (``None`` for a hashed long name, whose label is in the file)."""
    if "~" in name:
        return None
    return urllib.parse.unquote(name, errors="strict")


@functools.lru_cache(maxsize=4096)
def legacy_name(label: str) -> str:
    """The name earlier versions gave ``label``: unportable characters replaced by ``_`` (not injective)."""
    name = _LEGACY_UNSAFE.sub("_", label)
    return name.replace(".", "_") if name in ("", ".", "..") else name
