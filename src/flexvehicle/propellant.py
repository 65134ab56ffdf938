"""Propellant burn: burned fraction, quasi-steady modes, variable-mass rigid equations (SPEC 12).

The propellant (the vehicle's ``propellant`` block, :class:`flexvehicle.vehicle.Propellant`) of
mass ``m_p0`` burns at ``m_dot = -m_p0 T(t) / I_total`` (``I_total`` the total impulse of the
thrust curve as flown, scale included), so the burned fraction is
``f(t) = int_0^t T dt / I_total`` and the burn consumes exactly ``m_p0``. The vehicle at a burned
fraction (:meth:`flexvehicle.vehicle.Vehicle.at_burned_fraction`) has the remaining grain's mass
per length, by the grain's regression model.

Quasi-steady modes: :class:`VariableMassModel` builds the complete constant-mass model
(:class:`flexvehicle.dynamics.FlexibleVehicleModel`: modal analysis, modal integrals, every term
matrix) at ``n`` evenly spaced burned fractions ``f_k = k / (n - 1)`` and interpolates every
parameter linearly in f between the two neighbours: mass, CG station, inertias, frequencies and
damping (inside the term matrices), generalized masses, modal integrals and mode values at the
fin, nozzle, sensor and nose. The modes are normalized to a unit nose value at every fraction, so
their signs agree between fractions by construction (checked: MAC > 0.999 between neighbours for
vehicle A, and a positive mass-weighted product). At a grid fraction the interpolated model is
the quasi-steady model exactly.

Variable-mass rigid equations (about the instantaneous CG, body axes, axisymmetric vehicle;
RocketPy's equations of motion v1 with the CG as reference point, ``r_CM = 0``; RocketPy-Team/
RocketPy, docs/technical/equations_of_motion_v1.rst), with ``m_dot < 0``, ``l_n = s_T - s_cg``
the nozzle's distance aft of the CG and ``x_n = -l_n``::

    m dV/dt = C_B^I (F + F_cor + F_cg) + m g
        F_cor = 2 m_dot omega x (x_n, 0, 0) = 2 m_dot (0, r x_n, -q x_n)       Coriolis of the exhaust
        F_cg  = (2 m_dot d(s_cg)/dt, 0, 0)                                     CG moving in the body
    I dq/dt = M_y - (I_x - I) p r + (m_dot l_n^2 - dI/dt) q                   jet damping, inertia rate
    I dr/dt = M_z + (I_x - I) p q + (m_dot l_n^2 - dI/dt) r
    I_x dp/dt = M_x - (dI_x/dt) p

``m_dot l_n^2 q`` is the jet damping of the exhaust (stabilizing, ``m_dot < 0``), ``-dI/dt q``
the loss of angular momentum with the burned mass (destabilizing); the roll jet damping of the
exhaust's own spread (``m_dot r_e^2 / 2``) needs the nozzle exit radius, which the vehicle data do
not have, and is left out; ``m_ddot`` terms (zero for a constant thrust between its steps) are
left out. The rates ``dI/dt = (dI/df) df/dt`` etc. take the slope of the same piecewise-linear
interpolation, ``df/dt = T / I_total``. The gyroscopic terms ``(q r +- p_dot)`` of the modal
equations use the variable-mass ``p_dot``. With the motor off (``T = 0``) every term is zero and
the equations are the constant-mass ones at the final fraction.
"""

from __future__ import annotations

import bisect
import copy
import math

import numpy as np

from .dynamics import FlexibleVehicleModel, FlightInputs, ModelOptions, build_model
from .errors import InputError

#: Parameters of :class:`FlexibleVehicleModel` that depend on the mass distribution and are
#: interpolated between burned fractions (everything :meth:`FlexibleVehicleModel.rhs` and
#: :meth:`FlexibleVehicleModel.outputs` read that changes with the mass).
INTERPOLATED_PARAMETERS = (
    "mass_kg", "cg_station_m", "inertia_roll_kg_m2", "inertia_pitch_kg_m2", "_stack", "term_matrices",
    "theta_fin", "phi_nose", "theta_nose", "fin_arm_m", "imu_arm_m", "phi_fin", "phi_imu", "dphi_imu",
    "theta_imu", "_fin_modal_gain",
)

#: Default number of burned fractions of the quasi-steady modes.
DEFAULT_FRACTIONS = 5


def impulse_ns(curve, t_s: float) -> float:
    """Impulse [N s] the (scaled) thrust curve has delivered by flight time ``t_s``."""
    local = t_s - curve.ignition_time_s
    times, thrusts = curve._times, curve._thrusts
    if local <= times[0]:
        return 0.0
    if curve.kind == "constant":
        return curve.thrust_scale * thrusts[0] * min(local, times[-1])
    total = 0.0
    for index in range(len(times) - 1):
        t0, t1 = times[index], times[index + 1]
        if local <= t0:
            break
        end = min(local, t1)
        f0, f1 = thrusts[index], thrusts[index + 1]
        f_end = f0 + (f1 - f0) * (end - t0) / (t1 - t0)
        total += 0.5 * (f0 + f_end) * (end - t0)
    return curve.thrust_scale * total


class BurnSchedule:
    """Burned fraction against time for a thrust curve: ``f(t) = impulse(t) / I_total``.

    Parameters
    ----------
    curve : flexvehicle.thrust.ThrustCurve
        The thrust as flown (scale and ignition time applied).
    """

    def __init__(self, curve):
        self.curve = curve
        self.total_impulse_ns = float(curve.total_impulse_ns)
        self._last = (None, None)
        if not self.total_impulse_ns > 0.0:
            raise InputError("variable mass: the thrust curve delivers no impulse, so no propellant burns "
                             "(thrust_scale 0?)")

    def fraction(self, t_s: float) -> float:
        """Burned fraction f(t) in [0, 1] (the last time's is reused: an RK4 step's two middle
        stages share their time)."""
        if t_s == self._last[0]:
            return self._last[1]
        f = min(1.0, max(0.0, impulse_ns(self.curve, t_s) / self.total_impulse_ns))
        self._last = (t_s, f)
        return f


class VariableMassModel:
    """The vehicle with its propellant burning: quasi-steady models at ``n_fractions`` burned
    fractions, interpolated, plus the variable-mass rigid terms (module docstring).

    Parameters
    ----------
    vehicle : flexvehicle.vehicle.Vehicle
        A vehicle with a ``propellant`` block (its burned fraction is ignored: 0 is the loaded one).
    aero : flexvehicle.aero.AeroModel, optional
    options : ModelOptions, optional
    total_impulse_ns : float
        ``I_total`` of the motor as flown [N s]: ``m_dot = -m_p0 T / I_total``.
    n_fractions : int
        Burned fractions of the quasi-steady models (>= 2), evenly spaced over [0, 1].
    """

    def __init__(self, vehicle, aero=None, options: ModelOptions | None = None, *, total_impulse_ns: float,
                 n_fractions: int = DEFAULT_FRACTIONS):
        if vehicle.propellant is None:
            raise InputError(f"variable mass: vehicle {vehicle.name!r} has no propellant block")
        if isinstance(n_fractions, bool) or int(n_fractions) != n_fractions or not 2 <= n_fractions <= 101:
            raise InputError(f"burn fractions = {n_fractions!r} must be an integer within 2..101")
        if not (math.isfinite(total_impulse_ns) and total_impulse_ns > 0.0):
            raise InputError(f"total impulse = {total_impulse_ns!r} N s must be > 0")
        self.fractions = np.linspace(0.0, 1.0, int(n_fractions))
        loaded = vehicle.at_burned_fraction(0.0)
        self.models = []
        for f in self.fractions.tolist():
            model = build_model(loaded.at_burned_fraction(f), aero, options)
            self.models.append(model)
            aero = model.aero
        base = self.models[0]
        self.vehicle = loaded
        self.aero = base.aero
        self.options = base.options
        self.layout = base.layout
        self.propellant_mass_kg = float(vehicle.propellant.mass_kg)
        self.total_impulse_ns = float(total_impulse_ns)
        self.nozzle_station_m = float(vehicle.nozzle_station_m)
        self._values = {name: np.array([np.asarray(getattr(m, name), dtype=float) for m in self.models])
                        for name in INTERPOLATED_PARAMETERS}
        # one flat vector per fraction, so that an interpolation is three array operations
        self._flat = np.concatenate([values.reshape(len(self.models), -1) for values in self._values.values()], axis=1)
        self._slices = []
        start = 0
        for name, values in self._values.items():
            shape = values.shape[1:]
            size = int(np.prod(shape)) if shape else 1
            self._slices.append((name, start, size, shape))
            start += size
        self._fraction_list = self.fractions.tolist()
        props = ("mass_kg", "cg_station_m", "inertia_pitch_kg_m2", "inertia_roll_kg_m2")
        self._props = np.array([[float(getattr(m, name)) for name in props] for m in self.models])
        self._prop_slopes = (np.diff(self._props, axis=0) / np.diff(self.fractions)[:, None]).tolist()
        self._props_list = self._props.tolist()
        # one interpolated model per interval [f_i, f_i+1], with its own buffer; its attributes are
        # those of the model at f_i (loaded once), the interpolated ones views into the buffer
        self._vary_index = np.flatnonzero(np.any(self._flat != self._flat[0], axis=0))
        self._vary_base = self._flat[:, self._vary_index]
        self._vary_diff = np.diff(self._vary_base, axis=0)
        self._segments = []
        for i in range(len(self.models) - 1):
            buffer = self._flat[i].copy()
            views = {name: buffer[start:start + size].reshape(shape) for name, start, size, shape in self._slices
                     if shape}
            # the scalar parameters as Python floats: (name, difference, value at f_i), the same
            # arithmetic diff * w + base as the arrays'
            scalars = [(name, float(self._flat[i + 1, start] - self._flat[i, start]), float(self._flat[i, start]))
                       for name, start, size, shape in self._slices if not shape]
            model = copy.copy(self.models[i])
            model.__dict__.update(views)
            self._segments.append([model, buffer, scalars, None])  # None: the fraction it holds
        self._last = (None, None)  # (fraction, entry) of the last call: an RK4 step's two middle
        # stages share a fraction, and its last stage the next step's first
        self._propellant_rate = -self.propellant_mass_kg
        n = self.layout.n_bending
        self._zeta_dd, self._eta_dd = slice(n, 2 * n), slice(3 * n, 4 * n)
        # the gyroscopic correction of the modes as one product: rows zeta_dd get -eta, eta_dd +zeta
        self._gyro = None
        if n:
            gyro = np.zeros((self.layout.size - 13 + 4, self.layout.size))
            gyro[self._zeta_dd, self.layout.eta] = -np.eye(n)
            gyro[self._eta_dd, self.layout.zeta] = np.eye(n)
            self._gyro = gyro
        self._scratch = np.empty(self._vary_index.size)
        self._n_last = len(self._fraction_list) - 2

    # -- interpolation ------------------------------------------------------------------------
    def segment(self, burned_fraction: float) -> tuple[int, float]:
        """Index i of the fraction interval [f_i, f_i+1] holding f and the weight w of f_i+1."""
        f = min(1.0, max(0.0, float(burned_fraction)))
        fractions = self._fraction_list
        i = min(bisect.bisect_right(fractions, f) - 1, len(fractions) - 2)
        return i, (f - fractions[i]) / (fractions[i + 1] - fractions[i])

    def model_at(self, burned_fraction: float) -> FlexibleVehicleModel:
        """The quasi-steady model at a burned fraction, every mass-dependent parameter
        interpolated linearly between the two neighbouring fractions (exactly the neighbour's
        model at a grid fraction). The object returned may be reused by later calls."""
        return self._entry(burned_fraction)[0]

    def _entry(self, burned_fraction: float):
        """(model, mass properties and their slopes) at a fraction. The model of an interval is
        interpolated again only when the fraction changes (the last call's entry is reused)."""
        f = float(burned_fraction)
        last_fraction, entry = self._last
        if f == last_fraction:
            return entry
        # self.segment(f), inline
        clipped = 1.0 if f > 1.0 else (0.0 if not f >= 0.0 else f)
        fractions = self._fraction_list
        i = min(bisect.bisect_right(fractions, clipped) - 1, self._n_last)
        w = (clipped - fractions[i]) / (fractions[i + 1] - fractions[i])
        a, b, slopes = self._props_list[i], self._props_list[i + 1], self._prop_slopes[i]
        v = 1.0 - w
        props = (v * a[0] + w * b[0], v * a[1] + w * b[1], v * a[2] + w * b[2], v * a[3] + w * b[3], *slopes)
        if w == 0.0 or w == 1.0:  # a grid fraction: that model itself
            model = self.models[i if w == 0.0 else i + 1]
        else:
            segment = self._segments[i]
            model = segment[0]
            if segment[3] != f:
                # only the entries that differ between fractions (474 of 7738 for vehicle A, 3 + 1
                # modes); the others hold the value common to all fractions since it was made
                varying = np.multiply(self._vary_diff[i], w, out=self._scratch)
                varying += self._vary_base[i]
                segment[1][self._vary_index] = varying
                attributes = model.__dict__
                for name, difference, base in segment[2]:
                    attributes[name] = difference * w + base
                model._theta_fin_list = attributes["theta_fin"].tolist()
                segment[3] = f
        entry = (model, props)
        self._last = (f, entry)
        return entry

    def mass_properties(self, burned_fraction: float) -> dict:
        """Mass [kg], CG station [m], pitch and roll inertia [kg m^2] at a burned fraction and
        their slopes d/df of the interpolation."""
        i, w = self.segment(burned_fraction)
        result = {}
        a, b, slopes = self._props_list[i], self._props_list[i + 1], self._prop_slopes[i]
        for k, name in enumerate(("mass_kg", "cg_station_m", "inertia_pitch_kg_m2", "inertia_roll_kg_m2")):
            result[name] = (1.0 - w) * a[k] + w * b[k]
            result[f"d_{name}_df"] = slopes[k]
        return result

    # -- evaluation ---------------------------------------------------------------------------
    def _terms(self, x, state, inputs: FlightInputs, burned_fraction: float, burn_rate_per_s=None):
        model, props = self._entry(burned_fraction)
        air, forces, moments, p_dot, out, y, fx_aero = model._loads(x, state, inputs)
        rate = inputs.thrust_n / self.total_impulse_ns if burn_rate_per_s is None else burn_rate_per_s  # df/dt
        if rate != 0.0:
            m_dot = self._propellant_rate * rate  # -m_p0 df/dt
            p, q, r = x[10], x[11], x[12]
            l_n = self.nozzle_station_m - props[1]
            x_n = -l_n
            jet = m_dot * l_n * l_n - props[6] * rate  # props[5..7]: d(s_cg, I, I_x)/df
            cg_rate = props[5] * rate
            forces = (forces[0] + 2.0 * m_dot * cg_rate, forces[1] + 2.0 * m_dot * r * x_n,
                      forces[2] - 2.0 * m_dot * q * x_n)
            moments = (moments[0], moments[1] + jet * q, moments[2] + jet * r)
            delta_p_dot = -props[7] * rate * p / props[3]
            if delta_p_dot != 0.0:
                # zeta_dd has -(q r + p_dot) eta, eta_dd has -(q r - p_dot) zeta (gyroscopic terms);
                # out is the new array of this call's _loads
                if self._gyro is not None:  # (-eta, +zeta) exactly, times delta_p_dot, added
                    out += delta_p_dot * self._gyro.dot(state)  # ndarray.dot: the @ product, less dispatch
                p_dot += delta_p_dot
        return model, air, forces, moments, p_dot, out

    def rhs(self, t: float, state: np.ndarray, inputs: FlightInputs, burned_fraction: float,
            burn_rate_per_s: float | None = None) -> np.ndarray:
        """Time derivative of the state (the layout of the constant-mass model) at a burned
        fraction; the mass flow from ``inputs.thrust_n`` (module docstring), or from
        ``burn_rate_per_s`` = df/dt when given (0 once the propellant is gone)."""
        x = state[:13].tolist()
        model, _, forces, moments, p_dot, out = self._terms(x, state, inputs, burned_fraction, burn_rate_per_s)
        return model._derivative(x, forces, moments, p_dot, out)

    def step(self, t: float, state: np.ndarray, h: float, inputs: FlightInputs, burned_fraction: float,
             burn_rate_per_s: float) -> np.ndarray:
        """One RK4 step with the inputs held (the input-hold mode): the burned fraction grows
        linearly, ``f(t + tau) = min(1, f + rate tau)``; quaternion renormalized."""
        from .integrate import renormalize_quaternion, rk4_step

        rhs = self.rhs

        def derivative(time, y):
            fraction = min(1.0, burned_fraction + burn_rate_per_s * (time - t))
            return rhs(time, y, inputs, fraction, burn_rate_per_s if fraction < 1.0 else 0.0)

        return renormalize_quaternion(rk4_step(derivative, t, state, h), self.layout.QUATERNION)

    def fraction_of_impulse(self, impulse_ns: float) -> float:
        """Burned fraction ``min(1, max(0, J / I_total))`` of a delivered impulse ``J`` [N s]."""
        return min(1.0, max(0.0, impulse_ns / self.total_impulse_ns))

    def step_with_impulse(self, t: float, state: np.ndarray, impulse_ns: float, h: float,
                          inputs: FlightInputs) -> tuple[np.ndarray, float]:
        """One RK4 step of the state and of the delivered impulse ``J`` [N s] with the inputs held
        (the FlexibleVehicle FMU's doStep, whose only motor input is the thrust): ``dJ/dt = T``,
        the burned fraction ``f = min(1, J / I_total)`` at every stage, the mass flow
        ``df/dt = T / I_total`` while ``f < 1`` (0 once burnt out). ``J`` is part of the
        integrated state, so a step is a function of (state, J, inputs) only; quaternion
        renormalized. Returns the new state and ``J``."""
        from .integrate import renormalize_quaternion, rk4_step

        rhs, thrust, total = self.rhs, inputs.thrust_n, self.total_impulse_ns
        size = self.layout.size

        def derivative(time, y):
            fraction = min(1.0, max(0.0, float(y[size]) / total))
            result = np.empty(size + 1)
            result[:size] = rhs(time, y[:size], inputs, fraction, thrust / total if fraction < 1.0 else 0.0)
            result[size] = thrust
            return result

        augmented = np.empty(size + 1)
        augmented[:size] = state
        augmented[size] = impulse_ns
        augmented = rk4_step(derivative, t, augmented, h)
        return renormalize_quaternion(augmented[:size].copy(), self.layout.QUATERNION), float(augmented[size])

    def outputs(self, state, inputs: FlightInputs, burned_fraction: float) -> dict:
        """The constant-mass outputs of the quasi-steady model at the fraction, plus
        ``burned_fraction``, ``mass`` [kg], ``cg_station`` [m], ``inertia_pitch`` [kg m^2] and
        ``jet_damping`` [N m s] (``m_dot l_n^2 - dI/dt``, negative damps). The accelerometer
        outputs leave out the variable-mass forces (tens of newtons)."""
        model = self.model_at(burned_fraction)
        result = model.outputs(state, inputs)
        props = self.mass_properties(burned_fraction)
        rate = inputs.thrust_n / self.total_impulse_ns
        l_n = self.nozzle_station_m - props["cg_station_m"]
        result["burned_fraction"] = float(min(1.0, max(0.0, burned_fraction)))
        result["mass"] = props["mass_kg"]
        result["cg_station"] = props["cg_station_m"]
        result["inertia_pitch"] = props["inertia_pitch_kg_m2"]
        result["jet_damping"] = (-self.propellant_mass_kg * rate * l_n * l_n
                                 - props["d_inertia_pitch_kg_m2_df"] * rate)
        return result

    def air_data(self, state, inputs):
        return self.models[0].air_data(state, inputs)

    def initial_state(self, *args, **kwargs):
        return self.models[0].initial_state(*args, **kwargs)


#: Units of the variable-mass output columns.
VARIABLE_MASS_UNITS = {"burned_fraction": "1", "mass": "kg", "cg_station": "m", "inertia_pitch": "kg.m2",
                       "jet_damping": "N.m.s"}


def mode_sign_agreement(models) -> np.ndarray:
    """MAC-like agreement of each bending mode between neighbouring fractions: the
    mass-weighted product of mode i at fraction k and k+1 over the norms, on the first model's
    quadrature points (shape (n_fractions - 1, n)); +1 is the same shape and sign."""
    reference = models[0].modal
    s = np.asarray(reference.quadrature_s_m)
    w = np.asarray(reference.quadrature_weights_m) * np.asarray(reference.mass_per_length_q)
    n = models[0].layout.n_bending
    shapes = [np.asarray(m.modal.bending_at(s)[0][:n]) for m in models]
    rows = []
    for a, b in zip(shapes, shapes[1:]):
        product = (a * w) @ b.T
        rows.append(np.diag(product) / np.sqrt(np.diag((a * w) @ a.T) * np.diag((b * w) @ b.T)))
    return np.array(rows)
