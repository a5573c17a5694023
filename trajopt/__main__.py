"""``python -m trajopt``: the command line of :mod:`trajopt.cli`.

The imports sit inside the ``try``: a Ctrl-C while the interpreter is still
importing numpy and the rest exits with 130 and a line, as it does later,
not with a traceback.
"""

import sys

try:
    from trajopt.cli import main

    code = main()
except KeyboardInterrupt:
    print("\ntrajopt: interrupted", file=sys.stderr)
    code = 130
raise SystemExit(code)
