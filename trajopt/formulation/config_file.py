"""Settings files: overrides for a solve read from TOML or YAML.

A file sets the same keys as ``--set``: model parameters
(:class:`ollie_env.model.SkaterParams`), problem settings
(:class:`trajopt.formulation.settings.ProblemSettings`) and ``rider_mass``, at
the top level or in ``[model]`` and ``[problem]`` tables.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields
from pathlib import Path
from typing import Any

from ollie_env.model import SkaterParams
from trajopt.formulation.settings import ProblemSettings

CONFIG_TABLES = ("model", "problem")


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read overrides from a TOML (``.toml``) or YAML (``.yaml``/``.yml``) file.

    Keys sit at the top level or in ``[model]`` and ``[problem]`` tables. A
    malformed file, another table or an unknown key raises ``ValueError``
    naming the file, the line and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    text = path.read_text(errors="replace")
    if path.suffix == ".toml":
        import tomllib

        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML: {exc}") from None
    elif path.suffix in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text) or {}
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ValueError(f"{path}: not valid YAML{where}: {problem}") from None
    else:
        raise ValueError(f"config file must be .toml, .yaml or .yml, got {path.name}")
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must hold a table of key = value")
    known = {f.name for f in fields(SkaterParams)} | {f.name for f in fields(ProblemSettings)}
    known.add("rider_mass")
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            if key not in CONFIG_TABLES:
                raise ValueError(
                    f"{path}, line {_line_of(text, key)}: unknown table [{key}]; "
                    f"use {' or '.join(f'[{t}]' for t in CONFIG_TABLES)}, or none"
                )
            items = value.items()
        else:
            items = [(key, value)]
        for name, item in items:
            if name not in known:
                raise ValueError(
                    f"{path}, line {_line_of(text, name)}: unknown key {name!r} (see "
                    "`python -m trajopt solve SO --set nope=1` for the list)"
                )
            flat[name] = item
    return flat


def load_config_files(paths: Iterable[str | Path]) -> dict[str, Any]:
    """The overrides of several settings files, read in order: where two set the
    same key the later one wins (``trajopt solve --config A --config B``)."""
    merged: dict[str, Any] = {}
    for path in paths:
        merged.update(load_config_file(path))
    return merged


def _line_of(text: str, key: str) -> int | str:
    """The first line of ``text`` that defines ``key`` (1-based), or '?'."""
    import re

    pattern = re.compile(rf"^\s*\[?\s*{re.escape(key)}\s*(\]|=|:)")
    for number, line in enumerate(text.splitlines(), start=1):
        if pattern.match(line):
            return number
    return "?"
