"""``flexvehicle modes``: free-free modal analysis of a vehicle (SPEC section 3).

Prints the bending and torsion frequencies with their generalized masses and the mass
properties, and writes into the output folder (default ``results/modes``):

- ``bending_modes.csv``, ``torsion_modes.csv``: frequency, circular frequency and generalized
  mass (inertia) of every mode,
- ``mode_shapes.csv``: phi_i, dphi_i/ds and theta_j at the mesh nodes,
- ``properties.csv``: m, EI, GJ, i_x (vehicle data, without the stiffness scale) and the
  lift-part shapes along the body,
- ``mode_shapes.png``, ``properties.png`` (the paper's Fig. 3),
- ``summary.json``: the object that ``--json`` prints.
"""

from __future__ import annotations

import json
import re
import sys

COMMAND = "modes"
HELP = "free-free bending and torsion modes, generalized masses and mass properties of a vehicle"
ORDER = 20


def register(parser) -> None:
    """Add the arguments of ``flexvehicle modes``."""
    parser.add_argument("--vehicle", metavar="FILE", help="vehicle JSON file (default: the embedded vehicle A)")
    parser.add_argument("--modes", type=int, default=6, metavar="N",
                        help="elastic bending modes to report (default 6: more than the 3 per plane that "
                             "simulate, stability and ase fly with, to show the spectrum)")
    parser.add_argument(
        "--torsion-modes", type=int, default=3, metavar="N", help="elastic torsion modes (default 3)"
    )
    parser.add_argument("--elements", type=int, default=200, metavar="N",
                        help="finite elements, 10..1000 (default 200)")
    parser.add_argument(
        "--stiffness-scale", type=float, default=1.0, metavar="X", help="factor on EI and GJ (default 1.0)"
    )
    parser.add_argument("--out", default="results/modes", metavar="DIR", help="output folder (default results/modes)")
    from ._options import add_json_option

    add_json_option(parser)
    parser.set_defaults(handler=run)


def summary(model) -> dict:
    """The JSON summary of a modal analysis (SI units, named in ``units``)."""
    return {
        "vehicle": model.vehicle.name,
        "n_elements": model.n_elements,
        "stiffness_scale": model.stiffness_scale,
        "mass": model.mass_kg,
        "cg_station": model.cg_station_m,
        "inertia_pitch": model.inertia_pitch_kg_m2,
        "inertia_roll": model.inertia_roll_kg_m2,
        "bending_hz": model.bending_frequency_hz.tolist(),
        "torsion_hz": model.torsion_frequency_hz.tolist(),
        "bending_generalized_mass": model.bending_generalized_mass_kg.tolist(),
        "torsion_generalized_inertia": model.torsion_generalized_inertia_kg_m2.tolist(),
        "units": {
            "mass": "kg",
            "cg_station": "m from the nose",
            "inertia_pitch": "kg m^2 about the CG",
            "inertia_roll": "kg m^2",
            "bending_hz": "Hz",
            "torsion_hz": "Hz",
            "bending_generalized_mass": "kg (unit nose deflection)",
            "torsion_generalized_inertia": "kg m^2 (unit nose twist)",
        },
    }


def _column_name(text: str) -> str:
    return re.sub(r"[^0-9A-Za-z_]+", "_", text).strip("_") or "part"


def _write_tables(model, folder) -> None:
    import numpy as np

    from ..plots.modes import property_stations
    from ..results import write_csv

    for kind, omega, generalized, unit in (
        ("bending", model.bending_omega_rad_s, model.bending_generalized_mass_kg, "kg"),
        ("torsion", model.torsion_omega_rad_s, model.torsion_generalized_inertia_kg_m2, "kg m^2"),
    ):
        name = "generalized_mass" if kind == "bending" else "generalized_inertia"
        table = np.zeros(len(omega), dtype=[("mode", "i8"), ("frequency", "f8"), ("omega", "f8"), (name, "f8")])
        table["mode"] = np.arange(1, len(omega) + 1)
        table["frequency"] = omega / (2.0 * np.pi)
        table["omega"] = omega
        table[name] = generalized
        write_csv(folder / f"{kind}_modes.csv", table, {"frequency": "Hz", "omega": "rad/s", name: unit})

    stations = model.nodes_m
    phi, dphi = model.bending_at(stations)
    theta = model.torsion_at(stations)
    fields = [("station", "f8")]
    fields += [(f"phi_{i + 1}", "f8") for i in range(model.n_bending)]
    fields += [(f"dphi_ds_{i + 1}", "f8") for i in range(model.n_bending)]
    fields += [(f"theta_{j + 1}", "f8") for j in range(model.n_torsion)]
    table = np.zeros(len(stations), dtype=fields)
    table["station"] = stations
    units = {"station": "m"}
    for i in range(model.n_bending):
        table[f"phi_{i + 1}"] = phi[i]
        table[f"dphi_ds_{i + 1}"] = dphi[i]
        units[f"dphi_ds_{i + 1}"] = "1/m"
    for j in range(model.n_torsion):
        table[f"theta_{j + 1}"] = theta[j]
    write_csv(folder / "mode_shapes.csv", table, units)

    vehicle = model.vehicle
    stations = property_stations(vehicle)
    part_columns = []
    for part in vehicle.lift_parts:
        column = f"lift_shape_{_column_name(part.name)}"
        while column in part_columns:
            column += "_"
        part_columns.append(column)
    fields = [(name, "f8") for name in ("station", "mass_per_length", "bending_stiffness", "torsional_stiffness", "torsional_inertia")]
    fields += [(column, "f8") for column in part_columns]
    table = np.zeros(len(stations), dtype=fields)
    table["station"] = stations
    table["mass_per_length"] = vehicle.mass_per_length(stations)
    table["bending_stiffness"] = vehicle.bending_stiffness(stations)
    table["torsional_stiffness"] = vehicle.torsional_stiffness(stations)
    table["torsional_inertia"] = vehicle.torsional_inertia(stations)
    units = {
        "station": "m",
        "mass_per_length": "kg/m",
        "bending_stiffness": "N m^2",
        "torsional_stiffness": "N m^2",
        "torsional_inertia": "kg m",
    }
    for part, column in zip(vehicle.lift_parts, part_columns):
        table[column] = part.density(stations)
        units[column] = "1/m"
    write_csv(folder / "properties.csv", table, units)


def _format_table(model, out_dir: str) -> str:
    lines = [
        f"{model.vehicle.name}: free-free modes, {model.n_elements} elements, stiffness scale {model.stiffness_scale:g}",
        f"  mass                 {model.mass_kg:12.3f} kg",
        f"  CG station           {model.cg_station_m:12.4f} m from the nose",
        f"  I (pitch, yaw, CG)   {model.inertia_pitch_kg_m2:12.2f} kg m^2",
        f"  I_x (roll)           {model.inertia_roll_kg_m2:12.4f} kg m^2",
        "",
        "  bending  frequency [Hz]  omega [rad/s]  generalized mass [kg]",
    ]
    for index in range(model.n_bending):
        lines.append(
            f"  {index + 1:7d}  {model.bending_frequency_hz[index]:14.3f}  {model.bending_omega_rad_s[index]:13.2f}"
            f"  {model.bending_generalized_mass_kg[index]:21.4f}"
        )
    lines.append("  torsion  frequency [Hz]  omega [rad/s]  generalized inertia [kg m^2]")
    for index in range(model.n_torsion):
        lines.append(
            f"  {index + 1:7d}  {model.torsion_frequency_hz[index]:14.3f}  {model.torsion_omega_rad_s[index]:13.2f}"
            f"  {model.torsion_generalized_inertia_kg_m2[index]:28.5f}"
        )
    lines += ["", f"  written to {out_dir}: bending_modes.csv, torsion_modes.csv, mode_shapes.csv,",
              "  properties.csv, mode_shapes.png, properties.png, summary.json"]
    return "\n".join(lines)


def run(args) -> int:
    """Handler of ``flexvehicle modes``; returns the exit code."""
    from ..output import atomic_output_dir
    from ..plots.modes import plot_distributed_properties, plot_mode_shapes
    from ..structure import modal_analysis
    from ..vehicle import load_vehicle, vehicle_a

    from ..structure import MAX_ELEMENTS, MIN_ELEMENTS
    from ._options import option_error

    for flag, value, smallest in (
        ("--modes", args.modes, 0),
        ("--torsion-modes", args.torsion_modes, 0),
    ):
        if value < smallest:
            raise option_error(flag, value, f"must be >= {smallest}")
    if not MIN_ELEMENTS <= args.elements <= MAX_ELEMENTS:
        raise option_error("--elements", args.elements, f"must be within {MIN_ELEMENTS}..{MAX_ELEMENTS}")
    vehicle = load_vehicle(args.vehicle) if args.vehicle else vehicle_a()
    model = modal_analysis(
        vehicle,
        n_bending=args.modes,
        n_torsion=args.torsion_modes,
        n_elements=args.elements,
        stiffness_scale=args.stiffness_scale,
    )
    from ..plots import captioned
    from ..provenance import caption, provenance

    record = provenance("flexvehicle modes", args, vehicle)
    result = {"provenance": record, **summary(model)}
    with atomic_output_dir(args.out, replace_all=True) as folder, \
            captioned(caption(record, ("--modes", "--torsion-modes", "--elements", "--stiffness-scale"))):
        _write_tables(model, folder)
        plot_mode_shapes(model, folder / "mode_shapes.png")
        plot_distributed_properties(vehicle, folder / "properties.png")
        (folder / "summary.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(_format_table(model, args.out))
    return 0
