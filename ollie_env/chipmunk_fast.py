"""Chipmunk's C API for the simulator's per-step work, where this pymunk has it.

Reading every body's state in one C call and restarting in a new Chipmunk
space are three to five times faster than pymunk's Python properties, with
bit-identical results; :data:`DIRECT_READ` and :data:`BATCH_LAYOUT` say
whether this pymunk passes the probes, and :class:`ollie_env.sim.OllieSim`
falls back to pymunk's API where it does not.
"""

from __future__ import annotations

import pymunk

try:  # Chipmunk's C API: three times faster than pymunk's Python properties
    from pymunk._chipmunk import ffi as _ffi
    from pymunk._chipmunk import lib as _chipmunk
except ImportError:  # pragma: no cover - a pymunk without the cffi module
    _ffi = _chipmunk = None
try:  # one C call for every body's state (pymunk >= 6.6)
    import pymunk.batch as _batch

    _BATCH_FIELDS = (
        _batch.BodyFields.POSITION
        | _batch.BodyFields.ANGLE
        | _batch.BodyFields.VELOCITY
        | _batch.BodyFields.ANGULAR_VELOCITY
    )
except (ImportError, AttributeError):  # pragma: no cover - an older pymunk
    _batch = None


def _probe_space(bodies: int) -> pymunk.Space:
    """A space of ``bodies`` bodies whose six state values are all different
    (body k: x, y, angle, vx, vy, omega = 1 + k, ..., 6 + k)."""
    space = pymunk.Space()
    for k in range(bodies):
        body = pymunk.Body(1.0, 1.0)
        body.position, body.angle = (1.0 + k, 2.0 + k), 3.0 + k
        body.velocity, body.angular_velocity = (4.0 + k, 5.0 + k), 6.0 + k
        space.add(body)
    return space


def _public_batch_read(space: pymunk.Space, buffer, count: int) -> list[float]:
    """The first ``count`` packed floats of ``space``'s bodies through ``pymunk.batch``."""
    buffer.clear()
    _batch.get_space_bodies(space, _BATCH_FIELDS, buffer)
    return memoryview(buffer.float_buf()).cast("d")[:count].tolist()


def _batch_layout() -> tuple[int, ...] | None:
    """Where ``pymunk.batch`` puts x, y, angle, vx, vy and omega of a body.

    Its packing order is not fixed across pymunk versions (7.3 packs the
    position first, 7.4 the angle), so it is read off a probe body whose six
    values are all different; None where the batch module is missing or
    packs something else.
    """
    if _batch is None:
        return None
    packed = _public_batch_read(_probe_space(1), _batch.Buffer(), 6)
    if sorted(packed) != [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]:
        return None
    return tuple(packed.index(v) for v in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))


_BATCH_LAYOUT = _batch_layout()


class _BatchReader:
    """Every body's state in one C call, with less Python around it than ``pymunk.batch``.

    It calls the C iterator that ``pymunk.batch.get_space_bodies`` calls, on a
    request built once, and unpacks the floats straight into a list (2 us a
    read instead of 4). It is used only where it reads a probe space exactly
    as ``pymunk.batch`` does (``_DIRECT_READ``); the simulator falls back to
    ``pymunk.batch`` elsewhere.
    """

    def __init__(self) -> None:
        self._buffer = _batch.Buffer()
        self._floats = self._buffer._float_arr
        self._request = _ffi.new("pmBatchedData *")
        self._request.fields = _BATCH_FIELDS.value
        self._request.floatArray = self._floats
        self._request.intArray = self._buffer._int_arr
        self._iterator = _ffi.addressof(_chipmunk, "pmSpaceBodyGetIteratorFuncBatched")

    def read(self, space: pymunk.Space, count: int) -> list[float]:
        """The first ``count`` packed floats of ``space``'s bodies (``_BATCH_LAYOUT`` order)."""
        self._floats.num = 0
        _chipmunk.cpSpaceEachBody(space._space, self._iterator, self._request)
        return _ffi.unpack(self._floats.arr, count)


def _direct_read_works() -> bool:
    """Whether a :class:`_BatchReader` reads a probe space exactly as ``pymunk.batch`` does."""
    if _batch is None or _ffi is None:
        return False
    space = _probe_space(2)
    try:
        direct = _BatchReader().read(space, 12)
    except (AttributeError, TypeError, _ffi.error):  # pragma: no cover - another pymunk
        return False
    return direct == _public_batch_read(space, _batch.Buffer(), 12)


_DIRECT_READ = _direct_read_works()
