"""``flexvehicle simulate``: monolithic flight simulation of a scenario, rigid against elastic."""

from __future__ import annotations

import json
import math
import sys

COMMAND = "simulate"
HELP = "simulate a flight (scenario A by default), rigid and elastic; CSV, plots, summary"
ORDER = 30

#: The options a figure's caption shows (summary.json records them all).
CAPTION_OPTIONS = ("--config", "--modes", "--torsion-modes", "--elements", "--stiffness-scale", "--step",
                   "--input-hold", "--rate-gain", "--roll-gain", "--imu-station", "--notch", "--sample-period",
                   "--variable-mass", "--runtime")


def register(parser) -> None:
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--scenario", choices=["A"], default="A", help="built-in scenario (default A)")
    source.add_argument("--config", metavar="FILE", help="scenario JSON file instead of a built-in one")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--rigid", dest="runs", action="store_const", const=("rigid",), help="rigid vehicle only")
    which.add_argument("--elastic", dest="runs", action="store_const", const=("elastic",), help="elastic vehicle only")
    which.add_argument("--both", dest="runs", action="store_const", const=("rigid", "elastic"),
                       help="rigid and elastic (default)")
    parser.set_defaults(runs=("rigid", "elastic"))
    parser.add_argument("--step", type=float, default=2.5e-4, metavar="S", help="RK4 step [s] (default 2.5e-4)")
    parser.add_argument("--stop", type=float, default=None, metavar="S",
                        help="end time [s], a whole number of steps (default: the scenario's, 10)")
    parser.add_argument("--output-interval", type=float, default=0.01, metavar="S",
                        help="recording interval [s], a whole number of steps (default 0.01)")
    parser.add_argument("--vehicle", metavar="FILE",
                        help="vehicle JSON file (default: the scenario's, the embedded vehicle A)")
    parser.add_argument("--modes", type=int, default=3, metavar="N", help="bending modes per plane (default 3)")
    parser.add_argument("--torsion-modes", type=int, default=1, metavar="N", help="torsion modes (default 1)")
    parser.add_argument("--elements", type=int, default=200, metavar="N",
                        help="finite elements of the modal analysis, 10..1000 (default 200)")
    parser.add_argument("--stiffness-scale", type=float, default=1.0, metavar="X",
                        help="factor on EI and GJ (default 1)")
    parser.add_argument("--alpha-limit", type=float, default=None, metavar="DEG",
                        help="divergence limit on |alpha| and |beta| [deg] (default: the scenario's, 10)")
    parser.add_argument("--input-hold", type=float, default=None, metavar="S",
                        help="hold atmosphere and thrust over intervals of this length [s] (co-simulation mode)")
    parser.add_argument("--load-stations", default=None, metavar="S1,S2,..",
                        help="record the internal loads (shear, bending, torque) at these stations from the nose [m] "
                             "as CSV columns, with the loads envelope over the body and its plot "
                             "(default: the scenario's load_stations_m, none)")
    parser.add_argument("--envelope-stations", type=int, default=51, metavar="N",
                        help="stations of the loads envelope, evenly spread over the body (default 51)")
    parser.add_argument("--variable-mass", action="store_true", default=None,
                        help="burn the propellant: mass, CG, inertias and quasi-steady modes follow the burned "
                             "fraction, with jet damping (vehicle A: its propellant variant; default: the "
                             "scenario's variable_mass, false = constant mass, the paper)")
    parser.add_argument("--burn-fractions", type=int, default=5, metavar="N",
                        help="burned fractions of the quasi-steady modes with --variable-mass (default 5)")
    loop = parser.add_argument_group("closed loop (SPEC section 10; the loop closes when --rate-gain is given)")
    loop.add_argument("--rate-gain", type=float, default=None, metavar="K",
                      help="autopilot pitch and yaw rate gain [s]: fly with the Autopilot of flexvehicle.autopilot")
    loop.add_argument("--roll-gain", type=float, default=0.0, metavar="K", help="roll rate gain [s] (default 0)")
    loop.add_argument("--imu-station", type=float, default=None, metavar="S",
                      help="gyro station from the nose [m] (default: the vehicle's, 2.5)")
    loop.add_argument("--notch", type=float, default=0.0, metavar="HZ", help="notch frequency [Hz] (default 0: none)")
    loop.add_argument("--sample-period", type=float, default=None, metavar="S",
                      help="autopilot sample period [s] (default 1e-3; also the input hold)")
    parser.add_argument("--runtime", choices=["python", "c"], default="python",
                        help="step the vehicle in Python (default) or on the standalone C runtime "
                             "(native/runtime, compiled on first use; same results)")
    parser.add_argument("--out", default="results/simulate", metavar="DIR", help="output folder (default results/simulate)")
    from ._options import add_json_option

    add_json_option(parser)
    parser.set_defaults(handler=run)


def _stations(text: str) -> tuple[float, ...]:
    """``--load-stations 2.5,5,7.5`` as numbers (one-line error naming the flag otherwise)."""
    from ..errors import InputError

    values = []
    for cell in text.split(","):
        try:
            value = float(cell)
        except ValueError:
            raise InputError(f"--load-stations {text!r}: {cell.strip()!r} is not a number (give stations "
                             "from the nose in m, separated by commas)") from None
        if not math.isfinite(value):
            raise InputError(f"--load-stations {text!r}: {cell.strip()!r} is not finite")
        values.append(value)
    return tuple(values)


def run(args) -> int:
    from dataclasses import asdict, replace

    from ..dynamics import ModelOptions
    from ..errors import InputError
    from ..integrate import check_step
    from ..output import atomic_output_dir
    from ..plots import captioned
    from ..structure import MAX_ELEMENTS, MIN_ELEMENTS
    from ._options import option_error
    from ..progress import ProgressBar
    from ..provenance import caption, provenance
    from ..vehicle import load_vehicle
    from ..simulate import format_summary, load_scenario, scenario_a, simulate, time_grid

    for flag, value in (("--step", args.step), ("--stop", args.stop), ("--output-interval", args.output_interval),
                        ("--input-hold", args.input_hold), ("--alpha-limit", args.alpha_limit)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{flag} {value:g}: must be > 0")
    check_step(args.step, "--step")
    for flag, value in (("--modes", args.modes), ("--torsion-modes", args.torsion_modes)):
        if value < 0:
            raise option_error(flag, value, "must be >= 0")
    if not MIN_ELEMENTS <= args.elements <= MAX_ELEMENTS:
        raise option_error("--elements", args.elements, f"must be within {MIN_ELEMENTS}..{MAX_ELEMENTS}")
    loop_options = [f"{flag} {value:g}" for flag, value, given in (
        ("--roll-gain", args.roll_gain, args.roll_gain != 0.0), ("--notch", args.notch, args.notch != 0.0),
        ("--sample-period", args.sample_period or 0.0, args.sample_period is not None)) if given]
    if args.rate_gain is None and loop_options:
        raise InputError(f"{', '.join(loop_options)}: autopilot options without --rate-gain, which closes the "
                         "loop (give --rate-gain K, e.g. --rate-gain 0.05, or leave them out for an open-loop "
                         "run)")
    if args.sample_period is None and args.rate_gain is not None:
        args.sample_period = 1e-3
    scenario = load_scenario(args.config) if args.config else scenario_a()
    if args.vehicle is not None:
        scenario = replace(scenario, vehicle_file=args.vehicle)
    if args.alpha_limit is not None:
        scenario = replace(scenario, alpha_limit_deg=args.alpha_limit)
    if args.load_stations is not None:
        scenario = replace(scenario, load_stations_m=_stations(args.load_stations))
    if args.variable_mass:
        scenario = replace(scenario, variable_mass=True)
    if not 2 <= args.burn_fractions <= 101:
        raise InputError(f"--burn-fractions {args.burn_fractions}: must be within 2..101")
    if isinstance(args.envelope_stations, bool) or args.envelope_stations < 2:
        raise InputError(f"--envelope-stations {args.envelope_stations}: must be >= 2")
    scenario = scenario.validated()
    stop_s = scenario.duration_s if args.stop is None else args.stop
    stop_name = "--stop" if args.stop is not None else "the scenario's duration_s"
    hold_s, hold_name = args.input_hold, "--input-hold"
    if hold_s is None and args.rate_gain is not None:  # the closed loop holds over its sample period
        hold_s, hold_name = args.sample_period, "--sample-period"
    if hold_s is not None and not (math.isfinite(hold_s) and hold_s > 0.0):
        raise InputError(f"{hold_name} {hold_s:g}: must be > 0")
    if args.runtime == "c" and scenario.variable_mass and hold_s is None and scenario.wind_settings().active:
        # the C-recorded path that flies the field has no burn (docs/manual/standalone-runtime.md)
        source = "--variable-mass" if args.variable_mass else "the scenario's variable_mass"
        raise InputError(f"--runtime c flies turbulence and gusts at constant mass only without --input-hold "
                         f"({source}): use --runtime python, or --input-hold")
    time_grid(args.step, stop_s, args.output_interval, hold_s,
              names={"step_s": "--step", "stop_s": stop_name, "output_interval_s": "--output-interval",
                     "input_hold_s": hold_name})
    autopilot = None
    if args.rate_gain is not None:
        from ..autopilot import AutopilotParameters

        # a field's message (rate_gain_s = -1 must be >= 0) is written as the option by the caller
        autopilot = AutopilotParameters(rate_gain_s=args.rate_gain, roll_gain_s=args.roll_gain,
                                        notch_frequency_hz=args.notch, sample_period_s=args.sample_period)
    vehicle = load_vehicle(scenario.vehicle_file) if scenario.vehicle_file else None
    record = provenance("flexvehicle simulate", args, vehicle, scenario=scenario.name,
                        autopilot=None if autopilot is None else asdict(autopilot))
    runs = {}
    with atomic_output_dir(args.out, replace_all=True) as staging, captioned(caption(record, CAPTION_OPTIONS)):
        for label in args.runs:
            options = ModelOptions(elastic=(label == "elastic"), n_bending_modes=args.modes,
                                   n_torsion_modes=args.torsion_modes, imu_station_m=args.imu_station,
                                   n_elements=args.elements, stiffness_scale=args.stiffness_scale).validated()
            with ProgressBar(stop_s, label=f"{label:8s}") as progress:
                result = simulate(scenario, options, step_s=args.step, output_interval_s=args.output_interval,
                                  input_hold_s=args.input_hold, stop_s=stop_s, label=label, progress=progress,
                                  autopilot=autopilot, runtime=args.runtime,
                                  envelope_stations=args.envelope_stations, burn_fractions=args.burn_fractions)
            result.write_csv(staging / f"{label}.csv")
            if result.loads_envelope is not None:
                from ..results import write_csv

                write_csv(staging / f"{label}_loads_envelope.csv", result.loads_envelope["table"],
                          result.loads_envelope["units"])
            runs[label] = result
        from ..plots.flight import plot_flight_comparison

        plot_flight_comparison({label: r.table for label, r in runs.items()}, staging,
                               title=f"scenario {scenario.name}: ")
        summary = {"provenance": record, "runs": {label: r.summary() for label, r in runs.items()},
                   "settings": {label: r.settings for label, r in runs.items()}}
        if scenario.load_stations_m:
            from ..loads import envelope_peaks
            from ..plots.loads import plot_loads_envelope

            for label, r in runs.items():
                summary["runs"][label]["loads"] = envelope_peaks(r.loads_envelope["table"])
            plot_loads_envelope({label: r.loads_envelope["table"] for label, r in runs.items()}, staging,
                                title=f"scenario {scenario.name}: ", stations_m=scenario.load_stations_m)
        if autopilot is not None:
            from ..closed_loop import bending_growth
            from ..plots.closed_loop import plot_closed_loop

            for label, r in runs.items():
                summary["runs"][label]["bending_growth"] = bending_growth(r.table)
            plot_closed_loop({label: r.table for label, r in runs.items()}, staging,
                             title=f"scenario {scenario.name}, closed loop: ")
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps({"runs": summary["runs"]}, indent=2))
    else:
        mass = (f"variable mass ({args.burn_fractions} burned fractions)" if scenario.variable_mass
                else "constant mass")
        print(f"scenario {scenario.name}, {mass}, RK4 step {args.step:g} s, {stop_s:g} s, recorded every "
              f"{args.output_interval:g} s")
        print(caption(record, CAPTION_OPTIONS))
        print(format_summary(summary["runs"]))
        if scenario.load_stations_m:
            from ..loads import format_peaks

            print(format_peaks({label: run["loads"] for label, run in summary["runs"].items()}))
        if autopilot is not None:
            from ..closed_loop import format_growth

            print(format_growth({label: run["bending_growth"] for label, run in summary["runs"].items()}))
        print(f"results in {args.out}", file=sys.stderr)
    return 0
