"""Export of a built vehicle model as data for the standalone C runtime (SPEC section 11).

The Python package is the single source of the model: :func:`export_vehicle_data` takes a
:class:`~flexvehicle.dynamics.FlexibleVehicleModel` built with the largest mode counts the FMU
carries (6 bending modes per plane, 3 torsion modes: :func:`build_export_model`) and writes every
constant the C code (``native/runtime/vehicle_*.c``) needs into one binary data file. The C code
assembles from these constants, for the run-time parameters, exactly the term matrices of
:meth:`FlexibleVehicleModel._init_term_matrices` (SPEC section 4) and evaluates the right-hand
side of :meth:`FlexibleVehicleModel.rhs` in the same stacked form.

Why a data file and not generated C arrays
------------------------------------------
The same compiled code serves every vehicle: ``python build.py --vehicle FILE --aero FILE`` only
writes a new ``resources/vehicle.fvd``, and the in-process binding
(:mod:`flexvehicle.runtime.vehicle`) hands the C code the data of any model built in Python
without compiling anything. The file is versioned and read with size checks (a short, corrupt or
foreign file is a clean error at instantiation, never a crash), and it carries a checksum.

What is exported (per build)
----------------------------
* mass properties: m, s_cg, I_x, I = I_yy = I_zz; reference area S and length D; length L;
  roll damping Clp; fin, nozzle, axial-force and default sensor stations; fin control
  derivatives; the vehicle's damping ratios; gravity;
* the modes (unit nose value): omega_i, M_i (generalized masses), psi_j, J_j (generalized
  inertias) computed with ``stiffness_scale`` = 1; the C code multiplies omega_i^2 and psi_j^2 by
  the run-time ``stiffness_scale`` and omega_i, psi_j by its square root (the shapes of a
  uniformly scaled EI and GJ are unchanged);
* per lift part: the fixed fraction (NaN for the two free parts), the centroid, and the modal
  integrals of :class:`~flexvehicle.structure.PartIntegrals` (``x, xx, phi, x_phi, dphi,
  x_dphi, phi_phi, phi_dphi``);
* follower forces: mode values and slopes at the nozzle and at the axial-force station and the
  geometric stiffness ``G`` of a unit axial force at each (d'Alembert axial inertia included);
* mode values at the nose and the fins (``phi``, ``theta``);
* the mesh nodes and the nodal degrees of freedom of every mode (bending: deflection and slope
  per node, Hermite cubic; torsion: twist per node, linear), so that the sensor station, a
  run-time parameter, is interpolated in C with the shape functions of
  :func:`flexvehicle.structure._hermite` and :meth:`~flexvehicle.structure.ModalModel.locate`;
* the GANAM model set: for each of CA motor-on, CA motor-off, CY, CN, Cl, Cm, Cn the inputs in the
  model's order, the exponent tuples and the coefficients; and the lift-slope polynomials
  CN_alpha(M), Cm_alpha(M) at zero angles (the terms of d/d(alpha) without alpha or beta left,
  coefficient times exponent) that set the part weights (SPEC section 6);
* what the build fixed: ``vehicle_file``, ``aero_model_file`` and ``n_elements``, so the FMU can
  refuse a different value with a message;
* for the internal loads (SPEC section 12, ``native/runtime/vehicle_loads.c``,
  :func:`load_records`): the Gauss rule, m(s) and i_x(s) at both ends of every element and the
  lift-part shapes, so that C cuts the body at any station as :class:`flexvehicle.loads.LoadModel`
  does (optional records: a file without them serves everything but the loads).
* for a vehicle with a propellant block (SPEC section 12, optional: :func:`variable_mass_records`),
  ``vm_fractions``, ``vm_propellant`` and ``vm_<name>``: every record of
  :data:`VARIABLE_MASS_RECORDS` once per burned fraction (a leading fraction axis), from which
  ``native/runtime/vehicle_mass.c`` builds and interpolates the quasi-steady models as
  :class:`flexvehicle.propellant.VariableMassModel` does, and ``vm_element_mass``,
  ``vm_element_roll_inertia`` (:data:`LOAD_MASS_RECORDS` per fraction), from which it computes
  the internal loads of the burning vehicle as :class:`flexvehicle.loads.LoadRecorder` with
  ``fractions`` does (optional: without them the burning vehicle has no C loads). The
  constant-mass records are unchanged.

File format (little-endian)
---------------------------
A 32-byte header: magic ``b"FVVEHDAT"``, ``uint32`` format version, ``uint32`` header size
(32), ``uint64`` total file size, ``uint64`` CRC-32 (zlib's) of every byte after the header.
Then records, each: a 24-byte name (ASCII, NUL padded), ``uint32`` type (0 float64, 1 int32,
2 bytes), ``uint32`` element count, and the data padded to a multiple of 8 bytes.
"""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path

import numpy as np

from . import dynamics
from .errors import InputError

MAGIC = b"FVVEHDAT"
FORMAT_VERSION = 1
HEADER_SIZE = 32
NAME_SIZE = 24
TYPE_FLOAT64, TYPE_INT32, TYPE_BYTES = 0, 1, 2
#: File name of the data inside an FMU's ``resources`` folder (and of the in-process cache).
DATA_FILE_NAME = "vehicle.fvd"
#: Order of the GANAM models in the file.
AERO_MODEL_KEYS = ("CA_motor_on", "CA_motor_off", "CY", "CN", "Cl", "Cm", "Cn")
AERO_VARIABLES = ("alpha", "beta", "mach")


def data_checksum(data: bytes) -> int:
    """CRC-32 (zlib, ISO-HDLC) of the bytes after the header: the data file's checksum."""
    return zlib.crc32(data) & 0xFFFFFFFF


def build_export_model(vehicle=None, aero=None, n_elements: int = 200, modal=None) -> dynamics.FlexibleVehicleModel:
    """The model whose constants are exported: the largest mode counts, default options.

    Parameters
    ----------
    vehicle, aero : optional
        As :func:`flexvehicle.dynamics.build_model` (vehicle A and its model by default).
    n_elements : int
        Finite elements of the modal analysis (fixed at build time).
    modal : flexvehicle.structure.ModalModel, optional
        The vehicle's modal analysis with the largest mode counts at stiffness scale 1, to reuse
        (it does not depend on the aerodynamic model); computed when omitted.
    """
    options = dynamics.ModelOptions(elastic=True, n_bending_modes=dynamics.MAX_BENDING_MODES,
                                    n_torsion_modes=dynamics.MAX_TORSION_MODES, n_elements=n_elements)
    return dynamics.build_model(vehicle, aero, options, modal=modal)


def _lift_slope_polynomial(model, with_respect_to: str = "alpha"):
    """(coefficients, Mach exponents) of d(model)/d(alpha) at alpha = beta = 0 (aero._compile)."""
    coefficients, exponents = [], []
    for term, value in zip(model.exponents, model.coefficients):
        powers = dict(zip(model.inputs, term))
        if not powers.get(with_respect_to):
            continue
        factor = float(value) * powers[with_respect_to]
        powers[with_respect_to] -= 1
        if powers.get("alpha") or powers.get("beta"):
            continue
        coefficients.append(factor)
        exponents.append(int(powers.get("mach", 0)))
    return coefficients, exponents


def vehicle_records(model: dynamics.FlexibleVehicleModel, vehicle_file: str = "",
                    aero_model_file: str = "") -> list[tuple[str, int, object]]:
    """The named records of the data file of ``model`` (see the module docstring).

    Parameters
    ----------
    model : FlexibleVehicleModel
        Built with the largest mode counts and ``stiffness_scale`` 1 (:func:`build_export_model`).
    vehicle_file, aero_model_file : str
        The build-time values of the FMU parameters of these names ("" = embedded vehicle A).
    """
    modal = model.modal
    vehicle = model.vehicle
    if modal.stiffness_scale != 1.0:
        raise InputError("the exported modes must be computed with stiffness_scale = 1 "
                         "(the C runtime scales the modal stiffness)")
    if model.options.paper_diagonal:
        raise InputError("the C runtime evaluates the full modal coupling matrices (paper_diagonal = False)")
    nb, nt = modal.n_bending, modal.n_torsion
    if nb < 1 or nt < 1:
        raise InputError("the exported model needs at least one bending and one torsion mode")
    f64 = lambda name, values: (name, TYPE_FLOAT64, np.ascontiguousarray(values, dtype="<f8").ravel())  # noqa: E731
    i32 = lambda name, values: (name, TYPE_INT32, np.ascontiguousarray(values, dtype="<i4").ravel())  # noqa: E731
    records = [
        i32("sizes", [nb, nt, modal.n_elements, len(model.lift_parts)]),
        f64("mass", [model.mass_kg, model.cg_station_m, model.inertia_roll_kg_m2, model.inertia_pitch_kg_m2]),
        f64("reference", [model.reference_area_m2, model.reference_length_m, float(vehicle.length_m)]),
        f64("stations", [float(vehicle.fin_station_m), float(vehicle.nozzle_station_m),
                         float(vehicle.axial_force_station_m), float(vehicle.imu_station_m)]),
        f64("fins", [model.roll_damping_clp, model.fin_cn_delta, model.fin_cy_delta, model.fin_cl_delta]),
        f64("damping", [float(vehicle.bending_damping_ratio), float(vehicle.torsion_damping_ratio)]),
        f64("gravity", [dynamics.STANDARD_GRAVITY_M_S2]),
        f64("bending_omega", modal.bending_omega_rad_s[:nb]),
        f64("bending_mass", modal.bending_generalized_mass_kg[:nb]),
        f64("torsion_omega", modal.torsion_omega_rad_s[:nt]),
        f64("torsion_inertia", modal.torsion_generalized_inertia_kg_m2[:nt]),
    ]
    parts = model.lift_parts
    integrals = [modal.part_integrals(part) for part in parts]
    records += [
        f64("part_fixed", [math.nan if part.fixed_fraction is None else float(part.fixed_fraction) for part in parts]),
        f64("part_centroid", [float(part.centroid_m) for part in parts]),
        f64("part_x", [float(p.x) for p in integrals]),
        f64("part_xx", [float(p.xx) for p in integrals]),
    ]
    for field in ("phi", "x_phi", "dphi", "x_dphi"):
        records.append(f64(f"part_{field}", np.array([getattr(p, field) for p in integrals]).reshape(len(parts), nb)))
    for field in ("phi_phi", "phi_dphi"):
        records.append(f64(f"part_{field}", np.array([np.asarray(getattr(p, field)).reshape(nb, nb)
                                                       for p in integrals])))
    for label, station in (("nozzle", vehicle.nozzle_station_m), ("axial", vehicle.axial_force_station_m)):
        phi_s, dphi_s = (np.asarray(v, dtype=float)[:, 0] for v in modal.bending_at(np.array([station])))
        records += [
            f64(f"{label}_phi", phi_s),
            f64(f"{label}_dphi", dphi_s),
            f64(f"{label}_geometric", np.asarray(modal.geometric_stiffness(modal.unit_axial_load(station)))),
        ]
    phi_nose, _ = modal.bending_at(np.array([0.0]))
    records += [
        f64("phi_nose", np.asarray(phi_nose, dtype=float)[:, 0]),
        f64("phi_fin", modal.at_fin.phi[:nb]),
        f64("theta_fin", np.asarray(modal.torsion_at(np.array([vehicle.fin_station_m])), dtype=float)[:, 0]),
        f64("theta_nose", np.asarray(modal.torsion_at(np.array([0.0])), dtype=float)[:, 0]),
        f64("nodes", modal.nodes_m),
        f64("bending_dofs", modal._bending_dofs),  # (nb, 2 (ne + 1)): w, w' per node
        f64("torsion_dofs", modal._torsion_dofs),  # (nt, ne + 1)
    ]
    # GANAM model set: inputs (variable index per position, -1 padded), exponents, coefficients
    aero = model.aero
    n_terms, inputs, exponents, coefficients = [], [], [], []
    for key in AERO_MODEL_KEYS:
        ganam = aero.models[key]
        names = list(ganam.inputs)
        if len(names) > 3 or len(set(names)) != len(names):
            raise InputError(f"aero model {key}: inputs {names} must be distinct among {AERO_VARIABLES}")
        inputs.extend([AERO_VARIABLES.index(name) for name in names] + [-1] * (3 - len(names)))
        n_terms.append(len(ganam.exponents))
        for term, value in zip(ganam.exponents, ganam.coefficients):
            exponents.extend(list(term) + [0] * (3 - len(term)))
            coefficients.append(float(value))
    cn_coefficients, cn_exponents = _lift_slope_polynomial(aero.models["CN"])
    cm_coefficients, cm_exponents = _lift_slope_polynomial(aero.models["Cm"])
    records += [
        i32("aero_terms", n_terms),
        i32("aero_inputs", inputs),
        i32("aero_exponents", exponents if exponents else np.zeros(0)),
        f64("aero_coefficients", coefficients),
        f64("cn_alpha_coefficients", cn_coefficients),
        i32("cn_alpha_exponents", cn_exponents),
        f64("cm_alpha_coefficients", cm_coefficients),
        i32("cm_alpha_exponents", cm_exponents),
        ("vehicle_file", TYPE_BYTES, vehicle_file.encode("utf-8")),
        ("aero_model_file", TYPE_BYTES, aero_model_file.encode("utf-8")),
    ]
    records += load_records(model)
    return records


#: Codes of the lift-part shapes in the ``part_shape`` record (vehicle.LIFT_SHAPES).
PART_SHAPE_CODES = {"uniform": 0, "ramp_up": 1, "ramp_down": 2, "point": 3}


def _element_linear(function, nodes) -> np.ndarray:
    """(ne, 2): the values at the left and right end, from inside, of a function that is linear on
    every element (the mass and roll inertia per length: the mesh has a node at every property
    break, Vehicle.breakpoints), from its values at xi = 1/4 and 3/4."""
    h = np.diff(nodes)
    quarter = function(nodes[:-1] + 0.25 * h)
    three_quarters = function(nodes[:-1] + 0.75 * h)
    slope = 2.0 * (three_quarters - quarter)  # per unit xi
    left = quarter - 0.25 * slope
    return np.stack([left, left + slope], axis=1)


def load_records(model: dynamics.FlexibleVehicleModel) -> list[tuple[str, int, object]]:
    """The records the C internal loads need (SPEC section 12, :mod:`flexvehicle.loads`).

    ``load_gauss`` (the 4 points in [0, 1] and 4 weights of :data:`flexvehicle.loads._GAUSS_X`,
    ``_GAUSS_W`` bit for bit), ``element_mass`` and ``element_roll_inertia`` (per element the
    values of m(s) [kg/m] and i_x(s) [kg m] at its left and right end from inside: both are linear
    on every element, so C interpolates them to round-off), and the lift-part shapes
    ``part_shape`` (:data:`PART_SHAPE_CODES`), ``part_start``, ``part_end`` [m], from which C
    evaluates g_p(s) as :meth:`flexvehicle.vehicle.LiftPart.density` does.
    """
    from . import loads as loads_module

    vehicle = model.vehicle
    nodes = np.asarray(model.modal.nodes_m, dtype=float)
    mass = _element_linear(vehicle.mass_per_length, nodes)
    inertia = _element_linear(vehicle.torsional_inertia, nodes)
    parts = model.lift_parts
    return [
        ("load_gauss", TYPE_FLOAT64, np.concatenate([loads_module._GAUSS_X, loads_module._GAUSS_W]).astype("<f8")),
        ("element_mass", TYPE_FLOAT64, np.ascontiguousarray(mass, dtype="<f8").ravel()),
        ("element_roll_inertia", TYPE_FLOAT64, np.ascontiguousarray(inertia, dtype="<f8").ravel()),
        ("part_shape", TYPE_INT32, np.array([PART_SHAPE_CODES[part.shape] for part in parts], dtype="<i4")),
        ("part_start", TYPE_FLOAT64, np.array([float(part.start_m) for part in parts], dtype="<f8")),
        ("part_end", TYPE_FLOAT64, np.array([float(part.end_m) for part in parts], dtype="<f8")),
    ]


def encode_records(records) -> bytes:
    """The data file's bytes for a list of ``(name, type, values)`` records."""
    body = bytearray()
    for name, kind, values in records:
        encoded_name = name.encode("ascii")
        if len(encoded_name) >= NAME_SIZE:
            raise ValueError(f"record name {name!r} is too long")
        if kind == TYPE_BYTES:
            payload, count = bytes(values), len(values)
        else:
            array = np.asarray(values, dtype="<f8" if kind == TYPE_FLOAT64 else "<i4").ravel()
            payload, count = array.tobytes(), array.size
        body += encoded_name.ljust(NAME_SIZE, b"\0") + struct.pack("<II", kind, count) + payload
        body += b"\0" * (-len(payload) % 8)
    body = bytes(body)
    header = MAGIC + struct.pack("<IIQQ", FORMAT_VERSION, HEADER_SIZE, HEADER_SIZE + len(body), data_checksum(body))
    return header + body


def decode_records(data: bytes) -> dict[str, object]:
    """Read the records back (numpy arrays, bytes): the Python reference of the C reader."""
    if len(data) < HEADER_SIZE or data[:8] != MAGIC:
        raise InputError("not a flexvehicle vehicle data file")
    version, header_size, total, checksum = struct.unpack_from("<IIQQ", data, 8)
    if version != FORMAT_VERSION or header_size != HEADER_SIZE or total != len(data):
        raise InputError("vehicle data file of another version or truncated")
    if data_checksum(data[HEADER_SIZE:]) != checksum:
        raise InputError("vehicle data file checksum mismatch")
    records, offset = {}, HEADER_SIZE
    while offset < len(data):
        if len(data) - offset < NAME_SIZE + 8:
            raise InputError(f"vehicle data file: malformed record directory at byte {offset}")
        name = data[offset:offset + NAME_SIZE].rstrip(b"\0").decode("ascii", "replace")
        kind, count = struct.unpack_from("<II", data, offset + NAME_SIZE)
        offset += NAME_SIZE + 8
        if kind not in (TYPE_FLOAT64, TYPE_INT32, TYPE_BYTES):
            raise InputError(f"vehicle data file: record {name!r} of unknown type {kind}")
        size = count * (8 if kind == TYPE_FLOAT64 else 4 if kind == TYPE_INT32 else 1)
        if size > len(data) - offset:
            raise InputError(f"vehicle data file: record {name!r} overruns the file")
        raw = data[offset:offset + size]
        records[name] = (np.frombuffer(raw, "<f8") if kind == TYPE_FLOAT64
                         else np.frombuffer(raw, "<i4") if kind == TYPE_INT32 else bytes(raw))
        offset += size + (-size % 8)
    return records


def export_vehicle_data(model: dynamics.FlexibleVehicleModel, path: str | Path | None = None, *,
                        vehicle_file: str = "", aero_model_file: str = "") -> bytes:
    """The data file of ``model`` as bytes, also written to ``path`` when given.

    Parameters
    ----------
    model : FlexibleVehicleModel
        See :func:`build_export_model`.
    path : path-like, optional
        Where to write the file (an FMU's ``resources/vehicle.fvd``).
    vehicle_file, aero_model_file : str
        Build-time values of the FMU parameters of these names.
    """
    data = encode_records(vehicle_records(model, vehicle_file, aero_model_file))
    if path is not None:
        Path(path).write_bytes(data)
    return data


# ---------------------------------------------------------------------------------------------
# Variable mass (SPEC section 12): the quasi-steady models at the burned fractions
# ---------------------------------------------------------------------------------------------
#: Records of :func:`vehicle_records` that change with the burned fraction: exported again, one
#: row per fraction, as ``vm_<name>`` (shape ``(n_fractions, size of <name>)``). Every other
#: record (stations, reference values, mesh, lift-part layout, GANAM models) must be the same at
#: every fraction.
VARIABLE_MASS_RECORDS = (
    "mass", "bending_omega", "bending_mass", "torsion_omega", "torsion_inertia", "part_x", "part_xx",
    "part_phi", "part_x_phi", "part_dphi", "part_x_dphi", "part_phi_phi", "part_phi_dphi",
    "nozzle_phi", "nozzle_dphi", "nozzle_geometric", "axial_phi", "axial_dphi", "axial_geometric",
    "phi_nose", "phi_fin", "theta_fin", "theta_nose", "bending_dofs", "torsion_dofs",
)
#: Records of :func:`load_records` that change with the burned fraction (m(s), i_x(s)): exported
#: again, one row per fraction, as ``vm_<name>`` (the mass distribution of each quasi-steady
#: model, from which ``native/runtime/vehicle_mass.c`` cuts the body as
#: :class:`flexvehicle.loads.LoadRecorder` does with ``fractions``), and left out of the check
#: that the other records are the same at every fraction.
LOAD_MASS_RECORDS = ("element_mass", "element_roll_inertia")


def variable_mass_records(vehicle, aero=None, n_elements: int = 200, n_fractions: int | None = None,
                          base_records=None) -> list[tuple[str, int, object]]:
    """The ``vm_*`` records of a vehicle with a propellant block (SPEC section 12).

    The C runtime builds the constant-mass model of every fraction ``f_k`` from these rows
    exactly as from the constant-mass records, and interpolates between the neighbouring
    fractions what :class:`flexvehicle.propellant.VariableMassModel` interpolates. Records:
    ``vm_fractions`` (the ``f_k``, as :class:`~flexvehicle.propellant.VariableMassModel` spaces
    them), ``vm_propellant`` (``m_p0`` [kg]) and ``vm_<name>`` for each of
    :data:`VARIABLE_MASS_RECORDS` and :data:`LOAD_MASS_RECORDS` (``vm_element_mass`` [kg/m],
    ``vm_element_roll_inertia`` [kg m]: the mass distribution of every fraction for the C
    internal loads of the burning vehicle).

    Parameters
    ----------
    vehicle : flexvehicle.vehicle.Vehicle
        With a ``propellant`` block.
    aero : flexvehicle.aero.AeroModel, optional
    n_elements : int
    n_fractions : int, optional
        Burned fractions (default :data:`flexvehicle.propellant.DEFAULT_FRACTIONS`).
    base_records : list, optional
        The constant-mass records the file carries besides (checked: every record that does not
        depend on the fraction must equal the base's, so that one file serves both).
    """
    from . import propellant

    if vehicle.propellant is None:
        raise InputError(f"variable mass: vehicle {vehicle.name!r} has no propellant block")
    n_fractions = propellant.DEFAULT_FRACTIONS if n_fractions is None else int(n_fractions)
    if not 2 <= n_fractions <= 101:
        raise InputError(f"burn fractions = {n_fractions!r} must be an integer within 2..101")
    fractions = np.linspace(0.0, 1.0, n_fractions)
    loaded = vehicle.at_burned_fraction(0.0)
    rows = []
    for f in fractions.tolist():
        model = build_export_model(loaded.at_burned_fraction(f), aero, n_elements)
        aero = model.aero
        rows.append({name: values for name, _, values in vehicle_records(model)})
    reference = rows[0] if base_records is None else {name: values for name, _, values in base_records}
    for row in rows:
        for name, values in row.items():
            if name in VARIABLE_MASS_RECORDS or name in LOAD_MASS_RECORDS:
                continue
            same = (values == reference[name]) if isinstance(values, bytes) else (
                np.shape(values) == np.shape(reference[name])
                and np.array_equal(np.asarray(values), np.asarray(reference[name]), equal_nan=True))
            if not same:
                raise InputError(f"variable mass: the exported record {name!r} differs between the burned "
                                 "fractions or from the constant-mass vehicle (only the mass distribution may)")
    f64 = lambda name, values: (name, TYPE_FLOAT64, np.ascontiguousarray(values, dtype="<f8").ravel())  # noqa: E731
    records = [f64("vm_fractions", fractions), f64("vm_propellant", [float(vehicle.propellant.mass_kg)])]
    for name in VARIABLE_MASS_RECORDS + LOAD_MASS_RECORDS:
        records.append(f64(f"vm_{name}", np.array([np.asarray(row[name], dtype=float).ravel() for row in rows])))
    return records


def export_burning_vehicle_data(model: dynamics.FlexibleVehicleModel, burning_vehicle=None,
                                path: str | Path | None = None, *, vehicle_file: str = "",
                                aero_model_file: str = "") -> bytes:
    """:func:`export_vehicle_data` plus the ``vm_*`` records of ``burning_vehicle`` (a vehicle with
    a propellant block whose other records equal the model's: the same vehicle loaded, or vehicle
    A with its propellant for the embedded vehicle A), so that the FlexibleVehicle FMU can fly the
    burn (its parameter ``variable_mass``); none when ``burning_vehicle`` is None."""
    records = vehicle_records(model, vehicle_file, aero_model_file)
    if burning_vehicle is not None:
        records += variable_mass_records(burning_vehicle, model.aero, model.modal.n_elements, base_records=records)
    data = encode_records(records)
    if path is not None:
        Path(path).write_bytes(data)
    return data
