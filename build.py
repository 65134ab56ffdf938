"""Build the project's FMI 2.0 co-simulation FMUs with pythonfmu 0.7.0, and the SSP of scenario A.

Usage::

    python build.py [--out build] [--skip-validate] [--only NAME] [--no-standalone]
                    [--vehicle FILE] [--aero FILE]

builds ``build/FlexibleVehicle.fmu``, ``build/ThrustAtmosphere.fmu``, ``build/Autopilot.fmu``,
``build/Wind.fmu``, ``build/VehicleA.ssp``, ``build/VehicleA_autopilot.ssp`` and
``build/VehicleA_turbulence.ssp`` (the systems of ``ssp/``: scenario A open loop, closed loop
with the autopilot, and in turbulence with the Wind FMU), the standalone FMUs beside them (C
runtime, no Python on the target: ``build/standalone/<name>.fmu`` FMI 2.0,
``build/fmi3/<name>.fmu`` FMI 3.0, and ``build/VehicleA_standalone.ssp``,
``build/VehicleA_autopilot_standalone.ssp``, ``build/VehicleA_turbulence_standalone.ssp``; made by
``build_standalone.py``), prints
what it built, and exits 1 with the problems listed when a build or a validation fails. Files
land in the output folder only when every FMU and SSP built and validated (a failed build leaves it as it was). :func:`build_fmus` does
the same from Python (the tests build into a temporary folder with it).

Design
------
:data:`FMU_DEFINITIONS` lists one :class:`FmuDefinition` per FMU: its name (the slave class
name, which pythonfmu uses as model identifier and file name), its slave script in ``fmu/``
and the unique module name under which the FMU bundles its copy of the ``flexvehicle`` package.
Adding an FMU is adding an entry. An entry with ``skip_if_missing=True`` is skipped with a
printed notice while its script does not exist yet.

For each FMU:

1. Copy ``src/flexvehicle`` (``.py`` files and the package data of ``pyproject.toml``, no
   ``__pycache__``) to a staging folder under the FMU's module name, e.g.
   ``flexvehicle_thrustatmosphere``, and the slaves' base class ``fmu/fmi_guard.py`` as
   ``<that name>_guard.py``. All pythonfmu FMUs in one process share one Python
   interpreter, so each FMU needs its own module names; the package's imports are relative, so
   the renamed copy works as it is. The slave script imports that name (and falls back to
   ``flexvehicle`` when run from the source tree).
2. ``pythonfmu.FmuBuilder.build_FMU(script, dest=..., project_files=[copy],
   canGetAndSetFMUstate=True, canSerializeFMUstate=True)``; the copy lands in ``resources/``,
   which pythonfmu puts on ``sys.path``.
3. Post-process ``modelDescription.xml`` (pythonfmu 0.7.0 writes no units and no
   InitialUnknowns, so a raw build fails ``fmpy validate``):

   - ``UnitDefinitions`` and a ``unit`` on every Real;
   - ``variability="discrete"`` on Integer, Boolean and String inputs/outputs/locals that have
     none (FMI forbids "continuous" for them), ``"fixed"`` on parameters that have none;
   - ``ModelStructure`` rebuilt: ``Outputs`` (with the declared dependencies) and
     ``InitialUnknowns`` (every output with initial calculated/approx and every calculated
     parameter; no dependencies attribute, i.e. on all knowns, which is always correct);
   - ``DefaultExperiment`` from the declaration;
   - the FMU-state capability flags ``canGetAndSetFMUstate`` and ``canSerializeFMUstate``;
   - determinism: ``generationDateAndTime`` dropped and the GUID derived from a SHA-256 of the
     build inputs (this file, the slave script, every bundled file, the pythonfmu version), so
     the same sources give the same modelDescription.xml. The archive is rewritten with sorted
     entries and fixed timestamps, so the whole ``.fmu`` is byte-identical too.

4. Validate with ``fmpy.validation.validate_fmu``.

SSP archives
------------
:data:`SSP_DEFINITIONS` lists one :class:`SspDefinition` per ``.ssp``: its SSD and parameter
files in ``ssp/``. After the FMUs, :func:`build_fmus` packs each SSP whose FMUs (the
``resources/<name>.fmu`` sources of its components) were all built in the same call, with
:func:`flexcosim.ssp.pack_ssp` (sorted entries, fixed timestamps: byte-identical for the same
inputs), and validates it with :func:`flexcosim.ssp.read_system`: the SSD and ``.ssv`` files
against the SSP 1.0 schema (fmpy), every connector, connection and parameter against the
FMUs' model descriptions (names, causalities, types, units). A build of only some FMUs
(``--only``) skips the SSPs that need the others.

Declarations in the slave module
--------------------------------
build.py imports the slave module (as pythonfmu's builder does) and reads three module-level
names:

``UNITS`` (required)
    ``{variable name: unit}`` for every Real variable, e.g. ``{"thrust": "N", "alpha": "rad"}``;
    dimensionless Reals use ``"1"``. A Real without a unit, a unit for a variable that does not
    exist, or a unit missing from :data:`UNIT_BASE_EXPONENTS` fails the build (add new units to
    that table with their SI base-unit exponents).
``OUTPUT_DEPENDENCIES`` (optional)
    ``{output name: [input names]}``: the inputs an output depends on directly at a
    communication point (``[]`` for none: no direct feedthrough, e.g. outputs that depend on
    the state only). Outputs not listed get no ``dependencies`` attribute (FMI: they depend on
    all inputs).
``DEFAULT_EXPERIMENT`` (required)
    ``{"startTime": .., "stopTime": .., "stepSize": ..}`` (any of FMI's four attributes,
    also ``"tolerance"``).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import importlib.util
import math
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterable, Mapping
from fnmatch import fnmatch
from pathlib import Path

ROOT = Path(__file__).resolve().parent
PACKAGE_DIR = ROOT / "src" / "flexvehicle"
FMU_DIR = ROOT / "fmu"
#: The slaves' shared base class (fmu/fmi_guard.py), bundled into every FMU as
#: ``<package_alias>_guard``.
GUARD_MODULE = FMU_DIR / "fmi_guard.py"
#: The native layer compiled in front of pythonfmu's Linux library (see :func:`native_layer`).
NATIVE_SHIM_SOURCE = ROOT / "native" / "fmi2_python_shim.c"
#: Modules the native layer checks in a candidate interpreter before it uses it.
NATIVE_PYTHON_MODULES = ("numpy", "scipy")
#: Environment variable naming the interpreter for native hosts (README "FMI tools").
NATIVE_PYTHON_VARIABLE = "FLEXVEHICLE_PYTHON"


@dataclasses.dataclass(frozen=True)
class FmuDefinition:
    """One FMU to build.

    Attributes
    ----------
    name : str
        Model identifier and file name (``<name>.fmu``); must equal the slave class name.
    script : str
        Slave script, relative to the project root (its module name must be unique).
    package_alias : str
        Module name of the bundled ``flexvehicle`` copy (unique per FMU).
    skip_if_missing : bool
        Skip with a notice, instead of failing, while the script does not exist.
    """

    name: str
    script: str
    package_alias: str
    skip_if_missing: bool = False

    @property
    def script_path(self) -> Path:
        return ROOT / self.script

    @property
    def guard_alias(self) -> str:
        """Module name of the bundled copy of fmu/fmi_guard.py (unique per FMU)."""
        return f"{self.package_alias}_guard"


#: The FMUs of the project (SPEC section 8).
FMU_DEFINITIONS: tuple[FmuDefinition, ...] = (
    FmuDefinition("FlexibleVehicle", "fmu/flexiblevehicle_fmu.py", "flexvehicle_flexiblevehicle"),
    FmuDefinition("ThrustAtmosphere", "fmu/thrustatmosphere_fmu.py",
                  "flexvehicle_thrustatmosphere"),
    FmuDefinition("Autopilot", "fmu/autopilot_fmu.py", "flexvehicle_autopilot"),
    FmuDefinition("Wind", "fmu/wind_fmu.py", "flexvehicle_wind"),
)

@dataclasses.dataclass(frozen=True)
class SspDefinition:
    """One SSP archive to pack.

    Attributes
    ----------
    name : str
        File name without ``.ssp``.
    ssd : str
        The system structure, relative to the project root (stored as ``SystemStructure.ssd``).
    files : tuple of str
        More files for the archive root (parameter sets), relative to the project root.
    """

    name: str
    ssd: str
    files: tuple[str, ...] = ()

    def fmu_sources(self) -> list[str]:
        """The component sources of the SSD (``resources/<name>.fmu``), in SSD order."""
        namespace = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
        root = ET.parse(ROOT / self.ssd).getroot()
        return [component.get("source") for component in root.iter(f"{namespace}Component")]


#: The SSP archives of the project: scenario A (SPEC sections 6 and 8), open and closed loop
#: (SPEC section 10).
SSP_DEFINITIONS: tuple[SspDefinition, ...] = (
    SspDefinition("VehicleA", "ssp/SystemStructure.ssd",
                  ("ssp/VehicleA_elastic.ssv", "ssp/VehicleA_rigid.ssv")),
    SspDefinition("VehicleA_autopilot", "ssp/VehicleA_autopilot.ssd",
                  ("ssp/VehicleA_imu_slope_node.ssv", "ssp/VehicleA_imu_forward.ssv",
                   "ssp/Autopilot_nominal.ssv", "ssp/Autopilot_high_gain.ssv",
                   "ssp/Autopilot_high_gain_notch.ssv")),
    SspDefinition("VehicleA_turbulence", "ssp/VehicleA_turbulence.ssd",
                  ("ssp/VehicleA_elastic.ssv", "ssp/Wind_moderate.ssv", "ssp/Wind_severe.ssv", "ssp/Wind_gust.ssv")),
)

#: Units that may appear in ``UNITS``: exponents of the SI base units (FMI 2.0 BaseUnit).
UNIT_BASE_EXPONENTS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "K": {"K": 1},
    "rad": {"rad": 1},
    "Hz": {"s": -1},
    "1/s": {"s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.s": {"kg": 1, "m": 1, "s": -1},
    "N.m2": {"kg": 1, "m": 3, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "kg/m": {"kg": 1, "m": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "kg.m2/m": {"kg": 1, "m": 1},
}
#: Display units offered with a unit: (name, factor) with display = factor * value.
DISPLAY_UNITS: dict[str, tuple[tuple[str, float], ...]] = {
    "rad": (("deg", 180.0 / math.pi),),
    "rad/s": (("deg/s", 180.0 / math.pi),),
    "m": (("km", 1.0e-3),),
}
_BASE_UNIT_ORDER = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_DEFAULT_EXPERIMENT_KEYS = ("startTime", "stopTime", "tolerance", "stepSize")
_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class BuildError(Exception):
    """A build failed; ``problems`` lists why (one line each)."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


@dataclasses.dataclass(frozen=True)
class BuiltSsp:
    """Result of packing one SSP."""

    name: str
    path: Path
    components: tuple[str, ...]
    n_connections: int
    runs: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class BuiltFmu:
    """Result of building one FMU."""

    name: str
    path: Path
    guid: str
    n_variables: int
    problems: tuple[str, ...]
    validated: bool


# ----------------------------------------------------------------------------- inputs
def package_data_patterns() -> list[str]:
    """The ``[tool.setuptools.package-data]`` patterns of ``flexvehicle`` in pyproject.toml."""
    with open(ROOT / "pyproject.toml", "rb") as handle:
        config = tomllib.load(handle)
    data = config.get("tool", {}).get("setuptools", {}).get("package-data", {})
    return list(data.get("flexvehicle", []))


def package_files() -> list[Path]:
    """Files of the flexvehicle package to bundle (relative paths, sorted): .py and data."""
    patterns = package_data_patterns()
    files = []
    for path in sorted(PACKAGE_DIR.rglob("*")):
        relative = path.relative_to(PACKAGE_DIR)
        if not path.is_file() or "__pycache__" in relative.parts:
            continue
        if path.suffix == ".py" or any(fnmatch(relative.as_posix(), p) for p in patterns):
            files.append(relative)
    return files


def _pythonfmu_version() -> str:
    from importlib.metadata import version
    return version("pythonfmu")


def source_digest(definition: FmuDefinition) -> str:
    """SHA-256 (hex) of everything an FMU is built from; the same inputs, the same FMU."""
    digest = hashlib.sha256()

    def add(label: str, data: bytes) -> None:
        digest.update(f"{label}\0{len(data)}\0".encode())
        digest.update(data)

    add("definition", repr(dataclasses.astuple(definition)).encode())
    add("pythonfmu", _pythonfmu_version().encode())
    add("build.py", Path(__file__).read_bytes())
    add("script", definition.script_path.read_bytes())
    add("guard", GUARD_MODULE.read_bytes())
    add("native", repr(native_configuration()).encode())
    add("pyproject", repr(package_data_patterns()).encode())
    for relative in package_files():
        add(f"package/{relative.as_posix()}", (PACKAGE_DIR / relative).read_bytes())
    return digest.hexdigest()


def guid_for(definition: FmuDefinition) -> str:
    """The GUID an FMU gets: a UUID made of its :func:`source_digest`."""
    return str(uuid.UUID(bytes=bytes.fromhex(source_digest(definition))[:16], version=5))


def copy_package(destination: Path) -> None:
    """Copy the flexvehicle package files (see :func:`package_files`) into ``destination``."""
    for relative in package_files():
        target = destination / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(PACKAGE_DIR / relative, target)


def load_declarations(definition: FmuDefinition) -> dict:
    """``UNITS``, ``OUTPUT_DEPENDENCIES`` and ``DEFAULT_EXPERIMENT`` of the slave module."""
    script = definition.script_path
    if str(script.parent) not in sys.path:
        sys.path.insert(0, str(script.parent))
    if importlib.util.find_spec("flexvehicle") is None:  # not installed: use the source tree
        sys.path.insert(0, str(ROOT / "src"))
    try:
        module = importlib.import_module(script.stem)
    except Exception as error:  # noqa: BLE001 -- reported as a build problem
        raise BuildError([f"{definition.script}: import failed: {type(error).__name__}: "
                          f"{error}"]) from error
    problems = []
    units = getattr(module, "UNITS", None)
    if not isinstance(units, Mapping):
        problems.append(f"{definition.script}: no module-level UNITS dict")
    dependencies = getattr(module, "OUTPUT_DEPENDENCIES", {})
    if not isinstance(dependencies, Mapping):
        problems.append(f"{definition.script}: OUTPUT_DEPENDENCIES must be a dict")
    experiment = getattr(module, "DEFAULT_EXPERIMENT", None)
    if not isinstance(experiment, Mapping):
        problems.append(f"{definition.script}: no module-level DEFAULT_EXPERIMENT dict")
    if problems:
        raise BuildError(problems)
    return {"units": dict(units), "output_dependencies": dict(dependencies),
            "default_experiment": dict(experiment)}


# ----------------------------------------------------------------------------- modelDescription
def _format_number(value: float) -> str:
    return repr(float(value))


def _unit_definitions(units: Iterable[str]) -> ET.Element:
    node = ET.Element("UnitDefinitions")
    for name in sorted(set(units)):
        unit = ET.SubElement(node, "Unit", {"name": name})
        exponents = UNIT_BASE_EXPONENTS[name]
        ET.SubElement(unit, "BaseUnit", {key: str(exponents[key]) for key in _BASE_UNIT_ORDER
                                         if exponents.get(key)})
        for display, factor in DISPLAY_UNITS.get(name, ()):
            ET.SubElement(unit, "DisplayUnit", {"name": display, "factor": repr(factor)})
    return node


def postprocess_model_description(xml_bytes: bytes, declarations: Mapping, guid: str) -> bytes:
    """Complete pythonfmu's modelDescription.xml (see the module docstring); pure function.

    Parameters
    ----------
    xml_bytes : bytes
        modelDescription.xml as pythonfmu wrote it.
    declarations : mapping
        ``units``, ``output_dependencies``, ``default_experiment`` (:func:`load_declarations`).
    guid : str
        The GUID to write.

    Returns
    -------
    bytes
        The new modelDescription.xml (UTF-8, indented, deterministic).

    Raises
    ------
    BuildError
        Listing every declaration problem (missing or unknown units, bad dependencies, ...).
    """
    root = ET.fromstring(xml_bytes)
    problems: list[str] = []
    units: Mapping[str, str] = declarations["units"]
    output_dependencies: Mapping[str, list] = declarations["output_dependencies"]
    experiment: Mapping[str, float] = declarations["default_experiment"]

    root.attrib.pop("generationDateAndTime", None)
    root.set("guid", guid)
    cosimulation = root.find("CoSimulation")
    if cosimulation is None:
        raise BuildError(["modelDescription.xml has no CoSimulation element"])
    cosimulation.set("canGetAndSetFMUstate", "true")
    cosimulation.set("canSerializeFMUstate", "true")

    model_variables = root.find("ModelVariables")
    variables = list(model_variables) if model_variables is not None else []
    index_of: dict[str, int] = {}
    used_units = set()
    for index, variable in enumerate(variables, start=1):
        name = variable.get("name")
        index_of[name] = index
        type_node = variable[0]
        causality = variable.get("causality", "local")
        if type_node.tag == "Real":
            unit = units.get(name)
            if unit is None:
                problems.append(f"Real variable {name!r} has no unit in UNITS")
            elif unit not in UNIT_BASE_EXPONENTS:
                problems.append(f"unit {unit!r} of {name!r} is not in build.py's "
                                "UNIT_BASE_EXPONENTS")
            else:
                type_node.set("unit", unit)
                used_units.add(unit)
        if "variability" not in variable.attrib:
            if causality in ("parameter", "calculatedParameter"):
                variable.set("variability", "fixed")
            elif type_node.tag != "Real":
                variable.set("variability", "discrete")
    for name in sorted(set(units) - set(index_of)):
        problems.append(f"UNITS names {name!r}, which is not a variable")
    for name in sorted(set(units) & set(index_of)):
        if variables[index_of[name] - 1][0].tag != "Real":
            problems.append(f"UNITS gives a unit to {name!r}, which is not a Real")

    causality_of = {v.get("name"): v.get("causality", "local") for v in variables}
    outputs = [v for v in variables if v.get("causality") == "output"]
    for name in sorted(set(output_dependencies)):
        if causality_of.get(name) != "output":
            problems.append(f"OUTPUT_DEPENDENCIES names {name!r}, which is not an output")
        for known in output_dependencies[name]:
            if causality_of.get(known) != "input":
                problems.append(f"OUTPUT_DEPENDENCIES[{name!r}] names {known!r}, "
                                "which is not an input")
    bad_keys = sorted(set(experiment) - set(_DEFAULT_EXPERIMENT_KEYS))
    if bad_keys:
        problems.append(f"DEFAULT_EXPERIMENT has unknown keys {bad_keys}")
    if problems:
        raise BuildError(problems)

    # UnitDefinitions directly after CoSimulation (FMI 2.0 element order).
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if used_units:
        root.insert(list(root).index(cosimulation) + 1, _unit_definitions(used_units))

    # DefaultExperiment just before ModelVariables (after LogCategories).
    for old in root.findall("DefaultExperiment"):
        root.remove(old)
    default = ET.Element("DefaultExperiment", {key: _format_number(experiment[key])
                                               for key in _DEFAULT_EXPERIMENT_KEYS
                                               if key in experiment})
    position = list(root).index(model_variables) if model_variables is not None else len(root)
    root.insert(position, default)

    # ModelStructure: Outputs and InitialUnknowns.
    for old in root.findall("ModelStructure"):
        root.remove(old)
    structure = ET.SubElement(root, "ModelStructure")
    if outputs:
        outputs_node = ET.SubElement(structure, "Outputs")
        for variable in outputs:
            attributes = {"index": str(index_of[variable.get("name")])}
            if variable.get("name") in output_dependencies:
                attributes["dependencies"] = " ".join(
                    str(i) for i in sorted(index_of[k]
                                           for k in output_dependencies[variable.get("name")]))
            ET.SubElement(outputs_node, "Unknown", attributes)
    initial_unknowns = [
        v for v in variables
        if (v.get("causality") == "output"
            and v.get("initial", "calculated") in ("calculated", "approx"))
        or v.get("causality") == "calculatedParameter"]
    if initial_unknowns:
        initial_node = ET.SubElement(structure, "InitialUnknowns")
        for variable in initial_unknowns:
            ET.SubElement(initial_node, "Unknown", {"index": str(index_of[variable.get("name")])})

    ET.indent(root, space="  ")
    text = ET.tostring(root, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n").encode("utf-8")


# ----------------------------------------------------------------------------- native layer
def native_configuration() -> tuple:
    """What the native layer of an FMU is made of: compiler, shim source, recorded interpreter.

    Part of :func:`source_digest` (so of the GUID): the same sources, compiler and build
    interpreter give the same binary.
    """
    compiler = shutil.which(os.environ.get("CC", "cc"))
    source = NATIVE_SHIM_SOURCE.read_bytes() if NATIVE_SHIM_SOURCE.is_file() else b""
    return (compiler, hashlib.sha256(source).hexdigest(), build_interpreter(), NATIVE_PYTHON_MODULES,
            NATIVE_PYTHON_VARIABLE)


def build_interpreter() -> str:
    """The interpreter recorded in the native layer: ``<sys.prefix>/bin/python3`` if it exists
    (one name for ``python``, ``python3``, ``python3.11`` of one environment, a virtual
    environment's own), else ``sys.executable``."""
    candidate = Path(sys.prefix) / "bin" / "python3"
    return str(candidate) if candidate.is_file() else sys.executable


_NATIVE_CACHE: dict[tuple, bytes | None] = {}

#: Where the native layer finds pythonfmu's linux64 library (``SHIM_INNER_DIRECTORY`` and
#: ``SHIM_INNER_SUFFIX`` of ``native/fmi2_python_shim.c``, inside the resources folder).
PYTHONFMU_LIBRARY_ENTRY = "resources/linux64/{identifier}.pythonfmu"


def native_layer(echo: Callable[[str], None] = print) -> bytes | None:
    """The native layer (``native/fmi2_python_shim.c``) compiled for linux64, or None.

    Compiled once per configuration with the system C compiler (``$CC``, default ``cc``) as a
    shared library that build.py ships as ``binaries/linux64/<modelIdentifier>.so`` in front
    of pythonfmu's library (moved to ``resources/linux64/<modelIdentifier>.pythonfmu``). It records the build
    interpreter (:func:`build_interpreter`) as the fallback Python of native hosts. Nothing in it is
    FMU-specific. Without a compiler (or if compiling fails) it returns None after printing
    a notice: the FMU then keeps pythonfmu's own binary, which loads only in Python hosts.
    """
    configuration = native_configuration()
    if configuration in _NATIVE_CACHE:
        return _NATIVE_CACHE[configuration]
    compiler = configuration[0]
    result = None
    executable = build_interpreter()
    if compiler is None:
        echo(f"notice: no C compiler ({os.environ.get('CC', 'cc')}) found: the FMUs keep "
             "pythonfmu's own linux64 binary, which loads only in Python hosts (README, FMI tools)")
    elif any(c in executable for c in '"\\\n'):
        echo(f"notice: the build interpreter path {executable!r} cannot be recorded in the native "
             "layer; the FMUs keep pythonfmu's own linux64 binary")
    else:
        with tempfile.TemporaryDirectory(prefix="build-native-") as staging:
            output = Path(staging) / "shim.so"
            command = [compiler, "-std=gnu99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
                       "-Wall", "-Wno-format-truncation",
                       f'-DSHIM_BUILD_PYTHON="{executable}"',
                       f'-DSHIM_REQUIRED_MODULES="{" ".join(NATIVE_PYTHON_MODULES)}"',
                       f'-DSHIM_PYTHON_VARIABLE="{NATIVE_PYTHON_VARIABLE}"',
                       "-o", str(output), str(NATIVE_SHIM_SOURCE), "-ldl", "-lpthread"]
            try:
                completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
            except OSError as error:
                completed = None
                detail = str(error)
            if completed is not None and completed.returncode == 0 and output.is_file():
                result = output.read_bytes()
            else:
                if completed is not None:
                    detail = (completed.stderr or completed.stdout).strip().splitlines()
                    detail = detail[-1] if detail else f"exit {completed.returncode}"
                echo(f"notice: compiling the native layer with {compiler} failed ({detail}): the "
                     "FMUs keep pythonfmu's own linux64 binary, which loads only in Python hosts")
    _NATIVE_CACHE[configuration] = result
    return result


def native_binaries(identifier: str, entries: Mapping[str, bytes],
                    echo: Callable[[str], None] = print) -> dict[str, bytes]:
    """Archive entries that put the native layer in front of pythonfmu's linux64 library.

    Returns ``{}`` when there is no native layer (see :func:`native_layer`) or no linux64
    binary; else ``binaries/linux64/<identifier>.so`` (the layer) and
    :data:`PYTHONFMU_LIBRARY_ENTRY` (pythonfmu's library). The latter lives in ``resources/``,
    not ``binaries/``: it resolves its Python symbols only once the layer has loaded a
    libpython, so nothing that loads every library of ``binaries/linux64`` may find it there.
    """
    library = f"binaries/linux64/{identifier}.so"
    if library not in entries:
        return {}
    shim = native_layer(echo)
    if shim is None:
        return {}
    return {library: shim, PYTHONFMU_LIBRARY_ENTRY.format(identifier=identifier): entries[library]}


def rewrite_fmu(path: Path, model_description: bytes, identifier: str | None = None) -> None:
    """Rewrite the FMU archive: new modelDescription.xml, sorted entries, fixed timestamps.

    With ``identifier``, the native layer goes in front of pythonfmu's linux64 library
    (:func:`native_binaries`).
    """
    with zipfile.ZipFile(path) as archive:
        entries = {info.filename: archive.read(info) for info in archive.infolist()
                   if not info.is_dir() and "__pycache__" not in info.filename
                   and not info.filename.endswith(".pyc")}
    entries["modelDescription.xml"] = model_description
    if identifier is not None:
        entries.update(native_binaries(identifier, entries))
    names = ["modelDescription.xml"] + sorted(n for n in entries if n != "modelDescription.xml")
    temporary = path.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in names:
            info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, entries[name])
    temporary.replace(path)


def read_model_description(path: Path) -> bytes:
    """The modelDescription.xml of an FMU file."""
    with zipfile.ZipFile(path) as archive:
        return archive.read("modelDescription.xml")


# ----------------------------------------------------------------------------- building
def build_one(definition: FmuDefinition, out_dir: Path, validate: bool = True) -> BuiltFmu:
    """Build, post-process and (optionally) validate one FMU into ``out_dir``."""
    from pythonfmu import FmuBuilder

    script = definition.script_path
    declarations = load_declarations(definition)
    guid = guid_for(definition)
    destination = Path(out_dir) / f"{definition.name}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"build-{definition.name}-") as staging:
        bundle = Path(staging) / definition.package_alias
        copy_package(bundle)
        guard = Path(staging) / f"{definition.guard_alias}.py"
        shutil.copyfile(GUARD_MODULE, guard)
        try:
            FmuBuilder.build_FMU(script, dest=destination, project_files=[bundle, guard],
                                 canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        except Exception as error:  # noqa: BLE001 -- reported as a build problem
            raise BuildError([f"{definition.name}: pythonfmu build failed: "
                              f"{type(error).__name__}: {error}"]) from error
    raw = read_model_description(destination)
    identifier = ET.fromstring(raw).find("CoSimulation").get("modelIdentifier")
    if identifier != definition.name:
        raise BuildError([f"{definition.name}: the slave class in {definition.script} is "
                          f"{identifier!r}; it must be named {definition.name!r}"])
    try:
        model_description = postprocess_model_description(raw, declarations, guid)
    except BuildError as error:
        raise BuildError([f"{definition.name}: {p}" for p in error.problems]) from None
    rewrite_fmu(destination, model_description, identifier)
    n_variables = len(ET.fromstring(model_description).find("ModelVariables"))
    problems: tuple[str, ...] = ()
    if validate:
        from fmpy.validation import validate_fmu
        problems = tuple(validate_fmu(str(destination)))
    return BuiltFmu(definition.name, destination, guid, n_variables, problems, validate)


def build_fmus(out_dir: str | Path = "build", *, validate: bool = True,
               names: Iterable[str] | None = None,
               definitions: Iterable[FmuDefinition] = FMU_DEFINITIONS,
               ssps: Iterable[SspDefinition] = SSP_DEFINITIONS,
               echo: Callable[[str], None] = print, standalone: bool = True,
               vehicle_file: str | None = None, aero_model_file: str | None = None) -> list[BuiltFmu]:
    """Build the FMUs (and SSPs) into ``out_dir``; files land only if everything built and validated.

    Parameters
    ----------
    out_dir : path
        Output folder (created if missing).
    validate : bool
        Run ``fmpy.validation.validate_fmu`` on each FMU and fail on any problem.
    names : iterable of str, optional
        Build only these definitions (default: all).
    definitions : iterable of FmuDefinition
        The FMU list (default :data:`FMU_DEFINITIONS`).
    ssps : iterable of SspDefinition
        SSPs to pack after the FMUs (default :data:`SSP_DEFINITIONS`); an SSP is packed only
        when every FMU it needs is among the FMUs built in this call.
    echo : callable
        Receives one line per FMU built or skipped.
    standalone : bool
        Also build the standalone FMUs (C runtime, FMI 2.0 in ``standalone/``, FMI 3.0 in
        ``fmi3/``) of the FMUs built, and their SSPs (``<name>_standalone.ssp``); see
        ``build_standalone.py``. Without a C compiler they are skipped with a notice.
    vehicle_file, aero_model_file : str, optional
        The vehicle and aerodynamic model the standalone vehicle FMU is built for (its modal
        analysis is done here; default vehicle A).

    Returns
    -------
    list of BuiltFmu
        With paths inside ``out_dir``.

    Raises
    ------
    BuildError
        With every problem found (missing script, declaration errors, validation problems).
    """
    try:
        from flexvehicle.output import atomic_output_dir
    except ImportError:  # not installed: use the source tree
        sys.path.insert(0, str(ROOT / "src"))
        from flexvehicle.output import atomic_output_dir
    wanted = set(names) if names is not None else None
    selected = [d for d in definitions if wanted is None or d.name in wanted]
    if wanted is not None and len(selected) != len(wanted):
        unknown = sorted(wanted - {d.name for d in selected})
        raise BuildError([f"unknown FMU name(s): {', '.join(unknown)}"])
    out_dir = Path(out_dir)
    built: list[BuiltFmu] = []
    problems: list[str] = []
    lines: list[str] = []
    with atomic_output_dir(out_dir) as staging:
        for definition in selected:
            if not definition.script_path.exists():
                if definition.skip_if_missing:
                    lines.append(f"skipped {definition.name}: {definition.script} does not "
                                 "exist yet")
                    continue
                problems.append(f"{definition.name}: {definition.script} does not exist")
                continue
            try:
                result = build_one(definition, Path(staging), validate=validate)
            except BuildError as error:
                problems.extend(error.problems)
                continue
            problems.extend(f"{definition.name}: fmpy validation: {p}" for p in result.problems)
            built.append(result)
        if problems:
            raise BuildError(problems)
        packed = []
        fmus = {f"resources/{result.path.name}": result.path for result in built}
        for ssp in ssps:
            if not all(source in fmus for source in ssp.fmu_sources()):
                continue
            try:
                packed.append(build_ssp(ssp, fmus, Path(staging), validate=validate))
            except BuildError as error:
                problems.extend(error.problems)
        if problems:
            raise BuildError(problems)
        standalone_built, standalone_packed = [], []
        if standalone:
            standalone_built, standalone_packed = build_standalone_fmus(
                built, ssps, Path(staging), vehicle_file, aero_model_file, lines, validate)
    for line in lines:
        echo(line)
    final = []
    for result in built:
        path = out_dir / result.path.name
        final.append(dataclasses.replace(result, path=path))
        checked = "validated by fmpy, no problems" if result.validated else "not validated"
        echo(f"built {path}: {result.n_variables} variables, guid {result.guid}, {checked}")
    for result in standalone_built:
        relative = result.path.relative_to(result.path.parent.parent)
        echo(f"built {out_dir / relative}: standalone C, FMI {result.fmi_version}, {result.n_variables} "
             f"variables, token {result.token}, validated by fmpy, no problems")
    for result in packed + standalone_packed:
        checked = "checked against the FMUs" if validate else "not validated"
        echo(f"built {out_dir / result.path.name}: {len(result.components)} components "
             f"({', '.join(result.components)}), {result.n_connections} connections, runs "
             f"{', '.join(result.runs) or 'none'}, {checked}")
    return final


def standalone_module():
    """``build_standalone.py`` beside this file, as a module (it is not an installed package)."""
    name = "flexvehicle_build_standalone"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "build_standalone.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def build_standalone_fmus(built: list[BuiltFmu], ssps: Iterable[SspDefinition], staging: Path,
                          vehicle_file: str | None, aero_model_file: str | None, lines: list[str],
                          validate: bool) -> tuple[list, list[BuiltSsp]]:
    """The standalone FMUs of the Python FMUs ``built`` (build_standalone.py) and their SSPs.

    Returns (built standalone FMUs, packed SSPs). Without a C compiler, or while a C model does
    not exist yet, appends a notice to ``lines`` and builds what it can. Raises
    :class:`BuildError` on a failed standalone build (the Python FMUs are then not written
    either: a build is all or nothing).
    """
    standalone = standalone_module()
    options = standalone.BuildOptions(vehicle_file, aero_model_file)
    try:
        results = standalone.build_standalone(standalone.STANDALONE_DEFINITIONS,
                                              {result.name: result.path for result in built}, staging,
                                              options, echo=lines.append)
    except standalone.StandaloneUnavailable as error:
        lines.append(f"notice: the standalone FMUs (C runtime, no Python on the target) were not built: {error}; "
                     "the Python FMUs are complete")
        return [], []
    except standalone.StandaloneError as error:
        raise BuildError([f"standalone: {p}" for p in error.problems]) from None
    fmi2 = {f"resources/{r.path.name}": r.path for r in results if r.fmi_version == "2.0"}
    packed = []
    for ssp in ssps:
        if all(source in fmi2 for source in ssp.fmu_sources()):
            packed.append(build_ssp(dataclasses.replace(ssp, name=f"{ssp.name}_standalone"), fmi2, staging,
                                    validate=validate))
    return results, packed


def build_ssp(definition: SspDefinition, fmus: dict[str, Path], out_dir: Path,
              validate: bool = True) -> BuiltSsp:
    """Pack one SSP into ``out_dir`` with the FMUs ``{"resources/<name>.fmu": path}``; check it.

    Raises
    ------
    BuildError
        If a file is missing or the SSP does not validate (schema, FMU variables, units).
    """
    try:
        from flexcosim.ssp import pack_ssp, read_system
        from flexvehicle.errors import InputError
    except ImportError:  # not installed: use the source tree
        sys.path.insert(0, str(ROOT / "src"))
        from flexcosim.ssp import pack_ssp, read_system
        from flexvehicle.errors import InputError
    missing = [name for name in (definition.ssd, *definition.files) if not (ROOT / name).is_file()]
    if missing:
        raise BuildError([f"{definition.name}.ssp: {name} does not exist" for name in missing])
    destination = Path(out_dir) / f"{definition.name}.ssp"
    resources = {source: fmus[source] for source in definition.fmu_sources()}
    pack_ssp(destination, ROOT / definition.ssd, [ROOT / name for name in definition.files], resources)
    try:
        with read_system(destination, check=validate) as system:
            return BuiltSsp(definition.name, destination, tuple(system.components),
                            len(system.connections), tuple(system.runs))
    except InputError as error:
        raise BuildError([f"{definition.name}.ssp: {error}"]) from None


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python build.py [--out build] [--skip-validate]``."""
    parser = argparse.ArgumentParser(description="Build the project's FMUs: the pythonfmu FMI 2.0 FMUs, and the "
                                     "standalone C FMUs (FMI 2.0 and 3.0) beside them.")
    parser.add_argument("--out", default=str(ROOT / "build"),
                        help="output folder (default: build/ in the project)")
    parser.add_argument("--skip-validate", action="store_true",
                        help="do not run fmpy's validation")
    parser.add_argument("--only", action="append", metavar="NAME",
                        help="build only this FMU (repeatable)")
    parser.add_argument("--no-standalone", action="store_true",
                        help="do not build the standalone (C runtime) FMUs")
    parser.add_argument("--vehicle", metavar="FILE",
                        help="vehicle JSON the standalone FlexibleVehicle FMU is built for (default vehicle A)")
    parser.add_argument("--aero", metavar="FILE",
                        help="aerodynamic model-set JSON of the standalone FlexibleVehicle FMU (default: the vehicle's)")
    args = parser.parse_args(argv)
    for option, value in (("--vehicle", args.vehicle), ("--aero", args.aero)):
        if value is not None and not Path(value).is_file():
            print(f"build.py: error: {option} {value}: no such file", file=sys.stderr)
            return 2
    try:
        build_fmus(args.out, validate=not args.skip_validate, names=args.only, standalone=not args.no_standalone,
                   vehicle_file=args.vehicle, aero_model_file=args.aero)
    except BuildError as error:
        print("build.py: error: the build failed:", file=sys.stderr)
        for problem in error.problems:
            print(f"  - {problem}", file=sys.stderr)
        return 1
    except ValueError as error:  # flexvehicle.errors.InputError: a bad --out
        print(f"build.py: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
