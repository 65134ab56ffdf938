"""ssp/ and build/VehicleA.ssp: schema, structure, parameter sets, bindings, and the checks that
run before any FMU is loaded (these tests read modelDescription.xml only, so they run in the
pytest process).
"""

import math
import zipfile

import pytest

from flexcosim.component import FmuModel
from flexcosim.connection import Connection, check_connections, dependency_order, units_agree
from flexcosim.errors import InputError
from flexcosim.ssp import pack_ssp, read_system
from flexvehicle.simulate import scenario_a
from fmu_support import ROOT, edited_ssp_dir, load_build_module

#: SPEC section 8: ThrustAtmosphere.altitude <- FlexibleVehicle.altitude and
#: FlexibleVehicle.{thrust, motor_on, air_density, speed_of_sound} <- ThrustAtmosphere.
SPEC_CONNECTIONS = {
    ("FlexibleVehicle", "altitude", "ThrustAtmosphere", "altitude"),
    *{("ThrustAtmosphere", name, "FlexibleVehicle", name)
      for name in ("thrust", "motor_on", "air_density", "speed_of_sound")},
}


@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path()


@pytest.fixture(scope="module")
def system(ssp):
    with read_system(ssp) as description:
        yield description


def test_the_ssd_validates_against_the_ssp_schema_with_fmpy(ssp):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    ssd = read_ssd(str(ssp), validate=True)         # raises if the SSD or a bound .ssv is invalid
    assert ssd.version == "1.0" and ssd.name == "VehicleA"
    for name in ("VehicleA_elastic.ssv", "VehicleA_rigid.ssv"):
        assert read_ssv(str(ROOT / "ssp" / name), validate=True).name == name[:-4]


def test_the_system_is_scenario_a_of_spec_section_8(system):
    assert list(system.components) == ["FlexibleVehicle", "ThrustAtmosphere"]
    assert {(c.source_component, c.source_variable, c.target_component, c.target_variable)
            for c in system.connections} == SPEC_CONNECTIONS
    assert (system.start_time_s, system.stop_time_s, system.step_s) == (0.0, 10.0, 1e-3)
    vehicle = system.components["FlexibleVehicle"].connectors
    atmosphere = system.components["ThrustAtmosphere"].connectors
    assert (vehicle["altitude"].kind, vehicle["altitude"].type, vehicle["altitude"].unit) == ("output", "Real", "m")
    assert (atmosphere["altitude"].kind, atmosphere["altitude"].unit) == ("input", "m")
    for name, unit in (("thrust", "N"), ("air_density", "kg/m3"), ("speed_of_sound", "m/s")):
        assert (vehicle[name].kind, vehicle[name].unit) == ("input", unit)
        assert (atmosphere[name].kind, atmosphere[name].unit) == ("output", unit)
    assert vehicle["motor_on"].type == atmosphere["motor_on"].type == "Boolean"
    # every connector unit is the FMU's own
    for name, spec in system.components.items():
        model = system.model(name)
        for connector in spec.connectors.values():
            if connector.type == "Real":
                assert model.unit(connector.name) == connector.unit, (name, connector.name)
    assert list(system.runs) == ["rigid", "elastic"]


def test_the_parameter_sets_hold_scenario_a(system):
    initial = scenario_a().initial
    elastic = system.parameters("elastic")["FlexibleVehicle"]
    rigid = system.parameters("rigid")["FlexibleVehicle"]
    assert elastic["elastic"] is True and rigid["elastic"] is False
    for values in (elastic, rigid):
        assert values["n_bending_modes"] == 3 and values["n_torsion_modes"] == 1
        assert values["stiffness_scale"] == 1.0 and values["internal_step"] == 2.5e-4
        # bit for bit the monolithic scenario A (so that the runs can agree to 1e-9)
        assert values["alpha0"] == initial.alpha_rad == math.radians(1.0)
        assert values["beta0"] == initial.beta_rad == math.radians(0.5)
        assert (values["altitude0"], values["mach0"]) == (initial.altitude_m, initial.mach)
        for name in ("flight_path_angle0", "heading0", "roll0", "p0", "q0", "r0"):
            assert values[name] == 0.0, name
    assert {k: v for k, v in elastic.items() if k != "elastic"} == \
        {k: v for k, v in rigid.items() if k != "elastic"}
    # the system's own binding (what other SSP tools apply) is the elastic set
    assert system.parameters(None)["FlexibleVehicle"] == elastic
    assert system.parameters("rigid")["ThrustAtmosphere"] == {
        "thrust_scale": 1.0, "ignition_time": 0.0, "temperature_offset": 0.0}


def test_overrides_win_and_are_converted_to_the_variable_types(system):
    values = system.parameters("rigid", {"FlexibleVehicle.stiffness_scale": "0.8",
                                         "FlexibleVehicle.n_bending_modes": "2",
                                         "FlexibleVehicle.elastic": "true",
                                         "ThrustAtmosphere.thrust_scale": "0.5"})
    assert values["FlexibleVehicle"]["stiffness_scale"] == 0.8
    assert values["FlexibleVehicle"]["n_bending_modes"] == 2
    assert values["FlexibleVehicle"]["elastic"] is True
    assert values["ThrustAtmosphere"]["thrust_scale"] == 0.5
    for overrides, message in (
            ({"FlexibleVehicle.n_bending_modes": "2.5"}, "is not an integer"),
            ({"FlexibleVehicle.elastic": "maybe"}, "is not a Boolean"),
            ({"FlexibleVehicle.stifness_scale": "1"}, "FlexibleVehicle has no variable 'stifness_scale'"),
            ({"Vehicle.stiffness_scale": "1"}, "there is no component 'Vehicle'"),
            ({"FlexibleVehicle.alpha": "1"}, "cannot be set (causality output"),
            ({"stiffness_scale": "1"}, "must be Component.variable")):
        with pytest.raises(InputError, match=message.replace("(", r"\(")):
            system.parameters("elastic", overrides)
    with pytest.raises(InputError, match="defines no run 'flexible'"):
        system.parameters("flexible")


def test_system_bindings_with_a_prefix_override_component_bindings(ssp, tmp_path):
    binding = """
    <ssd:ParameterBindings>
      <ssd:ParameterBinding prefix="FlexibleVehicle.">
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="softer">
            <ssv:Parameters>
              <ssv:Parameter name="stiffness_scale"><ssv:Real value="0.7"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>"""
    folder = edited_ssp_dir(ssp, tmp_path / "s", {"SystemStructure.ssd": [("\n    <ssd:Elements>", binding)]})
    with read_system(folder) as system:
        assert len(system.system_bindings) == 1
        for run in ("rigid", "elastic"):
            assert system.parameters(run)["FlexibleVehicle"]["stiffness_scale"] == 0.7
        assert system.parameters("rigid", {"FlexibleVehicle.stiffness_scale": 0.9})[
            "FlexibleVehicle"]["stiffness_scale"] == 0.9


def test_the_ssp_archive_is_complete_and_deterministic(ssp, tmp_path, fmu_provider):
    with zipfile.ZipFile(ssp) as archive:
        names = archive.namelist()
        assert names == ["SystemStructure.ssd", "VehicleA_elastic.ssv", "VehicleA_rigid.ssv",
                         "resources/FlexibleVehicle.fmu", "resources/ThrustAtmosphere.fmu"]
        assert archive.read("SystemStructure.ssd") == (ROOT / "ssp" / "SystemStructure.ssd").read_bytes()
        assert archive.read("resources/FlexibleVehicle.fmu") == \
            fmu_provider.path("FlexibleVehicle").read_bytes()
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    build = load_build_module()
    definition = build.SSP_DEFINITIONS[0]
    assert definition.fmu_sources() == ["resources/FlexibleVehicle.fmu", "resources/ThrustAtmosphere.fmu"]
    fmus = {s: fmu_provider.path(s.split("/")[1][:-4]) for s in definition.fmu_sources()}
    again = pack_ssp(tmp_path / "again.ssp", ROOT / definition.ssd, [ROOT / f for f in definition.files], fmus)
    assert again.read_bytes() == ssp.read_bytes()


def test_an_ssd_directory_reads_like_the_archive(ssp, tmp_path, system):
    with read_system(edited_ssp_dir(ssp, tmp_path / "d")) as folder:
        assert folder.connections == system.connections
        assert folder.parameters("rigid") == system.parameters("rigid")
        assert folder.components["FlexibleVehicle"].fmu_path == tmp_path / "d" / "resources" / "FlexibleVehicle.fmu"
    with read_system(tmp_path / "d" / "SystemStructure.ssd") as same:   # the .ssd file itself
        assert same.root == tmp_path / "d"


SSD = "SystemStructure.ssd"
ALTITUDE_OUT = '<ssd:Connector name="altitude" kind="output"><ssc:Real unit="m"/></ssd:Connector>'


@pytest.mark.parametrize("edits, remove, message", [
    ({SSD: [('<ssd:SystemStructureDescription version="1.0"', '<ssd:SystemStructureDescription')]}, (),
     "does not validate against the SSP 1.0 schema"),
    ({SSD: [("<ssd:Elements>", "<ssd:Elements><ssd:Wrong/>")]}, (),
     "does not validate against the SSP 1.0 schema"),
    ({SSD: [("</ssd:System>", "</ssd:Systm>")]}, (), "is not well-formed XML"),
    ({"VehicleA_rigid.ssv": [('<ssv:Integer value="3"/>', '<ssv:Integer value="three"/>')]}, (),
     "parameter binding VehicleA_rigid.ssv of run rigid does not validate"),
    ({SSD: [('source="VehicleA_elastic.ssv"/>\n        </ssd:ParameterBindings>',
             'source="VehicleA_soft.ssv"/>\n        </ssd:ParameterBindings>')]}, (),
     "parameter binding VehicleA_soft.ssv of FlexibleVehicle: file .* not found"),
    ({}, ("resources/FlexibleVehicle.fmu",), "component FlexibleVehicle .*FlexibleVehicle.fmu does not exist"),
    ({SSD: [(ALTITUDE_OUT, ALTITUDE_OUT.replace('"altitude"', '"altitud"')),
            ('startConnector="altitude"', 'startConnector="altitud"')]}, (),
     "connector FlexibleVehicle.altitud: FlexibleVehicle has no variable 'altitud'"),
    ({SSD: [(ALTITUDE_OUT, ALTITUDE_OUT.replace('unit="m"', 'unit="km"'))]}, (),
     "connector FlexibleVehicle.altitude: unit mismatch, the SSD gives km but the FMU variable is in m"),
    ({SSD: [('startConnector="thrust" endElement', 'startConnector="air_pressure" endElement')]}, (),
     "component ThrustAtmosphere declares no connector 'air_pressure'"),
    ({SSD: [('<ssd:Connector name="thrust" kind="input"><ssc:Real unit="N"/>',
             '<ssd:Connector name="thrust" kind="output"><ssc:Real unit="N"/>')]}, (),
     "connector FlexibleVehicle.thrust is an output but the FMU variable's causality is input"),
    ({"VehicleA_elastic.ssv": [('<ssv:Integer value="3"/>', '<ssv:Real value="3.0"/>')]}, (),
     "VehicleA_elastic.ssv: FlexibleVehicle.n_bending_modes is given as Real but the FMU variable is Integer"),
    ({"VehicleA_rigid.ssv": [('value="1000.0" unit="m"', 'value="1.0" unit="km"')]}, (),
     "VehicleA_rigid.ssv: FlexibleVehicle.altitude0 is given in km but the FMU variable is in m"),
    ({SSD: [('<fv:ParameterBinding component="FlexibleVehicle" source="VehicleA_rigid.ssv"/>',
             '<fv:ParameterBinding component="Vehicle" source="VehicleA_rigid.ssv"/>')]}, (),
     "run rigid binds parameters to an unknown component 'Vehicle'"),
])
def test_bad_systems_fail_with_one_line_before_any_fmu_runs(ssp, tmp_path, edits, remove, message):
    folder = edited_ssp_dir(ssp, tmp_path / "bad", edits, remove)
    with pytest.raises(InputError, match=message) as error:
        read_system(folder)
    assert "\n" not in str(error.value)


def test_a_missing_or_foreign_system_file(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_system(tmp_path / "nothing.ssp")
    text = tmp_path / "notes.ssp"
    text.write_text("not a zip", encoding="utf-8")
    with pytest.raises(InputError, match="neither an .ssp archive nor an SSD directory"):
        read_system(text)
    with pytest.raises(InputError, match="there is no SystemStructure.ssd"):
        read_system(tmp_path)


# ----------------------------------------------------------------------------- connections
@pytest.fixture(scope="module")
def models(fmu_provider):
    return {name: FmuModel(fmu_provider.path(name)) for name in ("FlexibleVehicle", "ThrustAtmosphere")}


def test_unit_agreement_by_name_or_by_base_units():
    from fmpy.ssp.ssd import Unit

    table = {"N": Unit(name="N", kg=1, m=1, s=-2), "kg.m/s2": Unit(name="kg.m/s2", kg=1, m=1, s=-2),
             "m": Unit(name="m", m=1), "km": Unit(name="km", m=1, factor=1000.0)}
    assert units_agree("N", "N") and units_agree("N", None) and units_agree("", "m")
    assert units_agree("N", "kg.m/s2", [table])
    assert not units_agree("m", "km", [table])           # same dimension, another factor
    assert not units_agree("N", "Pa", [table])           # Pa undefined: cannot be proven equal


def test_connection_checks_name_causality_type_and_unit(models):
    good = [Connection("FlexibleVehicle", "altitude", "ThrustAtmosphere", "altitude")]
    assert check_connections(models, good) == good
    for connection, message in (
            (Connection("FlexibleVehicle", "altitud", "ThrustAtmosphere", "altitude"),
             "FlexibleVehicle has no variable 'altitud'"),
            (Connection("ThrustAtmosphere", "altitude", "FlexibleVehicle", "thrust"), "is not an output"),
            (Connection("FlexibleVehicle", "alpha", "ThrustAtmosphere", "thrust"), "is not an input"),
            (Connection("ThrustAtmosphere", "motor_on", "FlexibleVehicle", "thrust"), "type mismatch"),
            (Connection("FlexibleVehicle", "mach", "ThrustAtmosphere", "altitude"),
             "unit mismatch, FlexibleVehicle.mach is in 1 and ThrustAtmosphere.altitude in m"),
            (Connection("Nose", "altitude", "ThrustAtmosphere", "altitude"), "no component 'Nose'")):
        with pytest.raises(InputError, match=message):
            check_connections(models, [connection])
    twice = good + [Connection("FlexibleVehicle", "north", "ThrustAtmosphere", "altitude")]
    with pytest.raises(InputError, match="already connected to FlexibleVehicle.altitude"):
        check_connections(models, twice)


def test_dependency_order_puts_the_feedthrough_atmosphere_first(system, models):
    assert models["ThrustAtmosphere"].has_feedthrough("air_density")
    assert not models["ThrustAtmosphere"].has_feedthrough("thrust")
    assert not models["FlexibleVehicle"].has_feedthrough("altitude")
    order, loops = dependency_order(["FlexibleVehicle", "ThrustAtmosphere"], system.connections, models)
    assert order == ["ThrustAtmosphere", "FlexibleVehicle"] and loops == []
    # an algebraic loop of feedthrough outputs is reported, not hidden
    loop = [Connection("ThrustAtmosphere", "air_density", "FlexibleVehicle", "air_density"),
            Connection("FlexibleVehicle", "altitude", "ThrustAtmosphere", "altitude")]

    class Feedthrough:
        def __init__(self, model):
            self.model = model

        def has_feedthrough(self, output):
            return True

    order, loops = dependency_order(["FlexibleVehicle", "ThrustAtmosphere"], loop,
                                    {name: Feedthrough(m) for name, m in models.items()})
    assert loops == ["FlexibleVehicle", "ThrustAtmosphere"]
