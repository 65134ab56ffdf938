"""Physical constants and unit helpers (SI inside, degrees only at the edges)."""

import math

#: Standard gravity [m/s^2], acting along +z of the NED inertial frame (SPEC section 2).
STANDARD_GRAVITY_M_S2 = 9.80665

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0


def deg_to_rad(angle_deg):
    """Convert degrees to radians (works on scalars and numpy arrays)."""
    return angle_deg * RAD_PER_DEG


def rad_to_deg(angle_rad):
    """Convert radians to degrees (works on scalars and numpy arrays)."""
    return angle_rad * DEG_PER_RAD
