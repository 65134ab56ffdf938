"""What produced a result: package version, vehicle, aerodynamic model, options, overrides.

Every command line of the project records this in its ``summary.json`` (the ``provenance``
object), in the first lines of its text tables and in a caption line under every plot, so that a
result found later says which inputs made it:

.. code-block:: json

    {"flexvehicle_version": "0.1.0",
     "command": "flexvehicle stability",
     "vehicle": {"name": "vehicle A", "file": "(embedded)", "sha256": "e5e4b7d4f9c3...", "embedded": true},
     "aero_model": {"name": "vehicle A, eqs. (77)-(83)", "file": "(embedded)", "sha256": "..."},
     "options": {"--mach": 3.3, "--stiffness-scale": 0.5},
     "parameters": {"FlexibleVehicle.stiffness_scale": "0.8"}}

Options are listed under the names the user types (``--stiffness-scale``), with the values the
run used (defaults included).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: How many hex digits of a SHA-256 a caption or table header shows (the JSON has all 64).
SHORT_HASH = 12


def package_version() -> str:
    """The installed flexvehicle version (the distribution's metadata, else ``__version__``)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("flexvehicle")
    except (ImportError, PackageNotFoundError):  # a bundled copy inside an FMU has no metadata
        from . import __version__

        return __version__


def file_sha256(path) -> str | None:
    """SHA-256 of a file's bytes (hex), None when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return None
    return digest.hexdigest()


def _embedded_vehicle_file() -> Path:
    from .vehicle import VEHICLE_A_PATH

    return Path(VEHICLE_A_PATH)


def _embedded_aero_file() -> Path:
    return Path(__file__).resolve().parent / "data" / "aero_vehicle_a.json"


def vehicle_record(vehicle=None) -> dict:
    """Name, file and SHA-256 of ``vehicle`` (None: the embedded vehicle A).

    ``embedded`` is true for the package's own vehicle A (the published case of the paper).
    """
    from .vehicle import vehicle_a

    reference = vehicle_a()
    if vehicle is None:
        vehicle = reference
    embedded = vehicle == reference
    source = vehicle.source_path
    if source is not None and Path(source).resolve() == _embedded_vehicle_file().resolve():
        source = None
    sha = file_sha256(source) if source else file_sha256(_embedded_vehicle_file()) if embedded else None
    return {"name": vehicle.name, "file": source or ("(embedded)" if embedded else "(built in memory)"),
            "sha256": sha, "embedded": bool(embedded)}


def aero_record(vehicle=None) -> dict:
    """The aerodynamic model set ``vehicle`` uses: its file and SHA-256, or the embedded one."""
    path = getattr(vehicle, "aero_model_file", None) if vehicle is not None else None
    if path:
        return {"name": Path(path).name, "file": str(path), "sha256": file_sha256(path)}
    return {"name": "vehicle A, eqs. (77)-(83)", "file": "(embedded)", "sha256": file_sha256(_embedded_aero_file())}


def options_record(args, parser=None) -> dict:
    """The parsed options of a command as ``{"--option-name": value}`` (positionals by name).

    Parameters
    ----------
    args : argparse.Namespace
    parser : argparse.ArgumentParser, optional
        The subcommand's parser: gives the option strings the user types; without it the
        destination names are turned into ``--dest-name``.
    """
    names = {}
    if parser is not None:
        for action in parser._actions:  # noqa: SLF001 -- argparse has no public accessor
            if action.dest in ("help", "handler", "command"):
                continue
            long_options = [o for o in action.option_strings if o.startswith("--")]
            names.setdefault(action.dest, long_options[0] if long_options else action.dest)
    record = {}
    for dest, value in sorted(vars(args).items()):
        if dest in ("handler", "command", "help") or dest.startswith("_") or callable(value):
            continue
        key = names.get(dest, "--" + dest.replace("_", "-"))
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        elif isinstance(value, tuple):
            value = list(value)
        record[key] = value
    return record


def provenance(command: str, args=None, vehicle=None, parameters=None, parser=None, **extra) -> dict:
    """The ``provenance`` object of a summary (see the module docstring).

    Parameters
    ----------
    command : str
        ``"flexvehicle stability"``, ``"flexcosim run"``.
    args : argparse.Namespace, optional
        The parsed options.
    vehicle : flexvehicle.vehicle.Vehicle, optional
        The vehicle of the run (None: the embedded vehicle A); ``False`` when the command has
        no vehicle (``fit``).
    parameters : dict, optional
        ``--param`` overrides, ``{"Component.variable": "value"}``.
    extra
        More entries (e.g. ``system`` for ``flexcosim run``).
    """
    record = {"flexvehicle_version": package_version(), "command": command}
    if vehicle is not False:
        record["vehicle"] = vehicle_record(vehicle)
        record["aero_model"] = aero_record(vehicle)
    if args is not None:
        record["options"] = options_record(args, parser if parser is not None else getattr(args, "_parser", None))
    if parameters is not None:
        record["parameters"] = dict(parameters)
    record.update(extra)
    return record


def _short(sha: str | None) -> str:
    return sha[:SHORT_HASH] if sha else "unreadable"


def caption(record: dict, keys=()) -> str:
    """One line for a plot caption or a table header.

    ``flexvehicle 0.1.0 stability | vehicle A (embedded, sha256 3f0c1a2b4c5d) | aero vehicle A,
    eqs. (77)-(83) | --stiffness-scale 0.5 | FlexibleVehicle.stiffness_scale=0.8``: the
    version, the vehicle, a non-embedded aero model, the options named in ``keys`` (those that
    matter for the figure) and every ``--param`` override. The whole record is in
    ``summary.json``.
    """
    parts = [f"{record.get('command', 'flexvehicle')} ({record.get('flexvehicle_version', '?')})"]
    vehicle = record.get("vehicle")
    if vehicle:
        where = "embedded" if vehicle.get("embedded") else vehicle.get("file")
        parts.append(f"{vehicle['name']} ({where}, sha256 {_short(vehicle.get('sha256'))})")
    aero = record.get("aero_model")
    if aero and aero.get("file") != "(embedded)":
        parts.append(f"aero {aero['name']} (sha256 {_short(aero.get('sha256'))})")
    options = record.get("options", {})
    for key in keys:
        if key in options and options[key] not in (None, False, [], ""):
            value = options[key]
            parts.append(key if value is True else f"{key} {value if not isinstance(value, list) else ','.join(map(str, value))}")
    for name, value in (record.get("parameters") or {}).items():
        parts.append(f"{name}={value}")
    return " | ".join(parts)


def header_lines(record: dict, keys=(), prefix: str = "# ") -> str:
    """:func:`caption` as the first line of a text table (``# ...``)."""
    return f"{prefix}{caption(record, keys)}\n"
