"""The reach's observation entries: their keys, in the flat order, and their sizes (the table
of :mod:`ptl_mj.suite.reach`'s module doc)."""

from __future__ import annotations

OBSERVATION_KEYS = ("joint_angles", "joint_velocities", "target", "target_velocity", "error", "activation",
                    "excitation", "tendon_force")
PER_MUSCLE = ("activation", "excitation", "tendon_force")  # the other entries have one value per joint


def observation_sizes(muscles: int, joints: int) -> tuple[tuple[str, int], ...]:
    """(key, size) of each observation entry for N ``muscles`` and M ``joints``."""
    return tuple((key, muscles if key in PER_MUSCLE else joints) for key in OBSERVATION_KEYS)
