"""ollie_env: the skater model, reference motions, simulator and Gymnasium env.

Importing the package registers ``Ollie-v0`` with Gymnasium.
"""

__version__ = "0.1.0"

#: Steps of an episode over a whole shipped reference (its nodes minus one).
#: The registration sets no time limit: an episode ends at its reference's
#: last node, whatever the reference's length.
REFERENCE_STEPS = 59


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if "Ollie-v0" not in registry:
        register(
            id="Ollie-v0",
            entry_point="ollie_env.multi_reference:make_ollie_env",
        )


_register()
