"""``flexvehicle ase``: closed-loop aeroservoelastic stability of the rate-damping autopilot (SPEC section 10).

At the speed-held operating point of the stability module (Mach, altitude, thrust) the loop of
fin actuator, vehicle (fin inputs, gyro at the IMU station), notch and rate-damping law, sampled
at the autopilot's period with the co-simulation's delays, broken at the pitch actuator input
(:mod:`flexvehicle.stability.servo`). Prints the rigid loop's margins and crossover, each bending
mode's frequency and margins ("undefined" where the loop does not cross), the critical rate gain
with the mode that goes unstable, and the closed-loop eigenvalues; writes into the output folder
(default ``results/ase``):

- ``summary.json``: the object that ``--json`` prints,
- ``loop_response.csv``, ``loop_bode.png``: the loop's frequency response (Bode chart),
- ``nichols.png``: Nichols chart of the full and the rigid-only loop with the requirement regions,
- ``closed_loop_eigenvalues.csv``: z-plane roots at the rate gain with their labels,
- with ``--sweep``: ``window_trajectory.csv``/``.png`` and ``window_grid.csv``/``.png``, the stable
  rate-gain window and the margins along scenario A's flight and over a Mach x altitude grid,
- with ``--export FILE``: the plant and the loop as ``.npz`` or ``.mat``,
- ``station_sweep.csv``, ``mode1_margin_vs_station.png``: mode-1 gain margin and the critical
  gain against the gyro station, with the mode-1 slope shape (``--stations 0`` skips them).

Progress goes to standard error; ``--json`` prints only JSON to standard output.
"""

from __future__ import annotations

import json
import math
import sys

COMMAND = "ase"
HELP = "closed-loop aeroservoelasticity: rate-damping autopilot margins and critical gain (SPEC section 10)"
ORDER = 45

#: The options a figure's caption shows (summary.json records them all).
CAPTION_OPTIONS = ("--mach", "--altitude", "--thrust", "--imu-station", "--rate-gain", "--roll-gain", "--notch",
                   "--sample-period", "--communication-step", "--command-delay", "--loops", "--modes",
                   "--torsion-modes")


def register(parser) -> None:
    """Add the arguments of ``flexvehicle ase``."""
    parser.add_argument("--vehicle", metavar="FILE", help="vehicle JSON file (default: the embedded vehicle A)")
    parser.add_argument("--mach", type=float, default=3.0, metavar="M", help="Mach number (default 3.0, scenario A's)")
    parser.add_argument("--altitude", type=float, default=1000.0, metavar="M",
                        help="altitude [m]: US 1976 density and speed of sound (default 1000)")
    parser.add_argument("--thrust", type=float, default=0.0, metavar="N",
                        help="thrust [N]; the axial-load terms are on only when it is > 0 (default 0)")
    parser.add_argument("--imu-station", type=float, default=None, metavar="S",
                        help="gyro station [m from the nose] (default: the vehicle data's, 2.5 m for vehicle A)")
    parser.add_argument("--rate-gain", type=float, default=0.05, metavar="K",
                        help="pitch and yaw rate gain K [s] = fin rad per rad/s (default 0.05)")
    parser.add_argument("--roll-gain", type=float, default=0.0, metavar="K",
                        help="roll rate gain [s], used with --loops all (default 0)")
    parser.add_argument("--notch", type=float, default=0.0, metavar="HZ",
                        help="notch frequency [Hz] on the pitch and yaw gyro signals (default 0: no notch)")
    parser.add_argument("--notch-zero-damping", type=float, default=0.02, metavar="Z",
                        help="notch numerator damping (default 0.02)")
    parser.add_argument("--notch-pole-damping", type=float, default=0.5, metavar="Z",
                        help="notch denominator damping (default 0.5; depth = zero / pole damping)")
    parser.add_argument("--sample-period", type=float, default=1.0e-3, metavar="S",
                        help="autopilot sample period T [s] (default 1e-3)")
    parser.add_argument("--communication-step", type=float, default=None, metavar="S",
                        help="step over which the vehicle holds the fin positions [s] (default: the sample "
                             "period, as the co-simulation; 0 = continuous connection, no hold)")
    parser.add_argument("--command-delay", type=int, default=0, metavar="N",
                        help="extra whole samples of computational delay z^-N on the commands (default 0)")
    parser.add_argument("--loops", default="pitch", choices=("pitch", "pitch-yaw", "all"),
                        help="closed loops; the pitch loop is the one broken (default pitch)")
    parser.add_argument("--modes", type=int, default=3, metavar="N", help="bending modes per plane (default 3)")
    parser.add_argument("--torsion-modes", type=int, default=1, metavar="N", help="torsion modes (default 1)")
    parser.add_argument("--stations", type=int, default=50, metavar="N",
                        help="gyro stations of the station sweep along the body (default 50; 0 = none)")
    parser.add_argument("--require-rigid", type=float, nargs=2, default=(6.0, 45.0), metavar=("DB", "DEG"),
                        help="rigid-loop gain and phase margin requirements (default 6 dB 45 deg)")
    parser.add_argument("--require-structural", type=float, nargs=2, default=(8.0, 60.0), metavar=("DB", "DEG"),
                        help="bending-mode requirements: gain margin of a gain-stabilized mode, phase margin of a "
                             "phase-stabilized one (default 8 dB 60 deg)")
    parser.add_argument("--attitude-schedule", default=None, metavar="QBAR:GAIN,...",
                        help="outer attitude loop: 4 breakpoints dynamic pressure [Pa]:attitude gain [rad/rad], "
                             "e.g. 4e5:0.5,6e5:1,8e5:2,1e6:3 (default: no outer loop)")
    parser.add_argument("--attitude-washout", type=float, default=2.0, metavar="S",
                        help="washout time constant of the attitude integrators [s] (default 2; 0 = none)")
    parser.add_argument("--divergence", action="store_true",
                        help="also the dynamic pressure at which the closed loop loses stability at this Mach, "
                             "beside the open-loop divergence pressure")
    parser.add_argument("--sweep", action="store_true",
                        help="stable gain window [K_min, K_max] and margins along scenario A's flight and over a "
                             "Mach x altitude grid (window_trajectory.csv/png, window_grid.csv/png)")
    parser.add_argument("--sweep-times", default="0,1,2,3,3.5,4,5,6,7,8,9,10", metavar="LIST",
                        help="times of scenario A's rigid flight for --sweep [s] (default 0,1,...,10)")
    parser.add_argument("--sweep-mach", default="2.5,3,3.5,4", metavar="LIST", help="Mach numbers of the grid")
    parser.add_argument("--sweep-altitude", default="0,1000,3000", metavar="LIST", help="altitudes of the grid [m]")
    parser.add_argument("--export", metavar="FILE", default=None,
                        help="write the plant (fins -> gyro) and the loop (A, B, C, D, sample time, names, units) "
                             "to FILE.npz (numpy) or FILE.mat (MATLAB, scipy.io)")
    parser.add_argument("--out", default="results/ase", metavar="DIR", help="output folder (default results/ase)")
    from ._options import add_json_option

    add_json_option(parser)
    parser.set_defaults(handler=run)


def _check_arguments(args) -> None:
    from ._options import option_error

    checks = [
        ("--mach", math.isfinite(args.mach) and args.mach > 0.0, "must be > 0"),
        ("--altitude", math.isfinite(args.altitude) and 0.0 <= args.altitude <= 86000.0, "must be within 0..86000 m"),
        ("--thrust", math.isfinite(args.thrust) and args.thrust >= 0.0, "must be >= 0"),
        ("--imu-station", args.imu_station is None or math.isfinite(args.imu_station), "must be a finite station"),
        ("--rate-gain", math.isfinite(args.rate_gain) and args.rate_gain >= 0.0, "must be >= 0"),
        ("--roll-gain", math.isfinite(args.roll_gain) and args.roll_gain >= 0.0, "must be >= 0"),
        ("--notch", math.isfinite(args.notch) and args.notch >= 0.0, "must be >= 0 (0 = no notch)"),
        ("--sample-period", math.isfinite(args.sample_period) and args.sample_period > 0.0, "must be > 0"),
        ("--communication-step", args.communication_step is None
         or (math.isfinite(args.communication_step) and args.communication_step >= 0.0), "must be >= 0"),
        ("--command-delay", 0 <= args.command_delay <= 10, "must be within 0..10"),
        ("--modes", 1 <= args.modes <= 6, "must be within 1..6"),
        ("--torsion-modes", 0 <= args.torsion_modes <= 3, "must be within 0..3"),
        ("--stations", 0 <= args.stations <= 1000, "must be within 0..1000"),
        ("--require-rigid", all(math.isfinite(v) and v >= 0.0 for v in args.require_rigid), "must be >= 0"),
        ("--require-structural", all(math.isfinite(v) and v >= 0.0 for v in args.require_structural),
         "must be >= 0"),
    ]
    if args.sweep:  # fail before any work
        for flag in ("--sweep-times", "--sweep-mach", "--sweep-altitude"):
            _numbers(flag, getattr(args, flag[2:].replace("-", "_")))
    _schedule(args.attitude_schedule)
    if args.export is not None and not args.export.lower().endswith((".npz", ".mat")):
        raise option_error("--export", args.export, "must end in .npz or .mat")
    for flag, ok, reason in checks:
        if not ok:
            raise option_error(flag, getattr(args, flag[2:].replace("-", "_")), reason)


def _numbers(flag: str, text: str) -> list:
    from ._options import option_error

    try:
        values = [float(item) for item in text.split(",") if item.strip()]
    except ValueError:
        raise option_error(flag, text, "must be comma-separated numbers") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise option_error(flag, text, "must be comma-separated finite numbers")
    return values


SWEEP_COLUMNS = [("mach", None), ("altitude", "m"), ("dynamic_pressure", "Pa"), ("thrust", "N"), ("k_min", "s"),
                 ("k_max", "s"), ("lower_mode", None), ("upper_mode", None), ("stable_at_gain", None),
                 ("rigid_gain_margin_db", "dB"), ("rigid_phase_margin_deg", "deg"), ("mode1_gain_margin_db", "dB"),
                 ("mode1_phase_margin_deg", "deg"), ("mode1_stabilization", None)]


def _sweep_cells(row) -> list:
    keys = ["mach", "altitude_m", "dynamic_pressure_pa", "thrust_n", "k_min_s", "k_max_s", "lower_mode", "upper_mode",
            "stable_at_gain", "rigid_gain_margin_db", "rigid_phase_margin_deg", "mode1_gain_margin_db",
            "mode1_phase_margin_deg", "mode1_stabilization"]
    cells = []
    for key in keys:
        value = row[key]
        cells.append(("yes" if value else "no") if isinstance(value, bool) else ("" if value is None else value))
    return cells


def format_window(rows, label: str, x, xname: str) -> str:
    """The window table of a sweep."""
    lines = ["", f"  stable gain window {label}:",
             f"  {xname:>8} {'Mach':>6} {'qbar':>9} {'K_min':>9} {'K_max':>9}  bounded by (low / high)   at K"]
    for value, row in zip(x, rows):
        k_min = "none" if not math.isfinite(row["k_min_s"]) else f"{row['k_min_s']:.4g}"
        k_max = "none" if not math.isfinite(row["k_max_s"]) and not math.isfinite(row["k_min_s"]) else (
            "inf" if not math.isfinite(row["k_max_s"]) else f"{row['k_max_s']:.4g}")
        bounds = (f"{row['lower_mode']:>9} / {row['upper_mode']:<12}" if math.isfinite(row["k_min_s"])
                  else f"{'no stable K <= 100 s':<24}")
        lines.append(f"  {value:>8g} {row['mach']:>6.3f} {row['dynamic_pressure_pa'] / 1e3:>7.1f}kPa {k_min:>9} "
                     f"{k_max:>9}  {bounds} "
                     f"{'stable' if row['stable_at_gain'] else 'UNSTABLE'}")
    return "\n".join(lines)


def _schedule(text: str | None) -> dict:
    from ..autopilot import SCHEDULE_POINTS
    from ._options import option_error

    if text is None:
        return {}
    try:
        pairs = [tuple(float(x) for x in item.split(":")) for item in text.split(",") if item.strip()]
    except ValueError:
        raise option_error("--attitude-schedule", text, "must be QBAR:GAIN pairs") from None
    if len(pairs) != SCHEDULE_POINTS or any(len(pair) != 2 for pair in pairs):
        raise option_error("--attitude-schedule", text, f"must be {SCHEDULE_POINTS} QBAR:GAIN pairs")
    return {"schedule_pressure_pa": tuple(p for p, _ in pairs), "attitude_gain": tuple(g for _, g in pairs)}


def _margin_cells(band) -> tuple[str, str, str]:
    """Gain, phase and disk margins of a band as table cells, each with the frequency it is read at."""
    gm = _fmt(band.gain_margin_db, "dB", ".2f")
    if band.gain_margin_db is not None:
        gm += f" @ {band.phase_crossover_hz:.2f} Hz"
    pm = _fmt(band.phase_margin_deg, "deg", ".1f")
    if band.phase_margin_deg is not None:
        pm += f" @ {band.crossover_hz:.2f} Hz"
    disk = "undefined"
    if band.disk_gain_margin_db is not None:
        disk = f"{band.disk_gain_margin_db:.1f} dB / {band.disk_phase_margin_deg:.0f} deg"
    return gm, pm, disk


def _fmt(value, unit: str, digits: str = ".3g") -> str:
    if value is None or not math.isfinite(value):
        return "undefined"
    return f"{value:{digits}} {unit}"


def format_requirements(rows) -> str:
    """The requirements table: each checked margin, its value, the requirement and pass/FAIL."""
    lines = ["", f"  {'requirement':<12} {'stabilized':>10} {'margin':>7} {'value':>12} {'required':>10} {'at':>10}  result"]
    for row in rows:
        unit = row["unit"]
        value = "infinite" if row["value"] is None and row["passed"] else (
            "none" if row["value"] is None else f"{row['value']:.1f} {unit}")
        at = "" if row["frequency_hz"] is None else f"{row['frequency_hz']:.2f} Hz"
        verdict = "pass" if row["passed"] else "FAIL"
        note = f"  ({row['note']})" if row["note"] else ""
        lines.append(f"  {row['band']:<12} {row['stabilization'] or '':>10} {row['margin']:>7} {value:>12} "
                     f"{'>= ' + format(row['required'], 'g') + ' ' + unit:>10} {at:>10}  {verdict}{note}")
    passed = all(row["passed"] for row in rows)
    lines.append(f"  requirements: {'all met' if passed else 'NOT met'}")
    return "\n".join(lines)


def format_report(analysis) -> str:
    """The readable report of a :class:`~flexvehicle.stability.servo.ServoAnalysis`."""
    point, params = analysis.point, analysis.params
    hold = ("continuous fin connection" if analysis.communication_step_s == 0.0 else
            f"vehicle holds the fin positions over {analysis.communication_step_s * 1e3:g} ms")
    lines = [
        f"Closed-loop aeroservoelasticity ({'+'.join(analysis.loops)} loop{'s' if len(analysis.loops) > 1 else ''} "
        "closed; margins of the pitch loop broken at its actuator input)",
        f"  Mach {point.mach:g}, altitude {point.altitude_m:g} m, qbar {point.dynamic_pressure_pa / 1e3:.1f} kPa, "
        f"V {point.airspeed_m_s:.1f} m/s, thrust {point.thrust_n:g} N (speed held, gravity off)",
        f"  gyro at {analysis.imu_station_m:g} m, rate gain K = {params.rate_gain_s:g} s, T = {params.sample_period_s * 1e3:g} ms, "
        f"{hold}" + (f", command delay {analysis.command_delay_samples} sample(s)" if analysis.command_delay_samples else ""),
        "  notch " + (f"{params.notch_frequency_hz:g} Hz (zero damping {params.notch_zero_damping:g}, pole damping "
                      f"{params.notch_pole_damping:g}, depth {params.notch_depth:.3g})" if params.notch_on else "off")
        + f"; actuator {params.actuator_frequency_hz:g} Hz, damping {params.actuator_damping:g}",
        "",
        f"  {'band':<12} {'plane':<6} {'frequency':>10} {'stabilized':>10} {'gain margin':>22} {'phase margin':>24}"
        f" {'disk margin':>18}",
    ]
    rigid = analysis.rigid
    gm, pm, disk = _margin_cells(rigid)
    lines.append(f"  {'rigid':<12} {rigid.plane:<6} {'(rigid)':>10} {'':>10} {gm:>22} {pm:>24} {disk:>18}")
    for band in analysis.modes:
        gm, pm, disk = _margin_cells(band)
        lines.append(f"  {band.name:<12} {band.plane:<6} {band.frequency_hz:>7.2f} Hz {band.stabilization or '':>10} "
                     f"{gm:>22} {pm:>24} {disk:>18}")
    lines.append("  rigid: the rigid-only loop (elastic states removed); bending i: the full loop in mode i's band")
    lines.append("  phase margin: distance from -180 deg at the gain crossover closest to -1; disk: balanced disk margin")
    lines.append("  (undefined: the loop does not cross -180 deg / unity gain in that band)")
    critical = analysis.critical
    if critical.rate_gain_s == 0.0:
        lines.append(f"\n  unstable without the autopilot (K = 0): a {critical.mode} root lies outside the unit circle; "
                     "no critical rate gain")
    elif math.isfinite(critical.rate_gain_s):
        plane = f", {critical.plane}" if critical.plane else ""
        lines.append(f"\n  critical rate gain K_crit = {critical.rate_gain_s:.4g} s: {critical.mode}{plane} leaves the unit "
                     f"circle at {critical.frequency_hz:.2f} Hz")
    else:
        lines.append("\n  critical rate gain: stable up to K = 100 s")
    lines.append(f"  closed loop at K = {params.rate_gain_s:g} s: {'stable' if analysis.closed_loop_stable else 'UNSTABLE'}")
    lines.append("\n  closed-loop roots (largest |z| first; s = ln z / T):")
    lines.append(f"  {'root of':<12} {'|z|':>9} {'frequency':>11} {'damping':>9}")
    for row in analysis.closed_loop_table():
        if row["modulus"] == 0.0:
            continue
        frequency = "" if row["frequency_hz"] is None else f"{row['frequency_hz']:.2f} Hz"
        damping = "" if row["damping_ratio"] is None else f"{row['damping_ratio']:.4f}"
        if row["z_imag"] < 0.0:
            continue  # one of each conjugate pair
        lines.append(f"  {row['label']:<12} {row['modulus']:>9.6f} {frequency:>11} {damping:>9}")
    return "\n".join(lines)


def _write_rows(path, columns, rows) -> None:
    """CSV with ``name [unit]`` headers (:func:`flexvehicle.results.header_cell`) and text cells.

    Numbers are written with ``repr`` (round trip), undefined values as empty cells.
    """
    import csv

    from ..results import header_cell

    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([header_cell(name, unit) for name, unit in columns])
        for row in rows:
            cells = []
            for value in row:
                if isinstance(value, str):
                    cells.append(value)
                elif value is None or not math.isfinite(float(value)):
                    cells.append("")
                else:
                    cells.append(repr(float(value)))
            writer.writerow(cells)


def _finite(value):
    """JSON-safe copy: inf and nan become None."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run(args) -> int:
    """Handler of ``flexvehicle ase``; returns the exit code."""
    import numpy as np

    from .. import autopilot
    from ..dynamics import ModelOptions, build_model
    from ..output import atomic_output_dir
    from ..plots.servo import plot_loop_bode, plot_nichols, plot_station_sweep
    from ..progress import ProgressBar
    from ..results import write_csv
    from ..stability import analysis_options
    from ..stability import servo
    from ..vehicle import load_vehicle, vehicle_a

    _check_arguments(args)
    params = autopilot.AutopilotParameters(
        rate_gain_s=args.rate_gain, roll_gain_s=args.roll_gain, sample_period_s=args.sample_period,
        notch_frequency_hz=args.notch, notch_zero_damping=args.notch_zero_damping,
        notch_pole_damping=args.notch_pole_damping, attitude_washout_s=args.attitude_washout,
        **_schedule(args.attitude_schedule))
    servo._hold_substeps(params, args.communication_step)  # noqa: SLF001 -- refused before the plant is built
    vehicle = load_vehicle(args.vehicle) if args.vehicle else vehicle_a()
    point = servo.reference_point(args.mach, args.altitude, args.thrust)
    options = analysis_options(ModelOptions(n_bending_modes=args.modes, n_torsion_modes=args.torsion_modes),
                               args.thrust)
    model = build_model(vehicle, None, options)
    plant = servo.vehicle_plant(model, point, args.imu_station)
    loop = servo.ServoLoop(plant, params, args.loops, args.communication_step, args.command_delay)
    analysis = servo.analyse_loop(loop)
    from ..plots import captioned
    from ..provenance import caption, provenance

    record = provenance("flexvehicle ase", args, vehicle)
    summary = {**analysis.to_dict(), "provenance": record}   # the issue's keys first
    requirements = servo.MarginRequirements(*args.require_rigid, *args.require_structural)
    requirement_table = servo.requirement_rows(analysis, requirements)
    summary["requirements"] = {"rigid_gain_margin_db": requirements.rigid_gain_margin_db,
                               "rigid_phase_margin_deg": requirements.rigid_phase_margin_deg,
                               "structural_gain_margin_db": requirements.structural_gain_margin_db,
                               "structural_phase_margin_deg": requirements.structural_phase_margin_deg,
                               "rows": requirement_table,
                               "all_passed": all(row["passed"] for row in requirement_table)}

    sweep = None
    if args.stations:
        stations = np.linspace(0.0, float(vehicle.length_m), args.stations)
        bar = ProgressBar(len(stations), "station sweep", enabled=True)
        sweep = {"station_m": [], "mode1_gain_margin_db": [], "mode1_phase_margin_deg": [],
                 "critical_rate_gain_s": [], "critical_mode": [], "mode1_slope_per_m": []}
        chunks = np.array_split(stations, min(10, len(stations)))
        done = 0
        for chunk in chunks:
            part = servo.station_sweep(plant, params, chunk, args.loops, args.communication_step,
                                       args.command_delay)
            for name in sweep:
                sweep[name].extend(list(part[name]))
            done += len(chunk)
            bar.update(done)
        bar.close()
        sweep = {name: (values if name == "critical_mode" else np.array(values, dtype=float))
                 for name, values in sweep.items()}
        fine = np.linspace(0.0, float(vehicle.length_m), 401)
        sweep["slope_station_m"] = fine
        sweep["slope_fine_per_m"] = plant.modal.bending_at(fine)[1][0]

    if params.outer_loop_on:
        summary["outer_loop"] = {"schedule_pressure_pa": list(params.schedule_pressure_pa),
                                 "attitude_gain": list(params.attitude_gain),
                                 "attitude_washout_s": params.attitude_washout_s,
                                 "attitude_gain_here": loop.attitude_gain}
    divergence = None
    if args.divergence:
        import dataclasses

        from ..stability.linear import eigen_boundary

        start = dataclasses.replace(point, dynamic_pressure_pa=min(point.dynamic_pressure_pa, 3.0e5))
        open_loop = eigen_boundary(model, start)
        closed = servo.closed_loop_boundary(model, start, params, args.imu_station, args.loops)
        divergence = {"mach": point.mach, "open_loop_pa": float(open_loop.value), "open_loop_kind": open_loop.kind,
                      "closed_loop_pa": closed["dynamic_pressure_pa"], "closed_loop_mode": closed["mode"],
                      "closed_loop_frequency_hz": closed["frequency_hz"]}
        summary["divergence"] = divergence

    windows = None
    if args.sweep:
        times = _numbers("--sweep-times", args.sweep_times)
        machs = _numbers("--sweep-mach", args.sweep_mach)
        altitudes = _numbers("--sweep-altitude", args.sweep_altitude)
        trajectory = servo.trajectory_points(times, vehicle)
        grid = [servo.reference_point(m, h, 0.0) for h in altitudes for m in machs]
        bar = ProgressBar(len(trajectory) + len(grid), "gain window sweep", enabled=True)
        along = servo.window_sweep(trajectory, params, args.imu_station, args.loops, vehicle, args.modes,
                                   args.torsion_modes, progress=bar.update)
        over = servo.window_sweep(grid, params, args.imu_station, args.loops, vehicle, args.modes, args.torsion_modes,
                                  progress=lambda k: bar.update(len(trajectory) + k))
        bar.close()
        windows = {"times_s": sorted(times), "trajectory": along, "grid": over}
        summary["window"] = {"times_s": sorted(times), "trajectory": along, "grid": over}
        window = servo.stable_window(loop)
        summary["window"]["here"] = {"k_min_s": window.k_min_s, "k_max_s": window.k_max_s,
                                     "lower_mode": window.lower_mode, "upper_mode": window.upper_mode}

    with atomic_output_dir(args.out, replace_all=True) as folder, captioned(caption(record, CAPTION_OPTIONS)):
        (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        response = analysis.loop_response
        table = np.zeros(len(response), dtype=[(n, "f8") for n in ("frequency", "gain_db", "phase_deg", "real", "imag")])
        table["frequency"] = analysis.frequencies_hz
        table["gain_db"] = 20.0 * np.log10(np.maximum(np.abs(response), 1e-300))
        table["phase_deg"] = np.degrees(np.angle(response))
        table["real"], table["imag"] = response.real, response.imag
        write_csv(folder / "loop_response.csv", table, {"frequency": "Hz", "gain_db": "dB", "phase_deg": "deg"})
        plot_loop_bode(analysis, folder / "loop_bode.png")
        plot_nichols(analysis, folder / "nichols.png", requirements)
        rows = analysis.closed_loop_table()
        _write_rows(folder / "closed_loop_eigenvalues.csv",
                    [("root_of", None), ("z_real", None), ("z_imag", None), ("modulus", None),
                     ("frequency", "Hz"), ("damping_ratio", None)],
                    [(row["label"], row["z_real"], row["z_imag"], row["modulus"], row["frequency_hz"],
                      row["damping_ratio"]) for row in rows])
        if sweep is not None:
            _write_rows(folder / "station_sweep.csv",
                        [("imu_station", "m"), ("mode1_gain_margin_db", "dB"), ("mode1_phase_margin_deg", "deg"),
                         ("critical_rate_gain", "s"), ("critical_mode", None), ("mode1_slope", "1/m")],
                        list(zip(sweep["station_m"], sweep["mode1_gain_margin_db"], sweep["mode1_phase_margin_deg"],
                                 sweep["critical_rate_gain_s"], sweep["critical_mode"], sweep["mode1_slope_per_m"])))
            first = analysis.modes[0].frequency_hz if analysis.modes else None
            plot_station_sweep(sweep, folder / "mode1_margin_vs_station.png", analysis.imu_station_m,
                               params.rate_gain_s, float(vehicle.length_m), first)

        if windows is not None:
            from ..plots.servo import plot_window_sweep

            _write_rows(folder / "window_trajectory.csv", [("time", "s")] + SWEEP_COLUMNS,
                        [[t] + _sweep_cells(row) for t, row in zip(windows["times_s"], windows["trajectory"])])
            _write_rows(folder / "window_grid.csv", SWEEP_COLUMNS, [_sweep_cells(row) for row in windows["grid"]])
            plot_window_sweep(windows["trajectory"], windows["times_s"], "time along scenario A [s]",
                              folder / "window_trajectory.png", params.rate_gain_s,
                              f"Stable rate-gain window along scenario A (gyro at {analysis.imu_station_m:g} m)")
            plot_window_sweep(windows["grid"], range(len(windows["grid"])), "grid point (Mach fastest, then altitude)",
                              folder / "window_grid.png", params.rate_gain_s,
                              "Stable rate-gain window over the Mach x altitude grid")
            (folder / "summary.json").write_text(json.dumps(_finite(summary), indent=2) + "\n", encoding="utf-8")

    if args.export is not None:
        servo.export_linear_models(loop, args.export)
    if args.json:
        json.dump(_finite(summary), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_report(analysis))
        print(format_requirements(requirement_table))
        if divergence is not None:
            closed = divergence["closed_loop_pa"]
            closed_text = ("stable up to 4e6 Pa" if closed is not None and not math.isfinite(closed) else
                           f"{closed:.4g} Pa ({divergence['closed_loop_mode']}, "
                           f"{divergence['closed_loop_frequency_hz']:.2f} Hz)")
            print(f"\n  Mach {point.mach:g}: open-loop {divergence['open_loop_kind']} at {divergence['open_loop_pa']:.4g} Pa; "
                  f"closed loop at K = {params.rate_gain_s:g} s"
                  + (", with the attitude schedule" if params.outer_loop_on else "") + f": {closed_text}")
        if windows is not None:
            print(format_window(windows["trajectory"], "along scenario A (rigid flight)", windows["times_s"], "t [s]"))
            print(format_window(windows["grid"], "over the grid (altitude [m])",
                                [row["altitude_m"] for row in windows["grid"]], "h [m]"))
        files = "summary.json, loop_response.csv, loop_bode.png, nichols.png, closed_loop_eigenvalues.csv"
        if sweep is not None:
            files += ", station_sweep.csv, mode1_margin_vs_station.png"
        if windows is not None:
            files += ", window_trajectory.csv/png, window_grid.csv/png"
        print(f"\n  written to {args.out}: {files}")
        if args.export is not None:
            print(f"  linear models (plant and loop) exported to {args.export}")
    return 0
