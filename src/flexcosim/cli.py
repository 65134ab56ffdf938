"""The ``flexcosim`` command: ``flexcosim run [SYSTEM.ssp] ...``.

``flexcosim run`` with no arguments co-simulates scenario A through the built FMUs
(``build/VehicleA.ssp``, made by ``python build.py``), rigid and elastic, shows a progress bar
on standard error, writes ``rigid.csv``, ``elastic.csv``, the paper's Figs. 11-15 (rigid
against elastic), ``altitude_mach.png`` and ``summary.json`` into ``--out`` (default
``results/cosim``), and prints a summary: for each run whether and when it diverged, Mach and
dynamic pressure then, and the maxima of alpha, beta, q and r. ``--json`` prints
``{"runs": {"rigid": {...}, "elastic": {...}}}`` with the fields of ``flexvehicle simulate
--json`` instead.

FMUs: ``--fmus standalone`` runs the standalone FMUs (the C runtime, no Python in the FMU) that
``python build.py`` builds beside the pythonfmu ones: ``build/VehicleA_standalone.ssp``, or
``<SYSTEM>_standalone.ssp`` beside a given ``SYSTEM.ssp`` (an ``*_standalone.ssp`` given as
SYSTEM runs as it is, with or without the option). Same variables, same results.

Runs: the runs the system names (the SSD's ``org.flexvehicle.runs`` annotation, see
:mod:`flexcosim.ssp`) -- ``--rigid``, ``--elastic``, ``--both`` (default: all of them) or
``--run NAME`` (repeatable, any run name) --, or the system's own bindings when it names none.

Closed loop (``build/VehicleA_autopilot.ssp``, SPEC section 10): when the recorded runs carry the
fin positions (``fin_pitch``) and bending coordinates, the summary also says per run whether a
bending mode grew (:func:`flexvehicle.closed_loop.bending_growth`; ``--json``: the field
``bending_growth`` of each run), and the plots add ``closed_loop_<run>.png`` (fin deflections,
gyro rates, first bending coordinates) and ``bending_envelope.png``.

Errors: bad input (a missing system, an SSP that does not validate, an unknown variable, a unit
mismatch, a bad ``--param``, ``--param`` on a connected input, a stop time or output interval
off the communication grid, a parameter value the FMU refuses when it initializes -- reported
with the FMU's own message) prints one line ``flexcosim run: error: ...`` and exits with 2; an
FMU that fails otherwise (e.g. discards a step that cannot be made smaller) prints the same kind
of line, naming the component, the FMI call and the FMU's message, and exits with 1. Ctrl-C
exits with 130; SIGTERM prints ``terminated`` and ends the process by the signal (143 in a
shell); both are acted on between FMU calls. In every case nothing is
written into ``--out`` (:func:`flexvehicle.output.atomic_output_dir`) and no staging folder is
left.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

PROG = "flexcosim"
DEFAULT_SYSTEM = Path("build") / "VehicleA.ssp"


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are the usage and one line ``flexcosim run: error: ...``,
    exit 2 (as ``flexvehicle``'s)."""

    def error(self, message: str):  # noqa: D401 -- argparse's hook
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``flexcosim`` argument parser."""
    from flexvehicle.cli import add_version_option

    parser = _Parser(prog=PROG, description="Co-simulation of the flexvehicle FMUs (fmpy master, SSP).")
    add_version_option(parser, PROG)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    run = commands.add_parser("run", help="co-simulate a system (default: scenario A, rigid and elastic)",
                              description="Co-simulate an SSP system through its FMUs: scenario A of "
                                          "build/VehicleA.ssp, rigid and elastic, by default.")
    run.add_argument("system", nargs="?", metavar="SYSTEM",
                     help="an .ssp file or a directory with SystemStructure.ssd (default build/VehicleA.ssp)")
    which = run.add_mutually_exclusive_group()
    which.add_argument("--rigid", dest="runs", action="store_const", const=("rigid",), help="the rigid run only")
    which.add_argument("--elastic", dest="runs", action="store_const", const=("elastic",),
                       help="the elastic run only")
    which.add_argument("--both", dest="runs", action="store_const", const=None,
                       help="every run the system names: rigid and elastic (default)")
    which.add_argument("--run", dest="runs", action="append", metavar="NAME",
                       help="a run the system names, e.g. forward_gyro (repeatable)")
    run.add_argument("--step", type=float, default=None, metavar="S",
                     help="communication step [s] (default: the system's, 1e-3)")
    run.add_argument("--stop", type=float, default=None, metavar="S",
                     help="end time [s] (default: the system's DefaultExperiment, 10)")
    run.add_argument("--param", action="extend", nargs="+", default=[], metavar="NAME=VALUE",
                     help="override a parameter binding, e.g. FlexibleVehicle.stiffness_scale=0.8 "
                          "(repeatable; give SYSTEM before --param)")
    run.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                     help="order of the exchange (default gauss-seidel; jacobi is libcosim's)")
    run.add_argument("--output-interval", type=float, default=0.01, metavar="S",
                     help="recording interval [s] (default 0.01)")
    run.add_argument("--alpha-limit", type=float, default=10.0, metavar="DEG",
                     help="divergence limit on |alpha| and |beta| [deg] (default 10)")
    run.add_argument("--out", default=os.path.join("results", "cosim"), metavar="DIR",
                     help="output folder (default results/cosim)")
    run.add_argument("--fmus", choices=("python", "standalone"), default="python",
                     help="which FMUs: python (pythonfmu, the default) or standalone (the C runtime: "
                          "build/VehicleA_standalone.ssp, or SYSTEM_standalone.ssp beside the given SYSTEM)")
    from flexvehicle.cli._options import add_json_option

    add_json_option(run)
    run.set_defaults(handler=run_command)
    from flexvehicle.cli import accept_negative_numbers

    return accept_negative_numbers(parser)


def parse_parameters(items) -> dict[str, str]:
    """``["Component.variable=value", ...]`` -> ``{"Component.variable": "value"}``."""
    from flexvehicle.errors import InputError

    parameters = {}
    for item in items:
        name, equals, value = str(item).partition("=")
        name = name.strip()
        if not equals or "." not in name or not value.strip():
            hint = " (give SYSTEM before --param)" if not equals else ""
            raise InputError(f"--param {item!r} must be Component.variable=value{hint}")
        parameters[name] = value.strip()
    return parameters


#: Initial angles of the FlexibleVehicle FMU [rad]: a value beyond the divergence limit is
#: taken for degrees typed into radians.
_ANGLE_PARAMETERS = ("alpha0", "beta0")


def check_overrides(system, overrides, alpha_limit_deg: float | None = None) -> None:
    """Refuse ``--param`` on a component or variable that does not exist (with a "did you mean"),
    on an input that a connection sets (the master overwrites it every step), and an initial
    ``alpha0``/``beta0`` at or beyond the divergence limit (degrees typed into radians)."""
    from flexvehicle.cli._options import did_you_mean
    from flexvehicle.errors import InputError

    sources = {(c.target_component, c.target_variable): f"{c.source_component}.{c.source_variable}"
               for c in system.connections}
    for reference, value in overrides.items():
        component, _, variable = reference.partition(".")
        if component not in system.components:
            raise InputError(f"--param {reference}: there is no component {component!r}"
                             + did_you_mean(component, system.components, "components"))
        variables = getattr(system.model(component), "variables", None)
        if variables is not None and variable not in variables:
            raise InputError(f"--param {reference}: {component} has no variable {variable!r}"
                             + did_you_mean(variable, variables, "variables"))
        if variable in _ANGLE_PARAMETERS and alpha_limit_deg is not None:
            try:
                angle_rad = float(value)
            except ValueError:
                angle_rad = None
            if angle_rad is not None and math.isfinite(angle_rad) and \
                    abs(math.degrees(angle_rad)) >= alpha_limit_deg:
                raise InputError(f"--param {reference}={value}: {math.degrees(angle_rad):.4g} deg, at or beyond "
                                 f"the divergence limit {alpha_limit_deg:g} deg (--alpha-limit); {variable} is "
                                 f"in radians (1 deg = {math.radians(1.0):.6g})")
        if (component, variable) in sources:
            raise InputError(f"--param {reference}: this input is connected to {sources[component, variable]}, "
                             "which sets it at every step; a connected input cannot be given a value")


def check_time_grid(system, args) -> None:
    """Refuse a stop time or output interval that is not a whole number of communication steps."""
    from flexvehicle.errors import InputError
    from flexvehicle.timegrid import whole_steps

    from .runner import DEFAULT_STEP_S

    if args.step is not None:
        step, step_name = args.step, "--step"
    elif system.step_s:
        step, step_name = system.step_s, "the system's communication step"
    else:
        step, step_name = DEFAULT_STEP_S, "the default communication step"
    stop, stop_name = (args.stop, "--stop") if args.stop is not None else (system.stop_time_s, "the system's stop time")
    if stop is not None:
        start = system.start_time_s or 0.0
        if start:  # name what the user gave, not the derived span ("--stop -19.99" for --stop 0.01)
            if not stop > start:
                raise InputError(f"{stop_name} {stop:g} s is not after the system's start time {start:g} s")
            stop_name = f"{stop_name} {stop:g} s - start time {start:g} s ="
        whole_steps(stop - start, step, stop_name, step_name)
    whole_steps(args.output_interval, step, "--output-interval", step_name)


#: The options a figure's caption and the printed header show (summary.json records them all).
CAPTION_OPTIONS = ("--step", "--stop", "--algorithm", "--run")


def run_provenance(args, system, system_path, runs, overrides) -> dict:
    """The ``provenance`` of a ``flexcosim run``: version, vehicle (the FlexibleVehicle's
    ``vehicle_file`` parameter, else the embedded vehicle A), options, ``--param`` overrides, the
    system file and its SHA-256, and the autopilot parameters of each run."""
    from flexvehicle.provenance import file_sha256, provenance
    from flexvehicle.vehicle import load_vehicle

    from .runner import flight_component

    from flexvehicle.errors import InputError

    vehicle, vehicle_file = None, None
    flight = flight_component(system)
    autopilot = {}
    for name in runs:
        values = system.parameters(name, overrides)
        if flight is not None and values.get(flight, {}).get("vehicle_file"):
            vehicle_file = values[flight]["vehicle_file"]
            try:
                vehicle = load_vehicle(vehicle_file)
            except InputError:  # the FMU reports it, in its own words, when it initializes
                vehicle = None
        for component, settings in values.items():
            if getattr(system.model(component), "model_identifier", component) == "Autopilot":
                autopilot[name or system.name] = dict(settings)
    sha = file_sha256(system_path) if Path(system_path).is_file() else None
    record = provenance("flexcosim run", args, vehicle, parameters=overrides, system=str(system_path),
                        system_sha256=sha)
    if vehicle_file and vehicle is None:
        record["vehicle"] = {"name": None, "file": str(vehicle_file), "sha256": file_sha256(vehicle_file),
                             "embedded": False}
    if autopilot:
        record["autopilot"] = autopilot
    return record


def default_system(fmus: str = "python") -> Path:
    """``build/VehicleA.ssp`` of the current folder, or ``build/VehicleA_standalone.ssp`` for
    ``fmus="standalone"`` (``InputError`` saying how to make it)."""
    from flexvehicle.errors import InputError

    path = DEFAULT_SYSTEM if fmus == "python" else standalone_system(DEFAULT_SYSTEM)
    if path.is_file():
        return path
    raise InputError(f"{path} not found: run `python build.py` in the project folder first "
                     "(it builds the FMUs and the SSP), or give an .ssp file")


def standalone_system(system: Path) -> Path:
    """The SSP of the standalone FMUs that build.py packs beside ``system``: ``<name>_standalone.ssp``."""
    system = Path(system)
    if system.stem.endswith("_standalone"):
        return system
    return system.with_name(f"{system.stem}_standalone{system.suffix}")


def select_system(system: str | None, fmus: str) -> Path:
    """The system ``flexcosim run`` runs: SYSTEM, or the default, with the FMUs ``--fmus`` asks for."""
    from flexvehicle.errors import InputError

    if not system:
        return default_system(fmus)
    path = Path(system)
    if fmus == "python":
        return path
    if path.suffix != ".ssp":
        raise InputError(f"--fmus standalone needs an .ssp SYSTEM (build.py packs <name>_standalone.ssp beside it); "
                         f"{path} is not one")
    chosen = standalone_system(path)
    if not chosen.is_file():
        raise InputError(f"--fmus standalone: {chosen} not found: `python build.py` builds it (it needs a C "
                         "compiler)")
    return chosen


def run_command(args) -> int:
    """``flexcosim run``: see the module docstring."""
    from flexvehicle.errors import InputError
    from flexvehicle.limits import staged_file
    from flexvehicle.output import atomic_output_dir
    from flexvehicle.plots import captioned
    from flexvehicle.progress import ProgressBar
    from flexvehicle.provenance import caption
    from flexvehicle.signals import deferred_signals
    from flexvehicle.simulate import format_summary

    from .runner import flight_component, flight_components, run_system
    from .ssp import read_system

    overrides = parse_parameters(args.param)
    for flag, value in (("--step", args.step), ("--stop", args.stop), ("--output-interval", args.output_interval),
                        ("--alpha-limit", args.alpha_limit)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{flag} {value:g}: must be > 0")
    system_path = select_system(args.system, args.fmus)
    with read_system(system_path) as system:
        check_overrides(system, overrides, args.alpha_limit)
        check_time_grid(system, args)
        if args.runs is not None:
            for name in args.runs:
                if name not in system.runs:
                    known = ", ".join(system.runs) or "none"
                    raise InputError(f"{system_path}: the system defines no run {name!r} (runs: {known})")
            runs = list(args.runs)
        else:
            runs = list(system.runs) or [None]
        for name in runs:  # every parameter checked before the first FMU runs
            system.parameters(name, overrides)
        vehicles = flight_components(system)
        if len(vehicles) > 1:  # the summary and the plots are of one vehicle: refused before the run
            raise InputError(f"{system_path}: {len(vehicles)} components have the flight outputs "
                             f"({', '.join(vehicles)}); flexcosim run summarizes one flight vehicle")
        flight = flight_component(system) is not None
        record = run_provenance(args, system, system_path, runs, overrides)
        results = {}
        with atomic_output_dir(args.out, replace_all=True) as staging, captioned(caption(record, CAPTION_OPTIONS)):
            for name in runs:
                label = name or system.name
                stop = args.stop if args.stop is not None else system.stop_time_s
                with ProgressBar(stop or 1.0, label=f"{label:8s}") as progress, deferred_signals():
                    result = run_system(
                        system, name, overrides=overrides, step_s=args.step, stop_s=args.stop,
                        algorithm=args.algorithm, output_interval_s=args.output_interval,
                        alpha_limit_deg=args.alpha_limit if flight else None, label=label,
                        progress=progress,
                        on_retry=lambda retry, label=label: print(f"{PROG} run: {label}: {retry}",
                                                                  file=sys.stderr))
                result.write_csv(staged_file(staging, f"{label}.csv", "run name"))
                results[label] = result
            summaries = {label: r.summary() for label, r in results.items()} if flight else {
                label: {"t_end": r.t_end_s, "reason": r.reason, "stopped_early": r.diverged}
                for label, r in results.items()}
            closed_loop = all("fin_pitch" in (r.table.dtype.names or ()) for r in results.values())
            if closed_loop:
                from flexvehicle.closed_loop import bending_growth
                from flexvehicle.plots.closed_loop import plot_closed_loop

                for label, r in results.items():
                    summaries[label]["bending_growth"] = bending_growth(r.table)
                plot_closed_loop({label: r.table for label, r in results.items()}, staging,
                                 title=f"{system.name} (co-simulation): ")
            if flight:
                from flexvehicle.plots.flight import plot_flight_comparison

                plot_flight_comparison({label: r.table for label, r in results.items()}, staging,
                                       title=f"{system.name} (co-simulation): ")
            document = {"provenance": record, "runs": summaries,
                        "settings": {label: r.settings for label, r in results.items()}}
            (staging / "summary.json").write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps({"runs": summaries}, indent=2))
    else:
        first = next(iter(results.values()))
        print(f"system {system.name} ({system_path}), {args.algorithm}, communication step "
              f"{first.settings['step_s']:g} s, {first.settings['stop_s']:g} s")
        print(caption(record, CAPTION_OPTIONS))
        for label, settings in record.get("autopilot", {}).items():
            shown = ", ".join(f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}"
                              for name, value in settings.items())
            print(f"autopilot ({label}): {shown}")
        if flight:
            print(format_summary(summaries))
        if closed_loop:
            from flexvehicle.closed_loop import format_growth

            print(format_growth({label: summary["bending_growth"] for label, summary in summaries.items()}))
        elif not flight:                 # format_summary already gives the reasons
            for label, summary in summaries.items():
                print(f"{label}: {summary['reason']}")
        print(f"results in {args.out}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``flexcosim``; returns the exit code (2 bad input, 1 an FMU failed)."""
    from flexvehicle.cli import run_handler

    from .errors import CosimError

    try:
        return run_handler(PROG, build_parser(), argv, failures=((CosimError, 1),))
    finally:
        if "flexcosim.component" in sys.modules:
            sys.modules["flexcosim.component"].close_all_components()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
