"""Angle conventions.

Inside the planner a heading is in radians, counter-clockwise from +x (east), the mathematical
convention. At the API and MAVLink boundary headings are compass degrees (0 = north, clockwise).
These two functions are the only place where one is turned into the other.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np

TWO_PI = 2.0 * math.pi


# A float gives a float; an array gives an array, except a 0-d one, which gives a float.
@overload
def wrap_to_2pi(angle_rad: float) -> float: ...
@overload
def wrap_to_2pi(angle_rad: np.ndarray) -> float | np.ndarray: ...
def wrap_to_2pi(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap to [0, 2*pi). Works on floats and numpy arrays."""
    wrapped = np.mod(angle_rad, TWO_PI)
    # np.mod can return exactly 2*pi for tiny negative inputs; fold it back.
    wrapped = np.where(wrapped >= TWO_PI, wrapped - TWO_PI, wrapped)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


@overload
def wrap_to_pi(angle_rad: float) -> float: ...
@overload
def wrap_to_pi(angle_rad: np.ndarray) -> float | np.ndarray: ...
def wrap_to_pi(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap to [-pi, pi). Works on floats and numpy arrays."""
    wrapped = np.mod(np.asarray(angle_rad) + math.pi, TWO_PI) - math.pi
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def compass_deg_to_math_rad(heading_deg: float) -> float:
    """Compass heading (deg, 0 = north, clockwise) to planner heading (rad, CCW from east)."""
    return float(wrap_to_2pi(math.radians(90.0 - heading_deg)))


def math_rad_to_compass_deg(heading_rad: float) -> float:
    """Planner heading (rad, CCW from east) to compass heading in [0, 360)."""
    compass = (90.0 - math.degrees(heading_rad)) % 360.0
    return 0.0 if compass >= 360.0 else compass
