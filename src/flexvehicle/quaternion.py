"""Euler parameters (unit quaternions) for the body attitude (paper eqs. 61-63, 75-76).

Convention (SPEC section 2): ``(a, b, c, d)`` = (scalar, vector), rotating body axes into the
NED inertial axes, so that ``v_inertial = C_B^I v_body``. Euler angles are the aerospace 3-2-1
sequence (yaw psi, pitch theta, roll phi).
"""

from __future__ import annotations

import math

import numpy as np


def dcm_body_to_inertial(quaternion) -> np.ndarray:
    """Direction cosine matrix C_B^I of eq. (61), with its (1,1) element corrected.

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        Euler parameters (a, b, c, d); need not be exactly unit.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``C`` with ``v_inertial = C @ v_body``.
    """
    a, b, c, d = (float(value) for value in quaternion)
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (a * c + b * d)],
            [2.0 * (a * d + b * c), a * a - b * b + c * c - d * d, 2.0 * (c * d - a * b)],
            [2.0 * (b * d - a * c), 2.0 * (a * b + c * d), a * a - b * b - c * c + d * d],
        ]
    )


def quaternion_rates(quaternion, rates_rad_s) -> np.ndarray:
    """Time derivative of the Euler parameters, eqs. (75)-(76).

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        Euler parameters (a, b, c, d).
    rates_rad_s : array_like, shape (3,)
        Body angular rates (p, q, r) [rad/s].

    Returns
    -------
    numpy.ndarray, shape (4,)
        (a_dot, b_dot, c_dot, d_dot) [1/s].
    """
    a, b, c, d = (float(value) for value in quaternion)
    p, q, r = (float(value) for value in rates_rad_s)
    return 0.5 * np.array(
        [
            -(b * p + c * q + d * r),
            a * p + c * r - d * q,
            a * q - b * r + d * p,
            a * r + b * q - c * p,
        ]
    )


def from_euler_321(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """Euler parameters of the 3-2-1 sequence yaw psi, pitch theta, roll phi [rad]."""
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def product(left, right) -> np.ndarray:
    """Hamilton product ``left * right`` of Euler parameters (a, b, c, d).

    For body -> inertial parameters, ``product(q_AI, q_BA)`` is the attitude of frame B when
    ``q_AI`` rotates frame A into the inertial frame and ``q_BA`` rotates B into A
    (``C_B^I = C_A^I C_B^A``).
    """
    a1, b1, c1, d1 = (float(value) for value in left)
    a2, b2, c2, d2 = (float(value) for value in right)
    return np.array(
        [
            a1 * a2 - b1 * b2 - c1 * c2 - d1 * d2,
            a1 * b2 + b1 * a2 + c1 * d2 - d1 * c2,
            a1 * c2 - b1 * d2 + c1 * a2 + d1 * b2,
            a1 * d2 + b1 * c2 - c1 * b2 + d1 * a2,
        ]
    )


def from_flight_angles(heading_rad: float, flight_path_angle_rad: float, bank_rad: float,
                       alpha_rad: float, beta_rad: float) -> np.ndarray:
    """Body attitude of a flight condition given in velocity-axis angles (SPEC section 6).

    The velocity axes (x along the air-relative velocity) have the 3-2-1 attitude (heading
    chi, flight path angle gamma, bank mu about the velocity); the body axes follow from them
    by the wind-to-body rotation, -beta about z, then alpha about y::

        C_B^I = C_V^I(chi, gamma, mu) R_z(-beta) R_y(alpha)

    so that the air-relative velocity ``V (cos gamma cos chi, cos gamma sin chi, -sin gamma)``
    has, in body axes, ``u = V cos(alpha) cos(beta)``, ``v = V sin(beta)``,
    ``w = V sin(alpha) cos(beta)``: alpha, beta, gamma and chi hold exactly for any values.
    For gamma = mu = 0 this is the 3-2-1 sequence ``psi = chi - beta``, ``theta = alpha``,
    ``phi = 0``.

    Parameters
    ----------
    heading_rad, flight_path_angle_rad, bank_rad : float
        chi, gamma, mu of the air-relative velocity [rad].
    alpha_rad, beta_rad : float
        Angle of attack and sideslip [rad] (SPEC section 2 definitions).

    Returns
    -------
    numpy.ndarray, shape (4,)
        Unit Euler parameters (a, b, c, d), body -> inertial.
    """
    velocity_axes = from_euler_321(heading_rad, flight_path_angle_rad, bank_rad)
    wind_to_body = product(
        (math.cos(-0.5 * beta_rad), 0.0, 0.0, math.sin(-0.5 * beta_rad)),
        (math.cos(0.5 * alpha_rad), 0.0, math.sin(0.5 * alpha_rad), 0.0),
    )
    return normalized(product(velocity_axes, wind_to_body))


def to_euler_321(quaternion) -> tuple[float, float, float]:
    """Yaw, pitch and roll [rad] (3-2-1 sequence) of Euler parameters (a, b, c, d).

    Pitch is clipped to [-pi/2, pi/2] against round-off at the poles.
    """
    a, b, c, d = (float(value) for value in quaternion)
    yaw = math.atan2(2.0 * (b * c + a * d), a * a + b * b - c * c - d * d)
    sin_pitch = max(-1.0, min(1.0, -2.0 * (b * d - a * c)))
    pitch = math.asin(sin_pitch)
    roll = math.atan2(2.0 * (c * d + a * b), a * a - b * b - c * c + d * d)
    return yaw, pitch, roll


def normalized(quaternion) -> np.ndarray:
    """The quaternion divided by its norm (the constraint eq. 63)."""
    quaternion = np.asarray(quaternion, dtype=float)
    return quaternion / math.sqrt(float(quaternion @ quaternion))
