"""Scissor x-frame kinematics (thesis §1.3.3, Eq. 1-2)."""

from __future__ import annotations
import numpy as np
from pammorph_mj.core.errors import ParameterError



# --------------------------------------------------------------------------------------------
# Closed forms (thesis Eq. 1-2 and the geometry behind them)
# --------------------------------------------------------------------------------------------

def force_ratio(theta_rad, attach_ratio=1.0):
    """Eq. 1: F_y / F_x = L_ap / (L/2) * tan(theta).

    Args:
      theta_rad: leg angle from the chordwise axis, any shape.
      attach_ratio: L_ap / (L/2).
    Returns:
      output force over summed PAM tension, shape of ``theta_rad``.
    """
    return attach_ratio * np.tan(theta_rad)


def length_ratio(theta_rad, attach_ratio=1.0):
    """Eq. 2: L_y / L_a = (L/2) / L_ap * tan(theta) (shape of ``theta_rad``)."""
    return np.tan(theta_rad) / attach_ratio


def active_length(theta_rad, leg_length_m):
    """Spanwise distance between the pinned leg ends, L_y = L sin(theta) (m)."""
    return leg_length_m * np.sin(theta_rad)


def actuator_length(theta_rad, attach_distance_m):
    """Chordwise PAM length between its attachments, L_a = 2 L_ap cos(theta) (m)."""
    return 2.0 * attach_distance_m * np.cos(theta_rad)


def angle_from_active_length(active_length_m, leg_length_m):
    """Inverse of :func:`active_length`: theta = asin(L_y / L) (rad)."""
    ratio = np.asarray(active_length_m, dtype=float) / leg_length_m
    if np.any(ratio <= 0.0) or np.any(ratio >= 1.0):
        raise ParameterError(f"active_length_m={active_length_m!r} must lie in (0, L = {leg_length_m:g} m)")
    return np.arcsin(ratio)
