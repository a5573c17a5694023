"""``python -m trajopt``: the command line of :mod:`trajopt.cli`.

A Ctrl-C ends every command with exit status 130 and a line, whenever it
comes:

- While the interpreter imports numpy, CasADi and the rest (``trajopt.cli``
  and what it imports), it is only recorded, and the command exits once the
  imports are done. Raised there, the KeyboardInterrupt would land inside a
  C extension's import, and numpy turns it into an ImportError that reads
  like a broken install.
- Later, a KeyboardInterrupt that lands in some places (seen while the
  command's own modules import and make their dataclasses) leaves the
  interpreter to end itself by SIGINT (-2 to a parent process) even after
  Python code has handled it. An interrupted command has written nothing,
  so it leaves with ``os._exit(130)`` once its output streams are flushed.
"""

import os
import signal
import sys

INTERRUPTED = 130  # 128 + SIGINT
_received: list[int] = []


def _record(signum: int, frame: object) -> None:
    _received.append(signum)


_previous = signal.signal(signal.SIGINT, _record)
try:
    from trajopt.cli import main
finally:
    signal.signal(signal.SIGINT, _previous)

try:
    if _received:
        raise KeyboardInterrupt
    code = main()
except KeyboardInterrupt:
    print("\ntrajopt: interrupted", file=sys.stderr)
    code = INTERRUPTED
if code == INTERRUPTED:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(INTERRUPTED)
raise SystemExit(code)
