"""The ``flexvehicle`` command line: one module per subcommand in this package.

Each subcommand module defines ``COMMAND`` (its name), ``HELP`` (one line) and
``register(parser)`` that adds its arguments and sets ``handler`` (a function of the parsed
arguments returning the exit code). Modules are discovered automatically. Heavy imports stay
inside the handlers so that ``flexvehicle --help`` is fast.

Bad input (any :class:`flexvehicle.errors.InputError`) prints one line
``flexvehicle <command>: error: <reason>`` to standard error and exits with code 2; a failure of
the environment (disk full, a folder that cannot be written: an :class:`OSError`) prints the same
kind of line and exits with code 1.
"""

from __future__ import annotations

import argparse
import os
import importlib
import pkgutil
import re
import sys

from ..errors import InputError, plain_text

#: What argparse takes for a negative number rather than an option: ``-1``, ``-.5``, ``-1e-3``,
#: ``-inf`` (its own pattern misses the exponent form, so ``--step -1e-3`` was "expected one
#: argument" instead of a range error).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


def accept_negative_numbers(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Let ``parser`` and its subparsers read ``-1e-3`` as a value (then range-checked)."""
    parser._negative_number_matcher = _NEGATIVE_NUMBER  # noqa: SLF001 -- argparse has no public hook
    for action in parser._actions:  # noqa: SLF001
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for sub in action.choices.values():
                accept_negative_numbers(sub)
    return parser


def add_version_option(parser: argparse.ArgumentParser, prog: str) -> None:
    """``--version``: prints ``<prog> <version> (Python <version>, numpy <version>, scipy <version>)``."""

    class _Version(argparse.Action):
        def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs):
            super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                             help="print the version and exit")

        def __call__(self, parser, namespace, values, option_string=None):
            print(version_text(prog))
            parser.exit(0)

    parser.add_argument("--version", action=_Version)


def version_text(prog: str) -> str:
    """``flexvehicle 0.1.0 (Python 3.11.2, numpy 1.26.4, scipy 1.11.4)``."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    from ..provenance import package_version

    parts = [f"Python {platform.python_version()}"]
    for name in ("numpy", "scipy"):
        try:
            parts.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            parts.append(f"{name} not installed")
    return f"{prog} {package_version()} ({', '.join(parts)})"


def environment_failure(error: OSError, out=None) -> str:
    """One line for an :class:`OSError` of the environment (disk full, no permission).

    ``cannot write the results into results/modes: No space left on device (nothing was
    written)`` when the run writes an output folder ``out``, else ``<file>: <reason>``.
    """
    reason = error.strerror or plain_text(error)
    name = os.path.basename(os.path.abspath(os.fspath(out))) if out is not None else None
    if name is not None and (error.filename is None or name in os.fspath(error.filename)):
        return plain_text(f"cannot write the results into {out}: {reason} (nothing was written)")
    if error.filename is None:
        return plain_text(reason)
    return plain_text(f"{error.filename}: {reason}")


def _command_modules():
    modules = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "register") and hasattr(module, "COMMAND"):
            modules.append(module)
    return sorted(modules, key=lambda module: getattr(module, "ORDER", 100))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every discovered subcommand."""
    parser = argparse.ArgumentParser(
        prog="flexvehicle",
        description="Aeroelastic analysis of flexible supersonic flight vehicles (GANAM aerodynamics).",
    )
    add_version_option(parser, "flexvehicle")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules():
        sub = subparsers.add_parser(module.COMMAND, help=module.HELP, description=module.HELP)
        module.register(sub)
    return accept_negative_numbers(parser)


def _subcommand_parser(parser: argparse.ArgumentParser, command: str | None) -> argparse.ArgumentParser:
    """The parser of subcommand ``command`` (``parser`` itself when there is none)."""
    for action in parser._actions:  # noqa: SLF001 -- argparse has no public accessor
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:  # noqa: SLF001
            return action.choices[command]
    return parser


def _end_by_sigterm() -> int:
    """After the clean-up, end the process by SIGTERM again, so that its parent sees the signal
    (a shell shows exit status 143); returns 143 where the signal does not end it."""
    import signal

    sys.stdout.flush()
    sys.stderr.flush()
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no such signal here
        pass
    return 143


def run_handler(prog: str, parser: argparse.ArgumentParser, argv: list[str] | None,
                failures: tuple = ()) -> int:
    """Parse ``argv`` and run the chosen subcommand's handler; returns the exit code.

    The error contract of every command line of the project: an :class:`InputError` prints
    ``<prog> <command>: error: <reason>`` (one line) and gives 2; an exception of a class in
    ``failures`` (``(class, exit code)`` pairs, e.g. an FMU that failed) prints the same line
    and gives its code; Ctrl-C prints ``interrupted`` and gives 130, SIGTERM prints
    ``terminated`` and, after the clean-up (no staging folder is left), ends the process by the
    signal again (exit status 143 in a shell); a closed pipe on standard output
    stops quietly. An ``--out`` that cannot be an output folder is refused before the work
    starts (:func:`flexvehicle.output.check_output_dir`).
    """
    from ..output import check_output_dir
    from ..signals import Terminated, terminate_as_exception

    args, unknown = parser.parse_known_args(argv)
    if unknown:  # argparse would report them with the top-level usage: use the subcommand's
        _subcommand_parser(parser, getattr(args, "command", None)).error(
            f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    args._parser = _subcommand_parser(parser, getattr(args, "command", None))  # provenance: option names
    try:
        with terminate_as_exception():
            if getattr(args, "out", None) is not None:
                check_output_dir(args.out)
            return int(args.handler(args) or 0)
    except InputError as error:
        from ._options import as_typed, option_strings

        print(f"{prog} {args.command}: error: {as_typed(str(error), option_strings(args._parser))}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog} {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{prog} {args.command}: terminated", file=sys.stderr)
        return _end_by_sigterm()
    except BrokenPipeError:  # e.g. `flexvehicle fit ... | head`: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as error:  # the environment failed (disk full, no permission): nothing was committed
        print(f"{prog} {args.command}: error: {environment_failure(error, getattr(args, 'out', None))}",
              file=sys.stderr)
        return 1
    except Exception as error:  # noqa: BLE001 -- only the listed failure classes are handled
        for kind, code in failures:
            if isinstance(error, kind):
                print(f"{prog} {args.command}: error: {plain_text(error)}", file=sys.stderr)
                return code
        raise


def main(argv: list[str] | None = None) -> int:
    """Run the ``flexvehicle`` command; returns the exit code."""
    return run_handler("flexvehicle", build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
