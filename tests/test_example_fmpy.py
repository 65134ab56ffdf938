"""examples/fmpy_cosim.py (fmpy's public API only) against ``flexcosim run``: bit for bit.

Both run in subprocesses, as users run them. The example writes every communication point;
flexcosim records every 10 ms and at the stop: at every time flexcosim recorded, alpha, beta,
q, r, Mach, dynamic pressure and altitude must be the same floats, and both runs must stop at
the same step (scenario A, elastic: |alpha| > 10 deg at t = 4.307 s).
"""

import csv
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from fmu_support import ROOT, run_snippet
from shared_results import closed_loop_run, flexcosim_run
from flexvehicle.results import read_csv

EXAMPLE = ROOT / "examples" / "fmpy_cosim.py"
COMPARED = ("alpha", "beta", "q", "r", "mach", "dynamic_pressure", "altitude")


def read_example_csv(path):
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    names = [cell.split(" [")[0] for cell in rows[0]]
    values = np.array([[float(cell) for cell in row] for row in rows[1:]])
    return {name: values[:, index] for index, name in enumerate(names)}


@pytest.fixture(scope="module")
def both_runs(fmu_provider, tmp_path_factory, shared_results):
    work = tmp_path_factory.mktemp("fmpy_example")
    build = work / "build"
    build.mkdir()
    for name in ("FlexibleVehicle", "ThrustAtmosphere"):
        (build / f"{name}.fmu").symlink_to(fmu_provider.path(name))
    example = subprocess.run([sys.executable, str(EXAMPLE), "--build", str(build), "--out",
                              str(work / "example" / "elastic")], capture_output=True, text=True,
                             cwd=work, timeout=600)
    assert example.returncode == 0, example.stdout + example.stderr
    # `flexcosim run SSP --elastic` (tests/shared_results.py: the same run test_native_host.py reads)
    cosim, cosim_out = flexcosim_run(shared_results, fmu_provider.ssp_path(), "--elastic")
    assert cosim.returncode == 0, cosim.stderr
    table, _ = read_csv(cosim_out / "elastic.csv")
    return example.stdout, read_example_csv(work / "example" / "elastic.csv"), table, work


def test_the_example_reproduces_flexcosim_bit_for_bit(both_runs):
    stdout, example, cosim, _ = both_runs
    step = {int(round(t / 1e-3)): i for i, t in enumerate(example["time"])}
    rows = [step[int(round(t / 1e-3))] for t in cosim["time"]]
    assert len(rows) == len(cosim) > 400
    # times are labels (n h, which flexcosim may write as the rounded grid value); the values are exact
    np.testing.assert_allclose(example["time"][rows], cosim["time"], rtol=0, atol=1e-12)
    for name in COMPARED:
        np.testing.assert_array_equal(example[name][rows], cosim[name], err_msg=name)
    # the same last step: 4.307 s, where |alpha| first exceeds 10 deg (SPEC section 6: 4.29 s)
    assert example["time"][-1] == pytest.approx(cosim["time"][-1], abs=1e-12)
    assert example["time"][-1] == pytest.approx(4.307, abs=1e-12)
    assert np.degrees(max(abs(example["alpha"][-1]), abs(example["beta"][-1]))) > 10.0
    assert np.degrees(np.max(np.abs(np.r_[example["alpha"][:-1], example["beta"][:-1]]))) <= 10.0
    assert "exceeded the limit 10 deg at t = 4.307 s" in stdout


#: Stop time of the rigid comparison [s]: a property of the two masters (the same exchange, the
#: same floats), not of the flight, so the first 0.5 s suffice: the motor burns (it does so for
#: 4 s), the air data change with the altitude every step and the rigid body pitches and yaws
#: from alpha0, beta0. Scenario A's rigid 10 s (bounded) runs in test_standalone_equality.py.
RIGID_STOP_S = 0.5


def test_the_rigid_example_reproduces_flexcosim_bit_for_bit(fmu_provider, tmp_path):
    build = tmp_path / "build"
    build.mkdir()
    for name in ("FlexibleVehicle", "ThrustAtmosphere"):
        (build / f"{name}.fmu").symlink_to(fmu_provider.path(name))
    example = subprocess.run([sys.executable, str(EXAMPLE), "--build", str(build), "--rigid", "--stop",
                              f"{RIGID_STOP_S:g}", "--out", str(tmp_path / "rigid")], capture_output=True, text=True,
                             cwd=tmp_path, timeout=600)
    assert example.returncode == 0, example.stdout + example.stderr
    assert f"rigid: reached the end time {RIGID_STOP_S:g} s" in example.stdout
    cosim = subprocess.run([sys.executable, "-m", "flexcosim.cli", "run", str(fmu_provider.ssp_path()), "--rigid",
                            "--stop", f"{RIGID_STOP_S:g}", "--out", str(tmp_path / "cosim")], capture_output=True,
                           text=True, cwd=tmp_path, timeout=600)
    assert cosim.returncode == 0, cosim.stderr
    mine, (table, _) = read_example_csv(tmp_path / "rigid.csv"), read_csv(tmp_path / "cosim" / "rigid.csv")
    rows = np.rint(table["time"] / 1e-3).astype(int)
    assert len(rows) == 51 and len(mine["time"]) == 501
    for name in COMPARED:
        np.testing.assert_array_equal(mine[name][rows], table[name], err_msg=name)
    # the rigid vehicle (flexcosim's run carries no bending), and it moved: not a comparison of constants
    assert not np.any(table["zeta_1"])
    assert np.ptp(table["alpha"]) > 1e-4 and np.ptp(table["altitude"]) > 0.0


def test_the_example_starts_at_scenario_a_and_plots(both_runs):
    _, example, _, work = both_runs
    assert example["mach"][0] == pytest.approx(3.0, rel=1e-12)        # air at 1000 m before step 1
    assert example["altitude"][0] == 1000.0
    assert np.degrees(example["alpha"][0]) == pytest.approx(1.0, rel=1e-12)
    assert np.degrees(example["beta"][0]) == pytest.approx(0.5, rel=1e-12)
    assert (work / "example" / "elastic.png").stat().st_size > 10000


def test_the_example_names_a_missing_build(tmp_path):
    completed = subprocess.run([sys.executable, str(EXAMPLE), "--build", str(tmp_path)],
                               capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert completed.returncode == 2
    assert "FlexibleVehicle.fmu not found: run python build.py first" in completed.stderr


def test_fmpy_simulate_ssp_stops_at_the_first_step_as_the_readme_says(fmu_provider):
    """fmpy 0.3.x's simulate_ssp sets every connector to 0.0 and passes it before the first
    doStep: the vehicle receives air_density = 0 and refuses the step (fmi2Discard). The same
    SSP runs in flexcosim (test above) and libcosim (test_cosim_libcosim.py)."""
    code = textwrap.dedent("""
        import fmpy
        from fmpy.ssp.simulation import simulate_ssp
        try:
            simulate_ssp(ARGS["ssp"], stop_time=0.01, step_size=1e-3)
            emit({"error": None, "version": fmpy.__version__})
        except Exception as error:
            emit({"error": str(error), "version": fmpy.__version__})
    """)
    result = run_snippet(code, {"ssp": str(fmu_provider.ssp_path())}, timeout=300)
    if not result["version"].startswith("0.3."):
        pytest.skip(f"fmpy {result['version']}: the README describes fmpy 0.3.x")
    # discard with pythonfmu's own binaries; a native front layer may answer the zero density
    # with fmi2Error instead (issue 10): either way the first step is refused
    assert result["error"] in ("fmi2DoStep failed with status 2 (discard).",
                               "fmi2DoStep failed with status 3 (error).")


@pytest.mark.parametrize("arguments", [["--step", "0"], ["--stop", "1.0005"], ["--step=-1e-3"]])
def test_the_example_refuses_a_stop_time_off_the_grid(tmp_path, arguments):
    completed = subprocess.run([sys.executable, str(EXAMPLE), "--build", str(tmp_path), *arguments],
                               capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert completed.returncode == 2 and "must be a whole number (>= 1) of steps" in completed.stderr


#: Runs of build/VehicleA_autopilot.ssp and the example's options for the same system.
CLOSED_LOOP_RUNS = {"nominal": [], "forward_gyro": ["--imu-station", "1.0", "--rate-gain", "0.2"]}


@pytest.mark.parametrize("run", sorted(CLOSED_LOOP_RUNS))
def test_the_closed_loop_example_reproduces_flexcosim_bit_for_bit(fmu_provider, tmp_path, run, shared_results):
    build = tmp_path / "build"
    build.mkdir()
    for name in ("FlexibleVehicle", "ThrustAtmosphere", "Autopilot"):
        (build / f"{name}.fmu").symlink_to(fmu_provider.path(name))
    example = subprocess.run([sys.executable, str(EXAMPLE), "--build", str(build), "--autopilot",
                              *CLOSED_LOOP_RUNS[run], "--stop", "1", "--out", str(tmp_path / run)],
                             capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert example.returncode == 0, example.stdout + example.stderr
    # `flexcosim run SSP --run nominal --run forward_gyro --stop 1 --json`, once for both runs and
    # the other files that read it (tests/shared_results.py)
    cosim, cosim_out = closed_loop_run(shared_results, fmu_provider.ssp_path("VehicleA_autopilot"))
    assert cosim.returncode == 0, cosim.stderr
    mine, (table, _) = read_example_csv(tmp_path / f"{run}.csv"), read_csv(cosim_out / f"{run}.csv")
    rows = np.rint(table["time"] / 1e-3).astype(int)
    assert len(rows) == 101
    for name in COMPARED + ("zeta_1", "imu_q", "fin_pitch", "fin_yaw"):
        np.testing.assert_array_equal(mine[name][rows], table[name], err_msg=name)
    # bending mode 1 decays with the gyro at its slope node (0.59 mm at 0.4-0.6 s, 0.22 mm at
    # 0.8-1 s); with the forward gyro above the critical gain it stays at about 4.5 mm (the
    # fins at their 300 deg/s rate limit)
    zeta = np.abs(mine["zeta_1"])
    early, late = zeta[400:600].max(), zeta[800:1001].max()
    if run == "nominal":
        assert late < 0.5 * early < 0.5e-3
    else:
        assert late > 0.9 * early > 3e-3
