"""Output files: paths checked before long work starts, so a solve is never lost to a
bad path, and benchmark tables printed or written whole."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

from ollie_env.atomic import write_text_atomic
from ollie_env.reference import ReferenceError


def check_writable(path: str | os.PathLike, what: str) -> None:
    """Raise ``ValueError`` naming ``what`` if ``path`` could not be written.

    The path's nearest existing ancestor must be a folder this process may
    write into (folders below it are created when the output is written), and
    the path itself must not be an existing folder.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder; give a file name")
    ancestor = path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{what} {path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: no permission to write in {ancestor}")


def emit_table(make: Callable[[], str], out: str | os.PathLike | None) -> int:
    """Make a benchmark's Markdown text and print it, or write it to ``out`` atomically.

    Returns the exit status: 0, or 2 with the error on stderr where ``make``
    fails on bad input (a missing or invalid file, a bad value); nothing is
    written then.
    """
    try:
        text = make()
    except (OSError, ReferenceError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if out is None:
        print(text, end="")
    else:
        write_text_atomic(out, text)
        print(f"wrote {out}")
    return 0
