"""Internal loads along the body by force summation (SPEC section 12).

At a station ``s`` the internal loads are the resultant force and moment, about the section's
centre, of every load on the part of the body ahead of the cut (``0 <= s' < s``), in body axes
(x forward, y right, z down; stations ``s`` from the nose, positive aft, ``x(s) = s_cg - s``).
Sign: as the resultants on the forward part. The loads on the forward part are exactly those the
equations of motion of :mod:`flexvehicle.dynamics` use, so that the loads of the whole body
(``s = L``) vanish to round-off:

* the distributed aerodynamic load. Its rigid part is the global model's force and moment
  (``F_z = -qbar S CN``, ``M_y = qbar S D Cm``; ``F_y = qbar S CY``, ``M_z = qbar S D Cn``)
  spread over the lift parts: a part with a fixed fraction carries that share of the force, the
  two free parts take the rest and put the resultant's moment about the CG exactly where the
  global model puts it (the construction of SPEC section 6 with CN_alpha replaced by the actual
  force). Its elastic and rate parts are the strip-theory increments of SPEC section 4,
  ``f_z' = -qbar S c_na(s) (sum phi_i' zeta_i + sum phi_i zeta_dot_i / V - q x / V)``,
  ``f_y' = -qbar S c_na(s) (sum phi_i' eta_i + sum phi_i eta_dot_i / V + r x / V)``;
* the d'Alembert load of the mass distribution, ``-m(s) (a(s) - g)``. With the rigid equations
  ``a_cg - g = F / m`` (F every non-gravitational force, body axes), the acceleration of the
  station relative to the free fall is::

      a_x - g_x = F_x / m - (q^2 + r^2) x
      a_y - g_y = F_y / m + (r_dot + p q) x + sum phi_i (eta_dd_i - 2 p zeta_dot_i + (q r - p_dot) zeta_i - (p^2 + r^2) eta_i)
      a_z - g_z = F_z / m + (p r - q_dot) x + sum phi_i (zeta_dd_i + 2 p eta_dot_i + (q r + p_dot) eta_i - (p^2 + q^2) zeta_i)

  (the elastic brackets are the inertial terms of the modal equations, eqs. 20-21, so the
  projection of the load on a mode is its modal equation); the section roll inertia ``i_x``
  gives the distributed moments ``-i_x (p_dot + sum theta_j (gamma_dd_j - (p^2 + (q^2 + r^2)/2)
  gamma_j))`` about x and the gyroscopic ``-i_x p r`` about y and ``+i_x p q`` about z (the
  rigid equations' ``(I_x - I) p r`` terms; the model has no section pitch inertia);
* point loads ahead of the cut: the fin control forces at ``s_fin``, the roll moment (global Cl,
  roll damping, fin roll) at ``s_fin``, the follower thrust at the nozzle (lateral part
  ``-T phi'(s_T) zeta``, and the axial thrust acting at the deflected nozzle), the axial
  aerodynamic force at ``s_D`` (a follower like the thrust; with ``axial_force_follower`` off it
  acts along x at the CG station).

Axial forces act at the lateral deflection of their point, so the moment about the cut of an
axial force ``F_x'`` at ``s'`` is ``(w(s') - w(s)) F_x'`` (the geometric-stiffness part the
modes carry).

A misaligned thrust (the model's ``thrust_direction`` ``(d_x, d_y, d_z)``) is the point load
``T (d_x, d_y - d_x phi'(s_T) eta, d_z - d_x phi'(s_T) zeta)`` at the deflected nozzle. A lateral
CG offset ``(y_c, z_c)`` puts the mass line beside the axis: the axial d'Alembert load acts at
``w(s') + z_c`` and ``v(s') + y_c`` (moment ``z_c`` and ``-y_c`` times its resultant), the
counterpart of the axial force's arm about the CG in the equations of motion; its lateral
d'Alembert load's torque about the axis is left out as the equations of motion leave out the
roll moment of the lateral loads about the offset CG (:mod:`flexvehicle.dynamics`). Outputs (each an array over stations): ``force_x`` [N] (axial resultant; minus
the axial force, tension positive), ``shear_y``, ``shear_z`` [N], ``torque`` (M_x),
``bending_y`` (M_y), ``bending_z`` (M_z) [N m].

For the free vehicle the loads vanish at ``s = 0`` and ``s = L`` but for point loads applied
exactly at an end: a cut at ``s = L`` does not contain the thrust at a nozzle at ``L``, so there
the loads balance the thrust's lateral part and moment (SPEC section 12).

Every integral over ``[0, s)`` is a 4-point Gauss rule on every piece between mesh nodes and
the cut, exact for the piecewise polynomial integrands (the modal analysis' rule), so the
whole-body sums equal those of the equations of motion to round-off.

The mode-displacement method (:meth:`LoadModel.mode_displacement`) gives the elastic moments
``M_y = -EI sum phi_i'' zeta_i``, ``M_z = EI sum phi_i'' eta_i`` and torque
``M_x = -GJ sum theta_j' gamma_j`` in the same sign convention; the two converge to each other as
modes are added (tests).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import InputError

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W

#: Names and units of the load components, in the order of :class:`InternalLoads`.
LOAD_NAMES = ("force_x", "shear_y", "shear_z", "torque", "bending_y", "bending_z")
LOAD_UNITS = {"force_x": "N", "shear_y": "N", "shear_z": "N", "torque": "N.m", "bending_y": "N.m",
              "bending_z": "N.m"}


class InternalLoads(NamedTuple):
    """Internal loads at the stations of a :class:`LoadModel` (resultants on the forward part).

    Attributes
    ----------
    force_x, shear_y, shear_z : numpy.ndarray
        Resultant forces along body x, y, z [N].
    torque, bending_y, bending_z : numpy.ndarray
        Resultant moments M_x, M_y, M_z about the section's centre [N m].
    """

    force_x: np.ndarray
    shear_y: np.ndarray
    shear_z: np.ndarray
    torque: np.ndarray
    bending_y: np.ndarray
    bending_z: np.ndarray


def check_stations(stations_m, length_m: float) -> np.ndarray:
    """Stations as a float array after checking each is finite and within [0, L] (one-line error)."""
    try:
        stations = np.atleast_1d(np.asarray(stations_m, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise InputError(f"load stations {stations_m!r} must be numbers in metres") from None
    if stations.size == 0:
        raise InputError("load stations: give at least one station")
    for value in stations.tolist():
        if not (np.isfinite(value) and 0.0 <= value <= length_m):
            raise InputError(f"load station {value!r} m must be within [0, {length_m:g}] m (the body)")
    return stations


class LoadModel:
    """Force-summation loads of a :class:`~flexvehicle.dynamics.FlexibleVehicleModel` at fixed
    stations: every integral over ``[0, s_k)`` precomputed, so :meth:`loads` is a few small
    matrix products after one evaluation of the model's loads.

    Parameters
    ----------
    model : flexvehicle.dynamics.FlexibleVehicleModel
    stations_m : array_like
        Cut stations [m] in [0, L].
    """

    def __init__(self, model, stations_m):
        self.model = model
        vehicle, modal = model.vehicle, model.modal
        self.stations_m = check_stations(stations_m, vehicle.length_m)
        n, nt = model.layout.n_bending, model.layout.n_torsion
        self.n_bending, self.n_torsion = n, nt
        s_cg = model.cg_station_m
        parts = model.lift_parts
        nodes = np.asarray(modal.nodes_m)
        # Quadrature of every [0, s_k): rows of (station index, point, weight).
        index, points, weights = [], [], []
        for k, s_k in enumerate(self.stations_m.tolist()):
            inner = nodes[(nodes > 0.0) & (nodes < s_k)]
            edges = np.concatenate([[0.0], inner, [s_k]]) if s_k > 0.0 else np.zeros(1)
            lengths = np.diff(edges)
            if lengths.size:
                pts = (edges[:-1, None] + lengths[:, None] * _GAUSS_X[None, :]).ravel()
                wts = (lengths[:, None] * _GAUSS_W[None, :]).ravel()
                index.append(np.full(pts.size, k))
                points.append(pts)
                weights.append(wts)
        K = self.stations_m.size
        if points:
            index = np.concatenate(index)
            s = np.concatenate(points)
            w = np.concatenate(weights)
        else:
            index, s, w = np.zeros(0, int), np.zeros(0), np.zeros(0)
        lever = self.stations_m[index] - s  # s_k - s' >= 0
        x = s_cg - s
        m = vehicle.mass_per_length(s)
        ix = vehicle.torsional_inertia(s)
        phi, dphi = modal.bending_at(s) if s.size else (np.zeros((modal.n_bending, 0)),) * 2
        phi, dphi = phi[:n], dphi[:n]
        theta = modal.torsion_at(s)[:nt] if s.size else np.zeros((nt, 0))

        def integrate(values):
            """Sum over the points of each station: values (..., Q) -> (K, ...)."""
            values = np.asarray(values, dtype=float)
            out = np.zeros((K,) + values.shape[:-1])
            np.add.at(out, index, np.moveaxis(values * w, -1, 0))
            return out

        # Distributed bases: the value integral and the lever integral (moment -(s_k - s') f).
        self._m = integrate(np.stack([m, m * x]))                    # (K, 2)
        self._m_lev = integrate(np.stack([m * lever, m * x * lever]))
        self._m_phi = integrate(m * phi)                              # (K, n)
        self._m_x_phi = integrate(m * x * phi)
        self._m_phi_lev = integrate(m * phi * lever)
        self._ix = integrate(ix[None, :])[:, 0]                       # (K,)
        self._ix_theta = integrate(ix * theta)                        # (K, nt)
        # Lift parts: g_p, g_p x, g_p phi, g_p phi' and their lever integrals (K, P, ...).
        P = len(parts)
        g = np.stack([part.density(s) for part in parts]) if P else np.zeros((0, s.size))
        self._g = integrate(np.stack([g, g * x]).transpose(1, 0, 2)).reshape(K, P, 2)
        self._g_lev = integrate(np.stack([g * lever, g * x * lever]).transpose(1, 0, 2)).reshape(K, P, 2)
        self._g_phi = integrate(g[:, None, :] * phi[None, :, :])      # (K, P, n)
        self._g_dphi = integrate(g[:, None, :] * dphi[None, :, :])
        self._g_phi_lev = integrate(g[:, None, :] * phi[None, :, :] * lever)
        self._g_dphi_lev = integrate(g[:, None, :] * dphi[None, :, :] * lever)
        # Point lift parts as Dirac loads (their amplitude is handled like a point force).
        self._point_parts = [(p, float(part.start_m)) for p, part in enumerate(parts) if part.is_point]
        self._point_part_modes = {p: modal.station_modes(s0) for p, s0 in self._point_parts}
        self.part_centroids_m = np.array([part.centroid_m for part in parts])
        self.part_fractions = [part.fixed_fraction for part in parts]
        self._free = model._free_parts
        # Mode values at the cuts, the nozzle and the axial-force station.
        if n:
            self._phi_cut = modal.bending_at(self.stations_m)[0][:n].T     # (K, n)
        else:
            self._phi_cut = np.zeros((K, 0))
        self.nozzle_m = float(vehicle.nozzle_station_m)
        self.fin_m = float(vehicle.fin_station_m)
        self._nozzle = modal.station_modes(self.nozzle_m)
        follower = model.options.axial_force_follower
        self.axial_station_m = float(vehicle.axial_force_station_m) if follower else float(s_cg)
        self._axial_follower = follower
        self._axial = modal.station_modes(self.axial_station_m)
        self._fin = modal.station_modes(self.fin_m)

    # -------------------------------------------------------------------------------------
    def rigid_part_amplitudes(self, force_n: float, moment_cg_n_m: float, plane: str) -> np.ndarray:
        """Forces [N] carried by the lift parts so that their resultant is ``force_n`` and its
        moment about the CG ``moment_cg_n_m`` (``plane`` ``"z"``: F_z and M_y = -sum x F_z;
        ``"y"``: F_y and M_z = sum x F_y). Fixed parts carry ``fixed_fraction * force_n``."""
        s_cg = self.model.cg_station_m
        c = self.part_centroids_m
        # sum u_p c_p = s_cg F + M_y (z plane) or s_cg F - M_z (y plane)
        target_moment = s_cg * force_n + (moment_cg_n_m if plane == "z" else -moment_cg_n_m)
        u = np.zeros(len(c))
        fixed_sum = 0.0
        for p, fraction in enumerate(self.part_fractions):
            if fraction is not None:
                u[p] = fraction * force_n
                fixed_sum += fraction
        i1, i2 = self._free
        free_force = force_n * (1.0 - fixed_sum)
        free_moment = target_moment - float(u @ c)
        u[i2] = (free_moment - free_force * c[i1]) / (c[i2] - c[i1])
        u[i1] = free_force - u[i2]
        return u

    def flight_quantities(self, state, inputs) -> dict:
        """Everything the loads need from one evaluation of the model (forces, accelerations)."""
        model = self.model
        state = np.asarray(state, dtype=float)
        xl = state[:13].tolist()
        air, forces, moments, p_dot, out, y, fx_aero = model._loads(xl, state, inputs)
        derivative = model._derivative(xl, forces, moments, p_dot, out)
        _, cy, cn, _, cm, cnn = model.aero.coefficients(air.alpha_rad, air.beta_rad, air.mach, inputs.motor_on)
        qs = air.dynamic_pressure_pa * model.reference_area_m2
        qsd = qs * model.reference_length_m
        fins = inputs.fin_pitch_rad != 0.0 or inputs.fin_yaw_rad != 0.0 or inputs.fin_roll_rad != 0.0
        fin_fy, fin_fz, _ = model.fin_loads(air.dynamic_pressure_pa, inputs) if fins else (0.0, 0.0, 0.0)
        return {"air": air, "forces": forces, "moments": moments, "p_dot": p_dot, "derivative": derivative,
                "fx_aero": fx_aero, "qs": qs, "global_fy": qs * cy, "global_fz": -qs * cn,
                "global_my": qsd * cm, "global_mz": qsd * cnn, "fin_fy": fin_fy, "fin_fz": fin_fz,
                "weights": np.asarray(model.lift_part_weights(air.mach))}

    def loads(self, state, inputs) -> InternalLoads:
        """Internal loads at the stations for one state and input set (force summation).

        Parameters
        ----------
        state : numpy.ndarray
            State of the model (see :class:`flexvehicle.dynamics.StateLayout`).
        inputs : flexvehicle.dynamics.FlightInputs

        Returns
        -------
        InternalLoads
        """
        model = self.model
        layout = model.layout
        n, nt = self.n_bending, self.n_torsion
        state = np.asarray(state, dtype=float)
        fq = self.flight_quantities(state, inputs)
        d = fq["derivative"]
        air = fq["air"]
        p, q, r = state[10:13].tolist()
        p_dot, q_dot, r_dot = float(d[10]), float(d[11]), float(d[12])
        fx_total, fy_total, fz_total = fq["forces"]
        inv_m = 1.0 / model.mass_kg
        speed = air.airspeed_m_s
        thrust = inputs.thrust_n
        fx_aero = fq["fx_aero"]
        zeta, zeta_d = state[layout.zeta], state[layout.zeta_dot]
        eta, eta_d = state[layout.eta], state[layout.eta_dot]
        gamma = state[layout.gamma]
        zeta_dd, eta_dd, gamma_dd = d[layout.zeta_dot], d[layout.eta_dot], d[layout.gamma_dot]
        a_zeta = zeta_dd + 2.0 * p * eta_d + (q * r + p_dot) * eta - (p * p + q * q) * zeta
        a_eta = eta_dd - 2.0 * p * zeta_d + (q * r - p_dot) * zeta - (p * p + r * r) * eta
        a_gamma = gamma_dd - (p * p + 0.5 * (q * q + r * r)) * gamma

        # --- distributed loads: z plane (f_z), y plane (f_y), x (f_x) -----------------------
        qs_w = fq["qs"] * fq["weights"]  # (P,)
        u_z = self.rigid_part_amplitudes(fq["global_fz"], fq["global_my"], "z")
        u_y = self.rigid_part_amplitudes(fq["global_fy"], fq["global_mz"], "y")
        # aerodynamic: sum_p [u_p g_p - qs w_p g_p (phi' zeta + phi zeta_d / V -+ q x / V)]
        Gv, Gl = self._g[:, :, 0], self._g_lev[:, :, 0]       # int g, int g lever
        Gxv, Gxl = self._g[:, :, 1], self._g_lev[:, :, 1]     # int g x, int g x lever
        vz = Gv @ u_z + Gxv @ (qs_w * q / speed)
        lever_z = Gl @ u_z + Gxl @ (qs_w * q / speed)
        vy = Gv @ u_y - Gxv @ (qs_w * r / speed)
        lever_y = Gl @ u_y - Gxl @ (qs_w * r / speed)
        if n:
            vz = vz - np.einsum("kpi,p,i->k", self._g_dphi, qs_w, zeta) - np.einsum("kpi,p,i->k", self._g_phi, qs_w, zeta_d / speed)
            lever_z = lever_z - np.einsum("kpi,p,i->k", self._g_dphi_lev, qs_w, zeta) - np.einsum("kpi,p,i->k", self._g_phi_lev, qs_w, zeta_d / speed)
            vy = vy - np.einsum("kpi,p,i->k", self._g_dphi, qs_w, eta) - np.einsum("kpi,p,i->k", self._g_phi, qs_w, eta_d / speed)
            lever_y = lever_y - np.einsum("kpi,p,i->k", self._g_dphi_lev, qs_w, eta) - np.einsum("kpi,p,i->k", self._g_phi_lev, qs_w, eta_d / speed)
        # d'Alembert: -m (F/m + (rotational) x + sum phi a)
        rot_z = p * r - q_dot
        rot_y = r_dot + p * q
        vz = vz - self._m[:, 0] * fz_total * inv_m - self._m[:, 1] * rot_z
        lever_z = lever_z - self._m_lev[:, 0] * fz_total * inv_m - self._m_lev[:, 1] * rot_z
        vy = vy - self._m[:, 0] * fy_total * inv_m - self._m[:, 1] * rot_y
        lever_y = lever_y - self._m_lev[:, 0] * fy_total * inv_m - self._m_lev[:, 1] * rot_y
        if n:
            vz = vz - self._m_phi @ a_zeta
            lever_z = lever_z - self._m_phi_lev @ a_zeta
            vy = vy - self._m_phi @ a_eta
            lever_y = lever_y - self._m_phi_lev @ a_eta
        # axial d'Alembert -m (F_x/m - (q^2 + r^2) x) and its moment at the lateral offsets
        rot_x = -(q * q + r * r)
        fx = -self._m[:, 0] * fx_total * inv_m - self._m[:, 1] * rot_x
        # moment of the axial loads about the cut: (w(s') - w(s_k)) F_x'
        w_cut = self._phi_cut @ zeta if n else np.zeros(self.stations_m.size)
        v_cut = self._phi_cut @ eta if n else np.zeros(self.stations_m.size)
        if n:
            axial_w = -(self._m_phi @ zeta) * fx_total * inv_m - (self._m_x_phi @ zeta) * rot_x
            axial_v = -(self._m_phi @ eta) * fx_total * inv_m - (self._m_x_phi @ eta) * rot_x
        else:
            axial_w = axial_v = np.zeros(self.stations_m.size)
        if model.cg_offset:  # the mass line lies (y_c, z_c) beside the axis: its axial load's arm
            offset_y, offset_z = model.cg_offset_m
            axial_w = axial_w + offset_z * fx
            axial_v = axial_v + offset_y * fx
        # section roll inertia: torque and gyroscopic moments
        torque = -self._ix * p_dot
        if nt:
            torque = torque - self._ix_theta @ a_gamma
        bend_y_extra = -self._ix * (p * r)
        bend_z_extra = self._ix * (p * q)

        # --- point loads ahead of the cut ------------------------------------------------------
        stations = self.stations_m
        point_fx = np.zeros_like(stations)
        point_fy = np.zeros_like(stations)
        point_fz = np.zeros_like(stations)
        point_my = np.zeros_like(stations)  # moments about the cut, lateral forces and offsets
        point_mz = np.zeros_like(stations)
        point_mx = np.zeros_like(stations)

        def add_point(station, fx_p, fy_p, fz_p, w_p=0.0, v_p=0.0, mx_p=0.0, offsets=True):
            ahead = stations > station
            lever_p = stations - station
            point_fx[ahead] += fx_p
            point_fy[ahead] += fy_p
            point_fz[ahead] += fz_p
            w_rel = (w_p - w_cut) if offsets else -w_cut
            v_rel = (v_p - v_cut) if offsets else -v_cut
            point_my[ahead] += (w_rel * fx_p - lever_p * fz_p)[ahead]
            point_mz[ahead] += (lever_p * fy_p - v_rel * fx_p)[ahead]
            point_mx[ahead] += mx_p

        # thrust at the nozzle along the deformed tangent
        noz = self._nozzle
        w_n = float(noz.phi[:n] @ zeta) if n else 0.0
        v_n = float(noz.phi[:n] @ eta) if n else 0.0
        slope_z = float(noz.dphi[:n] @ zeta) if n else 0.0
        slope_y = float(noz.dphi[:n] @ eta) if n else 0.0
        dx, dy, dz = model.thrust_direction  # (1, 0, 0) unless misaligned (dynamics module docstring)
        axial = thrust * dx
        add_point(self.nozzle_m, axial, thrust * dy - axial * slope_y, thrust * dz - axial * slope_z, w_n, v_n)
        # axial aerodynamic force
        ax = self._axial
        if self._axial_follower:
            w_a = float(ax.phi[:n] @ zeta) if n else 0.0
            v_a = float(ax.phi[:n] @ eta) if n else 0.0
            sz = float(ax.dphi[:n] @ zeta) if n else 0.0
            sy = float(ax.dphi[:n] @ eta) if n else 0.0
            add_point(self.axial_station_m, fx_aero, -fx_aero * sy, -fx_aero * sz, w_a, v_a)
        else:
            add_point(self.axial_station_m, fx_aero, 0.0, 0.0, 0.0, 0.0)
        # fins: control forces and the whole roll moment (global Cl, damping, fin roll)
        add_point(self.fin_m, 0.0, fq["fin_fy"], fq["fin_fz"], mx_p=fq["moments"][0])
        # point lift parts: rigid amplitude plus strip increments at the station
        for p_index, s0 in self._point_parts:
            modes = self._point_part_modes[p_index]
            x0 = model.cg_station_m - s0
            fz_p = u_z[p_index] + qs_w[p_index] * q * x0 / speed
            fy_p = u_y[p_index] - qs_w[p_index] * r * x0 / speed
            if n:
                fz_p -= qs_w[p_index] * float(modes.dphi[:n] @ zeta + modes.phi[:n] @ zeta_d / speed)
                fy_p -= qs_w[p_index] * float(modes.dphi[:n] @ eta + modes.phi[:n] @ eta_d / speed)
            add_point(s0, 0.0, fy_p, fz_p)

        # distributed axial loads' moment needs the cut offset times their resultant
        bending_y = -lever_z + axial_w - w_cut * fx + bend_y_extra + point_my
        bending_z = lever_y - axial_v + v_cut * fx + bend_z_extra + point_mz
        return InternalLoads(fx + point_fx, vy + point_fy, vz + point_fz, torque + point_mx, bending_y, bending_z)

    def mode_displacement(self, state) -> InternalLoads:
        """Elastic internal moments by the mode-displacement method (same sign convention).

        ``M_y = -EI(s) sum phi_i''(s) zeta_i``, ``M_z = EI(s) sum phi_i''(s) eta_i``,
        ``M_x = -GJ(s) sum theta_j'(s) gamma_j`` [N m] with the model's stiffness scale; the forces
        are returned as NaN (the method gives shear only through a third derivative).
        """
        model = self.model
        layout = model.layout
        state = np.asarray(state, dtype=float)
        n, nt = self.n_bending, self.n_torsion
        K = self.stations_m.size
        scale = model.modal.stiffness_scale
        ei = model.vehicle.bending_stiffness(self.stations_m) * scale
        gj = model.vehicle.torsional_stiffness(self.stations_m) * scale
        nan = np.full(K, np.nan)
        if n:
            curvature = model.modal.bending_curvature_at(self.stations_m)[:n]
            my = -ei * (state[layout.zeta] @ curvature)
            mz = ei * (state[layout.eta] @ curvature)
        else:
            my = mz = np.zeros(K)
        if nt:
            mx = -gj * (state[layout.gamma] @ model.modal.torsion_slope_at(self.stations_m)[:nt])
        else:
            mx = np.zeros(K)
        return InternalLoads(nan, nan.copy(), nan.copy(), mx, my, mz)


class BurnLoadModel:
    """Force-summation loads of a burning vehicle at fixed stations: the :class:`LoadModel` of
    every quasi-steady model of a :class:`flexvehicle.propellant.VariableMassModel` (each with its
    fraction's mass distribution), and at a burned fraction ``f`` (clipped to [0, 1], NaN as 0)
    the loads of the two models around it blended linearly, ``(1 - w) L_i + w L_i+1`` with
    ``w = (f - f_i) / (f_i+1 - f_i)`` (each is balanced, so the blend is: the loads vanish at the
    free ends at every fraction).

    Parameters
    ----------
    models : sequence of flexvehicle.dynamics.FlexibleVehicleModel
        The quasi-steady models at ``fractions``.
    fractions : sequence of float
        Their burned fractions, increasing from 0 to 1.
    stations_m : array_like
        Cut stations [m] in [0, L].
    """

    def __init__(self, models, fractions, stations_m):
        self.fractions = [float(f) for f in fractions]
        self.models = [LoadModel(m, stations_m) for m in models]
        if len(self.models) != len(self.fractions) or len(self.fractions) < 2:
            raise InputError(f"burn loads: {len(self.models)} models for {len(self.fractions)} burned fractions "
                             "(one model per fraction, at least two)")
        self.stations_m = self.models[0].stations_m

    def loads(self, state, inputs, burned_fraction: float) -> InternalLoads:
        """Internal loads at the stations at ``burned_fraction`` (see the class docstring)."""
        import bisect

        fractions = self.fractions
        f = min(1.0, max(0.0, float(burned_fraction)))
        i = min(bisect.bisect_right(fractions, f) - 1, len(fractions) - 2)
        w = (f - fractions[i]) / (fractions[i + 1] - fractions[i])
        if w == 0.0:
            return self.models[i].loads(state, inputs)
        a, b = self.models[i].loads(state, inputs), self.models[i + 1].loads(state, inputs)
        return InternalLoads(*[(1.0 - w) * x + w * y for x, y in zip(a, b)])


def internal_loads(model, state, inputs, stations_m) -> InternalLoads:
    """Force-summation internal loads at ``stations_m`` for one state (see :class:`LoadModel`;
    build a :class:`LoadModel` once to evaluate many states)."""
    return LoadModel(model, stations_m).loads(state, inputs)


def column_names(stations_m) -> list[str]:
    """CSV column names of the loads at stations: ``force_x_at_2.5m``, ``shear_y_at_2.5m``, ...
    (station with ``%g``), component-major per station."""
    return [f"{name}_at_{station:g}m" for station in np.asarray(stations_m, dtype=float).tolist()
            for name in LOAD_NAMES]


#: Columns of the loads envelope table and their units.
ENVELOPE_UNITS = {
    "station": "m", "max_abs_force_x": "N", "max_abs_shear_y": "N", "max_abs_shear_z": "N", "max_shear": "N",
    "max_abs_torque": "N.m", "max_abs_bending_y": "N.m", "max_abs_bending_z": "N.m", "max_bending": "N.m",
    "time_max_shear": "s", "time_max_torque": "s", "time_max_bending": "s",
}


class LoadRecorder:
    """Loads of a flight: columns at chosen stations and the envelope over the body.

    Parameters
    ----------
    model : flexvehicle.dynamics.FlexibleVehicleModel
    stations_m : sequence of float
        Stations of the recorded columns [m] (distinct, within [0, L]).
    envelope_stations : int
        Stations of the envelope, evenly spread over [0, L] (>= 2).
    fractions : sequence of float, optional
        Burned fractions of the quasi-steady models ``model`` (a sequence) of a variable-mass run.
    c_model : flexvehicle.runtime.vehicle.CVehicleModel, optional
        Compute the loads on the C runtime (``native/runtime/vehicle_loads.c``, equal to
        :class:`LoadModel` to ~1e-14) instead of Python. With ``fractions`` a
        :class:`~flexvehicle.runtime.vehicle.CVariableMassModel` with the same fractions: the C
        loads of every quasi-steady model (its fraction's mass distribution) blended as below
        (``fv_vehicle_vm_loads``), as ``flexvehicle simulate --runtime c --variable-mass``
        records them.

    The envelope holds, per envelope station, the largest ``|F_x|``, ``|V_y|``, ``|V_z|``,
    ``|M_x|``, ``|M_y|``, ``|M_z|`` and the largest resultants ``sqrt(V_y^2 + V_z^2)`` and
    ``sqrt(M_y^2 + M_z^2)`` (the axisymmetric body's design loads) over the recorded rows, and
    the times of the largest resultants and torque.
    """

    def __init__(self, model, stations_m, envelope_stations: int = 51, fractions=None, c_model=None):
        models = list(model) if fractions is not None else [model]
        model = models[0]
        length = model.vehicle.length_m
        self.stations_m = check_stations(stations_m, length)
        if len(set(self.stations_m.tolist())) != self.stations_m.size:
            raise InputError(f"load stations {self.stations_m.tolist()}: a station is given twice")
        if isinstance(envelope_stations, bool) or int(envelope_stations) != envelope_stations or envelope_stations < 2:
            raise InputError(f"envelope stations = {envelope_stations!r} must be an integer >= 2")
        self.envelope_stations_m = np.linspace(0.0, length, int(envelope_stations))
        all_stations = np.concatenate([self.stations_m, self.envelope_stations_m])
        self._fractions = None if fractions is None else [float(f) for f in fractions]
        self._c_burn = None  # the C loads of the burn (CVariableMassLoadModel)
        if c_model is not None and fractions is not None:
            c_fractions = getattr(c_model, "fractions", None)
            if c_fractions is None or len(c_fractions) != len(self._fractions) or not np.allclose(
                    c_fractions, self._fractions, rtol=0.0, atol=1e-15):
                raise InputError(f"c_model: the C model's burned fractions {c_fractions} are not the recorder's "
                                 f"{self._fractions} (give the CVariableMassModel of the same burn)")
            self._c_burn = c_model.variable_load_model(all_stations)
            self._models = [self._c_burn]
        elif c_model is not None:  # the C runtime's loads (flexvehicle.runtime.vehicle.CLoadModel)
            self._models = [c_model.load_model(all_stations)]
        elif fractions is not None:  # the quasi-steady models' loads, blended (BurnLoadModel)
            self._models = [BurnLoadModel(models, self._fractions, all_stations)]
        else:
            self._models = [LoadModel(m, all_stations) for m in models]
        self._c = c_model is not None and fractions is None
        self._model = self._models[0]
        self.columns = column_names(self.stations_m)
        self.units = {name: LOAD_UNITS[name.split("_at_")[0]] for name in self.columns}
        n_env = self.envelope_stations_m.size
        self._max = np.zeros((8, n_env))
        self._time = np.zeros((3, n_env))

    def loads(self, state, inputs, burned_fraction: float | None = None) -> InternalLoads:
        """Loads at the recorder's stations (columns first, then the envelope stations). With
        burned fractions (a variable-mass run) the loads of the two quasi-steady models around
        the fraction, interpolated linearly (each balanced, so their blend is)."""
        if self._fractions is None:
            return self._model.loads(state, inputs)
        # BurnLoadModel, or the same blend in C (fv_vehicle_vm_loads)
        return self._model.loads(state, inputs, float(burned_fraction))

    def record(self, t_s: float, state, inputs, row: dict | None = None, burned_fraction: float | None = None) -> dict:
        """Add the loads of one instant to ``row`` (a dict, the new columns) and the envelope."""
        result = self.loads(state, inputs, burned_fraction)
        k = self.stations_m.size
        row = {} if row is None else row
        names = iter(self.columns)
        for index in range(k):
            for component in result:
                row[next(names)] = float(component[index])
        env = np.array([np.abs(component[k:]) for component in result])  # (6, E)
        shear = np.hypot(result.shear_y[k:], result.shear_z[k:])
        bending = np.hypot(result.bending_y[k:], result.bending_z[k:])
        current = np.vstack([env[:3], shear, env[3:], bending])  # fx, vy, vz, V, mx, my, mz, M
        for slot, line in ((0, 3), (1, 4), (2, 7)):  # shear, torque, bending: time of the maximum
            larger = current[line] > self._max[line]
            self._time[slot, larger] = t_s
        np.maximum(self._max, current, out=self._max)
        return row

    @property
    def c_load_model(self):
        """The :class:`flexvehicle.runtime.vehicle.CLoadModel` at the recorder's stations (the
        columns' first, then the envelope's) when its loads are C's of a constant-mass model, else
        None (Python's loads, or the C loads of a burn, evaluated row by row by :meth:`record`)."""
        return self._model if self._c else None

    def record_block(self, times_s, values) -> np.ndarray:
        """Add the loads of several instants, computed elsewhere, to the envelope; return their columns.

        Parameters
        ----------
        times_s : array_like, shape (B,)
            The instants [s], in recording order.
        values : array_like, shape (B, 6 * (K + E))
            Per instant the loads at the recorder's stations (the K column stations, then the E
            envelope stations), station-major in :data:`LOAD_NAMES` order: what
            :meth:`loads` returns, as ``fv_vehicle_run_record_loads`` appends it to a C row.

        Returns
        -------
        numpy.ndarray, shape (B, 6 K)
            The rows' load columns, in :attr:`columns` order.

        The envelope ends as :meth:`record` called row by row leaves it (the same maxima; the
        time of a maximum is the first instant that reaches it, as the strict comparison row by
        row keeps), for finite loads.
        """
        times = np.asarray(times_s, dtype=float)
        k, n_env = self.stations_m.size, self.envelope_stations_m.size
        block = np.asarray(values, dtype=float).reshape(times.size, k + n_env, 6)
        if times.size == 0:
            return block[:, :k, :].reshape(0, 6 * k)
        env = np.abs(block[:, k:, :]).transpose(0, 2, 1)  # (B, 6, E): fx, vy, vz, mx, my, mz
        shear = np.hypot(block[:, k:, 1], block[:, k:, 2])
        bending = np.hypot(block[:, k:, 4], block[:, k:, 5])
        current = np.concatenate([env[:, :3], shear[:, None], env[:, 3:], bending[:, None]], axis=1)  # (B, 8, E)
        peak = current.max(axis=0)
        first = current.argmax(axis=0)
        for slot, line in ((0, 3), (1, 4), (2, 7)):  # shear, torque, bending: time of the maximum
            larger = peak[line] > self._max[line]
            self._time[slot, larger] = times[first[line, larger]]
        np.maximum(self._max, peak, out=self._max)
        return block[:, :k, :].reshape(times.size, 6 * k)

    def envelope(self) -> dict:
        """``{"table": structured array (one row per envelope station), "units": ...}``."""
        names = list(ENVELOPE_UNITS)
        columns = [self.envelope_stations_m, *self._max, *self._time]
        table = np.array(list(zip(*[c.tolist() for c in columns])), dtype=[(name, "f8") for name in names])
        return {"table": table, "units": dict(ENVELOPE_UNITS)}


def envelope_peaks(table) -> dict:
    """The largest bending moment, shear and torque of an envelope table, with station and time
    (JSON-ready): ``{"max_bending": {"value": .., "station": .., "time": ..}, ...}`` [SI]."""
    peaks = {}
    for column, time_column, unit in (("max_bending", "time_max_bending", "N.m"), ("max_shear", "time_max_shear", "N"),
                                      ("max_abs_torque", "time_max_torque", "N.m")):
        index = int(np.argmax(table[column]))
        peaks[column] = {"value": float(table[column][index]), "unit": unit,
                         "station_m": float(table["station"][index]), "time_s": float(table[time_column][index])}
    return peaks


def format_peaks(peaks_by_run: dict) -> str:
    """Readable lines of :func:`envelope_peaks` results, one per run and quantity."""
    lines = []
    for label, peaks in peaks_by_run.items():
        for name, text in (("max_bending", "max |M|"), ("max_shear", "max |V|"), ("max_abs_torque", "max |T|")):
            peak = peaks[name]
            lines.append(f"{label}: {text} = {peak['value']:.4g} {peak['unit']} at s = {peak['station_m']:.4g} m, "
                         f"t = {peak['time_s']:.4g} s")
    return "\n".join(lines)
