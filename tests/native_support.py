"""Helpers of the native-host tests: the C host of ``native/fmi2_host.c``, extracted FMUs, and
plans for it (its command language is described at the top of that file).

Every C host runs in a subprocess with a clean environment: ``PATH=/usr/bin:/bin``, ``HOME``,
and nothing else (no ``LD_PRELOAD``, no ``PYTHONHOME``, no ``PYTHONPATH``, no virtual
environment on PATH), as a native FMI tool started from a desktop would be.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmu_support import ROOT, has_native_layer

HOST_SOURCE = ROOT / "native" / "fmi2_host.c"
CLEAN_PATH = "/usr/bin:/bin"


def clean_environment(**extra: str) -> dict[str, str]:
    """The environment of a native host started outside any Python set-up (plus ``extra``)."""
    environment = {"PATH": CLEAN_PATH, "HOME": os.environ.get("HOME", "/tmp"), "LANG": "C.UTF-8"}
    environment.update(extra)
    return environment


def compile_host(destination: Path, source: Path = HOST_SOURCE, libraries=("-ldl", "-lm"),
                 extra_flags=()) -> Path:
    """Compile a C program with the system compiler (``cc``); returns the executable."""
    compiler = shutil.which(os.environ.get("CC", "cc"))
    if compiler is None:
        import pytest
        pytest.skip("no C compiler (cc) on this machine")
    destination.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, "-O2", "-Wall", "-o", str(destination), str(source), *extra_flags, *libraries]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    if completed.returncode != 0:
        raise AssertionError(f"compiling {source} failed:\n{completed.stderr}")
    return destination


def extract_fmu(fmu: Path, destination: Path) -> Path:
    """Unzip an FMU into ``destination``; skip the test if it has no native layer."""
    if not has_native_layer(fmu):
        import pytest
        pytest.skip(f"{fmu.name} carries pythonfmu's own binary (built without a C compiler)")
    if not destination.is_dir():
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(destination)
    return destination


def library_of(unzipped: Path, identifier: str) -> Path:
    return unzipped / "binaries" / "linux64" / f"{identifier}.so"


@dataclass
class HostRun:
    """What a C host printed: the call lines, the log messages, the recorded rows."""

    returncode: int
    stdout: str
    stderr: str
    calls: list[tuple[str, int, int]] = field(default_factory=list)
    logs: list[tuple[str, int, str, str]] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)
    instantiated: dict[int, bool] = field(default_factory=dict)
    end: str | None = None
    loop_s: list[float] = field(default_factory=list)

    def status(self, call: str, slot: int = 0, index: int = 0) -> int:
        """The status of the ``index``-th ``call`` on ``slot``."""
        found = [status for name, s, status in self.calls if name == call and s == slot]
        return found[index]

    def describe(self) -> str:
        return (f"exit {self.returncode}\n--- stdout ---\n{self.stdout[-4000:]}\n--- stderr ---\n"
                f"{self.stderr[-4000:]}")


def run_host(host: Path, plan: list[str] | str, work_dir: Path, *, environment: dict | None = None,
             timeout: float = 600.0) -> HostRun:
    """Run the C host on a plan in a clean environment; parse what it prints."""
    text = plan if isinstance(plan, str) else "\n".join(plan) + "\n"
    work_dir.mkdir(parents=True, exist_ok=True)
    plan_path = work_dir / "plan.txt"
    plan_path.write_text(text, encoding="utf-8")
    completed = subprocess.run([str(host), str(plan_path)], capture_output=True, text=True,
                               env=environment or clean_environment(), cwd=work_dir, timeout=timeout)
    run = HostRun(completed.returncode, completed.stdout, completed.stderr)
    for line in completed.stdout.splitlines():
        if line.startswith("log "):
            instance, status, category, message = line[4:].split("|", 3)
            run.logs.append((instance, int(status), category, message))
        elif line.startswith("row "):
            run.rows.append([float(v) for v in line.split()[1:]])
        elif line.startswith("value "):
            run.values.append(float(line.split()[1]))
        elif line.startswith("instantiate "):
            _, slot, answer = line.split()
            run.instantiated[int(slot)] = answer == "ok"
        elif line.startswith("end "):
            run.end = line.split()[1]
        elif line.startswith("loop_s "):
            run.loop_s.append(float(line.split()[1]))
        else:
            parts = line.split()
            if len(parts) == 3 and parts[1].isdigit() and parts[2].lstrip("-").isdigit():
                run.calls.append((parts[0], int(parts[1]), int(parts[2])))
    return run


def load_lines(slot: int, library: Path, resources: str, instance: str, guid: str | None = None) -> list[str]:
    """Plan lines that load a library and instantiate it (logging on) in ``slot``.

    ``guid`` defaults to the GUID of the modelDescription.xml of the extracted FMU the library
    belongs to (``<FMU>/binaries/linux64/<id>.so``), as a host reads it.
    """
    if guid is None:
        description = Path(library).parent.parent.parent / "modelDescription.xml"
        guid = ""
        if description.is_file():
            import xml.etree.ElementTree as ET
            guid = ET.parse(description).getroot().get("guid", "")
    return [f"library {slot} {library}", f"guid {slot} {guid}", f"resources {slot} {resources}",
            f"instantiate {slot} {instance}"]


def file_uri(path: Path) -> str:
    return Path(path).resolve().as_uri()


def format_value(value) -> str:
    """A parameter value for a plan line (Booleans as 1/0, floats exactly)."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                       ("inf" if value > 0 else "-inf"))


def system_plan(ssp: Path, unzip_root: Path, run: str, *, stop_s: float, step_s: float,
                record_every: int, alpha_limit_deg: float | None = 10.0) -> tuple[list[str], list[str]]:
    """A plan that runs an SSP system as ``flexcosim run --algorithm gauss-seidel`` does.

    Returns the plan lines and the recorded ``Component.variable`` references (flexcosim's
    default recording, in its order).
    """
    from flexcosim.connection import dependency_order
    from flexcosim.runner import default_recording, flight_component
    from flexcosim.ssp import read_system
    from flexvehicle.constants import RAD_PER_DEG

    type_codes = {"Real": "R", "Integer": "I", "Boolean": "B", "Enumeration": "I"}
    lines: list[str] = []
    with read_system(ssp) as system:
        names = list(system.components)
        slots = {name: index for index, name in enumerate(names)}
        models = {name: system.model(name) for name in names}
        for name in names:
            model = models[name]
            unzipped = extract_fmu(model.path, unzip_root / name)
            lines += load_lines(slots[name], library_of(unzipped, model.model_identifier),
                                file_uri(unzipped / "resources"), name, model.guid)
        for name, values in system.parameters(run).items():
            for variable, value in values.items():
                info = models[name].variable(variable)
                lines.append(f"param {slots[name]} {type_codes[info.type]} {info.valueReference} "
                             f"{format_value(value)}")
        for connection in system.connections:
            source = models[connection.source_component].variable(connection.source_variable)
            target = models[connection.target_component].variable(connection.target_variable)
            lines.append(f"conn {type_codes[target.type]} {slots[connection.source_component]} "
                         f"{source.valueReference} {slots[connection.target_component]} "
                         f"{target.valueReference}")
        order, _ = dependency_order(names, system.connections, models)
        lines.append("order " + " ".join(str(slots[name]) for name in order))
        targets = {c.target_component for c in system.connections}
        for name in names:
            outputs = {c.source_variable for c in system.connections if c.source_component == name}
            if name in targets and any(models[name].has_feedthrough(o) for o in outputs):
                lines.append(f"reread {slots[name]}")
        references = default_recording(system)
        for reference in references:
            component, variable = reference.split(".", 1)
            info = models[component].variable(variable)
            lines.append(f"record {slots[component]} {type_codes[info.type]} {info.valueReference}")
        if alpha_limit_deg is not None:
            vehicle = flight_component(system)
            model = models[vehicle]
            lines.append(f"limit {slots[vehicle]} {model.variable('alpha').valueReference} "
                         f"{model.variable('beta').valueReference} "
                         f"{repr(alpha_limit_deg * RAD_PER_DEG)}")
        start = system.start_time_s or 0.0
    lines.append(f"run {repr(float(start))} {repr(float(stop_s))} {repr(float(step_s))} {record_every}")
    return lines, references
