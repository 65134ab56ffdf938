"""The master's pure-Python parts without FMUs: time grid, recorder, stop condition, errors."""

import math

import numpy as np
import pytest

from flexcosim.errors import FmuError, InputError, status_name
from flexcosim.master import time_grid
from flexcosim.recorder import Recorder, column_names, split_reference
from flexcosim.stop import AngleLimit


class FakeVariable:
    def __init__(self, kind):
        self.type = kind


class FakeModel:
    def __init__(self, units):
        self.units = units

    def unit(self, name):
        return self.units.get(name)


class FakeComponent:
    """What the recorder and the stop condition use of an FmuComponent: variable, model, reader."""

    def __init__(self, values, kinds, units):
        self.values, self.kinds = values, kinds
        self.model = FakeModel(units)

    def variable(self, name):
        return FakeVariable(self.kinds[name])

    def reader(self, names):
        return lambda: [float(self.values[n]) for n in names]


def test_time_grid_is_a_whole_number_of_steps():
    assert time_grid(0.0, 10.0, 1e-3) == 10000
    assert time_grid(0.0, 0.3, 1e-3) == 300          # 0.3 / 1e-3 = 299.99999999999994
    assert time_grid(1.0, 2.0, 0.25) == 4
    for start, stop, step, message in ((0.0, 0.0105, 1e-3, "not a whole number"), (0.0, 1.0, 0.0, "must be > 0"),
                                       (0.0, -1.0, 1e-3, "must be after"), (0.0, math.inf, 1e-3, "not finite")):
        with pytest.raises(InputError, match=message):
            time_grid(start, stop, step)


def test_column_names_are_bare_unless_two_components_share_a_name():
    assert column_names(["V.alpha", "V.thrust", "A.air_pressure"]) == ["alpha", "thrust", "air_pressure"]
    assert column_names(["V.altitude", "A.altitude", "V.mach"]) == ["V.altitude", "A.altitude", "mach"]
    assert split_reference("V.aero.force") == ("V", "aero.force")
    with pytest.raises(InputError, match="must be Component.variable"):
        split_reference("alpha")
    with pytest.raises(InputError, match="duplicate columns: time"):
        column_names(["V.time"])


def test_recorder_keeps_rows_with_units_and_writes_csv(tmp_path):
    from flexvehicle.results import read_csv

    vehicle = FakeComponent({"alpha": 0.1, "motor_on": True, "steps": 3},
                            {"alpha": "Real", "motor_on": "Boolean", "steps": "Integer"},
                            {"alpha": "rad"})
    recorder = Recorder(["V.alpha", "V.motor_on", "V.steps"], 0.01)
    recorder.bind({"V": vehicle})
    recorder.sample(0.0)
    vehicle.values.update(alpha=0.2, motor_on=False)
    recorder.sample(0.01)
    table = recorder.table()
    assert table.dtype.names == ("time", "alpha", "motor_on", "steps")
    np.testing.assert_array_equal(table["alpha"], [0.1, 0.2])
    np.testing.assert_array_equal(table["motor_on"], [1.0, 0.0])
    assert recorder.units == {"time": "s", "alpha": "rad", "motor_on": "1", "steps": "1"}
    recorder.write_csv(tmp_path / "r.csv")
    again, units = read_csv(tmp_path / "r.csv")
    assert np.array_equal(again, table) and units["alpha"] == "rad"
    with pytest.raises(InputError, match="no component 'W'"):
        Recorder(["W.alpha"], 0.01).bind({"V": vehicle})
    with pytest.raises(InputError, match="must be > 0"):
        Recorder(["V.alpha"], 0.0)


def test_angle_limit_reasons_read_like_the_monolithic_ones():
    vehicle = FakeComponent({"alpha": math.radians(1.0), "beta": math.radians(0.5)},
                            {"alpha": "Real", "beta": "Real"}, {})
    limit = AngleLimit("V", 10.0)
    limit.bind({"V": vehicle})
    assert limit.check(0.5) is None
    vehicle.values["beta"] = math.radians(-10.5)
    assert limit.check(4.25) == "|beta| = 10.500 deg exceeded the limit 10 deg at t = 4.25 s"
    vehicle.values["alpha"] = math.radians(12.0)
    assert limit.check(4.3).startswith("|alpha| = 12.000 deg exceeded")
    vehicle.values["alpha"] = math.nan
    assert limit.check(4.4) == "V.alpha became non-finite (nan) at t = 4.4 s"
    with pytest.raises(InputError, match="must be > 0"):
        AngleLimit("V", 0.0)
    with pytest.raises(InputError, match="no component 'X'"):
        AngleLimit("X").bind({"V": vehicle})


def test_fmu_errors_are_one_line_naming_component_call_and_message():
    error = FmuError("FlexibleVehicle", "fmi2DoStep(t = 0 s, h = 0.001 s)", 2,
                     "state became\nnon-finite")
    assert str(error) == ("FlexibleVehicle: fmi2DoStep(t = 0 s, h = 0.001 s) returned fmi2Discard: "
                          "state became non-finite")
    logged = FmuError("ThrustAtmosphere", "fmi2ExitInitializationMode", 3, "invalid parameter", logged=True)
    assert str(logged) == "ThrustAtmosphere: fmi2ExitInitializationMode logged an error: invalid parameter"
    assert status_name(4) == "fmi2Fatal" and status_name(9) == "status 9"
    assert "(the FMU logged no message)" in str(FmuError("X", "fmi2Terminate", 3))
