"""Helpers of the standalone-FMU tests: the tests' own C model (``tests/native/fv_test_model.c``)
built into FMI 2.0 and 3.0 FMUs by build_standalone.py, C programs compiled against fmpy's FMI
headers, and unzipped FMUs.

The test model ("FvTestModel", a first-order lag y' = (gain u - y) / tau integrated with RK4
sub-steps) exercises the entry layers without the flexvehicle models: its modelDescription is
written here in the form build.py gives the Python FMUs, and build_standalone turns it into
the standalone FMUs exactly as it does for FlexibleVehicle, ThrustAtmosphere and Autopilot.
Also :func:`assert_tables_agree`, the comparison of a C-runtime run's table with Python's.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from fmu_support import ROOT
from native_support import clean_environment

TEST_MODEL_SOURCE = ROOT / "tests" / "native" / "fv_test_model.c"
STATUS_CHECK_SOURCE = ROOT / "native" / "fmi2_status_check.c"
STATUS_CHECK3_SOURCE = ROOT / "native" / "fmi3_status_check.c"

#: The analytic solution of the test model with its defaults: y(t) = gain u (1 - exp(-t / tau)).
GAIN, TAU, U = 2.0, 0.05, 1.0


def lag_y(t_s: float) -> float:
    return GAIN * U * (1.0 - math.exp(-t_s / TAU))


TEST_MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="FvTestModel" guid="python-fmu-guid-of-the-test-model"
  description="First-order lag (test model of the entry layers)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="FvTestModel" needsExecutionTool="true"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="0.1" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="1" causality="parameter" variability="fixed"><Real start="2" unit="1"/></ScalarVariable>
    <ScalarVariable name="tau" valueReference="2" causality="parameter" variability="tunable"><Real start="0.05" unit="s"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="3" causality="input"><Real start="1" unit="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="steps" valueReference="5" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="enabled" valueReference="6" causality="input" variability="discrete"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="7" causality="parameter" variability="fixed"><String start=""/></ScalarVariable>
    <ScalarVariable name="n_sub" valueReference="8" causality="parameter" variability="fixed"><Integer start="4"/></ScalarVariable>
    <ScalarVariable name="resource_dir" valueReference="9" causality="output" variability="discrete"><String/></ScalarVariable>
    <ScalarVariable name="y0" valueReference="10" causality="parameter" variability="fixed"><Real start="0" unit="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="9" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="9"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

#: The C model's variable table (as build_standalone.model_table reads it from a library).
TEST_MODEL_TABLE = {
    "identifier": "FvTestModel", "guid": "{8c4e1a90-0000-4000-8000-fv0test0model}",
    "variables": {"gain": (1, "Real", 0), "tau": (2, "Real", 1), "u": (3, "Real", 2), "y": (4, "Real", 3),
                  "steps": (5, "Integer", 3), "enabled": (6, "Boolean", 2), "label": (7, "String", 0),
                  "n_sub": (8, "Integer", 0), "resource_dir": (9, "String", 3), "y0": (10, "Real", 0)},
}


def load_build_standalone():
    spec = importlib.util.spec_from_file_location("_build_standalone", ROOT / "build_standalone.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("_build_standalone", module)
    spec.loader.exec_module(module)
    return module


def compiler_or_skip() -> str:
    compiler = shutil.which(os.environ.get("CC", "cc"))
    if compiler is None:
        import pytest
        pytest.skip("no C compiler (cc) on this machine")
    return compiler


def fmi_headers() -> Path:
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def build_test_model_fmus(out_dir: Path, resources: dict[str, bytes] | None = None) -> dict[str, Path]:
    """FMI 2.0 and 3.0 FMUs of the test model, built by build_standalone.build_one into out_dir."""
    compiler_or_skip()
    builder = load_build_standalone()
    runtime = out_dir / "runtime"
    runtime.mkdir(parents=True, exist_ok=True)
    for name in ("fv_model.h", "fv_log.c"):
        shutil.copyfile(ROOT / "native" / "runtime" / name, runtime / name)
    shutil.copyfile(TEST_MODEL_SOURCE, runtime / TEST_MODEL_SOURCE.name)
    definition = builder.StandaloneDefinition("FvTestModel", "fv_test_model_class")
    built = {}
    for version in ("2.0", "3.0"):
        result = builder.build_one(definition, TEST_MODEL_DESCRIPTION.encode(), version, out_dir,
                                   resources or {"readme.txt": b"resources of the test model\n"},
                                   runtime_dir=runtime, table=TEST_MODEL_TABLE)
        assert result.problems == (), result.problems
        built[version] = result.path
    return built


def source_compiler():
    """fmpy's compiler of source FMUs: ``fmpy.build.build_platform_binary(unzipdir, build_dir=...)``
    (CMake, fmpy >= 0.3.22), else ``fmpy.util.compile_platform_binary``; skips without cmake."""
    import pytest

    if shutil.which("cmake") is None:
        pytest.skip("fmpy compiles source FMUs with cmake, which is not installed")
    try:
        from fmpy.build import build_platform_binary
        return build_platform_binary
    except ImportError:
        from fmpy.util import compile_platform_binary
        return lambda unzipdir, build_dir=None: compile_platform_binary(str(unzipdir))


def unzip(fmu: Path, destination: Path) -> Path:
    if not destination.is_dir():
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(destination)
    return destination


def compile_program(source: Path, destination: Path, *flags: str, libraries=("-ldl", "-lm", "-lpthread")) -> Path:
    """A C test program compiled against fmpy's FMI headers."""
    compiler = compiler_or_skip()
    destination.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, "-std=c99", "-O2", "-Wall", "-Wextra", f"-I{fmi_headers()}", *flags, "-o", str(destination),
               str(source), *libraries]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, f"compiling {source.name} failed:\n{completed.stderr}"
    return destination


def compile_layer_library(version: str, destination: Path, model_sources: list[Path], class_symbol: str,
                          token: str, *flags: str, include_dirs=()) -> Path:
    """An FMI entry layer and model sources compiled into a shared library (e.g. with sanitizers)."""
    compiler = compiler_or_skip()
    entry = ROOT / "native" / f"fmi{version[0]}" / f"fmi{version[0]}_entry.c"
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared", *flags,
               f"-I{fmi_headers()}", f"-I{ROOT / 'native' / 'runtime'}", f"-I{ROOT / 'native' / 'fmi_common'}",
               *(f"-I{d}" for d in include_dirs),
               f"-DFV_MODEL_CLASS={class_symbol}", f'-DFV_INSTANTIATION_TOKEN="{token}"', "-o", str(destination),
               str(entry), str(ROOT / "native" / "fmi_common" / "fv_entry.c"), *map(str, model_sources), "-lm"]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, f"compiling the FMI {version} layer failed:\n{completed.stderr}"
    return destination


def run_status_check(program: Path, library: Path, guid: str, resources: Path, *keys: str,
                     environment: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(program), str(library), guid, str(resources), *keys], capture_output=True, text=True,
                          errors="replace",
                          env=environment if environment is not None else clean_environment(), timeout=timeout)


class StandaloneProvider:
    """Up-to-date standalone FMUs for a test session: ``build/standalone`` / ``build/fmi3`` when
    their token is the one build_standalone would give the current sources (and the current
    Python FMU), else built once into ``work_dir`` (in process: compiling only, no FMU loaded).
    Skips the test without a C compiler or while the C model does not exist yet."""

    def __init__(self, fmu_provider, work_dir: Path, build_dir: Path = ROOT / "build"):
        self.fmu_provider = fmu_provider
        self.work_dir = Path(work_dir)
        self.build_dir = Path(build_dir)
        self.builder = load_build_standalone()
        self._paths: dict[tuple[str, str], Path] = {}

    def definition(self, name: str):
        return next(d for d in self.builder.STANDALONE_DEFINITIONS if d.name == name)

    def path(self, name: str, version: str = "2.0") -> Path:
        import pytest

        key = (name, version)
        if key in self._paths:
            return self._paths[key]
        compiler_or_skip()
        definition = self.definition(name)
        python_fmu = self.fmu_provider.path(name)
        try:
            self.builder.model_table(definition.class_symbol)
        except self.builder.StandaloneUnavailable as error:
            pytest.skip(f"standalone {name}: {error}")
        expected = self.builder.expected_token(definition, python_fmu, version)
        candidate = self.build_dir / self.builder.OUTPUT_FOLDERS[version] / f"{name}.fmu"
        if self.builder.fmu_token(candidate) != expected:
            out = self.work_dir / name
            for result in self.builder.build_standalone([definition], {name: python_fmu}, out, echo=lambda _: None):
                self._paths[(name, result.fmi_version)] = result.path
            candidate = self._paths[key]
            assert self.builder.fmu_token(candidate) == expected
        self._paths[key] = candidate
        return candidate

    def ssp_path(self, name: str = "VehicleA") -> Path:
        """``<name>_standalone.ssp`` of the current ssp/ files and up-to-date standalone FMUs."""
        import dataclasses

        key = (f"{name}.ssp", "2.0")
        if key in self._paths:
            return self._paths[key]
        build = self.fmu_provider._build
        definition = next(d for d in build.SSP_DEFINITIONS if d.name == name)
        fmus = {source: self.path(Path(source).stem) for source in definition.fmu_sources()}
        out = self.work_dir / "ssp"
        out.mkdir(parents=True, exist_ok=True)
        built = build.build_ssp(dataclasses.replace(definition, name=f"{name}_standalone"), fmus, out)
        self._paths[key] = built.path
        return built.path


def assert_tables_agree(actual, expected, tolerance=1e-10):
    """Two recorded tables (structured arrays) with the same columns and rows, every column of
    ``actual`` within ``tolerance`` of the largest magnitude of that column of ``expected``."""
    import numpy as np

    assert actual.dtype.names == expected.dtype.names
    assert len(actual) == len(expected)
    for name in expected.dtype.names:
        scale = max(float(np.max(np.abs(expected[name]))), 1e-300)
        assert float(np.max(np.abs(actual[name] - expected[name]))) <= tolerance * scale, name
