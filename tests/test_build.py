"""build.py: FMU definitions, bundling, modelDescription post-processing, determinism, errors."""

import ast
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from fmu_support import ROOT, load_build_module, run_snippet

build = load_build_module()


def run_build(*args, cwd=ROOT):
    return subprocess.run([sys.executable, str(ROOT / "build.py"), *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


# ----------------------------------------------------------------------------- definitions
def test_definitions_list_the_fmus_with_unique_module_names():
    names = {d.name: d for d in build.FMU_DEFINITIONS}
    assert set(names) == {"FlexibleVehicle", "ThrustAtmosphere", "Autopilot", "Wind"}
    assert names["Autopilot"].script == "fmu/autopilot_fmu.py"
    assert names["Wind"].script == "fmu/wind_fmu.py"
    assert names["FlexibleVehicle"].script == "fmu/flexiblevehicle_fmu.py"
    assert names["ThrustAtmosphere"].script == "fmu/thrustatmosphere_fmu.py"
    aliases = [d.package_alias for d in build.FMU_DEFINITIONS]
    stems = [Path(d.script).stem for d in build.FMU_DEFINITIONS]
    assert len(set(aliases)) == len(aliases) and len(set(stems)) == len(stems)
    assert all(alias.startswith("flexvehicle_") for alias in aliases)
    assert names["ThrustAtmosphere"].skip_if_missing is False


def test_package_uses_only_relative_imports():
    # The FMUs bundle renamed copies of the package: an absolute "flexvehicle" import inside it
    # would load a different (or no) package inside the FMU.
    offenders = []
    for path in sorted((ROOT / "src" / "flexvehicle").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            offenders += [f"{path.relative_to(ROOT)}:{node.lineno}" for name in names
                          if name == "flexvehicle" or name.startswith("flexvehicle.")]
    assert offenders == []


def test_package_files_are_python_and_package_data_only():
    from fnmatch import fnmatch

    files = build.package_files()
    patterns = build.package_data_patterns()
    assert "data/*.json" in patterns  # read from pyproject.toml
    assert Path("atmosphere.py") in files and Path("thrust.py") in files
    assert all(f.suffix == ".py" or any(fnmatch(f.as_posix(), p) for p in patterns)
               for f in files)
    assert not any("__pycache__" in f.parts or f.suffix == ".pyc" for f in files)
    on_disk = {p.relative_to(build.PACKAGE_DIR) for p in build.PACKAGE_DIR.rglob("*.py")
               if "__pycache__" not in p.parts}
    assert on_disk <= set(files)


# ----------------------------------------------------------------------------- post-processing
RAW_XML = b"""<?xml version="1.0" ?>
<fmiModelDescription fmiVersion="2.0" modelName="Demo" guid="random-1234"
    generationTool="PythonFMU 0.7.0" generationDateAndTime="2026-01-01T00:00:00+00:00"
    variableNamingConvention="structured">
  <CoSimulation needsExecutionTool="true" canGetAndSetFMUstate="false" modelIdentifier="Demo"/>
  <LogCategories><Category name="logAll" description="all"/></LogCategories>
  <DefaultExperiment startTime="5"/>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="0" causality="parameter" variability="tunable">
      <Real start="1"/></ScalarVariable>
    <ScalarVariable name="n_modes" valueReference="1" causality="parameter">
      <Integer start="3"/></ScalarVariable>
    <ScalarVariable name="angle" valueReference="2" causality="input"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="switch" valueReference="3" causality="input"><Boolean start="false"/>
      </ScalarVariable>
    <ScalarVariable name="force" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="rate" valueReference="5" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="on" valueReference="6" causality="output"><Boolean/></ScalarVariable>
    <ScalarVariable name="count" valueReference="7" causality="local"><Integer/>
      </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="5"/></Outputs></ModelStructure>
</fmiModelDescription>
"""

DECLARATIONS = {
    "units": {"gain": "1", "angle": "rad", "force": "N", "rate": "rad/s"},
    "output_dependencies": {"force": ["angle", "switch"], "rate": []},
    "default_experiment": {"startTime": 0.0, "stopTime": 2.5, "stepSize": 0.001},
}


def test_postprocessing_completes_the_model_description():
    text = build.postprocess_model_description(RAW_XML, DECLARATIONS, "guid-abc")
    root = ET.fromstring(text)
    assert root.get("guid") == "guid-abc" and "generationDateAndTime" not in root.attrib
    assert [child.tag for child in root] == ["CoSimulation", "UnitDefinitions", "LogCategories",
                                             "DefaultExperiment", "ModelVariables",
                                             "ModelStructure"]
    cosim = root.find("CoSimulation")
    assert cosim.get("canGetAndSetFMUstate") == "true"
    assert cosim.get("canSerializeFMUstate") == "true"
    units = {u.get("name"): u for u in root.find("UnitDefinitions")}
    assert sorted(units) == ["1", "N", "rad", "rad/s"]
    assert units["N"].find("BaseUnit").attrib == {"kg": "1", "m": "1", "s": "-2"}
    assert units["1"].find("BaseUnit").attrib == {}
    degree = units["rad"].find("DisplayUnit")
    assert degree.get("name") == "deg" and float(degree.get("factor")) == pytest.approx(57.29578)
    variables = {v.get("name"): v for v in root.find("ModelVariables")}
    assert variables["force"][0].get("unit") == "N"
    assert variables["angle"][0].get("unit") == "rad"
    assert variables["gain"].get("variability") == "tunable"  # kept
    assert variables["n_modes"].get("variability") == "fixed"
    for name in ("switch", "on", "count"):
        assert variables[name].get("variability") == "discrete", name
    assert variables["force"].get("variability") is None  # Real: continuous by default
    experiment = root.find("DefaultExperiment").attrib
    assert experiment == {"startTime": "0.0", "stopTime": "2.5", "stepSize": "0.001"}
    outputs = [u.attrib for u in root.find("ModelStructure/Outputs")]
    assert outputs == [{"index": "5", "dependencies": "3 4"}, {"index": "6", "dependencies": ""},
                       {"index": "7"}]
    initial = [u.attrib for u in root.find("ModelStructure/InitialUnknowns")]
    assert initial == [{"index": "5"}, {"index": "6"}, {"index": "7"}]
    # Deterministic, and stable when applied to its own output.
    assert build.postprocess_model_description(RAW_XML, DECLARATIONS, "guid-abc") == text
    assert build.postprocess_model_description(text, DECLARATIONS, "guid-abc") == text


def test_postprocessing_lists_every_declaration_problem():
    declarations = {
        "units": {"gain": "1", "angle": "furlong", "force": "N", "ghost": "m", "switch": "1"},
        "output_dependencies": {"force": ["gain"], "angle": []},
        "default_experiment": {"stopTime": 1.0, "duration": 3.0},
    }
    with pytest.raises(build.BuildError) as error:
        build.postprocess_model_description(RAW_XML, declarations, "g")
    problems = "\n".join(error.value.problems)
    for text in ["Real variable 'rate' has no unit in UNITS",
                 "unit 'furlong' of 'angle' is not in build.py's UNIT_BASE_EXPONENTS",
                 "UNITS names 'ghost', which is not a variable",
                 "UNITS gives a unit to 'switch', which is not a Real",
                 "OUTPUT_DEPENDENCIES[\'force\'] names 'gain', which is not an input",
                 "OUTPUT_DEPENDENCIES names 'angle', which is not an output",
                 "DEFAULT_EXPERIMENT has unknown keys ['duration']"]:
        assert text in problems
    assert len(error.value.problems) == 7


# ----------------------------------------------------------------------------- real builds
@pytest.fixture(scope="module")
def full_build(tmp_path_factory):
    """``python build.py --out <tmp>/all``, once for the tests below: (CompletedProcess, folder)."""
    out = tmp_path_factory.mktemp("build") / "all"
    return run_build("--out", str(out)), out


def test_build_is_deterministic_and_the_guid_comes_from_the_sources(tmp_path, full_build):
    """Two builds, the whole build and ``--only ThrustAtmosphere``, give the same bytes (and so
    does build/ThrustAtmosphere.fmu, a third build, when ``python build.py`` made it from the
    current sources: its GUID is the one the sources give).

    The ``--only`` build skips the standalone (C) FMUs (``--no-standalone``, 1.4 s of CPU instead
    of 7 s): only the pythonfmu ThrustAtmosphere.fmu is compared, and the whole build makes the
    standalone ones."""
    whole, whole_out = full_build
    alone = run_build("--out", str(tmp_path / "second"), "--only", "ThrustAtmosphere", "--no-standalone")
    outputs = []
    for completed, folder in ((whole, whole_out), (alone, tmp_path / "second")):
        assert completed.returncode == 0, completed.stderr
        assert "built" in completed.stdout and "no problems" in completed.stdout
        outputs.append(folder / "ThrustAtmosphere.fmu")
    assert not (tmp_path / "second" / "standalone").exists()
    descriptions = [build.read_model_description(path) for path in outputs]
    assert descriptions[0] == descriptions[1]
    assert outputs[0].read_bytes() == outputs[1].read_bytes()
    definition = next(d for d in build.FMU_DEFINITIONS if d.name == "ThrustAtmosphere")
    root = ET.fromstring(descriptions[0])
    assert root.get("guid") == build.guid_for(definition)
    made_before = ROOT / "build" / "ThrustAtmosphere.fmu"
    if made_before.is_file() and ET.fromstring(build.read_model_description(made_before)).get("guid") \
            == build.guid_for(definition):
        assert made_before.read_bytes() == outputs[0].read_bytes()
    assert "generationDateAndTime" not in root.attrib
    with zipfile.ZipFile(outputs[0]) as archive:
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_the_fmu_bundles_a_renamed_copy_of_the_package(thrust_atmosphere_fmu):
    with zipfile.ZipFile(thrust_atmosphere_fmu) as archive:
        names = set(archive.namelist())
        assert archive.read("resources/slavemodule.txt").decode() == "thrustatmosphere_fmu"
        assert (archive.read("resources/thrustatmosphere_fmu.py")
                == (ROOT / "fmu" / "thrustatmosphere_fmu.py").read_bytes())
        for relative in build.package_files():
            entry = f"resources/flexvehicle_thrustatmosphere/{relative.as_posix()}"
            assert archive.read(entry) == (build.PACKAGE_DIR / relative).read_bytes(), entry
    assert "binaries/linux64/ThrustAtmosphere.so" in names
    assert not any("__pycache__" in name or name.endswith(".pyc") for name in names)
    assert not any(name.startswith("resources/flexvehicle/") for name in names)
    assert not any(name.startswith("resources/flexiblevehicle_fmu") for name in names)


def test_a_raw_pythonfmu_build_fails_validation_and_postprocessing_fixes_it(tmp_path):
    result = run_snippet(textwrap.dedent("""
        import shutil, sys
        from pathlib import Path
        sys.path.insert(0, ARGS["root"])
        import build
        from fmpy.validation import validate_fmu
        from pythonfmu import FmuBuilder
        definition = next(d for d in build.FMU_DEFINITIONS if d.name == "ThrustAtmosphere")
        out = Path(ARGS["out"])
        bundle = out / "bundle" / definition.package_alias
        build.copy_package(bundle)
        raw = FmuBuilder.build_FMU(definition.script_path, dest=out / "raw.fmu",
                                   project_files=[bundle], canGetAndSetFMUstate=True,
                                   canSerializeFMUstate=True)
        raw_problems = validate_fmu(str(raw))
        fixed = shutil.copy(raw, out / "fixed.fmu")
        text = build.postprocess_model_description(build.read_model_description(Path(fixed)),
                                                   build.load_declarations(definition), "g-1")
        build.rewrite_fmu(Path(fixed), text)
        emit({"raw": raw_problems, "fixed": validate_fmu(str(fixed))})
    """), {"root": str(ROOT), "out": str(tmp_path)})
    raw = "\n".join(result["raw"])
    assert "InitialUnknowns" in raw and 'variability != "continuous"' in raw
    assert result["fixed"] == []


BAD_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

UNITS = {"y": "m"}
DEFAULT_EXPERIMENT = {"stopTime": 1.0}


class BadUnits(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x = 0.0
        self.y = 0.0
        self.register_variable(Real("x", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def test_a_slave_without_units_fails_the_build_and_leaves_the_output_alone(tmp_path):
    script = tmp_path / "badunits_fmu.py"
    script.write_text(BAD_SLAVE, encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old", encoding="utf-8")
    result = run_snippet(textwrap.dedent("""
        import sys
        sys.path.insert(0, ARGS["root"])
        import build
        definitions = [build.FmuDefinition("BadUnits", ARGS["script"], "flexvehicle_badunits"),
                       build.FmuDefinition("ThrustAtmosphere", "fmu/thrustatmosphere_fmu.py",
                                           "flexvehicle_thrustatmosphere")]
        try:
            build.build_fmus(ARGS["out"], definitions=definitions, echo=lambda line: None)
            emit(None)
        except build.BuildError as error:
            emit(error.problems)
    """), {"root": str(ROOT), "script": str(script), "out": str(out)})
    assert result == ["BadUnits: Real variable 'x' has no unit in UNITS"]
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]  # nothing landed


def test_missing_scripts_are_skipped_or_fail(tmp_path):
    lines = []
    optional = build.FmuDefinition("Later", "fmu/later_fmu.py", "flexvehicle_later",
                                   skip_if_missing=True)
    assert build.build_fmus(tmp_path / "a", definitions=[optional], echo=lines.append) == []
    assert lines == ["skipped Later: fmu/later_fmu.py does not exist yet"]
    required = build.FmuDefinition("Needed", "fmu/needed_fmu.py", "flexvehicle_needed")
    with pytest.raises(build.BuildError, match="Needed: fmu/needed_fmu.py does not exist"):
        build.build_fmus(tmp_path / "b", definitions=[required], echo=lines.append)
    assert not (tmp_path / "b").exists() or list((tmp_path / "b").iterdir()) == []


def test_command_line_builds_everything_and_reports_failures(tmp_path, full_build):
    completed, out = full_build
    assert completed.returncode == 0, completed.stderr
    assert (out / "ThrustAtmosphere.fmu").is_file()
    if (ROOT / "fmu" / "flexiblevehicle_fmu.py").exists():
        assert (out / "FlexibleVehicle.fmu").is_file()
    else:
        assert "skipped FlexibleVehicle: fmu/flexiblevehicle_fmu.py does not exist yet" in \
            completed.stdout
    failed = run_build("--out", str(tmp_path / "none"), "--only", "Nope")
    assert failed.returncode == 1
    assert "unknown FMU name(s): Nope" in failed.stderr
