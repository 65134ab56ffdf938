"""Figures of the modal analysis: mode shapes, and the distributed properties (paper Fig. 3)."""

from __future__ import annotations

import numpy as np

from . import new_figure, save_figure


def property_stations(vehicle, n_points: int = 1001) -> np.ndarray:
    """Stations [m] for drawing the distributed data: an even grid plus both sides of every
    breakpoint, so that steps of piecewise-constant data show as vertical jumps."""
    length = vehicle.length_m
    offset = 1e-7 * length
    breakpoints = vehicle.breakpoints()
    stations = np.concatenate(
        [np.linspace(0.0, length, n_points), breakpoints, breakpoints - offset, breakpoints + offset]
    )
    return np.unique(np.clip(stations, 0.0, length))


def plot_mode_shapes(model, path, n_points: int = 501) -> None:
    """Bending modes phi_i(s) and torsion modes theta_j(s) (unit nose value) against the station.

    Parameters
    ----------
    model : flexvehicle.structure.ModalModel
    path : path
        PNG file to write.
    n_points : int
        Stations per curve (the mesh nodes are added).
    """
    vehicle = model.vehicle
    stations = np.unique(np.concatenate([np.linspace(0.0, vehicle.length_m, n_points), model.nodes_m]))
    fig, axes = new_figure(2, 1, width_in=7.5, height_in=6.5, sharex=True)
    bending_ax, torsion_ax = axes[0, 0], axes[1, 0]
    if model.n_bending:
        phi, _ = model.bending_at(stations)
        for index in range(model.n_bending):
            bending_ax.plot(
                stations, phi[index], label=f"{index + 1}: {model.bending_frequency_hz[index]:.2f} Hz"
            )
    bending_ax.set_ylabel("bending mode phi [-]")
    bending_ax.set_title(f"{vehicle.name}: free-free modes (unit nose value), {model.n_elements} elements")
    if model.n_torsion:
        theta = model.torsion_at(stations)
        for index in range(model.n_torsion):
            torsion_ax.plot(
                stations, theta[index], label=f"{index + 1}: {model.torsion_frequency_hz[index]:.2f} Hz"
            )
    torsion_ax.set_ylabel("torsion mode theta [-]")
    torsion_ax.set_xlabel("station s from the nose [m]")
    for ax in (bending_ax, torsion_ax):
        ax.axvline(model.cg_station_m, color="0.4", linestyle=":", linewidth=1.0,
                   label=f"CG, s = {model.cg_station_m:.3f} m")
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.legend(fontsize=8, ncol=2)
    save_figure(fig, path)


def plot_distributed_properties(vehicle, path, n_points: int = 1001) -> None:
    """The paper's Fig. 3: m(s), EI(s), GJ(s), i_x(s) and the lift-slope part shapes g_p(s).

    The lift-slope panel shows the unit-integral part shapes; the weights that combine them
    into c_na(s) depend on the Mach number and come from the aerodynamic model.
    """
    stations = property_stations(vehicle, n_points)
    panels = [
        (vehicle.mass_per_length(stations), "m [kg/m]"),
        (vehicle.bending_stiffness(stations), "EI [N m^2]"),
        (vehicle.torsional_stiffness(stations), "GJ [N m^2]"),
        (vehicle.torsional_inertia(stations), "i_x [kg m]"),
    ]
    fig, axes = new_figure(5, 1, width_in=7.5, height_in=10.0, sharex=True)
    for ax, (values, label) in zip(axes[:4, 0], panels):
        ax.plot(stations, values, color="C0")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0, top=1.12 * float(np.max(values)))
    lift_ax = axes[4, 0]
    for part in vehicle.lift_parts:
        kind = "free" if part.fixed_fraction is None else f"fixed {part.fixed_fraction:g}"
        lift_ax.plot(stations, part.density(stations), label=f"{part.name} ({part.shape}, {kind})")
    lift_ax.set_ylabel("lift shape g [1/m]")
    lift_ax.set_xlabel("station s from the nose [m]")
    axes[0, 0].set_title(f"{vehicle.name}: distributed properties")
    for row, ax in enumerate(axes[:, 0]):
        for station, style, name in (
            (vehicle.fin_station_m, "--", "fins"),
            (vehicle.nozzle_station_m, "-.", "nozzle"),
        ):
            ax.axvline(station, color="0.5", linestyle=style, linewidth=0.8,
                       label=f"{name}, s = {station:.3f} m" if row in (0, 4) else None)
    axes[0, 0].legend(fontsize=8, loc="upper left")
    lift_ax.legend(fontsize=8)
    save_figure(fig, path)
