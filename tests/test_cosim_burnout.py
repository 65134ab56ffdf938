"""The co-simulation row at the burn-out time holds one motor state (FMUs in a subprocess).

With the FlexibleVehicle outputs computed from the state and the inputs of the communication
point (the monolithic simulation's convention), the row at burn-out pairs the motor-off
``thrust`` and ``motor_on`` with the motor-off axial force; before, the vehicle's loads used the
inputs held over the last step, the motor-on CA beside the motor-off inputs.
"""

import textwrap

import numpy as np
import pytest

from fmu_support import run_snippet
from flexvehicle.aero import vehicle_a_model

BURNOUT_S = 0.05  # ignition at -3.95 s: vehicle A's 4 s burn ends 50 ms into the run

RUN = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        run = run_system(system, "rigid", stop_s=0.1, step_s=1e-3, output_interval_s=1e-3,
                         overrides={"ThrustAtmosphere.ignition_time": ARGS["ignition"]})
    emit({name: run.table[name].tolist() for name in run.table.dtype.names})
"""


@pytest.fixture(scope="module")
def rows(fmu_provider):
    return run_snippet(textwrap.dedent(RUN), {"ssp": str(fmu_provider.ssp_path()), "ignition": BURNOUT_S - 4.0},
                       timeout=300)


def test_every_row_holds_one_motor_state(rows):
    aero = vehicle_a_model()
    area = np.pi * 0.5**2 / 4.0
    times = np.asarray(rows["time"])
    at_burnout = int(np.argmin(np.abs(times - BURNOUT_S)))
    assert times[at_burnout] == pytest.approx(BURNOUT_S, abs=1e-12)
    for k in range(len(times)):
        motor_on = bool(rows["motor_on"][k])
        assert motor_on == (times[k] < BURNOUT_S - 1e-9), times[k]
        assert (rows["thrust"][k] > 0.0) == motor_on
        ca = aero.coefficients(rows["alpha"][k], rows["beta"][k], rows["mach"][k], motor_on)[0]
        assert rows["aero_force_x"][k] == pytest.approx(-rows["dynamic_pressure"][k] * area * ca, rel=1e-12), times[k]
    # the two CA models differ enough for the check to see a mixed row
    on = aero.coefficients(0.0, 0.0, 3.0, True)[0]
    off = aero.coefficients(0.0, 0.0, 3.0, False)[0]
    assert abs(on / off - 1.0) > 0.05


def test_model_structure_declares_which_outputs_depend_on_the_inputs(fmu_provider):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_provider.path("FlexibleVehicle")))
    dependencies = {unknown.variable.name: sorted(v.name for v in (unknown.dependencies or []))
                    for unknown in md.outputs}
    wind = ["wind_down", "wind_east", "wind_north"]
    assert dependencies["altitude"] == [] and dependencies["zeta_1"] == [] and dependencies["q"] == []
    assert dependencies["alpha"] == wind
    assert dependencies["mach"] == sorted(["speed_of_sound"] + wind)
    assert dependencies["dynamic_pressure"] == sorted(["air_density"] + wind)
    assert dependencies["aero_force_x"] == sorted(["motor_on", "air_density", "speed_of_sound"] + wind)
