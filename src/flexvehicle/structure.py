"""Free-free modal analysis of the vehicle beam by finite elements (SPEC section 3).

Bending, eq. (5): (EI phi'')'' = omega^2 m phi, identical in both planes (axisymmetric vehicle),
solved with Hermite cubic beam elements (nodal deflection and slope d/ds). Torsion, eq. (7):
(GJ theta')' = -psi^2 i_x theta (i_x = rho J, the roll inertia per length), solved with linear
elements. Both use consistent mass matrices, free-free ends, and the symmetric generalized
eigensolver ``scipy.linalg.eigh(K, M, subset_by_index=...)`` for only the modes asked for, on
one BLAS thread (:func:`one_blas_thread`). The two rigid bending modes (translation, rotation) and the rigid torsion mode are checked to be
near zero and dropped; the elastic modes are made exactly M-orthogonal to them (mean axes:
int m phi ds = 0 and int m x phi ds = 0).

The mesh has a node at every station of :meth:`flexvehicle.vehicle.Vehicle.breakpoints`
(property segment boundaries or table stations, lift-part ends, fin, nozzle and axial-force
stations). Inside an element every property and lift shape is then of degree <= 1, so the
4-point Gauss rule used for every element integral (degree 7) is exact: element matrices,
mass properties, modal integrals of the lift parts (eq. 37) and the geometric stiffness.

Conventions: station s from the nose, positive aft; body coordinate x(s) = s_cg - s; every
slope ``dphi`` is d(phi)/ds (not d/dx). Modes have unit nose value, phi_i(0) = 1 and
theta_j(0) = 1, so a modal coordinate is the nose deflection (m) or nose twist (rad) of its
mode. Generalized masses: M_i = int m phi_i^2 ds (eq. 6), J_j = int i_x theta_j^2 ds (eq. 8).
Mass properties come from the translational mass distribution, without section rotary inertia.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError

#: Gauss-Legendre rule with 4 points on [0, 1] (exact for polynomials of degree <= 7).
_GAUSS_POINTS_01, _GAUSS_WEIGHTS_01 = np.polynomial.legendre.leggauss(4)
_GAUSS_POINTS_01 = 0.5 * (_GAUSS_POINTS_01 + 1.0)
_GAUSS_WEIGHTS_01 = 0.5 * _GAUSS_WEIGHTS_01

#: A rigid-body eigenvalue counts as "near zero" below this fraction of the first elastic one.
RIGID_MODE_TOLERANCE = 1e-6

_N_RIGID_BENDING = 2
_N_RIGID_TORSION = 1


@dataclass(frozen=True, eq=False)
class PartIntegrals:
    """Modal integrals of one lift part's unit-integral shape g(s) [1/m] (SPEC section 4).

    With x(s) = s_cg - s [m] and ' = d/ds. The paper's eq. (37) integrals I_1..I_6 of a
    lift-slope distribution c_na = sum_p w_p g_p are sum_p w_p times ``phi``, ``x_phi``,
    ``dphi``, ``x_dphi`` and the diagonals of ``phi_phi`` and ``phi_dphi``.

    Attributes
    ----------
    x, xx : float
        int g x ds [m], int g x^2 ds [m^2] (the shape itself has int g ds = 1).
    phi, x_phi : numpy.ndarray, shape (n,)
        int g phi_i ds [-], int g x phi_i ds [m].
    dphi, x_dphi : numpy.ndarray, shape (n,)
        int g phi_i' ds [1/m], int g x phi_i' ds [-].
    phi_phi, phi_dphi : numpy.ndarray, shape (n, n)
        [i, k] = int g phi_i phi_k ds [-] and int g phi_i phi_k' ds [1/m].
    """

    x: float
    xx: float
    phi: np.ndarray
    x_phi: np.ndarray
    dphi: np.ndarray
    x_dphi: np.ndarray
    phi_phi: np.ndarray
    phi_dphi: np.ndarray


@dataclass(frozen=True, eq=False)
class StationModes:
    """Mode values at one station.

    Attributes
    ----------
    station_m : float
    phi, dphi : numpy.ndarray, shape (n,)
        Bending mode values [-] and slopes d(phi)/ds [1/m].
    theta : numpy.ndarray, shape (nt,)
        Torsion mode values [-].
    """

    station_m: float
    phi: np.ndarray
    dphi: np.ndarray
    theta: np.ndarray


#: Most finite elements of a modal analysis. The useful range is 200-400; beyond about 800
#: round-off in the dense generalized eigensolver exceeds the discretization error, at 2000 the
#: rigid-mode check fails on vehicle A, and memory grows as n_elements^2 (1000 elements: 0.19 GB,
#: 10000 elements: 12.6 GB and a crash inside LAPACK).
MAX_ELEMENTS = 1000
#: Fewest finite elements the command lines accept (``--elements``): below 10 the higher modes
#: they report are meaningless. (:func:`modal_analysis` itself takes coarser meshes, for
#: convergence studies; :class:`~flexvehicle.dynamics.ModelOptions` requires 10.)
MIN_ELEMENTS = 10
#: Accepted factors on EI and GJ: 1e-6 lowers the frequencies 1000 times (vehicle A's first
#: bending mode to 0.03 Hz), 1e6 raises them 1000 times (26 kHz, a rigid vehicle for every
#: purpose); beyond, the stiffness matrices overflow long before anything physical is reached.
STIFFNESS_SCALE_RANGE = (1.0e-6, 1.0e6)


def _readonly(array) -> np.ndarray:
    array = np.ascontiguousarray(array, dtype=float)
    array.setflags(write=False)
    return array


def _hermite(xi, h):
    """Hermite cubic shape functions on an element of length h at xi = (s - s_a) / h.

    Degrees of freedom (w_a, w'_a, w_b, w'_b) with w' = dw/ds. Returns the values, the first
    and the second derivatives with respect to s, each with a last axis of 4.
    """
    xi, h = np.broadcast_arrays(np.asarray(xi, dtype=float), np.asarray(h, dtype=float))
    xi2, xi3 = xi * xi, xi * xi * xi
    values = np.stack(
        [1 - 3 * xi2 + 2 * xi3, h * (xi - 2 * xi2 + xi3), 3 * xi2 - 2 * xi3, h * (xi3 - xi2)], axis=-1
    )
    slopes = np.stack(
        [(6 * xi2 - 6 * xi) / h, 1 - 4 * xi + 3 * xi2, (6 * xi - 6 * xi2) / h, 3 * xi2 - 2 * xi],
        axis=-1,
    )
    curvatures = np.stack(
        [(12 * xi - 6) / h**2, (6 * xi - 4) / h, (6 - 12 * xi) / h**2, (6 * xi - 2) / h], axis=-1
    )
    return values, slopes, curvatures


def mesh_nodes(breakpoints_m, n_elements: int) -> np.ndarray:
    """Finite-element nodes with a node at every breakpoint and ``n_elements`` elements.

    The elements are spread over the intervals between breakpoints so that element lengths
    are as even as possible (each interval gets at least one element, uniform inside it).

    Parameters
    ----------
    breakpoints_m : array_like
        Sorted unique stations [m] from 0 to L.
    n_elements : int
        Total number of elements, at least the number of intervals.

    Returns
    -------
    numpy.ndarray
        Node stations [m], length n_elements + 1.
    """
    breakpoints = np.asarray(breakpoints_m, dtype=float)
    lengths = np.diff(breakpoints)
    n_intervals = len(lengths)
    if n_elements < n_intervals:
        raise InputError(
            f"n_elements = {n_elements}: the mesh needs at least {n_intervals} elements "
            f"(one per interval between the vehicle's breakpoints)"
        )
    total = breakpoints[-1] - breakpoints[0]
    counts = np.maximum(1, np.floor(n_elements * lengths / total)).astype(int)
    while counts.sum() < n_elements:
        counts[np.argmax(lengths / counts)] += 1
    while counts.sum() > n_elements:
        candidates = np.where(counts > 1, lengths / counts, np.inf)
        counts[np.argmin(candidates)] -= 1
    pieces = [np.linspace(a, b, count + 1)[:-1] for a, b, count in zip(breakpoints[:-1], breakpoints[1:], counts)]
    return np.concatenate(pieces + [breakpoints[-1:]])


class _Mesh:
    """Mesh, quadrature points and the vehicle's distributed data at them."""

    def __init__(self, vehicle, n_elements: int):
        self.nodes_m = mesh_nodes(vehicle.breakpoints(), n_elements)
        self.n_elements = len(self.nodes_m) - 1
        self.h_m = np.diff(self.nodes_m)
        s_q = self.nodes_m[:-1, None] + self.h_m[:, None] * _GAUSS_POINTS_01[None, :]
        w_q = self.h_m[:, None] * _GAUSS_WEIGHTS_01[None, :]
        self.s_q = s_q  # (ne, 4)
        self.w_q = w_q
        self.mass_per_length_q = vehicle.mass_per_length(s_q)
        self.bending_stiffness_q = vehicle.bending_stiffness(s_q)
        self.torsional_stiffness_q = vehicle.torsional_stiffness(s_q)
        self.torsional_inertia_q = vehicle.torsional_inertia(s_q)
        # Hermite shape functions at the Gauss points of every element: (ne, 4 points, 4 dofs).
        self.N, self.dN, self.d2N = _hermite(_GAUSS_POINTS_01[None, :], self.h_m[:, None])
        # Mass properties (exact: m is of degree <= 1 inside an element).
        mw = self.mass_per_length_q * w_q
        self.mass_kg = float(mw.sum())
        self.cg_station_m = float((mw * s_q).sum() / self.mass_kg)
        self.inertia_pitch_kg_m2 = float((mw * (s_q - self.cg_station_m) ** 2).sum())
        self.inertia_roll_kg_m2 = float((self.torsional_inertia_q * w_q).sum())
        # Mass ahead of every Gauss point, int_0^s m ds (exact, 4-point rule on [s_a, s_q]).
        element_mass = mw.sum(axis=1)
        mass_before = np.concatenate([[0.0], np.cumsum(element_mass)[:-1]])
        sub_length = s_q - self.nodes_m[:-1, None]  # (ne, 4)
        sub_s = self.nodes_m[:-1, None, None] + sub_length[:, :, None] * _GAUSS_POINTS_01[None, None, :]
        sub_mass = (vehicle.mass_per_length(sub_s) * _GAUSS_WEIGHTS_01).sum(axis=2) * sub_length
        self.mass_ahead_q = mass_before[:, None] + sub_mass

    def locate(self, s_m: np.ndarray):
        """Element index and local coordinate xi in [0, 1] of stations ``s_m``."""
        element = np.searchsorted(self.nodes_m, s_m, side="right") - 1
        element = np.clip(element, 0, self.n_elements - 1)
        xi = (s_m - self.nodes_m[element]) / self.h_m[element]
        return element, np.clip(xi, 0.0, 1.0)


def _bending_dofs(n_elements: int) -> np.ndarray:
    """Global dof numbers (w_a, w'_a, w_b, w'_b) of every element: (ne, 4)."""
    first = 2 * np.arange(n_elements)
    return first[:, None] + np.arange(4)[None, :]


def _assemble(element_matrices: np.ndarray, dofs: np.ndarray, n_dof: int) -> np.ndarray:
    matrix = np.zeros((n_dof, n_dof))
    rows = np.broadcast_to(dofs[:, :, None], element_matrices.shape)
    cols = np.broadcast_to(dofs[:, None, :], element_matrices.shape)
    np.add.at(matrix, (rows.ravel(), cols.ravel()), element_matrices.ravel())
    return matrix


def one_blas_thread():
    """A context in which BLAS and LAPACK run on one thread (``threadpoolctl``).

    The modal analysis runs there for two reasons. Its last bits depend on how many threads the
    BLAS splits the dense eigensolver over, so without it the modes (and every result after them)
    differed between a 2-core and an 8-core machine, between a process whose environment sets
    ``OMP_NUM_THREADS=1`` (Dask's workers) and one that doesn't, and between the data a
    standalone FMU was built with and a Python FMU's own analysis. And the matrices are small
    (about 400 x 400 for 200 elements): on one thread the analysis takes 0.03 s of CPU, while
    OpenBLAS's threads spinning against other busy processes (parallel sweeps, Monte Carlo
    workers, a co-simulation's other FMUs) took 0.2-0.5 s. Without ``threadpoolctl`` (a Python
    FMU in a host whose Python lacks it) the BLAS keeps its own thread count, and the results
    may differ from the package's in the last bits.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _solve_free_free(stiffness, mass, rigid, n_modes: int, label: str):
    """Lowest ``n_modes`` elastic eigenvectors of K v = lambda M v after the rigid ones.

    ``rigid`` (n_dof, n_rigid) holds the exact rigid-body vectors. The rigid eigenvalues must
    be near zero: below ``RIGID_MODE_TOLERANCE`` times the first elastic one, or below the
    round-off level of the dense solver, ~ 1e3 eps lambda_max (lambda_max estimated by
    max K_ii / M_ii). The elastic vectors are made exactly M-orthogonal to the rigid ones
    (mean axes). Returns the vectors (n_dof, n); the eigenvalues are recomputed by the caller
    as Rayleigh quotients, since the solver's absolute error ~ eps lambda_max grows like
    n_elements^4 and would spoil the low modes of fine meshes.
    """
    import scipy.linalg

    n_rigid = rigid.shape[1]
    if not (np.all(np.isfinite(stiffness)) and np.all(np.isfinite(mass))):
        raise InputError(f"{label}: the stiffness or mass matrix overflows; check the magnitudes of "
                         "the distributed properties")
    try:
        with one_blas_thread():
            eigenvalues, vectors = scipy.linalg.eigh(
                stiffness, mass, subset_by_index=[0, n_rigid + n_modes - 1], check_finite=False
            )
    except (np.linalg.LinAlgError, ValueError) as error:
        raise InputError(f"{label}: the eigenproblem has no solution ({' '.join(str(error).split())}); "
                         "check the distributed properties (the mass must be positive)") from None
    if len(eigenvalues) < n_rigid + n_modes:
        raise InputError(f"{label}: the eigensolver found {len(eigenvalues)} of {n_rigid + n_modes} "
                         "modes; check the magnitudes of the distributed properties")
    first_elastic = eigenvalues[n_rigid]
    largest_estimate = float(np.max(np.diag(stiffness) / np.diag(mass)))
    tolerance = max(RIGID_MODE_TOLERANCE * first_elastic, 1e3 * np.finfo(float).eps * largest_estimate)
    if not first_elastic > tolerance or np.any(np.abs(eigenvalues[:n_rigid]) > tolerance):
        raise InputError(
            f"{label}: the {n_rigid} rigid-body eigenvalues {eigenvalues[:n_rigid].tolist()} (rad/s)^2 are not "
            f"near zero against the first elastic one {first_elastic:.6g} (rad/s)^2; check the distributed "
            f"properties and the element count"
        )
    elastic = vectors[:, n_rigid:]
    m_rigid = mass @ rigid
    return elastic - rigid @ np.linalg.solve(rigid.T @ m_rigid, m_rigid.T @ elastic)


def _normalize_to_nose(vectors: np.ndarray, nose_row: int, value_rows, label: str) -> np.ndarray:
    nose = vectors[nose_row, :]
    scale = np.max(np.abs(vectors[value_rows, :]), axis=0)
    for index, (value, largest) in enumerate(zip(nose, scale)):
        if abs(value) <= 1e-8 * largest:
            raise InputError(f"{label} mode {index + 1}: nose value {value:.3g} is zero; cannot normalize to phi(0) = 1")
    return vectors / nose[None, :]


def _check_count(value, name: str, largest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} = {value!r}: must be an integer")
    if value < 0 or value > largest:
        raise InputError(f"{name} = {value}: must be in [0, {largest}]")
    return int(value)


def check_element_count(n_elements) -> int:
    """``n_elements`` after checking it is at most :data:`MAX_ELEMENTS` (``InputError`` otherwise)."""
    if n_elements > MAX_ELEMENTS:
        raise InputError(f"n_elements = {n_elements} must be at most {MAX_ELEMENTS} (200-400 is the "
                         "useful range; the dense eigensolver needs memory growing as n_elements^2)")
    return n_elements


def check_stiffness_scale(stiffness_scale) -> float:
    """``stiffness_scale`` after checking it lies in :data:`STIFFNESS_SCALE_RANGE` (``InputError``)."""
    low, high = STIFFNESS_SCALE_RANGE
    if not low <= stiffness_scale <= high:
        raise InputError(f"stiffness_scale = {stiffness_scale!r} must be within [{low:g}, {high:g}]")
    return stiffness_scale


def modal_analysis(vehicle, n_bending: int = 3, n_torsion: int = 1, n_elements: int = 200, stiffness_scale: float = 1.0):
    """Free-free bending and torsion modes of a vehicle, eqs. (5)-(8).

    Parameters
    ----------
    vehicle : flexvehicle.vehicle.Vehicle
    n_bending : int
        Number of elastic bending modes (per plane; both planes share them), >= 0.
    n_torsion : int
        Number of elastic torsion modes, >= 0.
    n_elements : int
        Number of finite elements (both problems share the mesh); at least the number of
        intervals between the vehicle's breakpoints.
    stiffness_scale : float
        Factor on EI and GJ (> 0); the frequencies scale with its square root.

    Returns
    -------
    ModalModel

    Raises
    ------
    InputError
        A bad count or scale, or rigid-body modes that are not near zero.
    """
    if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)) or n_elements < 1:
        raise InputError(f"n_elements = {n_elements!r}: must be a positive integer")
    check_element_count(n_elements)
    if isinstance(stiffness_scale, bool) or not isinstance(stiffness_scale, (int, float, np.floating, np.integer)):
        raise InputError(f"stiffness_scale = {stiffness_scale!r}: must be a number")
    if not (math.isfinite(stiffness_scale) and stiffness_scale > 0.0):
        raise InputError(f"stiffness_scale = {stiffness_scale!r}: must be positive and finite")
    check_stiffness_scale(stiffness_scale)
    mesh = _Mesh(vehicle, int(n_elements))
    ne = mesh.n_elements
    n_bending = _check_count(n_bending, "n_bending", 2 * (ne + 1) - _N_RIGID_BENDING)
    n_torsion = _check_count(n_torsion, "n_torsion", (ne + 1) - _N_RIGID_TORSION)
    scale = float(stiffness_scale)
    label = f"vehicle {vehicle.name!r}"

    # Bending: Hermite cubic elements, consistent mass.
    n_dof = 2 * (ne + 1)
    bending_dofs = np.zeros((n_dof, 0))
    bending_lambda = np.zeros(0)
    if n_bending:
        dofs = _bending_dofs(ne)
        k_weight = mesh.w_q * mesh.bending_stiffness_q * scale
        m_weight = mesh.w_q * mesh.mass_per_length_q
        k_elements = np.einsum("eg,ega,egb->eab", k_weight, mesh.d2N, mesh.d2N)
        m_elements = np.einsum("eg,ega,egb->eab", m_weight, mesh.N, mesh.N)
        stiffness = _assemble(k_elements, dofs, n_dof)
        mass = _assemble(m_elements, dofs, n_dof)
        rigid = np.zeros((n_dof, 2))
        rigid[0::2, 0] = 1.0
        rigid[0::2, 1] = mesh.nodes_m
        rigid[1::2, 1] = 1.0
        vectors = _solve_free_free(stiffness, mass, rigid, n_bending, f"{label} bending")
        bending_dofs = _normalize_to_nose(vectors, 0, slice(0, None, 2), f"{label} bending")
        # Rayleigh quotients int EI phi''^2 ds / int m phi^2 ds, sums of positive terms.
        element_dofs = bending_dofs.T[:, dofs]  # (n, ne, 4)
        curvature = np.einsum("ega,nea->neg", mesh.d2N, element_dofs)
        deflection = np.einsum("ega,nea->neg", mesh.N, element_dofs)
        bending_lambda = (k_weight * curvature**2).sum(axis=(1, 2)) / (m_weight * deflection**2).sum(axis=(1, 2))

    # Torsion: linear elements, consistent mass.
    torsion_dofs = np.zeros((ne + 1, 0))
    torsion_lambda = np.zeros(0)
    if n_torsion:
        dofs = np.arange(ne)[:, None] + np.arange(2)[None, :]
        xi = _GAUSS_POINTS_01
        shape = np.stack([1.0 - xi, xi], axis=-1)  # (4, 2)
        k_elements = (
            (mesh.w_q * mesh.torsional_stiffness_q * scale).sum(axis=1)[:, None, None]
            / mesh.h_m[:, None, None] ** 2
            * np.array([[1.0, -1.0], [-1.0, 1.0]])[None, :, :]
        )
        m_elements = np.einsum("eg,ga,gb->eab", mesh.w_q * mesh.torsional_inertia_q, shape, shape)
        stiffness = _assemble(k_elements, dofs, ne + 1)
        mass = _assemble(m_elements, dofs, ne + 1)
        rigid = np.ones((ne + 1, 1))
        vectors = _solve_free_free(stiffness, mass, rigid, n_torsion, f"{label} torsion")
        torsion_dofs = _normalize_to_nose(vectors, 0, slice(None), f"{label} torsion")
        # Rayleigh quotients int GJ theta'^2 ds / int i_x theta^2 ds.
        twist_rate = np.diff(torsion_dofs, axis=0).T / mesh.h_m[None, :]  # (nt, ne)
        twist = torsion_dofs.T[:, :-1, None] * (1.0 - xi) + torsion_dofs.T[:, 1:, None] * xi  # (nt, ne, 4)
        torsion_lambda = (
            ((mesh.w_q * mesh.torsional_stiffness_q * scale).sum(axis=1) * twist_rate**2).sum(axis=1)
            / (mesh.w_q * mesh.torsional_inertia_q * twist**2).sum(axis=(1, 2))
        )

    return ModalModel(
        vehicle=vehicle,
        mesh=mesh,
        stiffness_scale=scale,
        bending_dofs=bending_dofs.T,
        bending_omega_rad_s=np.sqrt(bending_lambda),
        torsion_dofs=torsion_dofs.T,
        torsion_omega_rad_s=np.sqrt(torsion_lambda),
    )


class ModalModel:
    """Result of :func:`modal_analysis`: modes, generalized masses, mass properties and the
    modal integrals the equations of motion need (SPEC section 4). All arrays are read-only.

    Attributes
    ----------
    vehicle : Vehicle
    n_elements : int
    stiffness_scale : float
    n_bending, n_torsion : int
    mass_kg, cg_station_m : float
        Total mass and CG station s_cg.
    inertia_pitch_kg_m2 : float
        I = I_yy = I_zz about the CG, int m (s - s_cg)^2 ds (no section rotary inertia).
    inertia_roll_kg_m2 : float
        I_x = int i_x ds.
    bending_omega_rad_s, bending_frequency_hz, bending_generalized_mass_kg : ndarray (n,)
        omega_i, omega_i / 2 pi, M_i = int m phi_i^2 ds (eq. 6).
    torsion_omega_rad_s, torsion_frequency_hz, torsion_generalized_inertia_kg_m2 : ndarray (nt,)
        psi_j, psi_j / 2 pi, J_j = int i_x theta_j^2 ds (eq. 8).
    nodes_m : ndarray (n_elements + 1,)
        Mesh nodes.
    quadrature_s_m, quadrature_weights_m : ndarray (k,)
        Gauss points (4 per element) and weights: int f ds = sum w f(s_q), exact for piecewise
        polynomials of degree <= 7 between nodes.
    phi_q, dphi_q : ndarray (n, k)
        Bending modes and slopes d(phi)/ds [1/m] at the Gauss points.
    theta_q : ndarray (nt, k)
        Torsion modes at the Gauss points.
    mass_per_length_q : ndarray (k,)
        m(s_q) [kg/m].
    at_fin : StationModes
        Values, slopes and twists at the vehicle's fin station (fin control loads).
    """

    def __init__(self, *, vehicle, mesh: _Mesh, stiffness_scale, bending_dofs, bending_omega_rad_s, torsion_dofs, torsion_omega_rad_s):
        self.vehicle = vehicle
        self._mesh = mesh
        self.n_elements = mesh.n_elements
        self.stiffness_scale = stiffness_scale
        self._bending_dofs = _readonly(bending_dofs)  # (n, n_dof)
        self._torsion_dofs = _readonly(torsion_dofs)  # (nt, ne + 1)
        self.n_bending = self._bending_dofs.shape[0]
        self.n_torsion = self._torsion_dofs.shape[0]
        self.mass_kg = mesh.mass_kg
        self.cg_station_m = mesh.cg_station_m
        self.inertia_pitch_kg_m2 = mesh.inertia_pitch_kg_m2
        self.inertia_roll_kg_m2 = mesh.inertia_roll_kg_m2
        self.nodes_m = _readonly(mesh.nodes_m)

        self.bending_omega_rad_s = _readonly(bending_omega_rad_s)
        self.bending_frequency_hz = _readonly(self.bending_omega_rad_s / (2.0 * math.pi))
        self.torsion_omega_rad_s = _readonly(torsion_omega_rad_s)
        self.torsion_frequency_hz = _readonly(self.torsion_omega_rad_s / (2.0 * math.pi))

        ne, k = mesh.n_elements, 4 * mesh.n_elements
        self.quadrature_s_m = _readonly(mesh.s_q.reshape(k))
        self.quadrature_weights_m = _readonly(mesh.w_q.reshape(k))
        self.mass_per_length_q = _readonly(mesh.mass_per_length_q.reshape(k))
        element_dofs = self._bending_dofs[:, _bending_dofs(ne)]  # (n, ne, 4)
        self.phi_q = _readonly(np.einsum("ega,nea->neg", mesh.N, element_dofs).reshape(self.n_bending, k))
        self.dphi_q = _readonly(np.einsum("ega,nea->neg", mesh.dN, element_dofs).reshape(self.n_bending, k))
        xi = _GAUSS_POINTS_01
        left, right = self._torsion_dofs[:, :-1], self._torsion_dofs[:, 1:]
        theta = left[:, :, None] * (1.0 - xi)[None, None, :] + right[:, :, None] * xi[None, None, :]
        self.theta_q = _readonly(theta.reshape(self.n_torsion, k))

        weights = self.quadrature_weights_m
        self.bending_generalized_mass_kg = _readonly((self.phi_q**2 * self.mass_per_length_q * weights).sum(axis=1))
        torsional_inertia_q = mesh.torsional_inertia_q.reshape(k)
        self.torsion_generalized_inertia_kg_m2 = _readonly((self.theta_q**2 * torsional_inertia_q * weights).sum(axis=1))
        self._mass_ahead_q = mesh.mass_ahead_q.reshape(k)

        self.at_fin = self.station_modes(vehicle.fin_station_m)
        self._part_cache = {}

    def __repr__(self) -> str:
        return (
            f"ModalModel(vehicle={self.vehicle.name!r}, n_elements={self.n_elements}, "
            f"bending_hz={np.round(self.bending_frequency_hz, 3).tolist()}, "
            f"torsion_hz={np.round(self.torsion_frequency_hz, 3).tolist()})"
        )

    # -- evaluation -----------------------------------------------------------------------------

    def _stations(self, s_m) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        length = self.vehicle.length_m
        tolerance = 1e-9 * length
        bad = ~((s >= -tolerance) & (s <= length + tolerance))
        if np.any(bad):
            raise InputError(f"station {float(s[bad][0])!r} m: outside [0, {length:g}] m")
        return np.clip(s.ravel(), 0.0, length)

    def bending_at(self, s_m):
        """Bending modes and slopes at stations, from the Hermite interpolation.

        Parameters
        ----------
        s_m : float or array_like
            Stations [m] in [0, L].

        Returns
        -------
        phi, dphi_ds : numpy.ndarray, each (n, len(s))
            phi_i(s) [-] and d(phi_i)/ds [1/m].
        """
        s = self._stations(s_m)
        element, xi = self._mesh.locate(s)
        values, slopes, _ = _hermite(xi, self._mesh.h_m[element])
        element_dofs = self._bending_dofs[:, _bending_dofs(self.n_elements)[element]]  # (n, len, 4)
        phi = np.einsum("ka,nka->nk", values, element_dofs)
        dphi = np.einsum("ka,nka->nk", slopes, element_dofs)
        return phi, dphi

    def bending_curvature_at(self, s_m) -> np.ndarray:
        """Bending mode curvatures d^2(phi_i)/ds^2 [1/m^2] at stations, shape (n, len(s)).

        From the Hermite interpolation (piecewise linear between nodes; at a node the value of
        the element to its right, of the last element at s = L). Used by the mode-displacement
        bending moment ``-EI sum phi_i'' zeta_i`` (:mod:`flexvehicle.loads`).
        """
        s = self._stations(s_m)
        element, xi = self._mesh.locate(s)
        _, _, curvatures = _hermite(xi, self._mesh.h_m[element])
        element_dofs = self._bending_dofs[:, _bending_dofs(self.n_elements)[element]]
        return np.einsum("ka,nka->nk", curvatures, element_dofs)

    def torsion_slope_at(self, s_m) -> np.ndarray:
        """Torsion mode slopes d(theta_j)/ds [1/m] at stations, shape (nt, len(s)) (linear elements:
        constant in an element; at a node the element to its right)."""
        s = self._stations(s_m)
        element, _ = self._mesh.locate(s)
        left = self._torsion_dofs[:, element]
        right = self._torsion_dofs[:, element + 1]
        return (right - left) / self._mesh.h_m[element]

    def torsion_at(self, s_m) -> np.ndarray:
        """Torsion modes theta_j(s) [-] at stations [m] in [0, L], shape (nt, len(s))."""
        s = self._stations(s_m)
        element, xi = self._mesh.locate(s)
        left = self._torsion_dofs[:, element]
        right = self._torsion_dofs[:, element + 1]
        return left * (1.0 - xi) + right * xi

    def station_modes(self, station_m: float) -> StationModes:
        """Values, slopes and twists of the modes at one station."""
        phi, dphi = self.bending_at(station_m)
        theta = self.torsion_at(station_m)
        return StationModes(float(station_m), _readonly(phi[:, 0]), _readonly(dphi[:, 0]), _readonly(theta[:, 0]))

    # -- derived models and integrals -------------------------------------------------------------

    def truncated(self, n_bending: int, n_torsion: int) -> "ModalModel":
        """The same analysis with only the first ``n_bending`` and ``n_torsion`` modes."""
        n_bending = _check_count(n_bending, "n_bending", self.n_bending)
        n_torsion = _check_count(n_torsion, "n_torsion", self.n_torsion)
        return ModalModel(
            vehicle=self.vehicle,
            mesh=self._mesh,
            stiffness_scale=self.stiffness_scale,
            bending_dofs=self._bending_dofs[:n_bending],
            bending_omega_rad_s=self.bending_omega_rad_s[:n_bending],
            torsion_dofs=self._torsion_dofs[:n_torsion],
            torsion_omega_rad_s=self.torsion_omega_rad_s[:n_torsion],
        )

    def part_integrals(self, part) -> PartIntegrals:
        """Modal integrals of a lift part's shape g(s) (eq. 37 generalized; cached per part).

        The integrals are exact (4-point Gauss on every piece of [start, end] between mesh
        nodes), also for a part whose ends are not mesh nodes. A ``"point"`` part (a
        concentrated lift slope of unit weight at ``start_m``) gives the values at its station:
        ``phi = phi(s_0)``, ``phi_dphi = phi(s_0) phi'(s_0)^T`` and so on (the Hermite modes are
        continuous with continuous slopes, so the station may be a node).
        """
        cached = self._part_cache.get(part)
        if cached is not None:
            return cached
        if getattr(part, "is_point", False):
            s = self._stations(part.start_m)
            gw = np.ones(1)
        else:
            start = max(part.start_m, 0.0)
            end = min(part.end_m, self.vehicle.length_m)
            inner = self.nodes_m[(self.nodes_m > start) & (self.nodes_m < end)]
            edges = np.concatenate([[start], inner, [end]])
            lengths = np.diff(edges)
            s = (edges[:-1, None] + lengths[:, None] * _GAUSS_POINTS_01[None, :]).ravel()
            weights = (lengths[:, None] * _GAUSS_WEIGHTS_01[None, :]).ravel()
            gw = part.density(s) * weights
        x = self.cg_station_m - s
        phi, dphi = self.bending_at(s)
        result = PartIntegrals(
            x=float((gw * x).sum()),
            xx=float((gw * x * x).sum()),
            phi=_readonly(phi @ gw),
            x_phi=_readonly(phi @ (gw * x)),
            dphi=_readonly(dphi @ gw),
            x_dphi=_readonly(dphi @ (gw * x)),
            phi_phi=_readonly((phi * gw) @ phi.T),
            phi_dphi=_readonly((phi * gw) @ dphi.T),
        )
        self._part_cache[part] = result
        return result

    def geometric_stiffness(self, axial_load_q) -> np.ndarray:
        """Geometric stiffness G_ik = int N(s) phi_i' phi_k' ds of an axial load (SPEC section 4).

        Parameters
        ----------
        axial_load_q : array_like, shape (k,)
            Axial force N(s) [N] at :attr:`quadrature_s_m`, tension positive.

        Returns
        -------
        numpy.ndarray, shape (n, n)
            G [N/m] (symmetric); it adds to the modal stiffness, so compression softens.
        """
        load = np.asarray(axial_load_q, dtype=float)
        if load.shape != self.quadrature_s_m.shape:
            raise ValueError(f"axial_load_q has shape {load.shape}; expected {self.quadrature_s_m.shape}")
        return (self.dphi_q * (load * self.quadrature_weights_m)) @ self.dphi_q.T

    def unit_axial_load(self, station_m: float) -> np.ndarray:
        """Axial force N(s_q) [N per N] of a unit forward (+x body) force at ``station_m``.

        d'Alembert equilibrium of the part ahead of a cut: the force, balanced by the axial
        inertia m(s) a_x of the whole vehicle, gives N(s) = H(s - station) - m_ahead(s) / m
        (tension positive). A thrust T at the nozzle gives T N(s) (compression); the axial
        aerodynamic force Fx = -qbar S CA at s_D gives Fx N(s). Exact at the Gauss points when
        the station is a mesh node (the vehicle's own stations are).
        """
        station = float(self._stations(station_m)[0])
        ahead = (self.quadrature_s_m > station).astype(float)
        return _readonly(ahead - self._mass_ahead_q / self.mass_kg)
