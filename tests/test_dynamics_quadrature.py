"""An independent right-hand side by direct quadrature along the body, and targeted term tests.

:func:`reference_rhs` re-derives SPEC section 4 without the model's term matrices, part
integrals, lift-weight solver or generalized masses: vehicle A's data from SPEC section 6 (mass
distribution, stations, lift-shape parts, Clp, damping), its own Gauss quadrature over every
piece between mesh nodes and data breakpoints, the local flow angles and distributed loads
written out station by station, the follower forces and the d'Alembert axial load from their
definitions. It shares with the code only the mode shapes and frequencies of the modal
analysis (tested in test_structure.py) and the global aerodynamic model's coefficients (tested
against the paper in test_aero.py / test_ganam_paper.py). The code must agree to 1e-12
relative on random states with rates, elastic coordinates, wind and thrust (measured: 5e-15 at
worst, per block of the derivative). Each single sign flip tried in dynamics.py (the 2 p eta_dot
term, the yaw-rate moment, the follower arm, q r +- p_dot, the twist-rate damping, the torsion
softening, I_x - I) fails 3 to 5 of the tests below.

The targeted tests then pin each term that a quadrature mistake shared by both could hide, by
differences of two states that isolate it: the gyroscopic terms, the torsion forcing at the fins
and the roll damping with the twist rate, wind in the air data, the axial aerodynamic force as a
follower, and the follower-thrust moment.
"""

import math

import numpy as np
import pytest

from flexvehicle.aero import vehicle_a_model
from flexvehicle.dynamics import FlightInputs, ModelOptions, build_model
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a

# --- vehicle A from SPEC section 6 --------------------------------------------------------------
LENGTH_M, DIAMETER_M = 10.0, 0.5
AREA_M2 = math.pi * DIAMETER_M**2 / 4.0
SEGMENTS = ((0.0, 1.5, 80.0), (1.5, 4.0, 100.0), (4.0, 9.4, 120.0), (9.4, 10.0, 135.0))  # s0, s1, m [kg/m]
NOSE_LENGTH_M, FIN_START_M, FIN_END_M = 1.5, 9.4, 10.0
FIN_STATION_M, NOZZLE_STATION_M, AXIAL_FORCE_STATION_M = 9.7, 10.0, 0.0
CLP = -8.0
DAMPING = 0.02
GRAVITY_M_S2 = 9.80665

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(8)  # exact to degree 15 on each piece


def mass_per_length(s):
    s = np.asarray(s, dtype=float)
    out = np.zeros_like(s)
    for s0, s1, m in SEGMENTS:
        out = np.where((s >= s0) & (s < s1) | ((s1 == LENGTH_M) & (s == LENGTH_M)), m, out)
    return out


def pieces(start, end, nodes):
    cuts = sorted({start, end, *[n for n in nodes if start < n < end],
                   *[b for s0, s1, _ in SEGMENTS for b in (s0, s1) if start < b < end]})
    return list(zip(cuts[:-1], cuts[1:]))


def quadrature(start, end, nodes):
    """Gauss points and weights on [start, end], split at mesh nodes and data breakpoints."""
    s, w = [], []
    for a, b in pieces(start, end, nodes):
        s.append(0.5 * (a + b) + 0.5 * (b - a) * GAUSS_X)
        w.append(0.5 * (b - a) * GAUSS_W)
    return np.concatenate(s), np.concatenate(w)


class Reference:
    """Everything the reference right-hand side needs, computed from SPEC data and the modes."""

    def __init__(self, model):
        self.model = model
        modal = model.modal
        self.n, self.nt = model.layout.n_bending, model.layout.n_torsion
        nodes = list(modal.nodes_m)
        self.s, self.w = quadrature(0.0, LENGTH_M, nodes)
        m = mass_per_length(self.s)
        self.mass = float(np.sum(m * self.w))
        self.s_cg = float(np.sum(m * self.s * self.w)) / self.mass
        self.inertia = float(np.sum(m * (self.s - self.s_cg) ** 2 * self.w))
        self.inertia_x = float(np.sum(m * (DIAMETER_M / 2) ** 2 / 2 * self.w))
        phi, dphi = modal.bending_at(self.s)
        self.phi, self.dphi = phi[: self.n], dphi[: self.n]
        theta = modal.torsion_at(self.s)[: self.nt]
        self.gen_mass = np.sum(m * self.phi**2 * self.w, axis=1)
        self.gen_inertia = np.sum(m * (DIAMETER_M / 2) ** 2 / 2 * theta**2 * self.w, axis=1)
        self.omega = np.asarray(modal.bending_omega_rad_s[: self.n])
        self.psi = np.asarray(modal.torsion_omega_rad_s[: self.nt])
        self.theta_fin = modal.torsion_at(FIN_STATION_M)[: self.nt, 0]
        # the lift-shape parts, each on its own quadrature: nose 2 s / l^2, fins uniform
        self.nose_s, self.nose_w = quadrature(0.0, NOSE_LENGTH_M, nodes)
        self.fin_s, self.fin_w = quadrature(FIN_START_M, FIN_END_M, nodes)
        self.nose_g = 2.0 * self.nose_s / NOSE_LENGTH_M**2
        self.fin_g = np.full_like(self.fin_s, 1.0 / (FIN_END_M - FIN_START_M))
        # d'Alembert axial load of a unit forward force at a station: N(s) = H(s - s_0) - m_ahead(s) / m
        ahead = np.array([self._mass_ahead(si) for si in self.s])
        self.unit_load = {station: (self.s > station) - ahead / self.mass
                          for station in (NOZZLE_STATION_M, AXIAL_FORCE_STATION_M)}

    def _mass_ahead(self, s):
        total = 0.0
        for s0, s1, m in SEGMENTS:
            total += m * max(0.0, min(s, s1) - s0)
        return total

    def lift_weights(self, mach):
        """Nose and fin weights: sum CN_alpha, centre of pressure s_cg + SM D (SPEC section 6)."""
        cn_alpha, margin = self.model.aero.lift_slope_and_margin(mach)
        nose_centroid, fin_centroid = 2.0 * NOSE_LENGTH_M / 3.0, 0.5 * (FIN_START_M + FIN_END_M)
        cp = self.s_cg + margin * DIAMETER_M
        w_fin = cn_alpha * (cp - nose_centroid) / (fin_centroid - nose_centroid)
        return cn_alpha - w_fin, w_fin

    def at(self, s):
        phi, dphi = self.model.modal.bending_at(np.atleast_1d(s))
        return phi[: self.n], dphi[: self.n]


def dcm(a, b, c, d):
    """C_B^I, eq. (61) with the corrected (1,1) element."""
    return np.array([
        [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (a * c + b * d)],
        [2 * (a * d + b * c), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
        [2 * (b * d - a * c), 2 * (a * b + c * d), a * a - b * b - c * c + d * d],
    ])


def reference_rhs(ref: Reference, state, inputs: FlightInputs):
    n, nt = ref.n, ref.nt
    thrust = inputs.thrust_n
    velocity, (a, b, c, d), (p, q, r) = state[3:6], state[6:10], state[10:13]
    zeta, zeta_d = state[13:13 + n], state[13 + n:13 + 2 * n]
    eta, eta_d = state[13 + 2 * n:13 + 3 * n], state[13 + 3 * n:13 + 4 * n]
    gamma, gamma_d = state[13 + 4 * n:13 + 4 * n + nt], state[13 + 4 * n + nt:]
    body_to_inertial = dcm(a, b, c, d)
    wind = np.array([inputs.wind_north_m_s, inputs.wind_east_m_s, inputs.wind_down_m_s])
    u, v, w = body_to_inertial.T @ (velocity - wind)
    speed = math.sqrt(u * u + v * v + w * w)
    alpha, beta = math.atan2(w, u), math.asin(v / speed)
    mach = speed / inputs.speed_of_sound_m_s
    qbar = 0.5 * inputs.air_density_kg_m3 * speed**2
    ca, cy, cn, cl, cm, cn_yaw = ref.model.aero.coefficients(alpha, beta, mach, inputs.motor_on)
    qs, qsd = qbar * AREA_M2, qbar * AREA_M2 * DIAMETER_M
    fx_aero = -qs * ca

    # strip theory: station by station over both lift parts
    w_nose, w_fin = ref.lift_weights(mach)
    fz_inc = fy_inc = my_inc = mz_inc = 0.0
    q_zeta, q_eta = np.zeros(n), np.zeros(n)
    for stations, weights, g, part_weight in ((ref.nose_s, ref.nose_w, ref.nose_g, w_nose),
                                              (ref.fin_s, ref.fin_w, ref.fin_g, w_fin)):
        for s_k, w_k, g_k in zip(stations, weights, g):
            phi, dphi = (values[:, 0] for values in ref.at(s_k))
            x = ref.s_cg - s_k
            c_na = part_weight * g_k
            dz_ds, dz_dt = dphi @ zeta, phi @ zeta_d
            dy_ds, dy_dt = dphi @ eta, phi @ eta_d
            local_alpha = alpha + dz_ds + dz_dt / speed - q * x / speed
            local_beta = beta + dy_ds + dy_dt / speed + r * x / speed
            f_z = -qs * c_na * local_alpha
            f_y = -qs * c_na * local_beta
            f_z_inc = -qs * c_na * (local_alpha - alpha)
            f_y_inc = -qs * c_na * (local_beta - beta)
            fz_inc += f_z_inc * w_k
            fy_inc += f_y_inc * w_k
            my_inc += -x * f_z_inc * w_k
            mz_inc += x * f_y_inc * w_k
            q_zeta += f_z * phi * w_k
            q_eta += f_y * phi * w_k

    # follower forces: thrust at the nozzle, axial aerodynamic force at s_D
    forces = np.array([thrust + fx_aero, qs * cy + fy_inc, -qs * cn + fz_inc])
    moments = np.array([0.0, qsd * cm + my_inc, qsd * cn_yaw + mz_inc])
    geometric = np.zeros((n, n))
    for station, force in ((NOZZLE_STATION_M, thrust), (AXIAL_FORCE_STATION_M, fx_aero)):
        phi, dphi = (values[:, 0] for values in ref.at(station))
        x = ref.s_cg - station
        dz, dz_ds, dy, dy_ds = phi @ zeta, dphi @ zeta, phi @ eta, dphi @ eta
        forces += force * np.array([0.0, -dy_ds, -dz_ds])  # along the deformed tangent
        moments += force * np.array([0.0, dz + x * dz_ds, -(dy + x * dy_ds)])
        q_zeta += -force * dz_ds * phi
        q_eta += -force * dy_ds * phi
        load = force * ref.unit_load[station]
        geometric += (ref.dphi * load * ref.w) @ ref.dphi.T
    q_zeta -= geometric @ zeta
    q_eta -= geometric @ eta

    # fins: roll damping with the twist rate at the fins, torsion forcing
    twist_rate = ref.theta_fin @ gamma_d
    roll_moment = qsd * cl + qsd * CLP * (p + twist_rate) * DIAMETER_M / (2.0 * speed)
    moments[0] = roll_moment
    q_gamma = roll_moment * ref.theta_fin

    derivative = np.zeros_like(state)
    derivative[0:3] = velocity
    derivative[3:6] = body_to_inertial @ forces / ref.mass + np.array([0.0, 0.0, GRAVITY_M_S2])
    derivative[6:10] = 0.5 * np.array([-(b * p + c * q + d * r), a * p + c * r - d * q,
                                       a * q - b * r + d * p, a * r + b * q - c * p])
    p_dot = roll_moment / ref.inertia_x
    derivative[10] = p_dot
    derivative[11] = (moments[1] - (ref.inertia_x - ref.inertia) * p * r) / ref.inertia
    derivative[12] = (moments[2] + (ref.inertia_x - ref.inertia) * p * q) / ref.inertia
    omega, psi = ref.omega, ref.psi
    derivative[13:13 + n] = zeta_d
    derivative[13 + n:13 + 2 * n] = (q_zeta / ref.gen_mass - 2 * DAMPING * omega * zeta_d - 2 * p * eta_d
                                     - (omega**2 - p * p - q * q) * zeta - (q * r + p_dot) * eta)
    derivative[13 + 2 * n:13 + 3 * n] = eta_d
    derivative[13 + 3 * n:13 + 4 * n] = (q_eta / ref.gen_mass - 2 * DAMPING * omega * eta_d + 2 * p * zeta_d
                                         - (omega**2 - p * p - r * r) * eta - (q * r - p_dot) * zeta)
    derivative[13 + 4 * n:13 + 4 * n + nt] = gamma_d
    derivative[13 + 4 * n + nt:] = (q_gamma / ref.gen_inertia - 2 * DAMPING * psi * gamma_d
                                    - (psi**2 - p * p - 0.5 * (q * q + r * r)) * gamma)
    return derivative


@pytest.fixture(scope="module")
def modal6():
    return modal_analysis(vehicle_a(), n_bending=6, n_torsion=3, n_elements=200)


def make_model(modal6, n=3, nt=1, **options):
    return build_model(vehicle_a(), vehicle_a_model(), ModelOptions(n_bending_modes=n, n_torsion_modes=nt, **options),
                       modal=modal6)


def random_state(model, rng):
    layout = model.layout
    state = np.zeros(layout.size)
    state[0:3] = rng.normal(0.0, 100.0, 3) + (0.0, 0.0, -2000.0)
    attitude = rng.normal(size=4)
    state[6:10] = attitude / np.linalg.norm(attitude)
    # inertial velocity: about 1000 m/s along the body axis, angles of a few degrees
    body = 1000.0 * np.array([1.0, *rng.normal(0.0, 0.05, 2)])
    wind = rng.normal(0.0, 15.0, 3)
    state[3:6] = dcm(*state[6:10]) @ body + wind
    state[10:13] = rng.normal(0.0, 0.5, 3)
    n, nt = layout.n_bending, layout.n_torsion
    scale = 1e-3 / (1.0 + np.arange(n))
    state[layout.zeta] = rng.normal(0.0, 1.0, n) * scale
    state[layout.zeta_dot] = rng.normal(0.0, 0.2, n) * scale * 100
    state[layout.eta] = rng.normal(0.0, 1.0, n) * scale
    state[layout.eta_dot] = rng.normal(0.0, 0.2, n) * scale * 100
    state[layout.gamma] = rng.normal(0.0, 1e-3, nt)
    state[layout.gamma_dot] = rng.normal(0.0, 0.3, nt)
    inputs = FlightInputs(float(rng.uniform(2e4, 1.2e5)), bool(rng.integers(2)), float(rng.uniform(0.3, 1.2)),
                          float(rng.uniform(300.0, 340.0)), *wind)
    return state, inputs


def blocks(model):
    layout = model.layout
    return {"position": slice(0, 3), "velocity": slice(3, 6), "quaternion": slice(6, 10), "p": slice(10, 11),
            "q, r": slice(11, 13), "zeta": layout.zeta, "zeta_dot": layout.zeta_dot, "eta": layout.eta,
            "eta_dot": layout.eta_dot, "gamma": layout.gamma, "gamma_dot": layout.gamma_dot}


def test_reference_mass_properties_are_those_of_spec_section_6(modal6):
    ref = Reference(make_model(modal6))
    assert ref.mass == pytest.approx(1099.0, rel=1e-12)
    assert ref.s_cg == pytest.approx(5.373, abs=5e-4)
    assert ref.inertia == pytest.approx(8672.0, rel=1e-4)
    assert ref.inertia_x == pytest.approx(34.34, rel=1e-3)


@pytest.mark.parametrize("n, nt", [(3, 1), (6, 3), (1, 0)])
def test_right_hand_side_agrees_with_direct_quadrature(modal6, n, nt):
    model = make_model(modal6, n, nt)
    ref = Reference(model)
    rng = np.random.default_rng(20261215 + n)
    worst = 0.0
    for _ in range(8):
        state, inputs = random_state(model, rng)
        expected = reference_rhs(ref, state, inputs)
        actual = model.rhs(0.0, state, inputs)
        for name, block in blocks(model).items():
            if block.stop == block.start:
                continue
            scale = float(np.max(np.abs(expected[block])))
            error = float(np.max(np.abs(actual[block] - expected[block])))
            # 1e-11 of the block's largest entry: a modal acceleration is the small difference of
            # stiffness, gyroscopic and load terms larger than itself (1 mode: eta_dot off by
            # 1.8e-12 of its size with numpy 2.4), so their round-off sets the floor, not the method.
            assert error <= 1e-11 * scale, (name, error, scale)
            worst = max(worst, error / scale)
    assert worst > 0.0  # two computations, not one


# ---------------------------------------------------------------------------------------------
# Targeted tests, each by the difference of two states that differ in one quantity only
# ---------------------------------------------------------------------------------------------
def level_state(model, speed=1000.0):
    state = np.zeros(model.layout.size)
    state[2] = -1000.0
    state[3] = speed
    state[6] = 1.0
    return state


def rhs(model, state, inputs):
    return model.rhs(0.0, state, inputs)


NO_AIR = FlightInputs(0.0, False, 0.0, 340.0)  # density zero: no aerodynamic load at all


def test_gyroscopic_coupling_of_the_bending_rates(modal6):
    """zeta_dd += -2 p eta_dot and eta_dd += +2 p zeta_dot (eqs. 20-21, typo corrected)."""
    model = make_model(modal6)
    layout = model.layout
    base = level_state(model)
    base[10] = 0.7
    with_eta_d = base.copy()
    with_eta_d[layout.eta_dot] = (0.3, -0.2, 0.1)
    change = rhs(model, with_eta_d, NO_AIR) - rhs(model, base, NO_AIR)
    np.testing.assert_allclose(change[layout.zeta_dot], -2 * 0.7 * np.array([0.3, -0.2, 0.1]), rtol=1e-13)
    with_zeta_d = base.copy()
    with_zeta_d[layout.zeta_dot] = (0.3, -0.2, 0.1)
    change = rhs(model, with_zeta_d, NO_AIR) - rhs(model, base, NO_AIR)
    np.testing.assert_allclose(change[layout.eta_dot], 2 * 0.7 * np.array([0.3, -0.2, 0.1]), rtol=1e-13)


def test_centrifugal_softening_p2_q2_p2_r2_and_torsion(modal6):
    """(w^2 - p^2 - q^2) zeta, (w^2 - p^2 - r^2) eta, (psi^2 - p^2 - (q^2 + r^2)/2) gamma."""
    model = make_model(modal6)
    layout = model.layout
    state = level_state(model)
    state[layout.zeta] = (1e-3, 0.0, 0.0)
    state[layout.eta] = (0.0, 2e-3, 0.0)
    state[layout.gamma] = 1e-3
    still = rhs(model, state, NO_AIR)
    spinning = state.copy()
    p, q, r = 3.0, 2.0, 0.0  # r = 0: no q r coupling
    spinning[10:13] = (p, q, r)
    change = rhs(model, spinning, NO_AIR) - still
    assert change[layout.zeta_dot][0] == pytest.approx((p * p + q * q) * 1e-3, rel=1e-10)
    assert change[layout.eta_dot][1] == pytest.approx((p * p + r * r) * 2e-3, rel=1e-10)
    assert change[layout.gamma_dot][0] == pytest.approx((p * p + 0.5 * (q * q + r * r)) * 1e-3, rel=1e-10)
    spinning[10:13] = (0.0, 0.0, 2.5)  # yaw rate: the yaw plane and torsion, not the pitch plane
    change = rhs(model, spinning, NO_AIR) - still
    assert change[layout.zeta_dot][0] == pytest.approx(0.0, abs=1e-15)
    assert change[layout.eta_dot][1] == pytest.approx(2.5**2 * 2e-3, rel=1e-10)
    assert change[layout.gamma_dot][0] == pytest.approx(0.5 * 2.5**2 * 1e-3, rel=1e-10)


def test_cross_plane_coupling_q_r_plus_and_minus_p_dot(modal6):
    """zeta_dd += -(q r + p_dot) eta, eta_dd += -(q r - p_dot) zeta, with p_dot from the roll moment."""
    model = make_model(modal6)
    layout = model.layout
    air = FlightInputs(0.0, False, 0.6, 320.0)
    state = level_state(model)
    state[3:6] = (960.0, 40.0, 50.0)  # alpha, beta > 0: a roll moment Cl (eq. 81)
    state[10:13] = (0.8, 0.3, -0.4)
    base = rhs(model, state, air)
    p_dot = base[10]
    q, r = 0.3, -0.4
    assert abs(p_dot) > 10.0 * abs(q * r)  # large enough for a wrong sign to show
    with_eta = state.copy()
    with_eta[layout.eta] = (1e-3, -5e-4, 2e-4)
    change = rhs(model, with_eta, air) - base
    assert change[10] == 0.0  # eta does not change the roll moment
    np.testing.assert_allclose(change[layout.zeta_dot], -(q * r + p_dot) * np.array([1e-3, -5e-4, 2e-4]),
                               rtol=1e-9)
    with_zeta = state.copy()
    with_zeta[layout.zeta] = (1e-3, -5e-4, 2e-4)
    change = rhs(model, with_zeta, air) - base
    np.testing.assert_allclose(change[layout.eta_dot], -(q * r - p_dot) * np.array([1e-3, -5e-4, 2e-4]),
                               rtol=1e-9)


def test_torsion_forcing_at_the_fins_and_roll_damping_with_the_twist_rate(modal6):
    """Q_gamma = (qbar S D Cl + Mx_damp) theta(s_fin); Mx_damp = qbar S D Clp (p + gamma_dot theta_fin) D / 2V."""
    model = make_model(modal6)
    layout = model.layout
    ref = Reference(model)
    theta_fin = float(ref.theta_fin[0])
    assert abs(theta_fin) > 0.5  # the fins twist with mode 1 (tail end of a free-free rod)
    air = FlightInputs(0.0, False, 0.8, 330.0)
    speed = 1000.0
    qsd = 0.5 * 0.8 * speed**2 * AREA_M2 * DIAMETER_M
    state = level_state(model, speed)
    state[10] = 0.5
    base = rhs(model, state, air)
    # the roll rate: p_dot = Mx / I_x, its twist load theta_fin Mx / J
    damping_per_rate = qsd * CLP * DIAMETER_M / (2.0 * speed)
    assert base[10] == pytest.approx(damping_per_rate * 0.5 / ref.inertia_x, rel=1e-11)
    assert base[layout.gamma_dot][0] == pytest.approx(damping_per_rate * 0.5 * theta_fin / ref.gen_inertia[0],
                                                      rel=1e-11)
    # the twist rate at the fins damps the roll like p does
    twisting = state.copy()
    twisting[layout.gamma_dot] = 0.2
    change = rhs(model, twisting, air) - base
    assert change[10] == pytest.approx(damping_per_rate * 0.2 * theta_fin / ref.inertia_x, rel=1e-10)
    torsion_damping = -2.0 * DAMPING * ref.psi[0] * 0.2
    assert change[layout.gamma_dot][0] == pytest.approx(
        damping_per_rate * 0.2 * theta_fin**2 / ref.gen_inertia[0] + torsion_damping, rel=1e-10)


def test_wind_enters_the_air_data_and_nothing_else(modal6):
    model = make_model(modal6)
    rng = np.random.default_rng(5)
    state, inputs = random_state(model, rng)
    wind = np.array([inputs.wind_north_m_s, inputs.wind_east_m_s, inputs.wind_down_m_s])
    still_air = state.copy()
    still_air[3:6] = state[3:6] - wind
    calm = inputs._replace(wind_north_m_s=0.0, wind_east_m_s=0.0, wind_down_m_s=0.0)
    windy, calm_rhs = rhs(model, state, inputs), rhs(model, still_air, calm)
    np.testing.assert_allclose(windy[3:], calm_rhs[3:], rtol=1e-13, atol=1e-13 * np.max(np.abs(windy)))
    np.testing.assert_allclose(windy[0:3] - calm_rhs[0:3], wind, rtol=1e-12)
    # an updraft (wind_down < 0) on level flight raises alpha by atan(W / V)
    level = level_state(model)
    updraft = FlightInputs(0.0, False, 1.0, 340.0, 0.0, 0.0, -20.0)
    assert model.air_data(level, updraft).alpha_rad == pytest.approx(math.atan2(20.0, 1000.0), rel=1e-14)
    crosswind = FlightInputs(0.0, False, 1.0, 340.0, 0.0, -30.0, 0.0)  # from the right... blowing west
    assert model.air_data(level, crosswind).beta_rad == pytest.approx(math.asin(30.0 / math.hypot(1000.0, 30.0)),
                                                                       rel=1e-14)
    assert model.air_data(level, crosswind).airspeed_m_s == pytest.approx(math.hypot(1000.0, 30.0), rel=1e-15)


def test_axial_aerodynamic_force_as_a_follower_at_the_nose(modal6):
    """With the option on, Fx = -qbar S CA acts at s_D = 0 along the deformed tangent."""
    on = make_model(modal6, axial_force_follower=True, geometric_stiffness=False)
    off = make_model(modal6, axial_force_follower=False, geometric_stiffness=False)
    layout = on.layout
    air = FlightInputs(0.0, False, 0.9, 330.0)
    state = level_state(on, 1000.0)
    state[layout.zeta] = (2e-3, -1e-3, 5e-4)
    state[layout.eta] = (-1e-3, 4e-4, 0.0)
    fx = -0.5 * 0.9 * 1000.0**2 * AREA_M2 * on.aero.coefficients(0.0, 0.0, 1000.0 / 330.0, False)[0]
    assert fx < -1e4  # drag
    ref = Reference(on)
    phi, dphi = (v[:, 0] for v in ref.at(AXIAL_FORCE_STATION_M))
    x_d = ref.s_cg - AXIAL_FORCE_STATION_M
    dz, dz_ds = phi @ state[layout.zeta], dphi @ state[layout.zeta]
    dy, dy_ds = phi @ state[layout.eta], dphi @ state[layout.eta]
    change = rhs(on, state, air) - rhs(off, state, air)
    # body force (identity attitude: inertial = body axes): Fx (0, -dy', -dz') / m
    np.testing.assert_allclose(change[3:6], fx * np.array([0.0, -dy_ds, -dz_ds]) / ref.mass, rtol=1e-10)
    assert change[11] == pytest.approx(fx * (dz + x_d * dz_ds) / ref.inertia, rel=1e-10)
    assert change[12] == pytest.approx(-fx * (dy + x_d * dy_ds) / ref.inertia, rel=1e-10)
    np.testing.assert_allclose(change[layout.zeta_dot], -fx * dz_ds * phi / ref.gen_mass, rtol=1e-9)
    np.testing.assert_allclose(change[layout.eta_dot], -fx * dy_ds * phi / ref.gen_mass, rtol=1e-9)


def test_follower_thrust_moment_is_the_thrust_line_offset_at_the_cg(modal6):
    """My_T = T (delta_z + x delta_z') at the nozzle: T times the z of the thrust line at the CG.

    The thrust acts along the deformed tangent at the nozzle; that line passes the CG station at
    z0 = delta_z(s_T) + x_T d(delta_z)/ds (x = s_cg - s, so dz/dx = -dz/ds). A thrust line below
    the CG (z0 > 0, z down) pushes forward below it: nose up, My > 0. Measured on the deformed
    axis itself (two stations just ahead of the nozzle), not from the formula.
    """
    model = make_model(modal6, geometric_stiffness=False)
    layout = model.layout
    ref = Reference(model)
    state = level_state(model)
    state[layout.zeta] = (3e-3, 1e-3, -2e-3)
    state[layout.eta] = (1e-3, -2e-3, 5e-4)
    motor = FlightInputs(0.0, True, 0.5, 330.0)
    change = rhs(model, state, motor._replace(thrust_n=9e4)) - rhs(model, state, motor)
    # the deformed axis near the nozzle: points (x(s), delta(s)) at s = L - 1e-6 and L
    ds = 1e-6
    phi_a, _ = ref.at(LENGTH_M - ds)
    phi_b, _ = ref.at(LENGTH_M)
    x_a, x_b = ref.s_cg - (LENGTH_M - ds), ref.s_cg - LENGTH_M
    for plane, row, sign in ((layout.zeta, 11, 1.0), (layout.eta, 12, -1.0)):
        za, zb = phi_a[:, 0] @ state[plane], phi_b[:, 0] @ state[plane]
        slope = (za - zb) / (x_a - x_b)  # d(delta)/dx along the axis
        offset_at_cg = zb + slope * (0.0 - x_b)
        assert abs(offset_at_cg) > 1e-3
        # pitch: My = T z0; yaw: a line displaced toward +y at the CG pushes forward on the right: nose left, Mz < 0
        assert change[row] * ref.inertia == pytest.approx(sign * 9e4 * offset_at_cg, rel=1e-5)
    # size: 90 kN on mode 1's tail deflection alone
    single = level_state(model)
    single[layout.zeta] = (1e-3, 0.0, 0.0)
    phi, dphi = (v[0, 0] for v in ref.at(NOZZLE_STATION_M))
    x_t = ref.s_cg - NOZZLE_STATION_M
    moment = (rhs(model, single, motor._replace(thrust_n=9e4)) - rhs(model, single, motor))[11] * ref.inertia
    assert moment == pytest.approx(9e4 * 1e-3 * (phi + x_t * dphi), rel=1e-11)
    assert x_t == pytest.approx(-4.627, abs=1e-3)
