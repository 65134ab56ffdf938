"""SSP 1.0 systems: reading an ``.ssp`` archive or an SSD directory, with its parameter bindings.

:func:`read_system` reads ``SystemStructure.ssd`` of an ``.ssp`` file (extracted into a
temporary folder) or of a directory (an extracted ``.ssp``), and returns a
:class:`SystemDescription`: the components with their FMUs and connectors, the connections,
the unit definitions, the DefaultExperiment, the parameter bindings and the named runs.

What fmpy 0.3.32 offers, and what is used: ``fmpy.ssp.ssd.read_ssd`` (which needs a zip
archive; an SSD directory is zipped in memory for it) returns components, connections and
parameter bindings with their parameter sets (``.ssv`` files through ``read_ssv``); its schema
check is ``fmpy.ssp.ssd.validate_tree`` with fmpy's SSP 1.0 schema files, which flexcosim calls
itself first on the SSD and on every bound ``.ssv``, so that a message names the file that is
wrong (fmpy's own says "SystemStructure.ssd" for every file). fmpy reads neither connector
types and units, nor the DefaultExperiment, nor annotations: those come from a second pass
over the same XML. And fmpy's ``simulate_ssp`` ignores the parameter bindings, which is why
flexcosim applies them itself (:meth:`SystemDescription.parameters`).

Supported: one flat system of FMI 2.0 co-simulation FMUs (``source`` relative to the SSD),
connectors typed Real, Integer or Boolean with units, connections between components,
parameter bindings on components and on the system (files or inline ``ssv:ParameterSet``,
with ``prefix``). Not supported (a clear error): nested systems, signal dictionaries,
parameter mappings, ``sourceBase="component"``, connections to the system's own connectors,
LinearTransformations on connections.

Untrusted archives: of an ``.ssp`` only the SSD, the parameter sets it binds and the FMUs it
names are extracted, within :data:`MAX_SSP_XML_BYTES`, :data:`MAX_SSP_EXTRACTED_BYTES` and
:data:`MAX_COMPRESSION_RATIO` (counted while written); every ``source`` must be a relative
reference inside the system (no absolute path, URI scheme or ``..``); the temporary copy is
removed on close and on SIGTERM.

Parameter precedence (SSP 1.0): later bindings of an element override earlier ones; system
bindings (names ``Component.variable``) override component bindings; ``overrides`` (the
``--param`` of the command line) override everything.

Named runs (a flexvehicle annotation)
-------------------------------------
SSP 1.0 has no variants within one SSD, so the SSD may carry an annotation of type
``org.flexvehicle.runs`` that names alternative bindings::

    <ssc:Annotation type="org.flexvehicle.runs">
      <fv:Runs xmlns:fv="urn:flexvehicle:ssp:runs:1">
        <fv:Run name="rigid">
          <fv:ParameterBinding component="FlexibleVehicle" source="VehicleA_rigid.ssv"/>
        </fv:Run>
      </fv:Runs>
    </ssc:Annotation>

A run's bindings take the place of the named component's own bindings. Other tools ignore the
annotation and see the system's own bindings (scenario A: the elastic vehicle).

:func:`pack_ssp` writes an ``.ssp`` archive deterministically (``build.py`` uses it).
"""

from __future__ import annotations

import io
import os
import shutil
import urllib.parse
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from flexvehicle.limits import MAX_COMPONENTS, check_label, check_name, check_text, shown_name

from .component import FmuModel, coerce_value
from .connection import Connection, check_connections, units_agree
from .errors import InputError, one_line
from .temporary import make_temporary, remove_temporary

SSD_FILE = "SystemStructure.ssd"
RUNS_ANNOTATION = "org.flexvehicle.runs"
RUNS_NAMESPACE = "urn:flexvehicle:ssp:runs:1"
OSP_ANNOTATION = "com.opensimulationplatform"
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "fv": RUNS_NAMESPACE,
    "osp": OSP_NAMESPACE,
}
_PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_XML_SUFFIXES = (".ssd", ".ssv", ".ssm", ".ssb")
_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)

#: Limits of ``.ssp`` extraction (an archive is untrusted input). Only the SSD, the parameter
#: sets it binds and the FMUs it names are extracted, each checked against these limits while
#: it is written (the sizes in the archive's directory are not trusted).
MIB = 1024 * 1024
#: Largest SSD or parameter set [bytes] (scenario A's are 6 kB and 1 kB).
MAX_SSP_XML_BYTES = 16 * MIB
#: Largest total extracted from one archive [bytes] (scenario A: 0.7 MB).
MAX_SSP_EXTRACTED_BYTES = 1024 * MIB
#: Largest ratio of extracted to compressed size of a member larger than 1 MiB (XML compresses
#: about 10 times, FMUs are stored or compressed about 3 times; a zip bomb of zeros 1000 times).
MAX_COMPRESSION_RATIO = 100.0
_RATIO_FREE_BYTES = MIB
#: Longest ``source`` reference [characters] (a path in the archive).
MAX_SOURCE_CHARS = 1024


@dataclass(frozen=True)
class Connector:
    """A connector of a component: ``kind`` (input, output, parameter, ...), FMI type and unit."""

    name: str
    kind: str
    type: str | None
    unit: str | None


@dataclass(frozen=True)
class ParameterValue:
    """One value of a parameter set (the value as written, a string) and where it comes from."""

    name: str
    type: str
    value: str
    unit: str | None
    origin: str


@dataclass
class ComponentSpec:
    """A component of the system: its FMU, connectors and own parameter bindings."""

    name: str
    source: str
    fmu_path: Path
    connectors: dict[str, Connector]
    bindings: list[list[ParameterValue]]


@dataclass
class RunSpec:
    """A named run: bindings that replace those of the components it names."""

    name: str
    description: str
    bindings: dict[str, list[list[ParameterValue]]]


@dataclass
class SystemDescription:
    """A system read from an SSP (see the module docstring).

    Attributes
    ----------
    path : Path
        The ``.ssp`` file or SSD directory given.
    root : Path
        The folder holding ``SystemStructure.ssd`` (a temporary copy for an ``.ssp``).
    name : str
        The SSD's name (``VehicleA``).
    components : dict
        Component name to :class:`ComponentSpec`, in SSD order.
    connections : list of Connection
    units : dict
        The SSD's unit definitions by name (fmpy ``Unit`` objects).
    start_time_s, stop_time_s : float or None
        The DefaultExperiment.
    step_s : float or None
        The base step of the OSP FixedStepAlgorithm annotation, if any.
    system_bindings : list
        Parameter sets bound to the system (names ``Component.variable``).
    runs : dict
        Run name to :class:`RunSpec` (empty without the runs annotation).
    models : dict
        Component name to :class:`~flexcosim.component.FmuModel`.
    """

    path: Path
    root: Path
    name: str
    description: str
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    units: dict
    start_time_s: float | None
    stop_time_s: float | None
    step_s: float | None
    system_bindings: list[list[ParameterValue]]
    runs: dict[str, RunSpec]
    models: dict[str, FmuModel] = field(default_factory=dict)
    _temporary: str | None = None

    # ------------------------------------------------------------------ parameters
    def parameters(self, run: str | None = None, overrides: Mapping[str, object] | None = None
                   ) -> dict[str, dict[str, object]]:
        """The parameter values to set, per component, converted to the FMU variables' types.

        Parameters
        ----------
        run : str, optional
            A named run (:attr:`runs`); its bindings replace those of the components it names.
        overrides : mapping, optional
            ``"Component.variable"`` to a value (a string is parsed by the variable's type);
            these win over every binding.

        Raises
        ------
        InputError
            An unknown run, component or variable, a value that does not fit the variable's
            type, a unit that differs from the variable's, or a variable that cannot be set
            (not a parameter or input).
        """
        if run is not None and run not in self.runs:
            known = ", ".join(self.runs) or "none"
            raise InputError(f"{self.path}: the system defines no run {run!r} (runs: {known})")
        replaced = self.runs[run].bindings if run is not None else {}
        merged: dict[str, dict[str, ParameterValue | tuple]] = {name: {} for name in self.components}
        for name, component in self.components.items():
            for parameter_set in replaced.get(name, component.bindings):
                for parameter in parameter_set:
                    merged[name][parameter.name] = parameter
        for parameter_set in self.system_bindings:
            for parameter in parameter_set:
                component, dot, variable = parameter.name.partition(".")
                if not dot or component not in self.components:
                    raise InputError(f"{parameter.origin}: system parameter {parameter.name!r} "
                                     "does not name a component (Component.variable)")
                merged[component][variable] = ParameterValue(variable, parameter.type, parameter.value,
                                                             parameter.unit, parameter.origin)
        for reference, value in (overrides or {}).items():
            component, dot, variable = str(reference).partition(".")
            if not dot or not variable:
                raise InputError(f"parameter {reference!r} must be Component.variable")
            if component not in self.components:
                raise InputError(f"parameter {reference}: there is no component {component!r} "
                                 f"(components: {', '.join(self.components)})")
            merged[component][variable] = ("override", value)
        result: dict[str, dict[str, object]] = {}
        for name, values in merged.items():
            model = self.model(name)
            result[name] = {}
            for variable_name, entry in values.items():
                where = f"{name}.{variable_name}"
                if isinstance(entry, tuple):
                    origin, declared_type, value, unit = "--param", None, entry[1], None
                else:
                    origin, declared_type, value, unit = entry.origin, entry.type, entry.value, entry.unit
                try:
                    variable = model.variable(variable_name, name)
                except InputError as error:
                    raise InputError(f"{origin}: {error}") from None
                if variable.causality not in ("parameter", "input") or variable.variability == "constant":
                    raise InputError(f"{origin}: {where} cannot be set (causality {variable.causality}, "
                                     f"variability {variable.variability})")
                if declared_type is not None and declared_type != variable.type and not (
                        {declared_type, variable.type} <= {"Integer", "Enumeration"}):
                    raise InputError(f"{origin}: {where} is given as {declared_type} but the FMU "
                                     f"variable is {variable.type}")
                if unit and variable.type == "Real":
                    fmu_unit = model.unit(variable_name)
                    if not units_agree(unit, fmu_unit, [model.unit_definitions, self.units]):
                        raise InputError(f"{origin}: {where} is given in {unit} but the FMU "
                                         f"variable is in {fmu_unit}")
                try:
                    result[name][variable_name] = coerce_value(variable, value, where)
                except InputError as error:
                    raise InputError(f"{origin}: {error}") from None
        return result

    def model(self, component: str) -> FmuModel:
        """The :class:`FmuModel` of a component (read on first use)."""
        if component not in self.models:
            spec = self.components[component]
            try:
                self.models[component] = FmuModel(spec.fmu_path)
            except InputError as error:
                raise InputError(f"component {component} (source {spec.source}): {error}") from None
        return self.models[component]

    # ------------------------------------------------------------------ checks
    def check(self) -> "SystemDescription":
        """Check everything against the FMUs before anything is instantiated; returns self.

        The FMUs exist and are FMI 2.0 co-simulation FMUs; every connector is a variable of
        its FMU with the same kind, type and unit; connections join declared connectors and
        pass :func:`~flexcosim.connection.check_connections`; every parameter of every run
        fits its variable.
        """
        for name, spec in self.components.items():
            model = self.model(name)
            for connector in spec.connectors.values():
                where = f"connector {name}.{connector.name}"
                try:
                    variable = model.variable(connector.name, name)
                except InputError as error:
                    raise InputError(f"{where}: {error}") from None
                if connector.kind in ("input", "output", "parameter", "calculatedParameter") and \
                        connector.kind != variable.causality:
                    raise InputError(f"{where} is an {connector.kind} but the FMU variable's causality "
                                     f"is {variable.causality}")
                if connector.type is not None and connector.type != variable.type:
                    raise InputError(f"{where} is typed {connector.type} but the FMU variable is "
                                     f"{variable.type}")
                if connector.unit and variable.type == "Real":
                    fmu_unit = model.unit(connector.name)
                    if not units_agree(connector.unit, fmu_unit, [model.unit_definitions, self.units]):
                        raise InputError(f"{where}: unit mismatch, the SSD gives {connector.unit} but "
                                         f"the FMU variable is in {fmu_unit}")
        for connection in self.connections:
            for component, connector in ((connection.source_component, connection.source_variable),
                                         (connection.target_component, connection.target_variable)):
                if component not in self.components:
                    raise InputError(f"connection {connection}: there is no component {component!r}")
                if connector not in self.components[component].connectors:
                    raise InputError(f"connection {connection}: component {component} declares no "
                                     f"connector {connector!r}")
        check_connections({name: self.model(name) for name in self.components}, self.connections,
                          self.units)
        for run in [None, *self.runs]:
            self.parameters(run)
        return self

    # ------------------------------------------------------------------ life cycle
    def close(self) -> None:
        """Remove the temporary copy of an ``.ssp`` (if any)."""
        if self._temporary:
            remove_temporary(self._temporary)
            self._temporary = None

    def __enter__(self) -> "SystemDescription":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


# ----------------------------------------------------------------------------- reading
def _fmpy_message(error: Exception) -> str:
    text = str(error)
    for prefix in ("Failed to validate SystemStructure.ssd:",):
        text = text.replace(prefix, "")
    return one_line(text) or type(error).__name__


def _validate(tree_root, schema: str, label: str) -> None:
    from fmpy.ssp.ssd import validate_tree

    try:
        validate_tree(tree_root, schema)
    except Exception as error:  # noqa: BLE001 -- fmpy raises a bare Exception with the log
        raise InputError(f"{label} does not validate against the SSP 1.0 schema: "
                         f"{_fmpy_message(error)}") from None


def _parse_xml(path: Path, label: str):
    from lxml import etree

    from flexvehicle.files import read_bytes

    # read as every file parameter is (regular, non-blocking, bounded: /proc/kmsg, a 2 GB link)
    data = read_bytes(path, label, MAX_SSP_XML_BYTES, missing=" not found")
    try:
        return etree.fromstring(data, base_url=str(path))
    except etree.XMLSyntaxError as error:
        raise InputError(f"{label} is not well-formed XML: {one_line(error)}") from None


def _parameter_values(parameter_set, origin: str) -> list[ParameterValue]:
    return [ParameterValue(p.name, p.type, p.value, p.unit, origin) for p in parameter_set.parameters]


def _read_binding_file(root: Path, source: str, owner: str) -> list[ParameterValue]:
    from fmpy.ssp.ssd import read_ssv

    path = _resolve(root, source)
    label = f"parameter binding {source} of {owner}"
    if not path.is_file():
        raise InputError(f"{label}: file {path} not found")
    _validate(_parse_xml(path, label), "SystemStructureParameterValues.xsd", label)
    try:
        parameter_set = read_ssv(str(path), validate=False)
    except Exception as error:  # noqa: BLE001
        raise InputError(f"{label}: {_fmpy_message(error)}") from None
    return _parameter_values(parameter_set, source)


def _member_name(source: str) -> str:
    """The archive member (a POSIX path below the SSD's folder) that a ``source`` reference names.

    Only relative references inside the system are followed: an absolute path, a ``file:`` or
    any other URI, or a ``..`` segment is an ``InputError`` (an untrusted ``.ssp`` must not make
    the master read files outside it; fmpy's reader looks members up by their literal name, so
    a ``..`` that would stay inside cannot be followed either).
    """
    if len(source) > MAX_SOURCE_CHARS:
        raise InputError(f"source {shown_name(source, 80)}: {len(source)} characters, more than the limit of "
                         f"{MAX_SOURCE_CHARS}")
    refusal = (f"source {source!r}: only files inside the system, relative to the SSD and "
               "without '..', are supported")
    parsed = urllib.parse.urlparse(source)
    if parsed.scheme or parsed.netloc or parsed.query or parsed.fragment:
        raise InputError(refusal)
    text = urllib.parse.unquote(parsed.path).replace("\\", "/")
    if not text or text.startswith("/") or (len(text) > 1 and text[1] == ":") or "\0" in text:
        raise InputError(refusal)
    parts = []
    for part in text.split("/"):
        if part in ("", "."):
            continue
        if part == "..":
            raise InputError(refusal)
        elif len(part.encode("utf-8", "surrogatepass")) > 255:  # NAME_MAX: ENAMETOOLONG otherwise
            raise InputError(f"source {shown_name(source, 80)}: a file name is longer than 255 bytes")
        else:
            parts.append(part)
    if not parts:
        raise InputError(refusal)
    return "/".join(parts)


def _resolve(root: Path, source: str) -> Path:
    """A file of the system from a URI reference relative to the SSD, kept inside ``root``.

    Raises ``InputError`` for references that leave the system (see :func:`_member_name`),
    also through a symbolic link in an SSD directory.
    """
    path = root / _member_name(source)
    try:
        inside = path.resolve().is_relative_to(root.resolve())
    except OSError:
        inside = False
    if not inside:
        raise InputError(f"source {shown_name(source, 80)}: resolves to {path.resolve()}, outside the system "
                         f"folder {root}")
    return path


def _memory_archive(root: Path, xml) -> io.BytesIO:
    """The SSD and the parameter sets it binds as an in-memory zip (what fmpy's read_ssd reads).

    Only the files the SSD references are read, each as a file parameter is (regular,
    non-blocking, within :data:`MAX_SSP_XML_BYTES`): a folder may hold other files, links to
    a 2 GB file or to ``/proc/kmsg``.
    """
    from flexvehicle.files import read_bytes

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr(SSD_FILE, read_bytes(root / SSD_FILE, SSD_FILE, MAX_SSP_XML_BYTES))
        done = {SSD_FILE}
        for binding in xml.iter(f"{{{NS['ssd']}}}ParameterBinding"):
            source = binding.get("source")
            if source:
                name = _member_name(source)
                path = _resolve(root, source)
                if name not in done and path.is_file():
                    done.add(name)
                    archive.writestr(name, read_bytes(path, f"parameter binding {source}", MAX_SSP_XML_BYTES))
    buffer.seek(0)
    return buffer


def _connector_type(node) -> tuple[str | None, str | None]:
    for kind in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary"):
        child = node.find(f"ssc:{kind}", NS)
        if child is not None:
            return kind, child.get("unit")
    return None, None


# ----------------------------------------------------------------------------- extraction
def _extract_member(archive: zipfile.ZipFile, name: str, root: Path, limit: int, budget: list[int]) -> None:
    """Extract one member to ``root / name`` within ``limit`` bytes, the remaining ``budget`` and
    :data:`MAX_COMPRESSION_RATIO`, counting the bytes actually written."""
    try:
        info = archive.getinfo(name)
    except KeyError:
        return  # reported as a missing file by the reader, with its context
    if info.is_dir():
        return
    target = root / name
    target.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    compressed = max(info.compress_size, 1)
    budget[2] += info.compress_size  # the ratio is checked on the total too: members of exactly 1 MiB
    with archive.open(info) as source, open(target, "wb") as sink:
        while True:
            chunk = source.read(MIB)
            if not chunk:
                break
            written += len(chunk)
            if written > limit:
                raise InputError(f"{name} is larger than the limit of {limit / MIB:g} MiB")
            if written > budget[0]:
                raise InputError(f"the files the system needs exceed the extraction limit of "
                                 f"{MAX_SSP_EXTRACTED_BYTES / MIB:g} MiB")
            if written > _RATIO_FREE_BYTES and written / compressed > MAX_COMPRESSION_RATIO:
                raise InputError(f"{name} expands more than {MAX_COMPRESSION_RATIO:g} times "
                                 "(a zip bomb?); refused")
            total = budget[1] + written
            if total > _RATIO_FREE_BYTES and total / max(budget[2], 1) > MAX_COMPRESSION_RATIO:
                raise InputError(f"the files the system needs expand more than {MAX_COMPRESSION_RATIO:g} "
                                 "times in all (a zip bomb?); refused")
            sink.write(chunk)
    budget[0] -= written
    budget[1] += written


def _extract_system(given: Path, root: Path) -> None:
    """Extract the SSD, the parameter sets it binds and the FMUs it names from an ``.ssp``."""
    from lxml import etree

    budget = [MAX_SSP_EXTRACTED_BYTES, 0, 0]  # bytes left; written and compressed in all
    try:
        with zipfile.ZipFile(given) as archive:
            _extract_member(archive, SSD_FILE, root, MAX_SSP_XML_BYTES, budget)
            ssd_path = root / SSD_FILE
            if not ssd_path.is_file():
                return  # "there is no SystemStructure.ssd", from the reader
            try:
                xml = etree.parse(str(ssd_path)).getroot()
            except etree.XMLSyntaxError:
                return  # reported by the reader, which parses it again
            wanted = []
            for component in xml.iter(f"{{{NS['ssd']}}}Component"):
                if component.get("source"):
                    wanted.append((component.get("source"), MAX_SSP_EXTRACTED_BYTES))
            for tag in (f"{{{NS['ssd']}}}ParameterBinding", f"{{{NS['fv']}}}ParameterBinding"):
                for binding in xml.iter(tag):
                    if binding.get("source"):
                        wanted.append((binding.get("source"), MAX_SSP_XML_BYTES))
            done = {SSD_FILE}
            for source, limit in wanted:
                name = _member_name(source)
                if name not in done:
                    done.add(name)
                    _extract_member(archive, name, root, limit, budget)
    except InputError as error:
        raise InputError(f"{given}: {error}") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError, OSError,
            zlib.error) as error:
        raise InputError(f"{given}: cannot extract the archive: {one_line(error)}") from None


def read_system(path: str | os.PathLike, check: bool = True) -> SystemDescription:
    """Read an ``.ssp`` file, a directory holding ``SystemStructure.ssd``, or that ``.ssd`` file.

    Parameters
    ----------
    path : path
        The system.
    check : bool
        Run :meth:`SystemDescription.check` (reads every FMU's modelDescription.xml).

    Returns
    -------
    SystemDescription
        Close it (or use it as a context manager) to remove the temporary copy of an ``.ssp``.

    Raises
    ------
    InputError
        One line naming the file and the problem.
    """
    from fmpy.ssp.ssd import read_ssd

    given = Path(path)
    temporary = None
    if given.is_dir():
        root = given
    elif given.is_file() and given.suffix.lower() == ".ssd":
        root = given.parent
    elif given.exists():
        from flexvehicle.files import regular_file_size

        regular_file_size(given, f"system {given}")
        if not zipfile.is_zipfile(given):
            raise InputError(f"{given} is neither an .ssp archive nor an SSD directory")
        temporary = make_temporary("flexcosim-ssp-")
        root = Path(temporary)
    else:
        raise InputError(f"system {given} does not exist")
    try:
        if temporary:
            _extract_system(given, root)
        system = _read(given, root, read_ssd)
    except BaseException:
        if temporary:
            remove_temporary(temporary)
        raise
    system._temporary = temporary
    if check:
        try:
            system.check()
        except BaseException:
            system.close()
            raise
    return system


def _read(given: Path, root: Path, read_ssd) -> SystemDescription:
    ssd_path = root / SSD_FILE
    label = f"{given}: {SSD_FILE}" if given != ssd_path else str(ssd_path)
    if not ssd_path.is_file():
        raise InputError(f"{given}: there is no {SSD_FILE}")
    xml = _parse_xml(ssd_path, label)
    _validate(xml, "SystemStructureDescription.xsd", label)
    system_node = xml.find("ssd:System", NS)

    # What fmpy does not support, or flexcosim does not: clear errors first.
    elements = system_node.find("ssd:Elements", NS)
    for child in (elements if elements is not None else []):
        tag = child.tag.split("}")[-1]
        if tag != "Component":
            raise InputError(f"{label}: {tag} elements are not supported (one flat system of FMUs)")
        if child.get("type", _FMU_TYPE) != _FMU_TYPE:
            raise InputError(f"{label}: component {child.get('name')} has type {child.get('type')!r}; "
                             f"only FMUs ({_FMU_TYPE}) are supported")
    if system_node.find("ssd:SignalDictionaries", NS) is not None:
        raise InputError(f"{label}: signal dictionaries are not supported")
    for binding in xml.iter(f"{{{NS['ssd']}}}ParameterBinding"):
        owner = binding.getparent().getparent().get("name")
        if binding.get("sourceBase", "SSD") != "SSD":
            raise InputError(f"{label}: parameter binding of {owner}: sourceBase="
                             f"{binding.get('sourceBase')!r} is not supported")
        if binding.get("type", _PARAMETER_SET_TYPE) != _PARAMETER_SET_TYPE:
            raise InputError(f"{label}: parameter binding of {owner}: type {binding.get('type')!r} "
                             "is not supported")
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise InputError(f"{label}: parameter binding of {owner}: parameter mappings are not supported")
        source = binding.get("source")
        if source:
            _read_binding_file(root, source, owner)  # validates it with a message naming it
    for connection in system_node.findall("ssd:Connections/ssd:Connection", NS):
        if not connection.get("startElement") or not connection.get("endElement"):
            raise InputError(f"{label}: connections to the system's own connectors are not supported")
        if connection.find("ssc:LinearTransformation", NS) is not None or \
                connection.find("ssd:LinearTransformation", NS) is not None:
            raise InputError(f"{label}: connection transformations are not supported")

    try:
        ssd = read_ssd(_memory_archive(root, xml), validate=False)
    except KeyError as error:
        raise InputError(f"{label}: {one_line(error)}") from None
    except Exception as error:  # noqa: BLE001 -- fmpy raises bare Exceptions
        raise InputError(f"{label}: {_fmpy_message(error)}") from None

    connector_nodes = {}
    for node in system_node.findall("ssd:Elements/ssd:Component", NS):
        connectors = {}
        for connector in node.findall("ssd:Connectors/ssd:Connector", NS):
            kind, unit = _connector_type(connector)
            connectors[connector.get("name")] = Connector(connector.get("name"), connector.get("kind"),
                                                          kind, unit)
        connector_nodes[node.get("name")] = connectors

    components: dict[str, ComponentSpec] = {}
    if len(ssd.system.elements) > MAX_COMPONENTS:
        raise InputError(f"{label}: {len(ssd.system.elements)} components, more than the limit of {MAX_COMPONENTS}")
    for element in ssd.system.elements:
        check_name(element.name or "", f"{label}: component name")
        if element.name in components:
            raise InputError(f"{label}: two components are named {element.name!r}")
        bindings = [[p for ps in binding.parameterValues
                     for p in _parameter_values(ps, binding.source or f"{element.name} inline parameters")]
                    for binding in element.parameterBindings]
        bindings = [_prefixed(values, binding.prefix)
                    for values, binding in zip(bindings, element.parameterBindings)]
        components[element.name] = ComponentSpec(element.name, element.source,
                                                 _resolve(root, element.source),
                                                 connector_nodes.get(element.name, {}), bindings)
    system_bindings = [_prefixed([p for ps in binding.parameterValues
                                  for p in _parameter_values(ps, binding.source or "system inline parameters")],
                                 binding.prefix)
                       for binding in ssd.system.parameterBindings]
    connections = [Connection(c.startElement, c.startConnector, c.endElement, c.endConnector)
                   for c in ssd.system.connections]

    start_time = stop_time = step = None
    experiment = xml.find("ssd:DefaultExperiment", NS)
    if experiment is not None:
        start_time = _float_attribute(experiment, "startTime", label)
        stop_time = _float_attribute(experiment, "stopTime", label)
        for annotation in experiment.findall("ssd:Annotations/ssc:Annotation", NS):
            if annotation.get("type") == OSP_ANNOTATION:
                algorithm = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if algorithm is not None:
                    step = _float_attribute(algorithm, "baseStepSize", label)

    runs: dict[str, RunSpec] = {}
    for annotation in xml.findall("ssd:Annotations/ssc:Annotation", NS):
        if annotation.get("type") != RUNS_ANNOTATION:
            continue
        for run in annotation.findall("fv:Runs/fv:Run", NS):
            name = run.get("name")
            if not name or name in runs:
                raise InputError(f"{label}: every run needs a unique name (got {shown_name(name or '')})")
            check_label(name, f"{label}: run name")
            check_text(run.get("description", ""), f"{label}: run {name}: description")
            bindings: dict[str, list[list[ParameterValue]]] = {}
            for binding in run.findall("fv:ParameterBinding", NS):
                component, source = binding.get("component"), binding.get("source")
                if component not in components:
                    raise InputError(f"{label}: run {name} binds parameters to an unknown component "
                                     f"{component!r}")
                if not source:
                    raise InputError(f"{label}: run {name}: a parameter binding needs a source")
                values = _read_binding_file(root, source, f"run {name}")
                bindings.setdefault(component, []).append(_prefixed(values, binding.get("prefix")))
            runs[name] = RunSpec(name, run.get("description", ""), bindings)

    system_name = check_label(xml.get("name") or system_node.get("name") or "", f"{label}: system name")
    description = check_text(xml.get("description") or system_node.get("description") or "",
                             f"{label}: system description")
    return SystemDescription(
        path=given, root=root, name=system_name, description=description,
        components=components, connections=connections,
        units={unit.name: unit for unit in ssd.units}, start_time_s=start_time,
        stop_time_s=stop_time, step_s=step, system_bindings=system_bindings, runs=runs)


def _prefixed(values: list[ParameterValue], prefix: str | None) -> list[ParameterValue]:
    if not prefix:
        return values
    return [ParameterValue(prefix + v.name, v.type, v.value, v.unit, v.origin) for v in values]


def _float_attribute(node, name: str, label: str) -> float | None:
    text = node.get(name)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{label}: {name} = {text!r} is not a number") from None


# ----------------------------------------------------------------------------- writing
def pack_ssp(destination: str | os.PathLike, ssd: str | os.PathLike,
             files: Sequence[str | os.PathLike] = (),
             resources: Mapping[str, str | os.PathLike] | None = None) -> Path:
    """Write an ``.ssp`` archive, byte for byte the same for the same inputs.

    Parameters
    ----------
    destination : path
        The ``.ssp`` file to write.
    ssd : path
        The SSD; stored as ``SystemStructure.ssd``.
    files : sequence of paths
        More files for the archive root (the ``.ssv`` parameter sets).
    resources : mapping, optional
        Archive name (e.g. ``resources/FlexibleVehicle.fmu``) to the file to store.

    Returns
    -------
    pathlib.Path
        ``destination``.
    """
    entries: dict[str, Path] = {SSD_FILE: Path(ssd)}
    for file in files:
        entries[Path(file).name] = Path(file)
    for name, file in (resources or {}).items():
        entries[str(name)] = Path(file)
    destination = Path(destination)
    temporary = destination.with_name(destination.name + ".tmp")
    with zipfile.ZipFile(temporary, "w") as archive:
        for name in [SSD_FILE] + sorted(n for n in entries if n != SSD_FILE):
            info = zipfile.ZipInfo(name, date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_STORED if name.endswith(".fmu") else zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, entries[name].read_bytes())
    temporary.replace(destination)
    return destination
