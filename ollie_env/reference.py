"""The reference-motion file format: one ``.npz``, loadable without pickle.

A reference holds N nodes of a motion: generalised coordinates and their
rates, actuator efforts, every body's world-frame state at its centre of mass,
and every contact's geometry and force. See ``docs/reference_format.md``.

Units are SI; the world frame has x forward and y up. Contact forces are the
force ON the contact's owner (the board for ground contacts, the foot for deck
contacts) FROM the surface.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .model import BODY_NAMES, FEET, GROUND_POINTS, Q_NAMES

FORMAT_NAME = "ollie-reference"
FORMAT_VERSION = 1

#: Required arrays and their shapes; letters are sizes checked for consistency:
#: N nodes, Q coordinates, U actuators, B bodies, C contacts, K impacts.
SCHEMA: dict[str, tuple[str, ...]] = {
    "t": ("N",),
    "q": ("N", "Q"),
    "dq": ("N", "Q"),
    "ddq": ("N", "Q"),
    "q_names": ("Q",),
    "u": ("N", "U"),
    "u_names": ("U",),
    "body_names": ("B",),
    "body_mass": ("B",),
    "body_inertia": ("B",),
    "body_pos": ("N", "B", 2),
    "body_angle": ("N", "B"),
    "body_vel": ("N", "B", 2),
    "body_omega": ("N", "B"),
    "body_acc": ("N", "B", 2),
    "body_alpha": ("N", "B"),
    "contact_names": ("C",),
    "contact_surface": ("C",),
    "contact_point": ("N", "C", 2),
    "contact_normal": ("N", "C", 2),
    "contact_gap": ("N", "C"),
    "contact_slip": ("N", "C"),
    "contact_force": ("N", "C", 2),
    "impact_nodes": ("K",),
    "meta": (),
}
#: Optional arrays: checked like :data:`SCHEMA` where present (the impact
#: arrays, with ``2`` for before/after the impact).
OPTIONAL_SCHEMA: dict[str, tuple[str | int, ...]] = {
    "joint_stop_force": ("N", 2),
    "impact_impulse": ("K", "C", 2),
    "impact_dq": ("K", 2, "Q"),
    "impact_body_vel": ("K", 2, "B", 2),
    "impact_body_omega": ("K", 2, "B"),
}
STRING_ARRAYS = ("q_names", "u_names", "body_names", "contact_names", "contact_surface", "meta")
SURFACES = ("ground", "deck")


class ReferenceError(ValueError):
    """A reference file is missing an array, has a wrong shape or an unknown version."""


@dataclass
class ReferenceMotion:
    """A reference motion: the arrays of :data:`SCHEMA` plus optional extras.

    ``meta`` is a dict (stored as a JSON string). Arrays are read with
    ``ref["q"]`` or as attributes (``ref.q``).
    """

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]
    source: str = "<memory>"

    def __post_init__(self) -> None:
        validate(self.arrays, self.meta, self.source)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    # --- convenience ---
    @property
    def nodes(self) -> int:
        return int(self.arrays["t"].shape[0])

    @property
    def manoeuvre(self) -> str:
        return str(self.meta.get("manoeuvre", "?"))

    def index(self, kind: str, name: str) -> int:
        """Index of a named coordinate/actuator/body/contact (kind: q, u, body, contact)."""
        names = list(self.arrays[f"{kind}_names"])
        if name not in names:
            raise KeyError(f"{kind} {name!r} not in this reference; it has {names}")
        return names.index(name)

    def body(self, name: str) -> int:
        return self.index("body", name)

    def contact(self, name: str) -> int:
        return self.index("contact", name)

    def interpolate(self, times: np.ndarray, name: str = "q") -> np.ndarray:
        """Linear interpolation of a node array (first axis N) at ``times`` [s]."""
        values = self.arrays[name]
        flat = values.reshape(values.shape[0], -1)
        out = np.stack([np.interp(times, self.arrays["t"], col) for col in flat.T], axis=-1)
        return out.reshape((len(np.atleast_1d(times)),) + values.shape[1:])

    # --- I/O ---
    @classmethod
    def load(cls, path: str | os.PathLike) -> ReferenceMotion:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"reference file not found: {path}")
        arrays = _read_npz(path)
        if "meta" not in arrays:
            raise ReferenceError(f"{path}: missing array 'meta' (not an {FORMAT_NAME} file?)")
        try:
            meta = json.loads(str(arrays.pop("meta")))
        except json.JSONDecodeError as exc:
            raise ReferenceError(f"{path}: 'meta' is not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise ReferenceError(f"{path}: 'meta' must be a JSON object, got {type(meta).__name__}")
        return cls(arrays, meta, str(path))

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically: a temporary file in the same folder, then a rename."""
        path = Path(path)
        payload = dict(self.arrays)
        payload["meta"] = np.array(json.dumps(self.meta, sort_keys=True, default=_json_default))
        with atomic_path(path) as tmp, tmp.open("wb") as fh:
            np.savez_compressed(fh, **payload)
        return path


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, or a :class:`ReferenceError` saying why not."""
    if path.stat().st_size == 0:
        raise ReferenceError(f"{path}: the file is empty")
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):  # a lone .npy array, not an archive
                raise ReferenceError(f"{path}: a single array, not an .npz archive of a reference")
            return {k: data[k] for k in data.files}
    except ReferenceError:
        raise
    except (zipfile.BadZipFile, EOFError, zlib.error) as exc:
        raise ReferenceError(f"{path}: damaged or truncated .npz archive ({exc})") from None
    except ValueError as exc:
        if "pickle" in str(exc):  # object arrays: never loaded (they could run code)
            raise ReferenceError(
                f"{path}: holds Python objects, which a reference never does; not a reference"
            ) from None
        raise ReferenceError(f"{path}: not a readable .npz reference ({exc})") from None
    except (OSError, KeyError) as exc:
        raise ReferenceError(f"{path}: not a readable .npz reference ({exc})") from None


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in reference meta")


def validate(arrays: dict[str, np.ndarray], meta: dict[str, Any], source: str = "") -> None:
    """Check names, shapes, dtypes and version; raise :class:`ReferenceError`."""
    where = f"{source}: " if source else ""
    version = meta.get("format_version")
    if meta.get("format") != FORMAT_NAME or version is None:
        raise ReferenceError(f"{where}meta does not name the {FORMAT_NAME!r} format")
    if version != FORMAT_VERSION:
        raise ReferenceError(
            f"{where}unknown format version {version!r}; this toolkit reads "
            f"version {FORMAT_VERSION}"
        )
    sizes: dict[str, int] = {}
    optional = {name: dims for name, dims in OPTIONAL_SCHEMA.items() if name in arrays}
    for name, dims in {**SCHEMA, **optional}.items():
        if name == "meta":
            continue
        if name not in arrays:
            raise ReferenceError(f"{where}missing array {name!r}")
        arr = arrays[name]
        if arr.ndim != len(dims):
            raise ReferenceError(
                f"{where}array {name!r} has {arr.ndim} dimensions, expected "
                f"{len(dims)} ({', '.join(map(str, dims))})"
            )
        for axis, dim in enumerate(dims):
            if isinstance(dim, int):
                if arr.shape[axis] != dim:
                    raise ReferenceError(
                        f"{where}array {name!r} axis {axis} has size "
                        f"{arr.shape[axis]}, expected {dim}"
                    )
                continue
            expected = sizes.setdefault(dim, arr.shape[axis])
            if arr.shape[axis] != expected:
                raise ReferenceError(
                    f"{where}array {name!r} has shape {arr.shape}; its axis "
                    f"{axis} ({dim}) should be {expected}"
                )
        if name in STRING_ARRAYS:
            if arr.dtype.kind != "U":
                raise ReferenceError(f"{where}array {name!r} must hold strings")
        elif name == "impact_nodes":
            if arr.size and arr.dtype.kind not in "iu":
                raise ReferenceError(f"{where}'impact_nodes' must hold integers")
        elif not np.all(np.isfinite(arr)):
            raise ReferenceError(f"{where}array {name!r} holds non-finite values")
    if sizes["N"] < 2:
        raise ReferenceError(f"{where}a reference needs at least 2 nodes")
    if np.any(np.diff(arrays["t"]) <= 0):
        raise ReferenceError(f"{where}'t' must increase strictly")
    bad = set(arrays["contact_surface"].tolist()) - set(SURFACES)
    if bad:
        raise ReferenceError(f"{where}unknown contact_surface {sorted(bad)}; use {SURFACES}")
    for kind, needed in (("body", BODY_NAMES), ("contact", GROUND_POINTS + FEET)):
        missing = [n for n in needed if n not in arrays[f"{kind}_names"].tolist()]
        if missing:
            raise ReferenceError(f"{where}{kind}_names lacks {missing}")
    if arrays["q_names"].tolist() != list(Q_NAMES):
        raise ReferenceError(f"{where}q_names must be {list(Q_NAMES)}")
    k = arrays["impact_nodes"]
    if k.size and (k.min() < 0 or k.max() >= sizes["N"] - 1):
        raise ReferenceError(f"{where}impact_nodes must lie in [0, N-2]")


#: The manoeuvres of the toolkit, each with a shipped reference.
MANOEUVRES: tuple[str, ...] = ("SO", "RO", "OD", "OU")


def shipped_reference_path(manoeuvre: str) -> Path:
    """Path of a reference shipped with the package (SO, RO, OD or OU)."""
    name = manoeuvre.upper()
    path = Path(__file__).parent / "references" / f"{name.lower()}.npz"
    if name not in MANOEUVRES:
        raise ValueError(f"unknown manoeuvre {manoeuvre!r}; choose SO, RO, OD or OU")
    if not path.is_file():
        raise FileNotFoundError(
            f"shipped reference {path} is missing; regenerate it with "
            f"`python -m trajopt solve {name} --out {path}`"
        )
    return path
