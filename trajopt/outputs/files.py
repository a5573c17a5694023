"""Check output paths before long work starts, so a solve is never lost to a bad path."""

from __future__ import annotations

import os
from pathlib import Path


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
