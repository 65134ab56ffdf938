"""The ``flexcosim`` command: ``flexcosim run [SYSTEM.ssp] ...``.

``flexcosim run`` with no arguments co-simulates scenario A through the built FMUs
(``build/VehicleA.ssp``, made by ``python build.py``), rigid and elastic, shows a progress bar
on standard error, writes ``rigid.csv``, ``elastic.csv``, the paper's Figs. 11-15 (rigid
against elastic), ``altitude_mach.png`` and ``summary.json`` into ``--out`` (default
``results/cosim``), and prints a summary: for each run whether and when it diverged, Mach and
dynamic pressure then, and the maxima of alpha, beta, q and r. ``--json`` prints
``{"runs": {"rigid": {...}, "elastic": {...}}}`` with the fields of ``flexvehicle simulate
--json`` instead.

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
    """An ArgumentParser whose errors are one line: ``flexcosim run: error: ...``, exit 2."""

    def error(self, message: str):  # noqa: D401 -- argparse's hook
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``flexcosim`` argument parser."""
    parser = _Parser(prog=PROG, description="Co-simulation of the flexvehicle FMUs (fmpy master, SSP).")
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
    run.add_argument("--json", action="store_true", help="print the summary as JSON (only JSON on stdout)")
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


def check_overrides(system, overrides) -> None:
    """Refuse ``--param`` on an input that a connection sets (the master overwrites it every step)."""
    from flexvehicle.errors import InputError

    sources = {(c.target_component, c.target_variable): f"{c.source_component}.{c.source_variable}"
               for c in system.connections}
    for reference in overrides:
        component, _, variable = reference.partition(".")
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


def default_system() -> Path:
    """``build/VehicleA.ssp`` of the current folder (``InputError`` saying how to make it)."""
    from flexvehicle.errors import InputError

    if DEFAULT_SYSTEM.is_file():
        return DEFAULT_SYSTEM
    raise InputError(f"{DEFAULT_SYSTEM} not found: run `python build.py` in the project folder first "
                     "(it builds the FMUs and the SSP), or give an .ssp file")


def run_command(args) -> int:
    """``flexcosim run``: see the module docstring."""
    from flexvehicle.errors import InputError
    from flexvehicle.limits import staged_file
    from flexvehicle.output import atomic_output_dir
    from flexvehicle.progress import ProgressBar
    from flexvehicle.signals import deferred_signals
    from flexvehicle.simulate import format_summary

    from .runner import flight_component, flight_components, run_system
    from .ssp import read_system

    overrides = parse_parameters(args.param)
    for flag, value in (("--step", args.step), ("--stop", args.stop), ("--output-interval", args.output_interval),
                        ("--alpha-limit", args.alpha_limit)):
        if value is not None and not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{flag} {value:g}: must be > 0")
    system_path = Path(args.system) if args.system else default_system()
    with read_system(system_path) as system:
        check_overrides(system, overrides)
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
        results = {}
        with atomic_output_dir(args.out, replace_all=True) as staging:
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
            document = {"runs": summaries, "settings": {label: r.settings for label, r in results.items()}}
            (staging / "summary.json").write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps({"runs": summaries}, indent=2))
    else:
        first = next(iter(results.values()))
        print(f"system {system.name} ({system_path}), {args.algorithm}, communication step "
              f"{first.settings['step_s']:g} s, {first.settings['stop_s']:g} s")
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
