"""What each manoeuvre changes from the base :class:`ProblemSettings`.

SO, RO, OD and OU are data, not code: each entry below names only the
settings in which a manoeuvre differs from the base settings of
:mod:`trajopt.formulation.settings`, with the reason and the section of
``docs/physical_fidelity.md`` that measured it. Lengths are in metres, speeds
in m/s, node indices count from 0. The shipped references are solved with
exactly these values (``tests/test_shipped_references.py`` checks each file's
meta against them), so changing one means solving that reference again.
"""

from __future__ import annotations

from typing import Any

#: a rolling start that must carry the board past x = 2 m (RO, OD, OU)
_ROLLING: dict[str, Any] = {
    "initial_speed_max": 5.0,
    "final_back_wheel_x_min": 2.0,
    "ground_penalty_gain": 10.0,
}

#: The base settings are the compliant-wheel defaults of 2026-12-24
#: (docs/physical_fidelity.md, "The compliant defaults"); the rigid-wheel
#: defaults before them are configs/rigid_wheels.toml (and, for OD's roll-off,
#: configs/ollie_down_roll_off.toml).
MANOEUVRE_DEFAULTS: dict[str, dict[str, Any]] = {
    # SO's and OU's back wheel is left free over the two nodes before the
    # strike, where the spinning board lifts it (docs/physical_fidelity.md,
    # "The back wheel's graze")
    "SO": {"back_wheel_open_before_pop": 2},
    # RO's retry sketches land in time (physical_fidelity.md, "The defaults of 2026-12-25")
    "RO": {
        **_ROLLING,
        "sketch_lands_in_time": True,
        # feet that land planted: with the 1 m/s of the base settings the feet
        # land sliding inside the landing step, whose replay then misses the
        # one-step maximum, and the unscheduled stage diverges (physical_fidelity.md,
        # "RO's feet land planted")
        "landing_slip_max": 0.5,
    },
    # OD pops off the top half a metre before the edge; at node 31 the back
    # wheel, still over the top, clears it by 0.25 m (docs/physical_fidelity.md,
    # "One compliant file over seeds, and an ollie down that clears the top").
    # Its 0.61 m drop needs a sketch that lands later, and its tail keeps 2 cm
    # off the step's corner ("The defaults of 2026-12-25")
    "OD": {
        **_ROLLING,
        "step_height": 0.36,
        "step_down": True,
        "peak_node": 31,
        "min_wheel_height": 0.25,
        "sketch_lands_in_time": True,
        "step_corner_clearance": 0.02,
        # should no unscheduled stage converge, the best complementary iterate they
        # passed is polished under its own contacts (physical_fidelity.md,
        # "Harvesting on the defaults of 2026-12-25")
        "polish_harvest": True,
        # feet that land planted, as RO's: with 1 m/s the default solve keeps the
        # sketch's sequence and its landing step replays at the one-step maximum
        # (physical_fidelity.md, "OD's feet land planted")
        "landing_slip_max": 0.5,
    },
    "OU": {
        **_ROLLING,
        "step_height": 0.1,
        "step_down": False,
        "step_edge_x": 1.5,  # far enough that the pop happens before the edge
        "back_wheel_open_before_pop": 2,
        # feet set down on the deck (physical_fidelity.md, "The defaults of 2026-12-25")
        "foot_approach_max": 1.5,
        "polish_harvest": True,  # as OD's
    },
}
