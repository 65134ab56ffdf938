"""``flexvehicle stability``: divergence dynamic pressure three ways, the paper's Table 9.

Prints the Table 9 comparison at one Mach number (the paper's published values 1.149e6 Elyada,
1.087e6 Haddadpour, 1.013e6 paper, and ours by the quasi-static, eigenvalue and time-domain
methods, with the one-mode, single-plane and paper-diagonal variants), and writes into the output
folder (default ``results/stability``):

- ``summary.json``: the object that ``--json`` prints,
- ``table9.txt``: the printed table,
- ``effective_static_margin.csv`` / ``.png``: SM_eff of both planes and the stiffnesses against qbar,
- ``divergence_boundary.csv`` / ``.png``: qbar_D against Mach (quasi-static and eigenvalue methods,
  computed in parallel), with scenario A's rigid flight path (``flight_path.csv``) overlaid,
- ``eigenvalues.csv`` / ``.png``: eigenvalues of the speed-held system against qbar (with the
  eigenvalue method).

Progress goes to standard error; ``--json`` prints only JSON to standard output.
"""

from __future__ import annotations

import json
import math
import sys

COMMAND = "stability"
HELP = "aeroelastic divergence dynamic pressure (quasi-static, eigenvalue, time domain): the paper's Table 9"
ORDER = 40

#: The options a figure's caption and the table header show (summary.json records them all).
CAPTION_OPTIONS = ("--mach", "--altitude", "--modes", "--torsion-modes", "--thrust", "--stiffness-scale")

_METHOD_NAMES = {
    "quasi-static": "quasi_static", "quasi_static": "quasi_static", "qs": "quasi_static",
    "eigen": "eigen", "eigenvalue": "eigen", "eigenvalues": "eigen",
    "time": "time_domain", "time-domain": "time_domain", "time_domain": "time_domain",
}


def register(parser) -> None:
    """Add the arguments of ``flexvehicle stability``."""
    parser.add_argument("--vehicle", metavar="FILE", help="vehicle JSON file (default: the embedded vehicle A)")
    parser.add_argument("--mach", type=float, default=3.3, metavar="M",
                        help="Mach number (default 3.3: the published Table 9 case; ase's default is scenario A's 3.0)")
    parser.add_argument("--altitude", type=float, default=1000.0, metavar="M",
                        help="altitude [m]: US 1976 speed of sound, V = M a(h) (default 1000, scenario A's, "
                             "as in ase; q_div itself does not depend on it)")
    parser.add_argument("--modes", type=int, default=3, metavar="N", help="bending modes per plane (default 3)")
    parser.add_argument("--torsion-modes", type=int, default=1, metavar="N", help="torsion modes (default 1)")
    parser.add_argument("--thrust", type=float, default=0.0, metavar="N",
                        help="thrust [N]; the axial-load terms are on only when it is > 0 (default 0)")
    parser.add_argument("--stiffness-scale", type=float, default=1.0, metavar="X", help="factor on EI and GJ (default 1)")
    parser.add_argument("--methods", default="quasi-static,eigen,time", metavar="LIST",
                        help="comma-separated subset of quasi-static, eigen, time (default all three)")
    parser.add_argument("--mach-range", default="1.5,4.5", metavar="LO,HI",
                        help="Mach range of the divergence boundary (default 1.5,4.5)")
    parser.add_argument("--mach-points", type=int, default=21, metavar="N",
                        help="Mach numbers of the divergence boundary (default 21)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local processes for the boundary sweep (default: one per core; 1 = serial)")
    parser.add_argument("--no-flight-path", action="store_true",
                        help="do not simulate scenario A's rigid flight path for the boundary plot")
    parser.add_argument("--burned-fraction", type=float, default=None, metavar="F",
                        help="analyse the vehicle with this fraction of its propellant burned, 0..1 (vehicle A: "
                             "its propellant variant; default: the vehicle as given, constant mass)")
    parser.add_argument("--out", default="results/stability", metavar="DIR",
                        help="output folder (default results/stability)")
    from ._options import add_json_option

    add_json_option(parser)
    parser.set_defaults(handler=run)


def parse_methods(text: str) -> tuple:
    """Method names of ``--methods`` -> internal names (quasi_static, eigen, time_domain)."""
    from ..errors import InputError

    methods = []
    for item in (part.strip().lower() for part in str(text).split(",")):
        if not item:
            continue
        if item not in _METHOD_NAMES:
            raise InputError(f"--methods {text}: {item!r} is not one of quasi-static, eigen, time")
        if _METHOD_NAMES[item] not in methods:
            methods.append(_METHOD_NAMES[item])
    if not methods:
        raise InputError(f"--methods {text!r}: must name at least one of quasi-static, eigen, time")
    return tuple(methods)


def parse_mach_range(text: str, points: int) -> list:
    """``--mach-range LO,HI`` and ``--mach-points N`` -> the Mach numbers."""
    import numpy as np

    from ..errors import InputError

    try:
        low, high = (float(part) for part in str(text).split(","))
    except ValueError:
        raise InputError(f"--mach-range {text}: must be LO,HI (two numbers)") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low < high):
        raise InputError(f"--mach-range {text}: must have 0 < LO < HI")
    if not 2 <= points <= 1000:
        from ._options import option_error

        raise option_error("--mach-points", points, "must be within 2..1000")
    return np.linspace(low, high, points).tolist()


def _check_arguments(args) -> None:
    from ._options import option_error

    checks = [
        ("--mach", math.isfinite(args.mach) and args.mach > 0.0, "must be > 0"),
        ("--altitude", math.isfinite(args.altitude) and 0.0 <= args.altitude <= 86000.0, "must be within 0..86000 m"),
        ("--modes", 1 <= args.modes <= 20, "must be within 1..20"),
        ("--torsion-modes", 0 <= args.torsion_modes <= 10, "must be within 0..10"),
        ("--thrust", math.isfinite(args.thrust) and args.thrust >= 0.0, "must be >= 0"),
        ("--stiffness-scale", math.isfinite(args.stiffness_scale) and args.stiffness_scale > 0.0, "must be > 0"),
        ("--workers", args.workers is None or args.workers >= 1, "must be >= 1"),
        ("--burned-fraction", args.burned_fraction is None
         or (math.isfinite(args.burned_fraction) and 0.0 <= args.burned_fraction <= 1.0), "must be within 0..1"),
    ]
    for flag, ok, reason in checks:
        if not ok:
            raise option_error(flag, getattr(args, flag[2:].replace("-", "_")), reason)


def _flight_path(vehicle_file, progress_enabled=True):
    """Scenario A's rigid flight (Mach, qbar) or None with the reason."""
    from dataclasses import replace

    from ..dynamics import ModelOptions
    from ..errors import InputError
    from ..progress import ProgressBar

    try:
        from ..simulate import scenario_a, simulate
    except ImportError as error:  # the thrust module may be missing in a partial checkout
        return None, f"flight path skipped: {error}"
    scenario = replace(scenario_a(), vehicle_file=vehicle_file)
    bar = ProgressBar(scenario.duration_s, "scenario A (rigid)", enabled=progress_enabled)
    try:
        run = simulate(scenario, ModelOptions(elastic=False), step_s=1e-3, progress=bar)
    except (InputError, ImportError) as error:
        return None, f"flight path skipped: {error}"
    finally:
        bar.close()
    return run, ""


def run(args) -> int:
    """Handler of ``flexvehicle stability``; returns the exit code."""
    import numpy as np

    from ..dynamics import ModelOptions, build_model
    from ..output import atomic_output_dir
    from ..plots import captioned
    from ..plots.stability import plot_divergence_boundary, plot_effective_static_margin, plot_eigenvalues
    from ..progress import ProgressBar
    from ..provenance import caption, header_lines, provenance
    from ..results import write_csv
    from ..stability import (
        OperatingPoint,
        StabilityCase,
        analysis_options,
        effective_static_margin,
        eigenvalues_along,
        sweep,
        table9,
    )
    from ..vehicle import load_vehicle, vehicle_a

    _check_arguments(args)
    methods = parse_methods(args.methods)
    machs = parse_mach_range(args.mach_range, args.mach_points)
    vehicle = load_vehicle(args.vehicle) if args.vehicle else vehicle_a()
    if args.burned_fraction is not None:
        from ..vehicle import vehicle_a_propellant

        vehicle = (vehicle if args.vehicle else vehicle_a_propellant()).at_burned_fraction(args.burned_fraction)
    base_options = ModelOptions(n_bending_modes=args.modes, n_torsion_modes=args.torsion_modes,
                                stiffness_scale=args.stiffness_scale)
    options = analysis_options(base_options, args.thrust)
    OperatingPoint(args.mach, 0.0, args.thrust, args.altitude)  # validates the point

    stages = ("quasi_static" in methods) + ("eigen" in methods) + 8 * ("time_domain" in methods)
    bar = ProgressBar(stages, "table 9", enabled=True)
    result = table9(vehicle, None, mach=args.mach, altitude_m=args.altitude, thrust_n=args.thrust,
                    options=base_options, methods=methods, progress=bar)
    bar.close()
    model = build_model(vehicle, None, options)

    # SM_eff against qbar, up to beyond the single-plane divergence
    candidates = [value for value in (result.q_div.get("single_plane"), result.q_div.get("quasi_static"),
                                      result.q_div.get("eigen")) if value is not None and math.isfinite(value) and value > 0]
    q_top = 1.25 * max(candidates) if candidates else 3.0e6
    q_values = np.linspace(0.0, q_top, 201)
    curves = effective_static_margin(model, args.mach, q_values, args.thrust)

    # divergence boundary against Mach (in parallel)
    boundary_methods = tuple(m for m in ("quasi_static", "eigen") if m in methods) or ("quasi_static",)
    case = StabilityCase(altitude_m=args.altitude, thrust_n=args.thrust, n_bending_modes=args.modes,
                         n_torsion_modes=args.torsion_modes, stiffness_scale=args.stiffness_scale,
                         vehicle_file=args.vehicle, methods=boundary_methods, burned_fraction=args.burned_fraction)
    boundary = sweep(case, {"mach": machs}, workers=args.workers, progress=True, label="divergence boundary")
    flight, flight_note = (None, "flight path skipped (--no-flight-path)") if args.no_flight_path \
        else _flight_path(args.vehicle)
    if flight_note:
        print(f"flexvehicle stability: {flight_note}", file=sys.stderr)

    # eigenvalues against qbar
    eigen_q = eigenvalues = None
    if "eigen" in methods:
        q_eig = result.q_div.get("eigen")
        q_end = 1.3 * q_eig if q_eig is not None and math.isfinite(q_eig) and q_eig > 0 else q_top
        eigen_q = np.linspace(0.02 * q_end, q_end, 66)
        eigenvalues = eigenvalues_along(model, OperatingPoint(args.mach, 1.0, args.thrust, args.altitude), eigen_q)

    summary = result.to_dict()
    summary["burned_fraction"] = args.burned_fraction
    summary["divergence_boundary"] = {
        "mach": machs,
        **{f"q_div_{m}": [v if math.isfinite(v) else None for v in boundary.column(f"q_div_{m}").tolist()]
           for m in boundary_methods},
    }
    summary["units"]["divergence_boundary"] = "Pa (mach: 1)"
    record = provenance("flexvehicle stability", args, vehicle)
    summary = {"provenance": record, **summary}

    with atomic_output_dir(args.out, replace_all=True) as folder, captioned(caption(record, CAPTION_OPTIONS)):
        (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        (folder / "table9.txt").write_text(header_lines(record, CAPTION_OPTIONS) + result.format() + "\n",
                                           encoding="utf-8")
        sm_table = np.zeros(len(q_values), dtype=[(name, "f8") for name in curves])
        for name in curves:
            sm_table[name] = curves[name]
        write_csv(folder / "effective_static_margin.csv", sm_table, {
            "dynamic_pressure": "Pa", "static_margin_pitch": "calibres", "static_margin_yaw": "calibres",
            "pitch_stiffness": "1/rad", "coupled_stiffness": "1/rad", "modal_stiffness_min": "1/s^2"})
        plot_effective_static_margin(curves, folder / "effective_static_margin.png", args.mach,
                                     result.q_div.get("quasi_static"), result.q_div.get("single_plane"))
        boundary.write_csv(folder / "divergence_boundary.csv")
        flight_mach = flight_q = None
        if flight is not None:
            flight_mach, flight_q = flight.table["mach"], flight.table["dynamic_pressure"]
            path_table = np.zeros(len(flight_mach), dtype=[("time", "f8"), ("mach", "f8"), ("dynamic_pressure", "f8")])
            path_table["time"] = flight.table["time"]
            path_table["mach"] = flight_mach
            path_table["dynamic_pressure"] = flight_q
            write_csv(folder / "flight_path.csv", path_table, {"time": "s", "mach": "1", "dynamic_pressure": "Pa"})
        labels = {"quasi_static": "quasi-static (coupled)", "eigen": "eigenvalues (speed held)"}
        plot_divergence_boundary(machs, {labels[m]: boundary.column(f"q_div_{m}") for m in boundary_methods},
                                 folder / "divergence_boundary.png", flight_mach, flight_q,
                                 lost_mach=result.rigid_coupled_stability_lost_mach)
        if eigenvalues is not None:
            size = eigenvalues.shape[1]
            dtype = [("dynamic_pressure", "f8")] + [(f"{part}_{k + 1}", "f8") for k in range(size) for part in ("real", "imag")]
            eig_table = np.zeros(len(eigen_q), dtype=dtype)
            eig_table["dynamic_pressure"] = eigen_q
            units = {"dynamic_pressure": "Pa"}
            for k in range(size):
                eig_table[f"real_{k + 1}"] = eigenvalues[:, k].real
                eig_table[f"imag_{k + 1}"] = eigenvalues[:, k].imag
                units[f"real_{k + 1}"] = units[f"imag_{k + 1}"] = "1/s"
            write_csv(folder / "eigenvalues.csv", eig_table, units)
            plot_eigenvalues(eigen_q, eigenvalues, folder / "eigenvalues.png", args.mach, result.q_div.get("eigen"))

    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(result.format())
        print(f"  written to {args.out}: summary.json, table9.txt, effective_static_margin.csv/.png, "
              f"divergence_boundary.csv/.png{', flight_path.csv' if flight is not None else ''}"
              f"{', eigenvalues.csv/.png' if eigenvalues is not None else ''}")
    return 0
