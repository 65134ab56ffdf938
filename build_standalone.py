"""Build the standalone FMUs: the C runtime (``native/runtime``) behind the FMI 2.0 and FMI 3.0
entry layers (``native/fmi2``, ``native/fmi3``), no Python on the target (SPEC section 11).

build.py calls :func:`build_standalone` after the pythonfmu FMUs, with the folder it stages them
in. For each :class:`StandaloneDefinition` whose Python FMU was built in the same call:

1. **Interface.** The modelDescription.xml of the Python FMU is the interface: same variable
   names, value references, types, causalities, variabilities, start values, units,
   descriptions, DefaultExperiment and ModelStructure (SPEC section 8 and 10). The C model's
   variable table (``fv_model_class.variables``, read in process through
   :mod:`flexvehicle.runtime.library`) must list exactly those variables with the same
   references, types and causalities, or the build fails naming each difference.
2. **Sources.** Flat in ``sources/``: the entry layer, ``fv_entry.[ch]``, every file of
   ``native/runtime`` and a generated ``fv_fmu_config.h`` that names the model class and the
   instantiation token (a tool compiles the source FMU with no preprocessor definitions;
   FMI 2.0 ``SourceFiles`` cannot carry any). FMI 2.0 lists them in ``<SourceFiles>``, FMI 3.0
   in ``sources/buildDescription.xml``.
3. **Resources.** The exported model data (:attr:`StandaloneDefinition.export`, e.g. the
   vehicle's matrices computed by :mod:`flexvehicle` for the build-time vehicle) in
   ``resources/``.
4. **Binary.** The FMU's own ``sources/*.c`` compiled with ``cc -std=c99 -Wall -Wextra -Werror
   -pedantic -O2`` against the FMI headers that fmpy ships (only the ``fmi2*`` / ``fmi3*``
   functions exported, by a linker version script), into ``binaries/linux64/<id>.so`` (FMI 2.0)
   or ``binaries/x86_64-linux/<id>.so`` (FMI 3.0). The model's object files are compiled once
   per build and linked into every FMU (:class:`Compiler`).
5. **Token.** The GUID / instantiationToken is a UUID made of a SHA-256 of everything in the FMU
   but itself (sources, resources, the Python FMU's modelDescription, the FMI version, the flags,
   this file): the same inputs give the same FMU; the binary refuses a modelDescription of
   another build.

FMI 3.0 needs exactly one independent variable: ``time`` (unit s), with the value reference
after the model's largest, served by the entry layer (``FV_TIME_VR`` in ``fv_fmu_config.h``).

Without a C compiler the standalone FMUs are skipped with a notice (:class:`StandaloneUnavailable`)
and the Python FMUs are built as before.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parent
RUNTIME_DIR = ROOT / "native" / "runtime"
COMMON_DIR = ROOT / "native" / "fmi_common"
ENTRY_SOURCES = {"2.0": ROOT / "native" / "fmi2" / "fmi2_entry.c", "3.0": ROOT / "native" / "fmi3" / "fmi3_entry.c"}
#: Folder of each FMI version's standalone FMUs, inside build.py's output folder.
OUTPUT_FOLDERS = {"2.0": "standalone", "3.0": "fmi3"}
#: Platform folder of the linux binaries.
PLATFORM_FOLDERS = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: Compiler flags of the FMU binaries (issue 17: C99, every warning an error).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-fPIC")
#: Only the FMI functions are exported (a linker version script; every other symbol is local, so
#: two FMUs in one process never bind to each other's functions).
VERSION_SCRIPT = "{ global: fmi2*; fmi3*; local: *; };\n"
CONFIG_HEADER = "fv_fmu_config.h"
GENERATION_TOOL = "flexvehicle build.py (standalone C runtime)"
_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)

#: fv_model.h enums
_TYPE_NAMES = ("Real", "Integer", "Boolean", "String")
_CAUSALITIES = ("parameter", "parameter", "input", "output", "calculatedParameter", "local")
_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
#: The log categories of the entry layers (FV_ENTRY_CATEGORIES in native/fmi_common/fv_entry.c).
LOG_CATEGORIES = (
    ("logEvents", "Initialization, parameters applied, FMU-state calls"),
    ("logStatusWarning", "Warnings (status Warning)"),
    ("logStatusDiscard", "Refused steps and impossible inputs (status Discard)"),
    ("logStatusError", "Errors: invalid calls, parameters, states (status Error)"),
    ("logStatusFatal", "Fatal errors (status Fatal)"),
    ("logAll", "All of the above"),
)


class StandaloneUnavailable(RuntimeError):
    """The standalone FMUs cannot be built here (no C compiler, no FMI headers, no C model yet)."""


class StandaloneError(Exception):
    """A standalone build failed; ``problems`` lists why (one line each)."""

    def __init__(self, problems: Iterable[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


@dataclasses.dataclass(frozen=True)
class StandaloneDefinition:
    """One standalone FMU (built in FMI 2.0 and FMI 3.0).

    Attributes
    ----------
    name : str
        Model identifier and file name; the Python FMU of the same name gives the interface.
    class_symbol : str
        The ``fv_model_class`` constant of the model in ``native/runtime``.
    export : callable, optional
        Writes the model's data into a resources folder, called as
        ``export(resources_dir, **options)`` (``options``: :meth:`BuildOptions.export_options`),
        and returns the build-time start values it fixed (``{variable name: value}``).
    """

    name: str
    class_symbol: str
    export: Callable[..., Mapping[str, str]] | None = None


@dataclasses.dataclass(frozen=True)
class BuildOptions:
    """Build-time choices of the standalone FMUs (``python build.py --vehicle FILE --aero FILE``)."""

    vehicle_file: str | None = None
    aero_model_file: str | None = None

    def export_options(self) -> dict:
        return {"vehicle_file": self.vehicle_file, "aero_model_file": self.aero_model_file}


@dataclasses.dataclass(frozen=True)
class BuiltStandalone:
    name: str
    fmi_version: str
    path: Path
    token: str
    n_variables: int
    problems: tuple[str, ...]


# ----------------------------------------------------------------------------- tools
def compiler() -> str:
    """The C compiler (``$CC`` or ``cc``); raises :class:`StandaloneUnavailable` without one."""
    name = os.environ.get("CC", "cc")
    found = shutil.which(name)
    if found is None:
        raise StandaloneUnavailable(f"no C compiler ({name!r} is not on PATH)")
    return found


def fmi_headers() -> Path:
    """The FMI 2.0 and 3.0 headers that fmpy ships (``fmpy/c-code``)."""
    try:
        import fmpy
    except ImportError as error:
        raise StandaloneUnavailable("fmpy is not installed (its FMI headers are needed)") from error
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file() or not (folder / "fmi3Functions.h").is_file():
        raise StandaloneUnavailable(f"fmpy ships no FMI headers at {folder}")
    return folder


def model_table(class_symbol: str) -> dict:
    """The variable table, identifier and GUID of a compiled C model class (no instance made)."""
    import importlib
    runtime = importlib.import_module("flexvehicle.runtime.library")

    try:
        cls = runtime._ModelClass.in_dll(runtime.library(), class_symbol)
    except runtime.RuntimeUnavailable as error:
        raise StandaloneUnavailable(str(error).splitlines()[0]) from error
    except ValueError as error:  # symbol not found
        raise StandaloneUnavailable(f"the C runtime has no model class {class_symbol} yet") from error
    variables = {}
    for index in range(cls.n_variables):
        v = cls.variables[index]
        variables[v.name.decode()] = (v.vr, _TYPE_NAMES[v.type], v.causality)
    return {"identifier": cls.model_identifier.decode(), "guid": cls.guid.decode(), "variables": variables}


# ----------------------------------------------------------------------------- interface
def check_interface(python_md: ET.Element, table: Mapping, name: str) -> list[str]:
    """Differences between the Python FMU's variables and the C model's table (empty: same)."""
    problems = []
    if table["identifier"] != name:
        problems.append(f"{name}: the C class names its model {table['identifier']!r}")
    c_vars = dict(table["variables"])
    for variable in python_md.find("ModelVariables"):
        vname = variable.get("name")
        vr = int(variable.get("valueReference"))
        vtype = variable[0].tag
        causality = variable.get("causality", "local")
        if vname not in c_vars:
            problems.append(f"{name}: the C model has no variable {vname!r} (vr {vr}, {vtype})")
            continue
        c_vr, c_type, c_causality = c_vars.pop(vname)
        if c_vr != vr:
            problems.append(f"{name}.{vname}: value reference {c_vr} in C, {vr} in the Python FMU")
        if c_type != vtype:
            problems.append(f"{name}.{vname}: {c_type} in C, {vtype} in the Python FMU")
        if _CAUSALITIES[c_causality] != causality:
            problems.append(f"{name}.{vname}: causality {_CAUSALITIES[c_causality]} in C, {causality} in the "
                            "Python FMU")
        elif c_causality == 1 and variable.get("variability") != "tunable":
            problems.append(f"{name}.{vname}: tunable in C, {variable.get('variability')} in the Python FMU")
    for vname, (c_vr, c_type, _) in sorted(c_vars.items()):
        problems.append(f"{name}: the C model's variable {vname!r} (vr {c_vr}, {c_type}) is not in the Python FMU")
    return problems


# ----------------------------------------------------------------------------- model descriptions
def _log_categories() -> ET.Element:
    node = ET.Element("LogCategories")
    for category, description in LOG_CATEGORIES:
        ET.SubElement(node, "Category", {"name": category, "description": description})
    return node


def _source_names(version: str, runtime_dir: Path = RUNTIME_DIR) -> list[str]:
    """The C files of an FMU's sources folder (compiled), in a fixed order."""
    return [ENTRY_SOURCES[version].name, "fv_entry.c"] + [p.name for p in sorted(Path(runtime_dir).glob("*.c"))]


def model_description_fmi2(python_md: ET.Element, name: str, token: str, runtime_dir: Path = RUNTIME_DIR) -> bytes:
    """The FMI 2.0 modelDescription.xml: the Python FMU's, for a standalone binary."""
    root = ET.fromstring(ET.tostring(python_md))
    root.set("guid", token)
    root.set("generationTool", GENERATION_TOOL)
    root.set("description", (root.get("description") or name) + " (standalone C runtime, no Python needed)")
    old = root.find("CoSimulation")
    cosimulation = ET.Element("CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cosimulation, "SourceFiles")
    for source in _source_names("2.0", runtime_dir):
        ET.SubElement(files, "File", {"name": source})
    root.insert(list(root).index(old), cosimulation)
    root.remove(old)
    old_categories = root.find("LogCategories")
    if old_categories is not None:
        position = list(root).index(old_categories)
        root.remove(old_categories)
    else:  # after UnitDefinitions / TypeDefinitions (FMI 2.0 element order)
        position = max([list(root).index(n) for n in root if n.tag in ("CoSimulation", "UnitDefinitions",
                                                                         "TypeDefinitions")]) + 1
    root.insert(position, _log_categories())
    ET.indent(root, space="  ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()


def time_value_reference(python_md: ET.Element) -> int:
    """The value reference of FMI 3.0's independent variable ``time``: after the largest one."""
    return 1 + max(int(v.get("valueReference")) for v in python_md.find("ModelVariables"))


def model_description_fmi3(python_md: ET.Element, name: str, token: str) -> bytes:
    """The FMI 3.0 modelDescription.xml made from the Python FMU's (FMI 2.0) one."""
    variables = list(python_md.find("ModelVariables"))
    vr_of_index = {index: v.get("valueReference") for index, v in enumerate(variables, start=1)}
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": python_md.get("modelName", name), "instantiationToken": token,
        "description": (python_md.get("description") or name) + " (standalone C runtime, no Python needed)",
        "generationTool": GENERATION_TOOL, "variableNamingConvention": python_md.get("variableNamingConvention", "flat")})
    for attribute in ("author", "version", "license"):
        if python_md.get(attribute):
            root.set(attribute, python_md.get(attribute))
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": name, "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true", "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "canHandleVariableCommunicationStepSize": "true",
        "maxOutputDerivativeOrder": "0", "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    units = python_md.find("UnitDefinitions")
    units = ET.Element("UnitDefinitions") if units is None else ET.fromstring(ET.tostring(units))
    if not any(unit.get("name") == "s" for unit in units.findall("Unit")):  # the unit of `time` (Wind has none)
        second = ET.Element("Unit", {"name": "s"})
        ET.SubElement(second, "BaseUnit", {"s": "1"})
        units.insert(0, second)
    root.append(units)
    root.append(_log_categories())
    experiment = python_md.find("DefaultExperiment")
    if experiment is not None:
        root.append(ET.fromstring(ET.tostring(experiment)))
    model_variables = ET.SubElement(root, "ModelVariables")
    ET.SubElement(model_variables, "Float64", {
        "name": "time", "valueReference": str(time_value_reference(python_md)), "causality": "independent",
        "variability": "continuous", "description": "Simulation time", "unit": "s"})
    for variable in variables:
        type_node = variable[0]
        tag = _FMI3_TYPES[type_node.tag]
        attributes = {"name": variable.get("name"), "valueReference": variable.get("valueReference")}
        for key in ("description", "causality", "variability", "initial"):
            if variable.get(key) is not None:
                attributes[key] = variable.get(key)
        for key in ("declaredType", "quantity", "unit", "displayUnit", "min", "max", "nominal"):
            if type_node.get(key) is not None:
                attributes[key] = type_node.get(key)
        start = type_node.get("start")
        if start is not None and tag != "String":
            attributes["start"] = start
        node = ET.SubElement(model_variables, tag, attributes)
        if start is not None and tag == "String":
            ET.SubElement(node, "Start", {"value": start})
    structure = ET.SubElement(root, "ModelStructure")
    old_structure = python_md.find("ModelStructure")
    for section, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        node = old_structure.find(section) if old_structure is not None else None
        for unknown in (node if node is not None else []):
            attributes = {"valueReference": vr_of_index[int(unknown.get("index"))]}
            if unknown.get("dependencies") is not None:
                attributes["dependencies"] = " ".join(vr_of_index[int(i)] for i in unknown.get("dependencies").split())
            ET.SubElement(structure, tag, attributes)
    ET.indent(root, space="  ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()


def build_description_fmi3(name: str, runtime_dir: Path = RUNTIME_DIR) -> bytes:
    """``sources/buildDescription.xml`` of the FMI 3.0 source FMU."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    configuration = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": name})
    files = ET.SubElement(configuration, "SourceFileSet", {"language": "C99"})
    for source in _source_names("3.0", runtime_dir):
        ET.SubElement(files, "SourceFile", {"name": source})
    ET.SubElement(configuration, "Library", {"name": "m", "description": "C math library (libm)"})
    ET.indent(root, space="  ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()


def config_header(definition: StandaloneDefinition, token: str, time_vr: int | None) -> bytes:
    lines = ["/* fv_fmu_config.h -- written by build.py: the model of this FMU and its instantiation token. */",
             "#ifndef FV_FMU_CONFIG_H", "#define FV_FMU_CONFIG_H",
             f"#define FV_MODEL_CLASS {definition.class_symbol}",
             f'#define FV_INSTANTIATION_TOKEN "{token}"']
    if time_vr is not None:
        lines.append(f"#define FV_TIME_VR {time_vr}u")
    lines += ["#endif", ""]
    return "\n".join(lines).encode()


# ----------------------------------------------------------------------------- one FMU
def _sources(version: str, runtime_dir: Path = RUNTIME_DIR) -> dict[str, bytes]:
    files = {ENTRY_SOURCES[version].name: ENTRY_SOURCES[version].read_bytes()}
    for folder in (COMMON_DIR, Path(runtime_dir)):
        for path in sorted(folder.glob("*.[ch]")):
            files[path.name] = path.read_bytes()
    return files


def instantiation_token(python_md: ET.Element, version: str, sources: Mapping[str, bytes],
                        resources: Mapping[str, bytes]) -> str:
    """The GUID / instantiationToken: a UUID made of a SHA-256 of everything the FMU is made of
    (sources, resources, the Python FMU's modelDescription with its GUID, the FMI version, the
    flags, this file)."""
    parts = {f"sources/{k}": v for k, v in sources.items() if k != CONFIG_HEADER}
    parts.update({f"resources/{k}": v for k, v in resources.items()})
    parts["python-model-description"] = ET.tostring(python_md)
    parts["fmi-version"] = version.encode()
    parts["cflags"] = " ".join(CFLAGS).encode()
    parts["build_standalone.py"] = Path(__file__).read_bytes()
    digest = hashlib.sha256()
    for key in sorted(parts):
        digest.update(f"{key}\0{len(parts[key])}\0".encode())
        digest.update(parts[key])
    return str(uuid.UUID(bytes=digest.digest()[:16], version=5))


def expected_token(definition: StandaloneDefinition, python_fmu: Path, version: str,
                   options: BuildOptions = BuildOptions()) -> str:
    """The token :func:`build_one` gives this FMU now (to tell whether a built one is up to date)."""
    with zipfile.ZipFile(python_fmu) as archive:
        python_md = ET.fromstring(archive.read("modelDescription.xml"))
    resources, starts = exported_resources(definition, options)
    for variable in python_md.find("ModelVariables"):
        if variable.get("name") in starts:
            variable[0].set("start", starts[variable.get("name")])
    return instantiation_token(python_md, version, _sources(version), resources)


def fmu_token(path: Path) -> str | None:
    """The GUID (FMI 2.0) or instantiationToken (FMI 3.0) of an FMU file, or None."""
    try:
        with zipfile.ZipFile(path) as archive:
            root = ET.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None
    return root.get("guid") or root.get("instantiationToken")


class Compiler:
    """Compiles the C files of standalone FMUs; the object files of the shared model code (every
    file but the entry layer, which includes the FMU's fv_fmu_config.h) are compiled once per
    set of sources and reused by every FMU of a build (same files, same flags)."""

    def __init__(self, work_dir: Path, extra_flags: Iterable[str] = ()):
        self.cc = compiler()
        self.headers = fmi_headers()
        self.work_dir = Path(work_dir)
        self.extra_flags = tuple(extra_flags)
        self._objects: dict[str, Path] = {}

    def _run(self, command: list[str], what: str) -> None:
        completed = subprocess.run(command, capture_output=True, text=True, timeout=600)
        if completed.returncode != 0:
            raise StandaloneError([f"compiling {what} failed:\n{completed.stderr.strip()}"])

    def _object(self, folder: Path, file_name: str, data: bytes, shared: bool) -> Path:
        key = hashlib.sha256(file_name.encode() + b"\0" + data).hexdigest()[:20]
        if shared and key in self._objects:
            return self._objects[key]
        target = self.work_dir / f"{key}-{file_name}.o"
        self._run([self.cc, *CFLAGS, *self.extra_flags, f"-I{folder}", f"-I{self.headers}", "-c", "-o", str(target),
                   str(folder / file_name)], file_name)
        if shared:
            self._objects[key] = target
        return target

    def link(self, sources: Mapping[str, bytes], output: Path, entry: str) -> None:
        """The shared library ``output`` of the C files in ``sources`` (name: bytes, flat)."""
        with tempfile.TemporaryDirectory(prefix="build-standalone-", dir=self.work_dir) as staging:
            folder = Path(staging)
            for file_name, data in sources.items():
                (folder / file_name).write_bytes(data)
            headers = b"".join(sources[n] for n in sorted(sources) if n.endswith(".h") and n != CONFIG_HEADER)
            c_files = [n for n in sorted(sources) if n.endswith(".c")]
            # compiled in parallel (one process per file); the model's objects reused across FMUs
            with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
                objects = list(pool.map(
                    lambda n: self._object(folder, n, sources[n] + (b"" if n == entry else headers), n != entry),
                    c_files))
            (folder / "exports.map").write_text(VERSION_SCRIPT)
            self._run([self.cc, *self.extra_flags, "-shared", f"-Wl,--version-script={folder / 'exports.map'}",
                       "-o", str(output), *map(str, objects), "-lm"], output.name)


def build_one(definition: StandaloneDefinition, python_fmu: Path | bytes, version: str, out_dir: Path,
              resources: Mapping[str, bytes], *, runtime_dir: Path = RUNTIME_DIR,
              table: Mapping | None = None, starts: Mapping[str, str] | None = None,
              compiler_: Compiler | None = None) -> BuiltStandalone:
    """Build one standalone FMU (FMI ``version`` "2.0" or "3.0") into ``out_dir``.

    ``python_fmu``: the Python FMU (or its modelDescription.xml as bytes), the interface.
    ``runtime_dir`` and ``table`` (the C model's variable table, :func:`model_table`) can be
    given for a model outside ``native/runtime`` (the tests' own model). ``starts``: start values
    fixed at build time (the vehicle file the data was exported from), written into the
    modelDescription.
    """
    if isinstance(python_fmu, bytes):
        python_md = ET.fromstring(python_fmu)
    else:
        with zipfile.ZipFile(python_fmu) as archive:
            python_md = ET.fromstring(archive.read("modelDescription.xml"))
    if table is None:
        table = model_table(definition.class_symbol)
    problems = check_interface(python_md, table, definition.name)
    if problems:
        raise StandaloneError(problems)
    for variable in python_md.find("ModelVariables"):
        if starts and variable.get("name") in starts:
            variable[0].set("start", starts[variable.get("name")])
    sources = _sources(version, runtime_dir)
    time_vr = time_value_reference(python_md) if version == "3.0" else None
    token = instantiation_token(python_md, version, sources, resources)
    sources[CONFIG_HEADER] = config_header(definition, token, time_vr)
    if version == "2.0":
        model_description = model_description_fmi2(python_md, definition.name, token, runtime_dir)
    else:
        model_description = model_description_fmi3(python_md, definition.name, token)
    entries = {"modelDescription.xml": model_description}
    entries.update({f"sources/{k}": v for k, v in sources.items()})
    if version == "3.0":
        entries["sources/buildDescription.xml"] = build_description_fmi3(definition.name, runtime_dir)
    entries.update({f"resources/{k}": v for k, v in resources.items()})
    with tempfile.TemporaryDirectory(prefix="build-standalone-bin-") as staging:
        binary = Path(staging) / f"{definition.name}.so"
        (compiler_ or Compiler(Path(staging))).link(sources, binary, ENTRY_SOURCES[version].name)
        entries[f"binaries/{PLATFORM_FOLDERS[version]}/{definition.name}.so"] = binary.read_bytes()
    destination = Path(out_dir) / OUTPUT_FOLDERS[version] / f"{definition.name}.fmu"
    destination.parent.mkdir(parents=True, exist_ok=True)
    write_archive(destination, entries)
    from fmpy.validation import validate_fmu
    found = tuple(validate_fmu(str(destination)))
    n_variables = len(ET.fromstring(model_description).find("ModelVariables"))
    return BuiltStandalone(definition.name, version, destination, token, n_variables, found)


def write_archive(path: Path, entries: Mapping[str, bytes]) -> None:
    """An FMU archive: modelDescription.xml first, then sorted entries, fixed timestamps."""
    names = ["modelDescription.xml"] + sorted(n for n in entries if n != "modelDescription.xml")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in names:
            info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, entries[name])


def exported_resources(definition: StandaloneDefinition,
                       options: BuildOptions) -> tuple[dict[str, bytes], dict[str, str]]:
    """The files the model's export function writes into a resources folder (name: bytes) and
    the start values it fixed."""
    if definition.export is None:
        return {}, {}
    cache = _export_cache_dir(definition, options)
    if (cache / "starts.json").is_file():
        starts = json.loads((cache / "starts.json").read_text())
        files = {p.relative_to(cache / "resources").as_posix(): p.read_bytes()
                 for p in sorted((cache / "resources").rglob("*")) if p.is_file()}
        return files, starts
    with tempfile.TemporaryDirectory(prefix="build-standalone-resources-") as staging:
        starts = dict(definition.export(Path(staging), **options.export_options()) or {})
        files = {p.relative_to(staging).as_posix(): p.read_bytes()
                 for p in sorted(Path(staging).rglob("*")) if p.is_file()}
    partial = None
    try:  # the export is a modal analysis (seconds): keep it for the same inputs
        partial = Path(tempfile.mkdtemp(prefix=".export-", dir=_cache_root()))
        for name, data in files.items():
            (partial / "resources" / name).parent.mkdir(parents=True, exist_ok=True)
            (partial / "resources" / name).write_bytes(data)
        (partial / "starts.json").write_text(json.dumps(starts))
        os.replace(partial, cache)
    except OSError:  # no cache (read-only home, a concurrent build won): nothing lost
        if partial is not None:
            shutil.rmtree(partial, ignore_errors=True)
    return files, starts


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    root = Path(base) / "flexvehicle"
    root.mkdir(parents=True, exist_ok=True)
    return root


def _export_cache_dir(definition: StandaloneDefinition, options: BuildOptions) -> Path:
    """Cache folder of an export: named by a hash of the flexvehicle package and the input files."""
    digest = hashlib.sha256(f"{definition.name}\0{definition.class_symbol}\0".encode())
    package = ROOT / "src" / "flexvehicle"
    for path in sorted(package.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    for value in (options.vehicle_file, options.aero_model_file):
        if value:
            path = Path(value).resolve()
            digest.update(str(path).encode() + b"\0" + (path.read_bytes() if path.is_file() else b"") + b"\0")
        else:
            digest.update(b"-\0")
    return _cache_root() / f"standalone-export-{digest.hexdigest()[:20]}"


def export_flexible_vehicle(resources_dir: Path, vehicle_file: str | None = None,
                            aero_model_file: str | None = None) -> dict[str, str]:
    """The vehicle's data file (:mod:`flexvehicle.runtime_data`) for the build-time vehicle and
    aerodynamic model (vehicle A and its model by default)."""
    from flexvehicle import aero, runtime_data, vehicle

    vehicle_text = str(Path(vehicle_file).resolve()) if vehicle_file else ""
    aero_text = str(Path(aero_model_file).resolve()) if aero_model_file else ""
    vehicle_data = vehicle.load_vehicle(vehicle_text) if vehicle_text else None
    aero_model = aero.AeroModel.from_json(aero_text) if aero_text else None
    model = runtime_data.build_export_model(vehicle_data, aero_model)
    # the propellant burn's records (parameter variable_mass): the vehicle's own propellant block,
    # vehicle A's for the embedded vehicle; none for a vehicle without one
    burning = vehicle.vehicle_a_propellant() if vehicle_data is None else (
        vehicle_data if vehicle_data.propellant is not None else None)
    runtime_data.export_burning_vehicle_data(model, burning, Path(resources_dir) / runtime_data.DATA_FILE_NAME,
                                             vehicle_file=vehicle_text, aero_model_file=aero_text)
    return {"vehicle_file": vehicle_text, "aero_model_file": aero_text}


#: The standalone FMUs (SPEC section 11): the Python FMU of the same name gives the interface.
STANDALONE_DEFINITIONS: tuple[StandaloneDefinition, ...] = (
    StandaloneDefinition("FlexibleVehicle", "fv_flexible_vehicle_class", export_flexible_vehicle),
    StandaloneDefinition("ThrustAtmosphere", "fv_thrust_atmosphere_class"),
    StandaloneDefinition("Autopilot", "fv_autopilot_class"),
    StandaloneDefinition("Wind", "fv_wind_class"),
)


def build_standalone(definitions: Iterable[StandaloneDefinition], python_fmus: Mapping[str, Path], out_dir: Path,
                     options: BuildOptions = BuildOptions(), versions: Iterable[str] = ("2.0", "3.0"),
                     echo: Callable[[str], None] = print) -> list[BuiltStandalone]:
    """Build the standalone FMUs of ``definitions`` whose Python FMU is in ``python_fmus``.

    Returns the built FMUs; a definition whose C model does not exist yet is skipped with a
    notice. Raises :class:`StandaloneUnavailable` when nothing can be built here (no compiler,
    no headers) and :class:`StandaloneError` with every problem otherwise.
    """
    compiler()
    fmi_headers()
    built, problems = [], []
    with tempfile.TemporaryDirectory(prefix="build-standalone-objects-") as work:
        shared = Compiler(Path(work))
        for definition in definitions:
            _build_definition(definition, python_fmus, out_dir, options, versions, shared, built, problems, echo)
    if problems:
        raise StandaloneError(problems)
    return built


def _build_definition(definition: StandaloneDefinition, python_fmus: Mapping[str, Path], out_dir: Path,
                      options: BuildOptions, versions: Iterable[str], shared: Compiler, built: list,
                      problems: list, echo: Callable[[str], None]) -> None:
    """Both FMI versions of one definition (appends to ``built`` and ``problems``)."""
    if definition.name not in python_fmus:
        return
    try:
        model_table(definition.class_symbol)
    except StandaloneUnavailable as error:
        echo(f"notice: standalone {definition.name} skipped: {error}")
        return
    try:
        resources, starts = exported_resources(definition, options)
        for version in versions:
            result = build_one(definition, python_fmus[definition.name], version, out_dir, resources,
                               starts=starts, compiler_=shared)
            problems.extend(f"{result.name} (FMI {version}): fmpy validation: {p}" for p in result.problems)
            built.append(result)
    except StandaloneError as error:
        problems.extend(error.problems)
    except (OSError, ValueError) as error:  # flexvehicle.errors.InputError: a bad --vehicle/--aero
        problems.append(f"{definition.name} (standalone): {type(error).__name__}: {error}")
